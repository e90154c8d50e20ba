"""The one control core: a stack compiled for a robot and a solver, stepped in C++.

In one call (wbc.core.state)::

    ctl = Controller(robot, stack, "hqp")          # or "analytic", or a solver's settings
    state = State.standing(robot)
    step = ctl.step(state, Measurement(features))  # u (rad/s) and a LevelReport per level
    state.integrate(step.u, ctl.dt)

The features are what the cameras measured (px); each target point's depth comes from them
through the controller's own model cameras (wbc.core.depth: stereo triangulation, or a depth policy
for one camera), or from `Measurement(features, points=...)` where a rig knows the points.

Each step (wbc._kernel, wbc/kernel/src: C++ over Pinocchio's and Eigen's C++ APIs, bound with
nanobind) is the kinematic snapshot at the sensed state, every task's rows (each task type one
C++ class, wbc.core.tasks its builder), and the solve: eq. 14 where the stack's flags allow it, the
recursive null space, or the strict HQP cascade (wbc.core.solvers: their settings). Its buffers are
allocated once; the outputs are numpy views of them, overwritten by the next step (copy what
you keep). The numpy references these are checked against live in tests/oracles.py.

The compiled calls themselves, with no Python in between (the simulation and the benchmark)::

    ctl = Controller(robot, stack, HierarchicalQP(), n_points=3)
    ctl.set_references(x_d, l_d, footholds, dt)   # kept until changed
    ctl.sense(q, points)                          # snapshot at q, features in ctl.x_model
    ctl.solve(x)                                  # u in ctl.u (rad/s), reports in ctl.residual ...
    ctl.sense_and_solve(q, points, x)             # both in one call
    ctl.solution()                                # the last step as a StackSolution (copies)

or, for one state, `solve_at(solver, stack, state)` with a StepState.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .. import _kernel
from .depth import PointsFromPixels, check_depth_policy
from ..base.errors import InputError
from .kinematics import Unsupported, kernel_robot
from ..base.limits import check_points
from .robot import Robot
from .solvers import check_closed_form, make_solver, resolve_solver
from .state import Measurement
from .solvers.report import LevelReport, StackSolution
from .task import Stack

STATUS = {_kernel.LevelStatus.Solved: "solved", _kernel.LevelStatus.Ignored: "ignored",
          _kernel.LevelStatus.Minimised: "minimised"}
FORMS = {_kernel.Form.Eq14: "eq14", _kernel.Form.RecursiveNullSpace: "recursive null space",
         _kernel.Form.Hqp: "hqp"}

__all__ = ["Controller", "StepState", "Unsupported", "build_task", "solve_at"]


def build_task(task, robot: Robot, n_points: int) -> _kernel.Task:
    """The compiled form of `task` for `robot` with n_points target points per camera."""
    return task.build(robot, n_points)


DEFAULT_DT = 0.033   # s, the paper's control period
_solution = StackSolution.of_step   # a compiled step's solution (bound once: a step calls it)
_NOTHING_SEEN = Measurement(np.zeros(0), points=np.zeros((0, 3)))   # a robot without cameras' measurement


class Controller:
    """One stack compiled for one robot and one solver; see the module doc.

    Args:
        robot: the robot (wbc.load_robot).
        stack: the task stack (wbc.core.task.Stack), e.g. StanceDistances() / ImagePoints() / Regularization().
        solver: "auto" (the default: the HQP where the stack has inequality tasks, else the
            closed form), "analytic" (the closed form: eq. 14, or the recursive null space),
            "hqp" (the strict hierarchical QP), or a solver's settings (wbc.core.solvers.ClosedForm,
            HierarchicalQP). The closed form refuses a stack with inequality tasks unless its
            settings say ignore_inequalities=True. Whatever the solver, every command stays
            within the model's joint velocity limits and its position limits one period ahead
            (`limited` flags the joints held at those bounds; wbc/kernel/src/solvers.hpp).
        n_points: target points per camera; None: those of the first `step`'s measurement; 0: none
            (a stack without image tasks on a robot with cameras: `step(state)` needs no measurement).
        dt: the control period (s) the position-limit rows look ahead by.
        x_d: the desired features (px); None: the first step's (hold the target where it is).
        l_d: the desired stance distances (m); None: the first step's (hold the stance).
        depth: where the depths come from when a measurement has no points (wbc.core.depth):
            "triangulated" (two or more cameras), "desired" (depth_d) or a depth in m.
        depth_d: (cameras, points) the depths at the desired pose, m: the "desired" policy's,
            and the fallback of a point not triangulated before any good depth.

    A bad task parameter or stack raises InputError; a robot the kernel cannot model raises
    Unsupported. The stack is compiled when n_points is known.
    """

    def __init__(self, robot: Robot, stack: Stack, solver="auto", n_points: int | None = None,
                 dt: float = DEFAULT_DT, x_d: np.ndarray | None = None, l_d: np.ndarray | None = None,
                 depth="triangulated", depth_d: np.ndarray | None = None):
        if isinstance(solver, str):
            solver = make_solver(resolve_solver(solver, stack))
        check_closed_form(solver, stack)
        if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
            raise InputError(f"Controller: dt = {dt!r}: expected a positive number of seconds")
        self.robot, self.stack, self.solver, self.dt = robot, stack, solver, float(dt)
        self._fresh = False   # the kernel holds this controller's x_d, l_d and dt (set_references)
        self.x_d = x_d
        self.l_d = l_d
        self.n_points: int | None = None
        self.depth_policy = check_depth_policy(depth, "Controller: depth")
        self._depth_d = _finite_or_none(depth_d, "depth_d", "m")
        self._pixels: PointsFromPixels | None = None
        self._names = [lvl.name() for lvl in stack.levels]
        self._lock = threading.Lock()
        if n_points is None and not robot.cameras:   # a robot without cameras sees no target point
            n_points = 0
        if n_points is not None:
            self._compile(n_points)

    @property
    def x_d(self) -> np.ndarray | None:
        """The desired features (px), camera, then point, then (u, v); None until the first step
        sets them to its features (unless given); settable between steps, or `set_target`
        (read-only in place: a new x_d is set, and reaches the kernel at the next step)."""
        return self._x_d

    @x_d.setter
    def x_d(self, value) -> None:
        self._x_d = _finite_or_none(value, "x_d", "px")
        self._fresh = False

    @property
    def l_d(self) -> np.ndarray | None:
        """The desired stance distances (m), pair by pair; None until the first step sets them to
        its state's (unless given); settable between steps."""
        return self._l_d

    @l_d.setter
    def l_d(self, value) -> None:
        self._l_d = _finite_or_none(value, "l_d", "m")
        self._fresh = False

    def set_target(self, x_d) -> None:
        """New desired features x_d (px) from the next step on."""
        self.x_d = x_d

    def _compile(self, n_points: int) -> None:
        if n_points != 0:   # none: the cameras see nothing (a task that needs their points is refused by name)
            check_points(n_points, "Controller")
        robot = self.robot
        kr = kernel_robot(robot)
        levels = [[build_task(t, robot, n_points) for t in lvl.tasks] for lvl in self.stack.levels]
        try:
            c = _kernel.Controller(robot=kr, levels=levels, n_points=n_points, **self.solver.kernel_settings())
        except ValueError as exc:
            raise InputError(str(exc)) from None
        # the built tasks held: set_target reaches them through weak references (wbc.core.tasks)
        self._c, self.n_points, self._fresh, self._built = c, n_points, False, levels
        # the compiled calls themselves (no Python frame in between; a point behind a camera
        # raises CameraError, a wrong size ValueError):
        #   set_references(x_d (m) px, l_d (nC2) m, footholds (n, 3) m, dt s): kept until changed
        #   sense(q (nq), points (p, 3) m): the snapshot; features in x_model, distances in l
        #   solve(x (m) px, NaN: not measured): the tasks and the solve at the sensed state
        #   sense_and_solve(q, points, x): sense then solve
        # solve and sense_and_solve return None: the command is in the view u (rad/s).
        self.sense, self.solve = c.sense, c.solve
        self.sense_and_solve = c.step
        #   advance(q, points, x, footholds): the footholds set, then sense and solve; the step's
        #   outputs copied (StepOutputs); outputs(): the last step's
        self._advance, self._outputs = c.advance, c.outputs
        #   set_image_jacobian(J_xp (m, 6) | None): an estimate instead of the model's, from the next sense
        self.set_image_jacobian = c.set_image_jacobian
        # views of the kernel's output buffers (valid as long as this object lives)
        self.u, self.xdot, self.l, self.x_model = c.u, c.xdot, c.l, c.x_model
        self.residual, self.violation, self.active, self.met = c.residual, c.violation, c.active, c.met
        self.status, self.damped, self.certificate = c.status, c.damped, c.certificate
        self.limited = c.limited   # per joint: its command at a bound of the model's limits
        self.equalities, self.inequalities = c.equalities, c.inequalities
        self._n_features = self.x_model.size

    def set_references(self, x_d: np.ndarray, l_d: np.ndarray, footholds: np.ndarray, dt: float) -> None:
        """The compiled set_references (above); `step` sets its own again at its next call."""
        self._fresh = False
        self._c.set_references(x_d, l_d, footholds, dt)

    def __repr__(self) -> str:
        points = "points from the first step" if self.n_points is None else f"{self.n_points} point(s) per camera"
        return f"Controller({self.robot.name}, {self.stack!r}, {type(self.solver).__name__}, {points})"

    def step(self, state, measurement=None) -> StackSolution:
        """One control step at `state` (wbc.State) for `measurement` (wbc.Measurement; none for a
        robot without cameras): the joint rates u (rad/s), a LevelReport per level and the
        feature rates J_xr J_rtheta u (px/s) the law predicts, as a StackSolution (copies; the
        level reports are built when first read). The references are the controller's x_d and
        l_d (the first step's features and stance distances unless given) and the state's
        footholds.

        A controller may be shared between threads: a step holds the controller's lock (an
        uncontended lock costs ~0.1 us), so concurrent steps run one after the other and each
        gets its own answer. The raw compiled calls (sense, solve, sense_and_solve) take no
        lock: a second thread entering one while another runs is refused with InputError."""
        if measurement is None:
            measurement = self._nothing_seen()
        with self._lock:
            points, x = measurement.points, measurement.features
            if self._fresh and x is not None and state.robot is self.robot:
                if points is None:   # pixels only: the points from the features (once: _step takes them)
                    points = self.points_from_pixels(state.q, x)
                try:   # compiled, with its references: one compiled call (which checks the sizes)
                    return _solution(self._advance(state.q, points, x, state.footholds), self._reports, self.u.copy())
                except TypeError:   # a state whose arrays were replaced by other types: converted below
                    pass
                except ValueError as exc:   # sizes this controller was not compiled for: named below
                    if isinstance(exc, InputError):   # (the kernel's refusal of a value: as it is)
                        raise
            return _solution(self._step(state, points, x), self._reports)

    def _nothing_seen(self) -> Measurement:
        """The measurement of a robot without cameras, or of a controller of no target point (none
        is needed); an InputError for one whose cameras see points."""
        if self.robot.cameras and self.n_points != 0:
            raise InputError("step: no measurement: expected wbc.Measurement(features) from this robot's cameras "
                             "(or a controller of no target point: n_points=0)")
        return _NOTHING_SEEN

    def points_from_pixels(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The target points (p, 3) m the law takes from its features x (px, NaN: missing) at
        its configuration q (wbc.core.depth); their depths (cameras x points, m) in `depth`."""
        return self.pixels.points(q, x)

    @property
    def pixels(self) -> PointsFromPixels:
        """The law's points from its pixels (wbc.core.depth), made on first use (the compiled stack first)."""
        if self._pixels is None:
            self._pixels = PointsFromPixels(self.robot, self.n_points, self.depth_policy, self._depth_d)
        return self._pixels

    @property
    def kernel(self) -> _kernel.Controller:
        """The compiled controller itself (wbc._kernel.Controller), for compiled loops (wbc.lab.sim)."""
        return self._c

    @property
    def depth(self) -> np.ndarray | None:
        """The depths (cameras x points, m) the last step took from the pixels (None before)."""
        return None if self._pixels is None else self._pixels.depth

    @property
    def depth_fallbacks(self) -> dict[str, int]:
        """Point-steps whose depth fell back on the last good one, by cause (wbc.core.depth)."""
        return {} if self._pixels is None else dict(self._pixels.fallbacks)

    def _step(self, state, points, x):
        """The step's outputs (wbc._kernel.StepOutputs) where `step` could not take them in one
        compiled call (the first step: the checks, the compilation, the references; new
        references; a state of other types), for the measured points (or None) and features x."""
        m_per_point = 2 * len(self.robot.cameras)
        n = points.shape[0] if points is not None else x.size // m_per_point
        if self.n_points is None:
            if points is None and x.size % m_per_point:
                raise InputError(f"step: {x.size} measured features: expected 2 x {len(self.robot.cameras)} "
                                 "cameras x points, px")
            self._compile(n)
        elif n != self.n_points or (points is None and x.size != m_per_point * self.n_points):
            what = f"{n} target points" if points is not None else f"{x.size} measured features"
            raise InputError(f"step: {what}: expected {self.n_points} points ({m_per_point * self.n_points} "
                             "features), as this controller was compiled for")
        if state.robot is not self.robot and (state.robot.name, state.robot.model.nq) != (self.robot.name,
                                                                                            self.robot.model.nq):
            raise InputError(f"step: a state of robot '{state.robot.name}' for a controller of '{self.robot.name}'")
        q = np.ascontiguousarray(state.q, float)
        if points is None:
            points = self.points_from_pixels(q, x)
        self.sense(q, points)
        x = self.x_model.copy() if x is None else x
        if x.shape != self.x_model.shape:
            raise InputError(f"step: {x.size} measured features: expected {self.x_model.size} (2 x "
                             f"{len(self.robot.cameras)} cameras x {self.n_points} points), px")
        if self.x_d is None:
            if not np.all(np.isfinite(x)):
                raise InputError("step: the first measurement misses features, so it cannot be the "
                                 "reference: expected Controller(..., x_d=...) or a complete first measurement")
            self.x_d = x.copy()
        if self.l_d is None:
            self.l_d = self.l.copy()
        self.set_references(self.x_d, self.l_d, np.ascontiguousarray(state.footholds, float), self.dt)
        self._fresh = True
        self.solve(x)
        return self._outputs()

    def solution(self) -> StackSolution:
        """The last step as a StackSolution (copies, with a LevelReport per level)."""
        return StackSolution.of_step(self._outputs(), self._reports)

    def _reports(self, out) -> list[LevelReport]:
        """A LevelReport per level of the step whose outputs are `out`."""
        reports = []
        for i, name in enumerate(self._names):
            status = STATUS.get(_kernel.LevelStatus(int(out.status[i]))) or out.messages[i]
            cert = tuple(float(v) for v in out.certificate[i]) if out.certificate[i, 4] > 0 else ()
            conflicts = tuple(out.conflict_names[i])   # named as that step left its tasks
            proximity = tuple(sorted(((p, float(d)) for p, d in out.proximity[i]), key=lambda pd: pd[1]))
            reports.append(LevelReport(i, name, int(out.equalities[i]), int(out.inequalities[i]),
                                       float(out.residual[i]), float(out.violation[i]), int(out.active[i]),
                                       bool(out.met[i]), status, conflicts, cert, proximity))
        return reports

    def snapshot(self) -> dict:
        """The last snapshot's arrays (copies), keyed as in wbc/kernel/src/snapshot.hpp."""
        return self._c.snapshot()

    @property
    def form(self) -> str:
        """The form the solve takes, "eq14", "recursive null space" or "hqp", decided once from
        the solver and the stack's flags when the stack is compiled (at construction with
        n_points, else at the first step; InputError before)."""
        if self.n_points is None:
            raise InputError("form: this controller is compiled at its first step (its number of target "
                             "points is not known yet): expected Controller(..., n_points=N) or a step first")
        return FORMS[self._c.form]

    def level_rows(self, level: int, x: np.ndarray):
        """(A, b, C, d, unreachable) of level `level` at the sensed state for features x (copies)."""
        return self._c.level_rows(level, x)

    @property
    def ranks(self) -> tuple[int, int]:
        """(rank of J_lr, rank of J_xr N) of the last eq. 14 step; (-1, -1) for other forms."""
        return self._c.ranks


def _finite_or_none(value, name: str, unit: str) -> np.ndarray | None:
    """`value` as a read-only float array of its own, None kept; InputError unless every entry
    is finite. Read-only: a reference is changed by setting it (the controller hands it to the
    kernel then), never in place."""
    if value is None:
        return None
    a = np.array(value, dtype=float).ravel()
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise InputError(f"Controller: {name}[{bad[0]}] = {float(a[bad[0]])!r}: expected finite values in {unit}")
    a.flags.writeable = False
    return a


@dataclass
class StepState:
    """One control step's inputs: the configuration q (nq), the target points (p, 3) in the
    ground frame (m), the features x the law uses (m,) px (NaN: not measured), and the
    references x_d (px), l_d (m), the footholds (n, 3) m and the period dt (s); J_xp (m, 6):
    an estimated image Jacobian the law used instead of its model's (None: the model's)."""

    robot: Robot
    q: np.ndarray
    points: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    l_d: np.ndarray
    footholds: np.ndarray
    dt: float
    J_xp: np.ndarray | None = None


_CACHE: OrderedDict = OrderedDict()   # (solver, stack, robot, n_points) ids -> (the keys, Controller)
_CACHE_SIZE = 16


def solve_at(solver, stack: Stack, state) -> StackSolution:
    """`solver` on `stack` at one state (a StepState, or anything with its fields): the
    compiled controller (kept for the last few stacks) stepped once."""
    points = np.ascontiguousarray(state.points, float)
    key = (id(solver), id(stack), id(state.robot), points.shape[0])
    hit = _CACHE.get(key)
    if hit is None:
        hit = _CACHE[key] = ((solver, stack, state.robot), Controller(state.robot, stack, solver, points.shape[0]))
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    _CACHE.move_to_end(key)
    ctl = hit[1]
    J_xp = getattr(state, "J_xp", None)
    with ctl._lock:
        ctl.set_image_jacobian(None if J_xp is None else np.ascontiguousarray(J_xp, float))
        ctl.set_references(np.asarray(state.x_d, float), np.asarray(state.l_d, float),
                           np.ascontiguousarray(state.footholds, float), float(state.dt))
        ctl.sense_and_solve(np.asarray(state.q, float), points, np.asarray(state.x, float))
        return ctl.solution()
