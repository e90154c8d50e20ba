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
from dataclasses import dataclass, field

import numpy as np

from .. import _kernel
from ..base.errors import InputError
from .kinematics import Kinematics, base_pose, kernel_robot
from .robot import Robot


@dataclass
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

    def __post_init__(self):
        if self.features is None and self.points is None:
            raise InputError("Measurement: neither features nor points: expected the measured features (px)")
        if self.points is not None:
            self.points = np.ascontiguousarray(self.points, dtype=float)
            if self.points.ndim != 2 or self.points.shape[1] != 3 or not np.all(np.isfinite(self.points)):
                raise InputError(f"Measurement.points of shape {self.points.shape}: expected (p, 3) finite "
                                 "positions in m")
        if self.features is not None:
            self.features = np.ascontiguousarray(self.features, dtype=float).ravel()
            if np.isinf(self.features).any():
                bad = int(np.flatnonzero(np.isinf(self.features))[0])
                raise InputError(f"Measurement.features[{bad}] = {self.features[bad]}: expected finite pixels "
                                 "(NaN where not measured)")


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
    at_limit: np.ndarray = field(init=False)

    def __post_init__(self):
        nq, n = self.robot.model.nq, self.robot.n_feet
        self.q = np.array(self.q, dtype=float)
        self.footholds = np.array(self.footholds, dtype=float)
        if self.q.shape != (nq,) or not np.all(np.isfinite(self.q)):
            raise InputError(f"State.q of shape {self.q.shape}: expected {nq} finite numbers (base pose, "
                             f"then {self.robot.n_joints} joint angles)")
        if self.footholds.shape != (n, 3) or not np.all(np.isfinite(self.footholds)):
            raise InputError(f"State.footholds of shape {self.footholds.shape}: expected ({n}, 3) finite "
                             "positions in m")
        self.at_limit = np.zeros(self.robot.n_joints, bool)
        self._chain: Chain | None = None
        self._kin: Kinematics | None = None
        self._feet_at: np.ndarray | None = None   # the q the kernel's last fit left its feet for

    @classmethod
    def standing(cls, robot: Robot, q: np.ndarray | None = None) -> "State":
        """The robot at q (default: its neutral stance) with its footholds where its feet are."""
        q = robot.q_neutral if q is None else np.asarray(q, dtype=float)
        return cls(robot, q, Kinematics(robot, 0).feet_world(q))

    def __repr__(self) -> str:
        R, p = self.base_pose
        return (f"State({self.robot.name} at t = {self.t:.3f} s: base at {(np.round(p, 4) + 0.0).tolist()} m, "
                f"{self.robot.n_feet} footholds)")

    @property
    def joints(self) -> np.ndarray:
        """The joint angles (rad), the entries of q from index 7 on, in the robot's joint order;
        a view of q (setting an entry sets q)."""
        return self.q[7:]

    @property
    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, p): the base's orientation (3 x 3) and position (m) in the ground frame."""
        return base_pose(self.q)

    @property
    def feet(self) -> np.ndarray:
        """The feet (n, 3) in the ground frame at q, m."""
        if self._feet_at is not None and (self._feet_at == self.q).all():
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
        other.at_limit = self.at_limit.copy()
        return other

    def _kernel_chain(self) -> Chain:
        if self._chain is None:
            self._chain = Chain(self.robot)
        return self._chain

    def _take(self, chain: Chain) -> None:
        self.q = chain.q.copy()
        self._feet_at = self.q.copy()

    def refit(self) -> "State":
        """The base pose refitted onto the footholds at the current joint angles, in place (after
        joints or footholds were set by hand); returns self."""
        chain = self._kernel_chain()
        chain.fit(self.q, np.ascontiguousarray(self.footholds, float))
        self._take(chain)
        return self

    def integrate(self, u: np.ndarray, dt: float) -> "State":
        """One period: theta += u dt (rad/s, s) stopped at the position limits, the base refitted
        onto the footholds, t += dt. In place; returns self. The rates are applied as given (a
        plant that saturates clips them first)."""
        u = np.asarray(u, dtype=float)
        # a sum is finite only if every term is (or the terms overflow it: rates of 1e308 rad/s)
        if u.shape != (self.robot.n_joints,) or not math.isfinite(u.sum()):
            raise InputError(f"integrate: u of shape {u.shape}: expected {self.robot.n_joints} finite joint "
                             "rates in rad/s")
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"integrate: dt = {dt!r}: expected a positive number of seconds")
        chain = self._kernel_chain()
        chain.step(self.q, u, float(dt), np.ascontiguousarray(self.footholds, float))
        self._take(chain)
        self.at_limit = chain.at_limit.copy()
        self.t += float(dt)
        return self


class Chain:
    """The closed chain (wbc.State.integrate) in the kernel: theta += u dt stopped at the joint
    limits, then the base pose is the Kabsch fit of the feet onto the footholds,
    (R, p) = argmin sum_i ||p + R r_i - f_i||^2. Outputs are views."""

    def __init__(self, robot: Robot):
        self._c = c = _kernel.Chain(kernel_robot(robot))
        self.q, self.feet, self.at_limit = c.q, c.feet, c.at_limit

    def step(self, q: np.ndarray, u: np.ndarray, dt: float, footholds: np.ndarray) -> None:
        self._c.step(q, u, dt, footholds)

    def fit(self, q: np.ndarray, footholds: np.ndarray) -> None:
        """q with its base refitted onto the footholds, into `q`; the feet into `feet`."""
        self._c.fit(q, footholds)
