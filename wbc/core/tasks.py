"""Task types: each turns the per-step snapshot into rows in joint-velocity space u (rad/s).

A task returns equalities A u = b (a least-squares objective ||A u - b||^2 at its level) and/or
inequalities C u <= d. Every task has a name, a gain (1/s, where it servoes an error) and a
weight (its share of its level's cost: w ||A u - b||^2). The rows are expressed through the
closed leg/ground loop: r-dot = J_rtheta u, and the base moves as the feet allow,
p-dot = J_rp^+ r-dot (eq. 12). The types::

    | type (TOML)              | rows                                                                 |
    |--------------------------|----------------------------------------------------------------------|
    | stance_distances         | eq. 5: J_lr J_rtheta u = K_l (l_d - l), cut at rank_rtol; flexes held |
    | image_points             | eq. 13: J_xr J_rtheta u = K_x (x_d - x), chosen cameras and points   |
    | fixed_feet               | r-dot in range(J_rp): Q^T J_rtheta u = K_f Q^T (r_hold - r)          |
    | joint_position_limits    | lo + margin <= theta + u dt <= hi - margin                           |
    | joint_velocity_limits    | |u| <= limit (or scale x the model's limits)                         |
    | field_of_view            | margin <= x + J_xr J_rtheta u dt <= size - margin, every feature     |
    | static_balance           | CoM after one step inside the feet's support polygon shrunk by margin|
    | regularization           | min ||r-dot|| (space = "feet") or min ||u|| (space = "joints")       |
    | com_height               | J_com,z u = K (height - c_z)                                         |
    | com_position             | J_com,axes u = K (c_d - c)_axes, axes among x, y, z                  |
    | posture                  | u_j = K (theta_d,j - theta_j) for the chosen joints                  |
    | frame_task               | a frame's position and/or orientation servoed to a settable target  |
    | (PythonTask)             | rows from a Python function, run with the compiled solvers           |

Each type is a thin builder of its compiled form (`build`, ``wbc/kernel/src/tasks/*.cpp``), where
its rows are computed; its fields are its parameters and its TOML keys (`param`).
docs/adding-a-task.md walks through adding one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .. import _kernel
from ..base.errors import InputError
from ..base.text import did_you_mean
from .robot import Robot
from .task import Task, _check_range, _field, _finite_tuple, param


@dataclass(frozen=True)
class StanceDistances(Task):
    """Task 1, the stance servo (eq. 5): l-dot = J_lr J_rtheta u = K_l (l_d - l). gain = K_l (1/s).

    Rank-safe: J_lr = U S V^T is cut at s_i > rank_rtol * s_max (default 1e-3), the same cut as
    the closed form's, and the task solves U_r^T J_lr J_rtheta u = U_r^T K_l (l_d - l): the
    out-of-plane flexes of coplanar feet (J_lr of rank 2n - 3, docs/method.md) and the rounding
    noise along them are never inverted. With 6 feet the 15 rates are not all reachable: the
    part of K_l (l_d - l) outside the kept row space is reported as unreachable, and the level
    as met only in the least-squares sense.

    The flexes change no distance, so the paper's law leaves them free; vision cannot see them
    (J_xr = J_xp J_rp^+) and eq. 14's minimum norm sets them to zero. A lower level that gains
    from them through an active bound or a CoM row would lift a foot or push it into the
    ground. With hold_flexes (the default) the task also holds them: the cut directions of
    J_lr, less their rigid-motion part, give n - 3 rows F^T J_rtheta u = K_l F^T (r_hold - r)
    (r_hold: the footholds seen from the base). Without bounds this changes no solution (the
    flexes are zero anyway); with bounds it keeps the feet on the ground.
    """

    gain: float = param(5.0, within=(0.0, 1e4), unit="1/s")
    rank_rtol: float = param(1e-3, within=(0.0, 0.5))
    hold_flexes: bool = param(True, "bool")
    kind = "stance_distances"

    def build(self, robot, n_points):
        return _kernel.StanceDistances(name=self.name, gain=self.gain, weight=self.weight, rank_rtol=self.rank_rtol,
                                       hold_flexes=self.hold_flexes)


    def counts(self, robot, n_features):
        n = robot.n_feet
        return n * (n - 1) // 2, 0


def feature_indices(robot: Robot, n_points: int, cameras, points) -> np.ndarray:
    """Indices into x (camera, then point, then (u, v)) of the chosen cameras and points."""
    names = [c.name for c in robot.cameras]
    cams = range(len(names)) if cameras is None else []
    if cameras is not None:
        for c in cameras:
            if c not in names:
                raise InputError(f"image_points: camera '{c}' is not in the rig{did_you_mean(c, names)}")
            cams.append(names.index(c))
    pts = range(n_points) if points is None else points
    for p in pts:
        if not 0 <= p < n_points:
            raise InputError(f"image_points: point {p} does not exist, expected 0 .. {n_points - 1}")
    return np.array([2 * (c * n_points + p) + k for c in cams for p in pts for k in (0, 1)], dtype=int)


@dataclass(frozen=True)
class ImagePoints(Task):
    """Task 2, image-based visual servoing through the closed loop (eq. 13):
    x-dot = J_xr r-dot = K_x (x_d - x) for the chosen cameras (names) and points (0-based);
    None means all. gain = K_x (1/s). Features missing from the measurement (NaN: dropped,
    out of the image, rejected by the gate, target lost) give no rows at that step."""

    gain: float = param(10.0, within=(0.0, 1e4), unit="1/s")
    cameras: list[str] | None = param(None, "names", what="camera")
    points: list[int] | None = param(None, "indices", what="point")
    kind = "image_points"

    def build(self, robot, n_points):
        features = feature_indices(robot, n_points, self.cameras, self.points).tolist()
        return _kernel.ImagePoints(name=self.name, gain=self.gain, weight=self.weight, features=features)


    def counts(self, robot, n_features):
        n_points = n_features // (2 * len(robot.cameras))
        return feature_indices(robot, n_points, self.cameras, self.points).size, 0


@dataclass(frozen=True)
class FixedFeet(Task):
    """The modern contact formulation, for comparison: the feet do not move in the world.

    With the base twist eliminated, the feet are fixed iff r-dot = J_rp p-dot for some p-dot,
    i.e. r-dot lies in range(J_rp). With Q an orthonormal basis of its complement (3n - 6
    columns): Q^T J_rtheta u = K_f Q^T (r_hold - r), r_hold_i = R^T (f_i - p) the footholds
    seen from the base. Unlike the distances, this also forbids the flexes of coplanar feet.
    """

    gain: float = param(5.0, within=(0.0, 1e4), unit="1/s")
    kind = "fixed_feet"

    def build(self, robot, n_points):
        return _kernel.FixedFeet(name=self.name, gain=self.gain, weight=self.weight)


    def counts(self, robot, n_features):
        return 3 * robot.n_feet - 6, 0


@dataclass(frozen=True)
class JointPositionLimits(Task):
    """lo + margin <= theta + u dt <= hi - margin (rad), the model's limits; 2 nj rows."""

    gain: float = param(1.0, toml=False)
    margin: float = param(0.0, within=(0.0, np.pi), unit="rad", open_low=False)
    kind = "joint_position_limits"
    is_constraint = True

    def build(self, robot, n_points):
        return _kernel.JointPositionLimits(name=self.name, weight=self.weight, margin=self.margin)


    def counts(self, robot, n_features):
        return 0, 2 * robot.n_joints

    def row_name(self, i, robot, n_features):
        return joint_bound_name(self.name, i, robot)


