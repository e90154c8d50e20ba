"""The robot's state and what its cameras measure: the inputs of `Controller.step`. ::

    state = State.standing(robot)                  # the neutral stance, feet on their footholds
    step = controller.step(state, Measurement(features))
    state.integrate(step.u, dt)                    # joints move, the base follows the feet

A :class:`State` is the configuration q = [p (m), quaternion (x, y, z, w), joint angles (rad)]
and the footholds f_i (n, 3) in the ground frame (m). It integrates itself as the closed chain
does: theta <- theta + u dt, stopped at the joints' position limits, then the base pose is the
rigid fit of the feet onto the footholds, (R, p) = argmin sum_i ||p + R r_i - f_i||^2 (the
kernel's Chain). A :class:`Measurement` is the image features the cameras measured and,
optionally, the target points for a rig that knows them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _kernel
from ..base.errors import InputError
from .kinematics import Kinematics, base_pose, kernel_robot
from .robot import Robot


MAX_PIXEL = _kernel.MAX_PIXEL   # px: the largest feature a Measurement takes (any real one is within 1e5)


@dataclass(init=False)
class Measurement:
    """One step's measurement: what the cameras saw.

    Attributes:
        features: (2 x cameras x p,) the measured image features, px, [u, v] of point 1 in
            camera 1, point 2 in camera 1, ..., NaN where a feature was not measured. The
            controller takes each point's depth from them (wbc.core.depth: stereo triangulation
            through its model cameras, or its depth policy). None: the projection of `points`
            through the controller's model (a perfect camera).
        points: (p, 3) the target points in the ground frame, m, for a rig that knows them
            (motion capture, a known plate): the depths come from them instead. Optional.
    """

    features: np.ndarray | None = None
    points: np.ndarray | None = None

    def __init__(self, features: np.ndarray | None = None, points: np.ndarray | None = None):
        self.features, self.points = f, p = features, points
        if f is None and p is None:
            raise InputError("Measurement: neither features nor points: expected the measured features (px)")
        try:   # arrays of doubles in C order, checked in one compiled call
            fault = _kernel.check_measurement(f, p)
        except TypeError:   # anything else: converted first
            if p is not None:
                self.points = p = np.ascontiguousarray(p, dtype=float)
            if f is not None:
                self.features = f = np.ascontiguousarray(f, dtype=float).ravel()
            fault = -2 if p is not None and p.ndim != 2 else _kernel.check_measurement(f, p)
        if fault == -2:   # (the controller refuses a non-finite point, naming it)
            raise InputError(f"Measurement.points of shape {p.shape}: expected (p, 3) finite positions in m")
        if fault >= 0:   # NaN: not measured; inf and |x| > MAX_PIXEL px refused
            raise InputError(f"Measurement.features[{fault}] = {f[fault]}: expected finite pixels "
                             f"within +-{MAX_PIXEL:g} (NaN where not measured)")


@dataclass
class State:
    """The robot's configuration q (nq,) and footholds (n, 3) in m, at time t (s).

    `integrate(u, dt)` moves it one control period; `at_limit` then flags the joints that
    stopped at a position limit. The base pose is never integrated: it is refitted onto the
    footholds (so the feet slip only as much as the legs' stance error forces them to).
    """

    robot: Robot
    q: np.ndarray
    footholds: np.ndarray
    t: float = 0.0

    def __post_init__(self):
        nq, n = self.robot.model.nq, self.robot.n_feet
        self.q = np.array(self.q, dtype=float)
        self.footholds = np.array(self.footholds, dtype=float)
        if self.q.shape != (nq,) or not np.all(np.isfinite(self.q)):
            base = "base pose, then " if self.robot.floating else ""
            raise InputError(f"State.q of shape {self.q.shape}: expected {nq} finite numbers ({base}"
                             f"{self.robot.n_joints} joint angles)")
        if self.footholds.shape != (n, 3) or not np.all(np.isfinite(self.footholds)):
            raise InputError(f"State.footholds of shape {self.footholds.shape}: expected ({n}, 3) finite "
                             "positions in m")
        self._at_limit = np.zeros(self.robot.n_joints, bool)
        self._chain: Chain | None = None
        self._kin: Kinematics | None = None
        self._fitted = False   # the chain's q and feet are those of the last integrate or refit

    @classmethod
    def standing(cls, robot: Robot, q: np.ndarray | None = None) -> "State":
        """The robot at q (default: its neutral stance) with its footholds where its feet are."""
        q = robot.q_neutral if q is None else np.asarray(q, dtype=float)
        return cls(robot, q, Kinematics(robot, 0).feet_world(q))

    def __repr__(self) -> str:
        if not self.robot.floating:
            return f"State({self.robot.name} at t = {self.t:.3f} s: {self.robot.n_joints} joints, fixed base)"
        R, p = self.base_pose
        return (f"State({self.robot.name} at t = {self.t:.3f} s: base at {(np.round(p, 4) + 0.0).tolist()} m, "
                f"{self.robot.n_feet} footholds)")

    @property
    def joints(self) -> np.ndarray:
        """The joints' coordinates, the entries of q from index 7 on (all of q on a fixed base),
        in the robot's joint order; a view of q (setting an entry sets q). A continuous joint
        has two (cos, sin): robot.positions(q) gives the angles."""
        return self.q[self.robot.base_q:]

    @property
    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, p): the base's orientation (3 x 3) and position (m) in the ground frame (a fixed
        base's: the identity and the origin)."""
        return base_pose(self.q) if self.robot.floating else (np.eye(3), np.zeros(3))

    @property
    def at_limit(self) -> np.ndarray:
        """The joints (nj,) that the last `integrate` stopped at a position limit (a copy)."""
        return self._at_limit.copy()

    @at_limit.setter
    def at_limit(self, value) -> None:
        self._at_limit = np.array(value, dtype=bool)

    @property
    def feet(self) -> np.ndarray:
        """The feet (n, 3) in the ground frame at q, m."""
        if self._fitted and (self._chain.q == self.q).all():
            return self._chain.feet.copy()   # the last fit's, at this q
        if self._kin is None:
            self._kin = Kinematics(self.robot, 0)
        return self._kin.feet_world(self.q)

    @property
    def slip(self) -> np.ndarray:
        """How far each foot is from its foothold (n, 3), m."""
        return self.feet - self.footholds

    def copy(self) -> "State":
        other = State(self.robot, self.q, self.footholds, self.t)
        other.at_limit = self._at_limit
        return other

    def _kernel_chain(self) -> Chain:
        if self._chain is None:
            self._chain = Chain(self.robot)
        return self._chain

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """q and the footholds as the kernel takes them (float, C order), q kept the same array
        where it already is one (a user may have replaced either by a list)."""
        q, holds = self.q, self.footholds
        if not (type(q) is np.ndarray and q.dtype == np.float64 and q.flags.c_contiguous):
            self.q = q = np.array(q, dtype=float)
        if not (type(holds) is np.ndarray and holds.dtype == np.float64 and holds.flags.c_contiguous):
            holds = np.ascontiguousarray(holds, float)
        return q, holds

    def refit(self) -> "State":
        """The base pose refitted onto the footholds at the current joint angles, in place (after
        joints or footholds were set by hand); returns self."""
        chain = self._kernel_chain()
        q, holds = self._arrays()
        chain.fit(q, holds)
        q[:] = chain.q
        self._fitted = True
        return self

    def integrate(self, u: np.ndarray, dt: float) -> "State":
        """One period: theta += u dt (rad/s, s) stopped at the position limits, the base refitted
        onto the footholds, t += dt. In place (q stays the same array); returns self. The rates
        are applied as given (a plant that saturates clips them first)."""
        chain = self._chain or self._kernel_chain()
        try:   # the compiled call checks the types, the sizes, the period and u's entries
            chain.advance(self.q, u, dt, self.footholds)
        except (TypeError, ValueError) as exc:   # named here, or converted (arrays replaced by lists)
            self._integrate_checked(chain, u, dt, exc)
        self._at_limit, self._fitted = chain.at_limit, True   # the chain's view: at_limit copies it
        self.t += dt
        return self

    def _integrate_checked(self, chain: "Chain", u, dt, exc: Exception) -> None:
        """`integrate`'s compiled call where the fast one refused its arguments: a bad u or dt
        named (InputError), other types converted."""
        if not (type(u) is np.ndarray and u.dtype == np.float64 and u.flags.c_contiguous):
            u = np.ascontiguousarray(u, dtype=float)
        if u.shape != self._at_limit.shape:   # (the kernel refuses a non-finite rate, naming it)
            raise InputError(f"integrate: u of shape {u.shape}: expected {self.robot.n_joints} finite joint "
                             "rates in rad/s") from None
        if not (isinstance(dt, (int, float)) and 0.0 < dt < math.inf):
            raise InputError(f"integrate: dt = {dt!r}: expected a positive number of seconds") from None
        if isinstance(exc, InputError):   # the kernel's own refusal (a non-finite rate, q or foothold)
            raise exc
        q, holds = self._arrays()
        chain.advance(q, u, dt, holds)

class Chain:
    """The closed chain (wbc.State.integrate) in the kernel: theta += u dt stopped at the joint
    limits, then the base pose is the Kabsch fit of the feet onto the footholds,
    (R, p) = argmin sum_i ||p + R r_i - f_i||^2. Outputs are views."""

    def __init__(self, robot: Robot):
        self._c = c = _kernel.Chain(kernel_robot(robot))
        self.q, self.feet, self.at_limit = c.q, c.feet, c.at_limit
        # advance(q, u, dt, footholds): step, with the next q written back into q (the compiled call)
        self.advance = c.advance

    def step(self, q: np.ndarray, u: np.ndarray, dt: float, footholds: np.ndarray) -> None:
        self._c.step(q, u, dt, footholds)

    def fit(self, q: np.ndarray, footholds: np.ndarray) -> None:
        """q with its base refitted onto the footholds, into `q`; the feet into `feet`."""
        self._c.fit(q, footholds)
