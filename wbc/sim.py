"""Closed-chain kinematic simulation of the swaying experiment.

Joints integrate the commanded rates, theta_{k+1} = theta_k + u_k dt. The base pose is not
integrated: the feet stand on their footholds f_i, so after every step the base pose is the
rigid fit of the feet (from the joint angles, r_i in the base frame) onto the footholds,

    (R_R, p_R) = argmin sum_i || p_R + R_R r_i - f_i ||^2      (Kabsch / Procrustes),

solved in closed form by an SVD of the 3 x 3 covariance. The residual p_R + R_R r_i - f_i is
the foot slip: what the legs' stance error forces the feet to do, free of integration drift
(integrating a least-squares base twist instead drifts by ~2.4 mm over the paper's run).

The joints are velocity controlled: a joint runs at most at its model's velocity limit, so the
applied rate is clip(u, -limit, limit) (`velocity_saturation`, on by default; the log's
`saturated` flags the joints it clipped). A run's log is kept in memory: a run whose log would
exceed MAX_LOG_BYTES is refused before it starts (`wbc soak` keeps no log).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from . import fast as kernel
from .errors import InputError, SolverError, WbcError
from .faults import check_faults, law_model
from .kinematics import Kinematics, base_pose, with_base_pose
from .robot import Robot
from .scenario import Scenario
from .sensing import Camera, Gate
from .solvers import StackSolution, make_solver
from .tasks import TaskContext


def kabsch(r: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) minimising sum_i ||R r_i + p - f_i||^2 over rotations R and translations p.

    r, f: (n, 3) with n >= 3 non-collinear points. Standard Kabsch: H = sum (r_i - r_bar)(f_i - f_bar)^T,
    H = U S V^T, R = V diag(1, 1, det(V U^T)) U^T, p = f_bar - R r_bar.
    """
    rc, fc = r.mean(axis=0), f.mean(axis=0)
    H = (r - rc).T @ (f - fc)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, fc - R @ rc


