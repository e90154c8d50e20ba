"""How the target moves: the target points (p, 3) at time t from where they rest (ground frame,
m; t in s). Every motion starts at rest (t = 0: the points where they rest) and has a
`duration`, the scenario's default length; `periodic` repeats it without end (wbc soak).
`trajectory(rest, times)` gives the points at many times at once (K, p, 3) — a run takes its
whole target motion so — and `points(rest, t)` at one: the same formula, written once per type. ::

    sway      out-and-back raised-cosine moves along a direction (the paper's)
    circle    the plate's translation around a circle of `radius` in the plane normal to `axis`
    rotation  the plate turned about `axis` through its centre, out to `angle` and back
    spline    the plate's translation through waypoints (a cubic spline, at rest at both ends)
    callable  any Python function of (t, rest) (CallableMotion; not a TOML type)

In TOML, `[motion] type = "sway" | "circle" | "rotation" | "spline"` (default "sway") with the
type's keys (MOTION_TYPES).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from ..base.errors import InputError
from ..base.schema import REQUIRED, Invalid, Tagged, integer, matrix, number, setting, tagged, vector

MAX_AMPLITUDE = 10.0     # m
MAX_PATTERN = 100.0      # multiples of the amplitude
MAX_TIME = 1e6           # s
MIN_WAYPOINT_GAP = 0.01  # s between a spline's waypoints (a third of the paper's control period)
MAX_SPLINE_REACH = 2 * MAX_AMPLITUDE   # m: a spline's overshoot between its waypoints


def _unit(motion, key: str) -> None:
    """Make `motion`'s vector `key` a unit numpy vector; a zero vector is refused."""
    v = np.asarray(getattr(motion, key), dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.abs(v).max() > 0:
        raise Invalid(motion, key, v.tolist(), "a non-zero vector")
    v = v / np.abs(v).max()   # scaled first: no overflow in the norm
    object.__setattr__(motion, key, v / np.linalg.norm(v))


AMPLITUDE = number(0.0, MAX_AMPLITUDE, "m")
PERIOD = number(0.0, MAX_TIME, "s", open_low=True)


def _wrap(t, duration: float, periodic: bool):
    """The times t (s, a number or an array) within one period where the motion repeats."""
    t = np.asarray(t, dtype=float)
    if not (periodic and duration > 0):
        return t
    return np.where(t >= 0, t % duration, t)


class _Translating:
    """A motion that translates the plate by `offsets(times)` (K, 3) m, ground frame."""

    def offset(self, t: float) -> np.ndarray:
        """Displacement of the target from its start at time t (s), ground frame, m."""
        return self.offsets(np.array([float(t)]))[0]

    def pose(self, rest: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R, p): the plate's rigid motion from rest at t, points = rest R^T + p."""
        return np.eye(3), self.offset(t)

    def points(self, rest: np.ndarray, t: float) -> np.ndarray:
        return rest + self.offset(t)

    def trajectory(self, rest: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The points (K, p, 3) at the times (K,) s."""
        return rest[None, :, :] + self.offsets(np.asarray(times, float))[:, None, :]


@dataclass(frozen=True)
class SwayMotion(_Translating):
    """Target translation along `direction`: segments of out-and-back raised-cosine moves.

    Segment k (duration `segment`, s) moves the target by pattern[k] * amplitude (m) and back:
    d(tau) = pattern[k] * amplitude * (1 - cos(2 pi tau / segment)) / 2, smooth (zero velocity at
    both ends). After the last segment the target rests where it started.
    """

    amplitude: float = setting(REQUIRED, AMPLITUDE, "how far each segment moves the target")
    segment: float = setting(REQUIRED, PERIOD, "the duration of one out-and-back move")
    direction: np.ndarray = setting((0.0, 1.0, 0.0), vector(3), "the direction of the moves (any length)")
    pattern: tuple[float, ...] = setting((1.0, -1.0, 1.0, -1.0), vector(None, MAX_PATTERN, nonempty=True),
                                         "each segment's move in amplitudes (its sign: the way)")
    periodic: bool = False   # repeat the pattern without end (wbc soak)

    def __post_init__(self):
        _unit(self, "direction")
        if len(self.pattern) == 0:
            raise Invalid(self, "pattern", [], "at least one segment")
        object.__setattr__(self, "pattern", tuple(float(v) for v in self.pattern))

    @property
    def duration(self) -> float:
        return self.segment * len(self.pattern)

    def offsets(self, times: np.ndarray) -> np.ndarray:
        t = _wrap(times, self.duration, self.periodic)
        k = np.floor(t / self.segment)
        moving = (t >= 0) & (k < len(self.pattern))
        k = np.where(moving, k, 0).astype(int)
        s = 0.5 * (1.0 - np.cos(2.0 * np.pi * (t - k * self.segment) / self.segment))
        return np.where(moving, np.asarray(self.pattern)[k] * self.amplitude * s, 0.0)[:, None] * self.direction


def _plane(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors that make a right-handed frame with `axis` (unit)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


@dataclass(frozen=True)
class CircleMotion(_Translating):
    """The plate translated around a circle of `radius` (m) in the plane normal to `axis`,
    `turns` turns of `period` s each, starting at rest with zero velocity: the angle follows
    phi(t) = 2 pi (t / period - sin(2 pi t / period) / (2 pi)) within each turn, and the offset
    radius ((cos phi - 1) e1 + sin phi e2) (e1, e2 orthonormal, normal to the axis)."""

    radius: float = setting(REQUIRED, AMPLITUDE, "the circle's radius")
    period: float = setting(REQUIRED, PERIOD, "the duration of one turn")
    axis: np.ndarray = setting((1.0, 0.0, 0.0), vector(3), "the normal of the circle's plane")
    turns: int = setting(1, integer(1, 10**6), "how many turns")
    periodic: bool = False

    def __post_init__(self):
        _unit(self, "axis")

    @property
    def duration(self) -> float:
        return self.period * self.turns

    def offsets(self, times: np.ndarray) -> np.ndarray:
        t = _wrap(times, self.duration, self.periodic)
        moving = (t > 0) & (t < self.duration)
        s = (t % self.period) / self.period
        phi = 2.0 * np.pi * s - np.sin(2.0 * np.pi * s)
        e1, e2 = _plane(self.axis)
        out = self.radius * ((np.cos(phi) - 1.0)[:, None] * e1 + np.sin(phi)[:, None] * e2)
        return np.where(moving[:, None], out, 0.0)


@dataclass(frozen=True)
class RotationMotion:
    """The plate turned about `axis` through its centre (the rest points' centroid) moved by
    `pivot` (m, ground frame; e.g. [-d, 0, 0]: an axis through the cameras, d behind the plate,
    about which the plate swings on an arc, facing them), out to `angle` (rad) and back in each
    of `cycles` periods of `period` s: theta(t) = angle (1 - cos(2 pi t / period)) / 2."""

    angle: float = setting(REQUIRED, number(-np.pi, np.pi, "rad"), "how far the plate turns")
    period: float = setting(REQUIRED, PERIOD, "the duration of one turn out and back")
    axis: np.ndarray = setting((0.0, 0.0, 1.0), vector(3), "the axis of the turn (ground frame)")
    cycles: int = setting(1, integer(1, 10**6), "how many turns out and back")
    periodic: bool = False
    pivot: np.ndarray = setting((0.0, 0.0, 0.0), vector(3, MAX_AMPLITUDE, "m"),
                                "the axis' offset from the plate's centre (ground frame)")

    def __post_init__(self):
        _unit(self, "axis")
        object.__setattr__(self, "pivot", np.asarray(self.pivot, dtype=float))

    @property
    def duration(self) -> float:
        return self.period * self.cycles

    def angles(self, times: np.ndarray) -> np.ndarray:
        """The plate's angle (K,) rad about the axis at the times (K,) s."""
        t = _wrap(times, self.duration, self.periodic)
        moving = (t > 0) & (t < self.duration)
        return np.where(moving, self.angle * 0.5 * (1.0 - np.cos(2.0 * np.pi * t / self.period)), 0.0)

    def poses(self, rest: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R (K, 3, 3), p (K, 3)): the plate's rigid motions from rest, points = rest R^T + p."""
        centre = rest.mean(axis=0) + self.pivot
        R = Rotation.from_rotvec(self.angles(np.asarray(times, float))[:, None] * self.axis).as_matrix()
        return R, centre - R @ centre

    def pose(self, rest: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R, p): the plate's rigid motion from rest at t, points = rest R^T + p."""
        R, p = self.poses(rest, np.array([float(t)]))
        return R[0], p[0]

    def points(self, rest: np.ndarray, t: float) -> np.ndarray:
        return self.trajectory(rest, np.array([float(t)]))[0]

    def trajectory(self, rest: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The points (K, p, 3) at the times (K,) s."""
        R, p = self.poses(rest, times)
        return np.einsum("pj,kij->kpi", rest, R) + p[:, None, :]


@dataclass(frozen=True)
class SplineMotion(_Translating):
    """The plate translated through `waypoints` (k, 3) m at `times` (k,) s, from rest at t = 0
    (a waypoint (0, [0, 0, 0]) is implied), by a cubic spline with zero velocity at both ends;
    after the last time the plate stays at the last waypoint."""

    times: np.ndarray = setting(REQUIRED, vector(None, MAX_TIME, "s", nonempty=True), "the waypoints' times")
    waypoints: np.ndarray = setting(REQUIRED, matrix(3, MAX_AMPLITUDE, "m"), "the plate's offsets from rest")
    periodic: bool = False

    def __post_init__(self):
        times, points = np.asarray(self.times, float), np.asarray(self.waypoints, float)
        gaps = np.diff(np.concatenate(([0.0], times)))
        if times.ndim != 1 or points.shape != (times.size, 3) or not np.all(gaps >= MIN_WAYPOINT_GAP):
            raise Invalid(self, "times", times.tolist(), f"one increasing time > 0 s per waypoint ({len(points)}), "
                          f"in steps of at least {MIN_WAYPOINT_GAP:g} s")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "waypoints", points)
        knots = np.concatenate(([0.0], times))
        fine = np.linspace(0.0, knots[-1], 50 * knots.size)
        reach = np.abs(CubicSpline(knots, np.vstack((np.zeros(3), points)), bc_type="clamped")(fine)).max()
        if not reach <= MAX_SPLINE_REACH:
            raise Invalid(self, "waypoints", points.tolist(), f"a curve within {MAX_SPLINE_REACH:g} m of rest (this "
                          f"one reaches {reach:.3g} m: waypoints too close in time for their distance)")

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def offsets(self, times: np.ndarray) -> np.ndarray:
        t = _wrap(times, self.duration, self.periodic)
        knots = np.concatenate(([0.0], self.times))
        points = np.vstack((np.zeros(3), self.waypoints))
        out = CubicSpline(knots, points, bc_type="clamped")(np.clip(t, 0.0, knots[-1]))
        out[t <= 0] = 0.0
        out[t >= knots[-1]] = points[-1]
        return out


@dataclass(frozen=True)
class CallableMotion:
    """Any motion written in Python: `fn(t, rest) -> points (p, 3)` (ground frame, m), over
    `duration` s. Checked at t = 0: it must return the rest points' shape."""

    fn: Callable[[float, np.ndarray], np.ndarray]
    duration: float = 14.0
    periodic: bool = False

    def points(self, rest: np.ndarray, t: float) -> np.ndarray:
        got = np.asarray(self.fn(float(_wrap(t, self.duration, self.periodic)), rest), float)
        if got.shape != rest.shape or not np.all(np.isfinite(got)):
            raise InputError(f"the motion's function gave {got.shape} points at t = {t:g} s, expected finite "
                             f"points of shape {rest.shape}")
        return got

    def trajectory(self, rest: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The points (K, p, 3) at the times (K,) s: the function called at each."""
        return np.stack([self.points(rest, float(t)) for t in times]) if len(times) else np.zeros((0, *rest.shape))


MOTION_TYPES = {"sway": SwayMotion, "circle": CircleMotion, "rotation": RotationMotion, "spline": SplineMotion}
MOTION = Tagged(MOTION_TYPES, default="sway", what="motion")   # a [motion] table's schema


def motion_from_table(data: dict, where: str):
    """A scenario's [motion] table: `type` (default "sway") and that type's keys."""
    return tagged(MOTION, data, where)