def joint_bound_name(task: str, i: int, robot: Robot) -> str:
    """Row i of [I; -I] bounds: the joint's upper bound for i < nj, its lower bound after."""
    nj = robot.n_joints
    return f"{task}: {robot.model.names[2 + i % nj]} {'upper' if i < nj else 'lower'} bound"


@dataclass(frozen=True)
class JointVelocityLimits(Task):
    """|u_j| <= limit (rad/s) for every joint; limit = None takes scale x the model's limits."""

    gain: float = param(1.0, toml=False)
    limit: float | None = param(None, "optional number", within=(0.0, 1e4), unit="rad/s")
    scale: float = param(1.0, within=(0.0, 1e3))
    kind = "joint_velocity_limits"
    is_constraint = True

    def build(self, robot, n_points):
        return _kernel.JointVelocityLimits(name=self.name, weight=self.weight, bound=self.bound(robot))

    def bound(self, robot: Robot) -> np.ndarray:
        if self.limit is not None:
            return np.full(robot.n_joints, float(self.limit))
        return self.scale * robot.velocity_limit


    def counts(self, robot, n_features):
        return 0, 2 * robot.n_joints

    def row_name(self, i, robot, n_features):
        return joint_bound_name(self.name, i, robot)


@dataclass(frozen=True)
class FieldOfView(Task):
    """Every feature stays inside the image, `margin` px from its border, over the next step:
    margin <= x + J_xr J_rtheta u dt <= (width | height) - margin, with x the model's features
    at the current state. 2 rows per feature."""

    gain: float = param(1.0, toml=False)
    margin: float = param(5.0, within=(0.0, 1e4), unit="px", open_low=False)
    kind = "field_of_view"
    is_constraint = True

    def build(self, robot, n_points):
        return _kernel.FieldOfView(name=self.name, weight=self.weight, margin=self.margin)


    def counts(self, robot, n_features):
        return 0, 2 * n_features

    def row_name(self, i, robot, n_features):
        f = i % n_features
        per_camera = n_features // len(robot.cameras)
        cam, point, coord = robot.cameras[f // per_camera].name, (f % per_camera) // 2, "uv"[f % 2]
        return f"{self.name}: camera {cam}, point {point}, {coord} {'far' if i < n_features else 'near'} border"


@dataclass(frozen=True)
class StaticBalance(Task):
    """The centre of mass, after one step, projects inside the support polygon of the feet
    shrunk by `margin` (m): N (c_xy + J_com,xy u dt) >= h + margin, with J_com through the
    closed chain (wbc.core.kinematics). One row per edge of the polygon."""

    gain: float = param(1.0, toml=False)
    margin: float = param(0.02, within=(0.0, 10.0), unit="m", open_low=False)
    kind = "static_balance"
    is_constraint = True
    needs_com = True

    def build(self, robot, n_points):
        return _kernel.StaticBalance(name=self.name, weight=self.weight, margin=self.margin)


    def counts(self, robot, n_features):
        return 0, robot.n_feet


@dataclass(frozen=True)
class Regularization(Task):
    """The lowest level: min ||r-dot||^2 (space = "feet", what eq. 14's pseudo-inverses pick)
    or min ||u||^2 (space = "joints")."""

    gain: float = param(1.0, toml=False)
    space: str = param("feet", "string")
    kind = "regularization"
    is_objective = True

    def build(self, robot, n_points):
        space = _kernel.RegularizationSpace.Feet if self.space == "feet" else _kernel.RegularizationSpace.Joints
        return _kernel.Regularization(name=self.name, weight=self.weight, space=space)

    def __post_init__(self):
        super().__post_init__()
        if self.space not in ("feet", "joints"):
            raise InputError(f"task '{self.name}': space = {self.space!r}, expected 'feet' or 'joints'")


    def counts(self, robot, n_features):
        return (3 * robot.n_feet if self.space == "feet" else robot.n_joints), 0


@dataclass(frozen=True)
class ComHeight(Task):
    """The height of the centre of mass: c-dot_z = J_com,z u = K (height - c_z), with J_com
    through the closed chain (the base moves as the fixed feet allow). gain = K (1/s), height
    in m (ground frame). One row; its rows are compiled only (src/tasks/com_height.cpp)."""

    gain: float = param(2.0, within=(0.0, 1e4), unit="1/s")
    height: float | None = param(None, "optional number", within=(0.0, 10.0), unit="m", target=True)
    kind = "com_height"
    needs_com = True

    def __post_init__(self):
        super().__post_init__()
        if self.height is None:
            raise InputError(f"task '{self.name}': height is missing, expected the centre of mass's target "
                             "height in m")

    def build(self, robot, n_points):
        built = _kernel.ComHeight(name=self.name, gain=self.gain, weight=self.weight, height=float(self.height))
        _live(self).append(built)
        return built

    def set_target(self, height: float) -> None:
        """A new target height (m), in every controller built from this task."""
        value = float(height)
        _check_range(self.name, _field(self, "height"), value)
        self._set(height=value)
        for t in _live(self):
            t.height = self.height

    def counts(self, robot, n_features):
        return 1, 0


def _live(task) -> list:
    """The compiled copies of `task` that its set_target moves (kept on the builder)."""
    return task.__dict__.setdefault("_built", [])


@dataclass(frozen=True)
class Posture(Task):
    """Joint angles servoed to a posture: u_j = K (theta_d,j - theta_j) (rad/s) for the chosen
    `joints` (names; None: every joint) towards `target` (rad, one per joint; None: the robot's
    neutral posture). `set_target` moves it between steps. One row per joint."""

    gain: float = param(2.0, within=(0.0, 1e4), unit="1/s")
    joints: list[str] | None = param(None, "names", what="joint")
    target: list[float] | None = param(None, "angles", within=(-2 * np.pi, 2 * np.pi), unit="rad")
    kind = "posture"

    def columns(self, robot: Robot) -> list[int]:
        """The joints' columns in u."""
        names = [robot.model.names[2 + j] for j in range(robot.n_joints)]
        if self.joints is None:
            return list(range(robot.n_joints))
        for j in self.joints:
            if j not in names:
                raise InputError(f"task '{self.name}': robot '{robot.name}' has no joint '{j}'{did_you_mean(j, names)}")
        return [names.index(j) for j in self.joints]

    def _angles(self, robot: Robot, cols: list[int]) -> np.ndarray:
        if self.target is None:
            return robot.q_neutral[7:][cols].copy()
        if len(self.target) != len(cols):
            raise InputError(f"task '{self.name}': {len(self.target)} target angles, expected {len(cols)} "
                             "(one per joint)")
        return np.asarray(self.target, float)

    def build(self, robot, n_points):
        cols = self.columns(robot)
        built = _kernel.Posture(name=self.name, gain=self.gain, weight=self.weight, joints=cols,
                                target=self._angles(robot, cols))
        _live(self).append(built)
        return built

    def set_target(self, angles) -> None:
        """New target angles (rad, one per joint of the task), in every controller built from it."""
        target = _finite_tuple(self.name, "target", angles, "rad", bound=2 * np.pi)
        for t in _live(self):
            if len(target) != t.target.size:
                raise InputError(f"task '{self.name}': {len(target)} target angles, expected {t.target.size}")
        self._set(target=target)
        for t in _live(self):
            t.target = np.asarray(target)

    def counts(self, robot, n_features):
        return len(self.columns(robot)), 0


@dataclass(frozen=True)
class ComPosition(Task):
    """The centre of mass servoed to `position` (m, ground frame) along `axes` ("xy": over the
    support, "xyz", any of x, y, z): J_com,axes u = K (c_d - c)_axes, J_com through the closed
    chain. `set_target` moves it between steps. One row per axis."""

    gain: float = param(2.0, within=(0.0, 1e4), unit="1/s")
    position: list[float] | None = param(None, "vector3", within=(-100.0, 100.0), unit="m")
    axes: str = param("xy", "string")
    kind = "com_position"
    needs_com = True

    def __post_init__(self):
        super().__post_init__()
        if self.position is None:
            raise InputError(f"task '{self.name}': position is missing, expected the centre of mass's target (m)")
        if not self.axes or any(a not in "xyz" for a in self.axes) or len(set(self.axes)) != len(self.axes):
            raise InputError(f"task '{self.name}': axes = {self.axes!r}, expected some of 'x', 'y', 'z' once each")

    def build(self, robot, n_points):
        built = _kernel.ComPosition(name=self.name, gain=self.gain, weight=self.weight,
                                    axes=["xyz".index(a) for a in self.axes], target=np.asarray(self.position, float))
        _live(self).append(built)
        return built

    def set_target(self, position) -> None:
        """A new target position (m, ground frame), in every controller built from this task."""
        self._set(position=_finite_tuple(self.name, "position", position, "m", 3, bound=100.0))
        for t in _live(self):
            t.target = np.asarray(self.position)

    def counts(self, robot, n_features):
        return len(self.axes), 0


def frame_placement(robot: Robot, frame: str) -> tuple[int, pin.SE3]:
    """The parent joint and placement of the model's frame named `frame`."""
    model = robot.model
    if not model.existFrame(frame):
        names = [f.name for f in model.frames]
        raise InputError(f"frame_task: robot '{robot.name}' has no frame '{frame}'{did_you_mean(frame, names)}")
    f = model.frames[model.getFrameId(frame)]
    return int(f.parentJoint), f.placement


@dataclass(frozen=True)
class FrameTask(Task):
    """The position and/or orientation of any frame of the robot, servoed to a target through
    the closed chain: J_p u = K (p_d - p) (3 rows, m/s) for `position` = p_d (m, ground frame)
    and J_w u = K log(R_d R^T) (3 rows, rad/s, ground frame) for `rpy` = R_d as roll, pitch,
    yaw (rad, R_d = Rz(yaw) Ry(pitch) Rx(roll)); None leaves that part free. `set_target`
    moves the target between steps, in every controller built from this task."""

    frame: str = param("", "string")
    gain: float = param(5.0, within=(0.0, 1e4), unit="1/s")
    position: list[float] | None = param(None, "vector3", within=(-100.0, 100.0), unit="m")
    rpy: list[float] | None = param(None, "vector3", within=(-2 * np.pi, 2 * np.pi), unit="rad")
    kind = "frame_task"

    def __post_init__(self):
        super().__post_init__()
        if not self.frame:
            raise InputError(f"task '{self.name}': frame is missing, expected the name of a frame of the model")
        if self.position is None and self.rpy is None:
            raise InputError(f"task '{self.name}': neither position nor rpy, expected a target for at least one")

    def _target(self) -> tuple[np.ndarray, np.ndarray]:
        p = np.zeros(3) if self.position is None else np.asarray(self.position, float)
        R = np.eye(3) if self.rpy is None else pin.rpy.rpyToMatrix(*np.asarray(self.rpy, float))
        return p, R

    def set_target(self, position=None, rpy=None) -> None:
        """New targets (None: keep that part's); the part servoed stays as built."""
        if position is not None:
            self._set(position=_finite_tuple(self.name, "position", position, "m", 3, bound=100.0))
        if rpy is not None:
            self._set(rpy=_finite_tuple(self.name, "rpy", rpy, "rad", 3, bound=2 * np.pi))
        p, R = self._target()
        for t in _live(self):
            t.target_position, t.target_rotation = p, R

    def build(self, robot, n_points):
        joint, M = frame_placement(robot, self.frame)
        p, R = self._target()
        t = _kernel.FrameTask(name=self.name, gain=self.gain, weight=self.weight, joint=joint, rotation=M.rotation,
                              translation=M.translation, position=self.position is not None,
                              orientation=self.rpy is not None, target_position=p, target_rotation=R)
        _live(self).append(t)
        return t

    def counts(self, robot, n_features):
        frame_placement(robot, self.frame)
        return 3 * (self.position is not None) + 3 * (self.rpy is not None), 0


@dataclass(frozen=True)
class PythonTask(Task):
    """A task whose rows come from a Python function, run with the compiled solvers:
    `rows_fn(ctx) -> Rows` is called at every step with the step's context, a wbc._kernel
    StepView: ctx.snap (q, R, p, r, J_rtheta, l, J_lr, J_rp, J_rp_pinv, x, depth, J_xp, J_xr, and
    com, J_com with `com`; wbc/kernel/src/snapshot.hpp), ctx.x (the measured features), ctx.x_d,
    ctx.l_d, ctx.footholds, ctx.dt; valid during the call only. `constraint`: its rows are inequalities only; `objective`: a cost only minimised.
    `n_rows(robot, n_features)` gives its (equality, inequality) row counts for reports.
    Not a TOML type (a function is not data). Its step costs what the function costs."""

    rows_fn: Callable | None = param(None, toml=False)
    n_rows: Callable | None = param(None, toml=False)
    constraint: bool = param(False, toml=False)
    objective: bool = param(False, toml=False)
    com: bool = param(False, toml=False)
    unit: str = param("", toml=False)
    kind = "python"

    def __post_init__(self):
        super().__post_init__()
        if not callable(self.rows_fn):
            raise InputError(f"task '{self.name}': rows_fn = {self.rows_fn!r}, expected a function ctx -> Rows")
        self._set(is_constraint=self.constraint, is_objective=self.objective, needs_com=self.com)


    def build(self, robot, n_points):
        fn = self.rows_fn

        def rows(view):
            r = fn(view)
            return (np.asarray(r.A, float), np.asarray(r.b, float).reshape(-1), np.asarray(r.C, float),
                    np.asarray(r.d, float).reshape(-1))

        return _kernel.PythonTask(name=self.name, gain=self.gain, weight=self.weight, rows=rows,
                                  constraint=self.constraint, objective=self.objective, needs_com=self.com,
                                  unit=self.unit)

    def counts(self, robot, n_features):
        return (0, 0) if self.n_rows is None else tuple(self.n_rows(robot, n_features))


TASK_TYPES: dict[str, type[Task]] = {t.kind: t for t in (
    StanceDistances, ImagePoints, FixedFeet, JointPositionLimits, JointVelocityLimits,
    FieldOfView, StaticBalance, Regularization, ComHeight, ComPosition, FrameTask, Posture)}
"""The task types a TOML [tasks.NAME] table may name in its `type` (PythonTask is Python only)."""