class ClosedChain:
    """Integrates joint rates with the base refitted onto the footholds after every step.

    The joints stop at the model's position limits (theta is clipped there, and the step says
    which joints hit them). A foot in `sliding` is free to slide: after every fit its foothold
    moves to where the foot is (wbc.faults: a foot displaced mid-run). Slip is measured from
    each foot's original foothold.
    """

    def __init__(self, kin: Kinematics, footholds: np.ndarray, fast: bool = True):
        self.kin = kin
        self.footholds = np.array(footholds, dtype=float)
        self.original = self.footholds.copy()
        self.sliding: set[int] = set()
        robot = kin.robot
        self.lower, self.upper = robot.joint_lower, robot.joint_upper
        self.kernel = None   # the compiled step (wbc.fast.Chain), where the robot allows it
        if fast:
            try:
                self.kernel = kernel.Chain(robot)
            except kernel.Unsupported:
                pass

    def fit_base(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q with the base refitted onto the footholds, and the foot slip (n, 3) in m."""
        r = self.kin.foot_positions_base(q)
        R, p = kabsch(r, self.footholds)
        feet = r @ R.T + p
        for i in self.sliding:
            self.footholds[i] = feet[i]
        return with_base_pose(q, R, p), feet - self.original

    def slide(self, foot: int, offset: np.ndarray) -> None:
        """Foot `foot` slides by `offset` (m, ground frame) and stays free to slide."""
        self.footholds[foot] += offset
        self.sliding.add(foot)

    def step(self, q: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """theta += u dt (stopped at the joint limits), then the base fit; (q_next, slip, at_limit).
        In the kernel where it can run this robot, else `step_reference`."""
        k = self.kernel
        if k is None:
            return self.step_reference(q, u, dt)
        k.step(q, u, dt, self.footholds)
        feet = k.feet
        for i in self.sliding:
            self.footholds[i] = feet[i]
        return k.q.copy(), feet - self.original, k.at_limit.copy()

    def step_reference(self, q: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`step` in numpy and Pinocchio's Python API (the reference the kernel is tested against)."""
        model = self.kin.robot.model
        v = np.zeros(model.nv)
        v[6:] = u
        q_next = pin.integrate(model, q, v * dt)
        theta = q_next[7:]
        at_limit = (theta < self.lower) | (theta > self.upper)
        q_next[7:] = np.clip(theta, self.lower, self.upper)
        q_next, slip = self.fit_base(q_next)
        return q_next, slip, at_limit


def target_plate(robot: Robot, q: np.ndarray, scenario: Scenario) -> np.ndarray:
    """World positions (p, 3) of the target points at rest.

    The plate centre is `distance` ahead of the cameras' mean optical centre along their mean
    optical axis, with the plate's 'right' and 'up' axes along the cameras' mean x and -y axes.
    """
    R, p = base_pose(q)
    centre = np.mean([p + R @ c.position for c in robot.cameras], axis=0)
    axes = np.mean([R @ c.rotation for c in robot.cameras], axis=0)
    lengths = np.linalg.norm(axes, axis=0)
    if lengths.min() < 0.5:   # cameras' axes more than 120 deg apart: no common 'ahead' for the plate
        raise InputError(f"robot '{robot.name}': its cameras look in directions too far apart (their mean "
                         f"{('right', 'down', 'optical')[int(lengths.argmin())]} axis has length "
                         f"{lengths.min():.2g}): expected cameras that look the same way, where the target is")
    right, down, ahead = (axes[:, i] / lengths[i] for i in range(3))
    plate = centre + scenario.target_distance * ahead
    pts = scenario.target_points
    return plate + pts[:, :1] * right - pts[:, 1:2] * down


@dataclass
class RunResult:
    """Everything logged over a run: arrays of steps + 1 samples at t = k dt."""

    robot: Robot
    scenario: Scenario
    solver: str
    t: np.ndarray            # (K,) s
    q: np.ndarray            # (K, nq)
    u: np.ndarray            # (K, nj) rad/s; u[k] is applied over [t_k, t_k+1)
    x_image: np.ndarray      # (K, m) px, the image taken at t_k
    x_used: np.ndarray       # (K, m) px, the features the law used at t_k (latency)
    x_still: np.ndarray      # (K, m) px, the image a robot that does not move would take
    x_d: np.ndarray          # (m,) px
    targets: np.ndarray      # (K, p, 3) m, target points in the ground frame
    l: np.ndarray            # (K, nC2) m
    l_d: np.ndarray          # (nC2,) m
    slip: np.ndarray         # (K, n, 3) m, feet's displacement from their footholds
    footholds: np.ndarray    # (n, 3) m
    level_names: list[str]   # (L,) the stack's levels
    level_residual: np.ndarray   # (K, L) residual of each level's equalities
    level_violation: np.ndarray  # (K, L) violation of each level's inequalities
    level_met: np.ndarray        # (K, L) bool
    damped: np.ndarray       # (K, n) bool: leg inverse damped near a singularity
    at_limit: np.ndarray     # (K, nj) bool: joint stopped at a position limit on the step into t_k
    saturated: np.ndarray    # (K, nj) bool: u[k] clipped to the joint's velocity limit when applied
    valid: np.ndarray        # (K,) number of features the law used
    step_seconds: np.ndarray  # (K,) wall time of snapshot + tasks + solve, s
    gate_rejections: int = 0  # measurements the outlier gate rejected
    stop_reason: str = "completed"  # or "interrupted (Ctrl-C)", "SIGTERM", "error: ..."


class RunStopped(WbcError):
    """A run that stopped before its end; `result` holds every completed step."""

    def __init__(self, result: RunResult, cause: BaseException):
        super().__init__(f"run stopped at t = {result.t[-1] if result.t.size else 0:.3f} s: {result.stop_reason}")
        self.result, self.cause = result, cause
        self.note = ""   # what the caller did about it (the CLI: the files it wrote)


Observer = Callable[[int, TaskContext, StackSolution], None]


@dataclass(slots=True)
class StepRecord:
    """One control step, from the compiled path or the reference (arrays are the step's own)."""

    u: np.ndarray            # (nj,) rad/s
    image: np.ndarray        # (m,) px, the image taken at this step
    x_used: np.ndarray       # (m,) px, the features the law used (NaN: not measured)
    l: np.ndarray            # (nC2,) m
    points: np.ndarray       # (p, 3) m, target points
    residual: np.ndarray     # (L,) each level's residual
    violation: np.ndarray    # (L,)
    met: np.ndarray          # (L,) bool
    damped: np.ndarray       # (n,) bool
    xdot: np.ndarray         # (m,) px/s, the feature rates J_xr J_rtheta u the law predicts
    seconds: float           # wall time of snapshot + sensing + tasks + solve
    ctx: TaskContext | None = None          # reference path, or a kernel step asked for its context
    solution: StackSolution | None = None   # the same


class Simulation:
    """One run's state, advanced a control step at a time (see `run`, and `soak` for long runs).

    The simulated truth images the target with the rig's cameras; the law works on its own
    model (wbc.faults) with the measurements of wbc.sensing, delayed by the latency. With `fast`
    (the default), the control step and the closed-chain step run in the compiled kernel
    (wbc.fast) where it supports the robot, stack and solver; `fast_reason` says why not.
    """

    def __init__(self, robot: Robot, scenario: Scenario, solver: str = "analytic", fast: bool = True):
        check_faults(scenario.faults, robot)
        n_points = scenario.target_points.shape[0]
        n_features = 2 * len(robot.cameras) * n_points
        for task in scenario.stack.tasks:   # the stack fits this robot (cameras, points) before any step
            task.counts(robot, n_features)
        self.robot, self.scenario, self.solver = robot, scenario, solver
        self.truth = Kinematics(robot)
        model_robot = law_model(robot, scenario.faults)
        self.kin = self.truth if model_robot is robot else Kinematics(model_robot)
        self.law = make_solver(solver, rtol=scenario.rank_rtol, **(
            {"leg_singular_rtol": scenario.leg_singular_rtol} if solver == "analytic" else {}))
        self.fast, self.fast_reason = None, "the reference path was asked for"
        if fast:
            try:
                self.fast = kernel.compile_controller(model_robot, scenario.stack, self.law, n_points)
                self.fast_reason = ""
            except kernel.Unsupported as exc:
                self.fast_reason = str(exc)
        q = robot.q_neutral.copy()
        self.chain = ClosedChain(self.truth, self.truth.feet_world(q), fast=fast)
        self.q, self.slip = self.chain.fit_base(q)
        self.q0 = self.q.copy()
        self.at_limit = np.zeros(robot.n_joints, bool)
        self.vlimit = robot.velocity_limit if scenario.velocity_saturation else None
        self.rest = target_plate(robot, self.q, scenario)
        self.x_d = self.truth.project_points(self.q, self.target(0.0))
        if self.kin is not self.truth:   # the law's model sees the target too, before any step
            self.kin.project_points(self.q, self.target(0.0))
        self.l_d = self.truth.distances(self.truth.foot_positions_base(self.q))[0]
        self.camera = Camera(scenario.sensing, robot, n_points)
        self.gate = Gate(scenario.sensing, self.x_d.size)
        self.slides = sorted(scenario.faults.foot_slides, key=lambda s: s.time)
        self.measured: list[np.ndarray] = []   # the last latency + 1 measurements
        if self.fast is not None:
            self.fast.set_references(self.x_d, self.l_d, self.chain.footholds, scenario.dt)

    def _slide(self, event) -> None:
        """A push displaces one foot by event.offset (ground frame): its leg gives way (the
        joints move by J_leg^+ R^T offset), its foothold moves with it, and from then on the
        foot is free to slide, so that the stance servo can pull it back (wbc.faults)."""
        cols = self.robot.leg_joints[event.foot]
        snap = self.truth.snapshot(self.q, self.rest)
        J = snap.J_rtheta[3 * event.foot:3 * event.foot + 3, cols]
        self.q[7 + cols] += np.linalg.pinv(J) @ (snap.R.T @ event.offset)
        self.chain.slide(event.foot, event.offset)
        self.q, self.slip = self.chain.fit_base(self.q)

    def target(self, t: float) -> np.ndarray:
        """The target points (p, 3) in the ground frame at time t."""
        return self.rest + self.scenario.motion.offset(t)

    def _image(self, x_model: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """The true image at the current state: the law's own predicted features x_model (copied)
        when its model is the truth, else the truth's projection of the targets."""
        return x_model.copy() if self.kin is self.truth else self.truth.project_points(self.q, targets)

    def _sense(self, t: float, image: np.ndarray) -> np.ndarray:
        """The measurement of `image` at t, delayed by the latency and gated: what the law uses."""
        self.measured.append(self.camera.measure(t, image))
        del self.measured[:-(self.scenario.latency_frames + 1)]
        return self.gate.accept(self.measured[0])

    def _targets(self, k: int) -> tuple[float, np.ndarray]:
        t = k * self.scenario.dt
        while self.slides and self.slides[0].time <= t:
            self._slide(self.slides.pop(0))
        return t, self.target(t)

    def control(self, k: int):
        """Sense and solve at step k on the reference path (Python): (ctx, solution, image, seconds)."""
        sc = self.scenario
        t, targets = self._targets(k)
        tic = time.perf_counter()
        snap = self.kin.snapshot(self.q, targets, with_com=sc.stack.needs_com)
        image = self._image(snap.x, targets)
        x_used = self._sense(t, image)
        ctx = TaskContext(self.robot, snap, x_used, self.x_d, self.l_d, self.chain.footholds, sc.dt)
        sol = self.law.solve(sc.stack, ctx)
        seconds = time.perf_counter() - tic
        self._check(sol.u, t)
        return ctx, sol, image, seconds

    def _check(self, u: np.ndarray, t: float) -> None:
        if not np.all(np.isfinite(u)):
            raise SolverError(f"the {self.solver} solver returned a non-finite command at t = {t:.3f} s")

    def step(self, k: int, context: bool = False) -> StepRecord:
        """Sense and solve at step k: in the kernel where it runs, else on the reference path.
        With `context`, a kernel step also carries its task context and solution (an observer's
        view of it: the law's model's snapshot at the same state, computed after the timed step)."""
        fast = self.fast
        if fast is None:
            ctx, sol, image, seconds = self.control(k)
            snap = ctx.snap
            damped = np.zeros(self.robot.n_feet, bool)
            damped[list(sol.damped_legs)] = True
            return StepRecord(sol.u, image, ctx.x, snap.l, snap.points,
                              np.array([r.residual for r in sol.levels]), np.array([r.violation for r in sol.levels]),
                              np.array([r.met for r in sol.levels]), damped, snap.J_xr @ (snap.J_rtheta @ sol.u),
                              seconds, ctx, sol)
        t, targets = self._targets(k)
        tic = time.perf_counter()
        fast.sense(self.q, targets)
        image = self._image(fast.x_model, targets)
        x_used = self._sense(t, image)
        if self.chain.sliding:   # a foot free to slide moves its foothold every step
            fast.set_references(self.x_d, self.l_d, self.chain.footholds, self.scenario.dt)
        fast.solve(x_used)
        u = fast.u.copy()
        seconds = time.perf_counter() - tic
        self._check(u, t)
        ctx = sol = None
        if context:
            snap = self.kin.snapshot(self.q, targets, with_com=self.scenario.stack.needs_com)
            ctx = TaskContext(self.robot, snap, x_used, self.x_d, self.l_d, self.chain.footholds, self.scenario.dt)
            sol = fast.solution()
        return StepRecord(u, image, x_used, fast.l.copy(), targets, fast.residual.copy(), fast.violation.copy(),
                          fast.met.copy(), fast.damped.copy(), fast.xdot.copy(), seconds, ctx, sol)

    def saturated(self, u: np.ndarray) -> np.ndarray:
        """The joints whose |u| exceeds the velocity limit (none without velocity_saturation)."""
        return np.zeros(u.size, bool) if self.vlimit is None else np.abs(u) > self.vlimit

    def advance(self, step: StepRecord) -> None:
        """Apply the step's u over one period, clipped to the velocity limits: the joints move,
        the base follows the closed chain. The gate predicts the motion the law commanded."""
        dt = self.scenario.dt
        self.gate.predict(step.xdot * dt)
        u = step.u if self.vlimit is None else np.clip(step.u, -self.vlimit, self.vlimit)
        self.q, self.slip, self.at_limit = self.chain.step(self.q, u, dt)


def run(robot: Robot, scenario: Scenario, solver: str = "analytic", observe: Observer | None = None,
        stop_reason=lambda exc: f"error: {exc}", fast: bool = True) -> RunResult:
    """The scenario's experiment from the robot's neutral stance, driven by `solver`
    ('analytic': eq. 14 / recursive null space; 'hqp': the strict hierarchical QP).

    `observe(k, ctx, solution)`, if given, is called after every control step with the step's
    task context (the law's model's snapshot at the state the solver saw), e.g. to evaluate
    another solver in lockstep or to stream a live view. The steps run in the compiled kernel
    (wbc.fast) where it supports the robot, stack and solver, unless `fast` is False; a kernel
    step builds the observer's context after its timed part. If anything
    stops the run (an error, Ctrl-C, SIGTERM), RunStopped is raised carrying every completed
    step, with `stop_reason(exception)` as the reason.
    """
    K = scenario.steps + 1
    check_log_size(robot, scenario)
    sim = Simulation(robot, scenario, solver, fast=fast)
    stack = scenario.stack
    t = np.arange(K) * scenario.dt
    log = {key: np.zeros((K, *shape), dtype) for key, (shape, dtype) in log_layout(robot, scenario).items()}
    done, reason, failure = 0, "completed", None
    try:
        for k in range(K):
            q, slip, at_limit = sim.q, sim.slip, sim.at_limit
            st = sim.step(k, context=observe is not None)
            log["step_seconds"][k] = st.seconds
            log["x_image"][k], log["x_used"][k], log["valid"][k] = st.image, st.x_used, np.isfinite(st.x_used).sum()
            log["q"][k], log["u"][k], log["l"][k], log["slip"][k] = q, st.u, st.l, slip
            log["targets"][k], log["at_limit"][k] = st.points, at_limit
            log["level_residual"][k], log["level_violation"][k], log["level_met"][k] = st.residual, st.violation, st.met
            log["damped"][k], log["saturated"][k] = st.damped, sim.saturated(st.u)
            done = k + 1
            if observe is not None:
                observe(k, st.ctx, st.solution)
            if k + 1 < K:
                sim.advance(st)
    except BaseException as exc:   # noqa: BLE001 - every cause keeps the completed steps
        reason, failure = stop_reason(exc), exc
    log = {key: value[:done] for key, value in log.items()}
    x_still = sim.truth.project_points_many(sim.q0, log["targets"])
    result = RunResult(robot, scenario, solver, t[:done], x_still=x_still, x_d=sim.x_d, l_d=sim.l_d,
                       footholds=sim.chain.original, level_names=[lvl.name() for lvl in stack.levels],
                       gate_rejections=sim.gate.rejected, stop_reason=reason, **log)
    if failure is not None:
        raise RunStopped(result, failure) from failure
    return result


MAX_LOG_BYTES = 2 << 30   # 2 GiB of log in memory: ~2.5 million steps of the default run


def log_layout(robot: Robot, scenario: Scenario) -> dict[str, tuple[tuple[int, ...], type]]:
    """Per-step shape and dtype of every logged array (RunResult's arrays of K samples)."""
    n, nj, L = robot.n_feet, robot.n_joints, len(scenario.stack.levels)
    p = scenario.target_points.shape[0]
    m = 2 * len(robot.cameras) * p
    return dict(q=((robot.model.nq,), float), u=((nj,), float), x_image=((m,), float), x_used=((m,), float),
                l=((n * (n - 1) // 2,), float), slip=((n, 3), float), targets=((p, 3), float),
                level_residual=((L,), float), level_violation=((L,), float), level_met=((L,), bool),
                damped=((n,), bool), at_limit=((nj,), bool), saturated=((nj,), bool), valid=((), int),
                step_seconds=((), float))


def check_log_size(robot: Robot, scenario: Scenario) -> int:
    """The bytes a run's log takes (its samples and the still-robot projection); an InputError
    naming the bound if that exceeds MAX_LOG_BYTES."""
    per_step = sum(int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
                   for shape, dtype in log_layout(robot, scenario).values())
    per_step += 8 * 2 * len(robot.cameras) * scenario.target_points.shape[0]   # x_still
    samples = scenario.steps + 1
    if samples * per_step > MAX_LOG_BYTES:
        raise InputError(f"duration {scenario.duration:g} s at dt = {scenario.dt:g} s is {samples} steps, whose "
                         f"log would take {samples * per_step / 2**30:.3g} GiB: expected at most "
                         f"{MAX_LOG_BYTES // per_step} steps ({MAX_LOG_BYTES / 2**30:g} GiB; `wbc soak` keeps no log)")
    return samples * per_step


MAX_SOAK_STEPS = 10**9


def rss_mib() -> float:
    """This process's resident memory (MiB), from /proc."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak(robot: Robot, scenario: Scenario, steps: int, solver: str = "analytic", report=None) -> dict:
    """`steps` control steps of the scenario's motion repeated without end, keeping no log:
    the largest stance error, slip and |u|, and the resident memory at the start and the end."""
    if not 1 <= steps <= MAX_SOAK_STEPS:
        raise InputError(f"--steps {steps}: expected a number of control steps in 1 .. {MAX_SOAK_STEPS}")
    scenario = replace(scenario, motion=replace(scenario.motion, periodic=True), duration=steps * scenario.dt)
    sim = Simulation(robot, scenario, solver)
    stance = slip = umax = 0.0
    rss = [rss_mib()]
    tic = time.perf_counter()
    for k in range(steps):
        st = sim.step(k)
        stance = max(stance, float(np.abs(st.l - sim.l_d).max()))
        slip = max(slip, float(np.linalg.norm(sim.slip, axis=1).max()))
        umax = max(umax, float(np.abs(st.u).max()))
        sim.advance(st)
        if report is not None and (k + 1) % max(steps // 10, 1) == 0:
            rss.append(rss_mib())
            report(k + 1, rss[-1])
    rss.append(rss_mib())
    return {"robot": robot.name, "scenario": scenario.name, "steps": steps,
            "seconds": time.perf_counter() - tic, "rss_start_mib": rss[0], "rss_end_mib": rss[-1],
            "rss_max_mib": max(rss), "stance_error_max_m": stance, "foot_slip_max_m": slip, "u_max_rad_s": umax}
