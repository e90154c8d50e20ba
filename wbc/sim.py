"""Closed-chain kinematic simulation of the swaying experiment.

Joints integrate the commanded rates, theta_{k+1} = theta_k + u_k dt. The base pose is not
integrated: the feet stand on their footholds f_i, so after every step the base pose is the
rigid fit of the feet (from the joint angles, r_i in the base frame) onto the footholds, ::

    (R_R, p_R) = argmin sum_i || p_R + R_R r_i - f_i ||^2      (Kabsch / Procrustes),

solved in closed form by an SVD of the 3 x 3 covariance. The residual p_R + R_R r_i - f_i is
the foot slip: what the legs' stance error forces the feet to do, free of integration drift
(integrating a least-squares base twist instead drifts by ~2.4 mm over the paper's run).

The integration and the fit are wbc.State's (in the kernel: wbc.controller.Chain), every
control step is wbc.Controller's: the simulation is the user's control loop with a simulated
world around it (its cameras, their faults, feet that slide).

The joints are velocity controlled: a joint runs at most at its model's velocity limit, so the
applied rate is clip(u, -limit, limit) (`velocity_saturation`, on by default; the log's
`saturated` flags the joints it clipped). A run's log is kept in memory: a run whose log would
exceed MAX_LOG_BYTES is refused before it starts (`wbc soak` keeps no log).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .controller import Controller, StepState
from .errors import InputError, SolverError, WbcError, WbcWarning
from .log import RunResult, check_log_size, log_layout
from .faults import check_faults, law_model
from .aids import ImageAids
from .estimation import relative_error
from .kinematics import Kinematics, base_pose
from .robot import Robot
from .scenario import Scenario
from .sensing import Camera, Gate
from .solvers import StackSolution, make_solver
from .state import State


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


class RunStopped(WbcError):
    """A run that stopped before its end; `result` holds every completed step."""

    def __init__(self, result: RunResult, cause: BaseException):
        super().__init__(f"run stopped at t = {result.t[-1] if result.t.size else 0:.3f} s: {result.stop_reason}")
        self.result, self.cause = result, cause
        self.note = ""   # what the caller did about it (the CLI: the files it wrote)


@dataclass(slots=True)
class StepRecord:
    """One control step (its arrays are its own)."""

    u: np.ndarray            # (nj,) rad/s, the command (the law's, plus an estimation's exploration)
    image: np.ndarray        # (m,) px, the image taken at this step
    x_used: np.ndarray       # (m,) px, the features the law used (NaN: not measured)
    l: np.ndarray            # (nC2,) m
    points: np.ndarray       # (p, 3) m, target points
    residual: np.ndarray     # (L,) each level's residual
    violation: np.ndarray    # (L,)
    met: np.ndarray          # (L,) bool
    active: np.ndarray       # (L,) the inequality rows active at each level (at their bound)
    damped: np.ndarray       # (n,) bool
    xdot: np.ndarray         # (m,) px/s, the feature rates J_xr J_rtheta u the law predicts
    seconds: float           # wall time of snapshot + sensing + (feed-forward) + tasks + solve
    q: np.ndarray | None = None             # (nq,) the configuration the step was solved at
    state: StepState | None = None          # the solver's inputs (a step asked for its context)
    solution: StackSolution | None = None   # the same: the solution with its level reports
    ff_velocity: np.ndarray | None = None   # (m,) px/s, the target's image velocity fed forward
    jacobian: np.ndarray | None = None      # (m, 6) the estimated J_xp the law used (estimation)
    jacobian_error: float | None = None     # its relative error against the truth's J_xp now


Observer = Callable[[int, StepRecord], None]


class Simulation:
    """One run's state, advanced a control step at a time (see `run`, and `soak` for long runs).

    The simulated truth images the target with the rig's cameras; the law works on its own
    model (wbc.faults) with the measurements of wbc.sensing, delayed by the latency. Every
    control step runs in the compiled controller (wbc.controller), built on the law's model;
    the robot is a wbc.State. A foot in `sliding` is free to slide: after every step its
    foothold moves to where the foot is (wbc.faults: a foot displaced mid-run); `slip` is
    measured from each foot's original foothold (`original`).
    """

    def __init__(self, robot: Robot, scenario: Scenario, solver: str = "analytic"):
        check_faults(scenario.faults, robot)
        n_points = scenario.target_points.shape[0]
        n_features = 2 * len(robot.cameras) * n_points
        for task in scenario.stack.tasks:   # the stack fits this robot (cameras, points) before any step
            task.counts(robot, n_features)
        self.robot, self.scenario, self.solver = robot, scenario, solver
        self.truth = Kinematics(robot, n_points)
        model_robot = law_model(robot, scenario.faults)
        self.kin = self.truth if model_robot is robot else Kinematics(model_robot, n_points)
        self.law = make_solver(solver, rtol=scenario.rank_rtol, **(
            {"leg_singular_rtol": scenario.leg_singular_rtol} if solver == "analytic" else {}))
        self.controller = Controller(model_robot, scenario.stack, self.law, n_points)
        self.state = State.standing(robot).refit()
        self.original = self.state.footholds.copy()
        self.sliding: set[int] = set()
        self.slip = self.state.feet - self.original
        self.q0 = self.q.copy()
        self.vlimit = robot.velocity_limit if scenario.velocity_saturation else None
        self.rest = target_plate(robot, self.q, scenario)
        start = self.truth.snapshot(self.q, self.target(0.0))
        self.x_d, self.l_d = start["x"], start["l"]
        if self.kin is not self.truth:   # the law's model sees the target too, before any step
            self.kin.snapshot(self.q, self.target(0.0))
        self.camera = Camera(scenario.sensing, robot, n_points)
        self.gate = Gate(scenario.sensing, self.x_d.size)
        self.slides = sorted(scenario.faults.foot_slides, key=lambda s: s.time)
        self.measured: list[np.ndarray] = []   # the last latency + 1 measurements
        # wbc.aids: the target's image motion fed forward, the image Jacobian learnt on line
        est = scenario.estimation
        self.aids = ImageAids(self.controller, self.x_d, scenario.dt, scenario.latency_frames, scenario.feedforward,
                              est, self.kin.snapshot(self.q, self.target(0.0))["J_xp"] if est.enabled else None,
                              scenario.sensing.noise_px, scenario.sensing.round_pixels)
        self.controller.set_references(self.x_d, self.l_d, self.state.footholds, scenario.dt)

    @property
    def q(self) -> np.ndarray:
        """The robot's configuration now (the state's q)."""
        return self.state.q

    @property
    def at_limit(self) -> np.ndarray:
        """The joints the last step stopped at a position limit."""
        return self.state.at_limit

    def _moved(self) -> None:
        """After a fit: the sliding feet's footholds follow them; the slip from the originals."""
        feet = self.state.feet
        for i in self.sliding:
            self.state.footholds[i] = feet[i]
        self.slip = feet - self.original

    def _slide(self, event) -> None:
        """A push displaces one foot by event.offset (ground frame): its leg gives way (the
        joints move by J_leg^+ R^T offset), its foothold moves with it, and from then on the
        foot is free to slide, so that the stance servo can pull it back (wbc.faults)."""
        cols = self.robot.leg_joints[event.foot]
        snap = self.truth.snapshot(self.q, self.rest)
        J = snap["J_rtheta"][3 * event.foot:3 * event.foot + 3, cols]
        self.state.q[7 + cols] += np.linalg.pinv(J) @ (snap["R"].T @ event.offset)
        self.state.footholds[event.foot] += event.offset
        self.sliding.add(event.foot)
        self.state.refit()
        self._moved()

    def target(self, t: float) -> np.ndarray:
        """The target points (p, 3) in the ground frame at time t."""
        return self.scenario.motion.points(self.rest, t)

    def _image(self, x_model: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """The true image at the current state: the law's own predicted features x_model (copied)
        when its model is the truth, else the truth's projection of the targets."""
        return x_model.copy() if self.kin is self.truth else self.truth.snapshot(self.q, targets)["x"]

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

    def _check(self, u: np.ndarray, t: float) -> None:
        if not np.all(np.isfinite(u)):
            raise SolverError(f"the {self.solver} solver returned a non-finite command at t = {t:.3f} s")

    def step(self, k: int, context: bool = False) -> StepRecord:
        """Sense and solve at step k. With `context`, the record also carries the solver's
        inputs (a StepState) and the solution with its level reports, built after the timed step."""
        ctl = self.controller
        t, targets = self._targets(k)
        aids = self.aids
        used_J = None if aids.J_law is None else aids.J_law.copy()   # what this step's sense takes
        tic = time.perf_counter()
        ctl.sense(self.q, targets)
        image = self._image(ctl.x_model, targets)
        x_used, x_d = aids.prepare(t, self._sense(t, image), self.q)
        if self.sliding or aids.velocity is not None:   # a sliding foot moves its foothold every step
            ctl.set_references(x_d, self.l_d, self.state.footholds, self.scenario.dt)
        ctl.solve(x_used)
        u, xdot = aids.finish(t)
        seconds = time.perf_counter() - tic
        jacobian = jacobian_error = None
        if aids.estimation is not None:
            jacobian = aids.estimation.J.copy()
            jacobian_error = relative_error(jacobian, self.truth.snapshot(self.q, targets)["J_xp"])
        self._check(u, t)
        state = sol = None
        if context:
            state = StepState(self.controller.robot, self.q.copy(), targets, x_used, x_d, self.l_d,
                              self.state.footholds.copy(), self.scenario.dt, used_J)
            sol = ctl.solution()
        return StepRecord(u, image, x_used, ctl.l.copy(), targets, ctl.residual.copy(), ctl.violation.copy(),
                          ctl.met.copy(), ctl.active.copy(), ctl.damped.copy(), xdot, seconds, self.q.copy(), state, sol,
                          aids.velocity, jacobian, jacobian_error)

    def saturated(self, u: np.ndarray) -> np.ndarray:
        """The joints whose |u| exceeds the velocity limit (none without velocity_saturation)."""
        return np.zeros(u.size, bool) if self.vlimit is None else np.abs(u) > self.vlimit

    def advance(self, step: StepRecord) -> None:
        """Apply the step's u over one period, clipped to the velocity limits: the joints move,
        the base follows the closed chain. The gate predicts the motion the law commanded."""
        dt = self.scenario.dt
        self.gate.predict(step.xdot * dt)
        u = step.u if self.vlimit is None else np.clip(step.u, -self.vlimit, self.vlimit)
        self.state.integrate(u, dt)
        self._moved()


def run(robot: Robot, scenario: Scenario, solver: str = "analytic", observe: Observer | None = None,
        stop_reason: Callable[[BaseException], str] | None = None,
        progress: Callable[[int], None] | None = None) -> RunResult:
    """The scenario's experiment from the robot's neutral stance, driven by `solver`
    ('analytic': eq. 14 / recursive null space; 'hqp': the strict hierarchical QP).

    `observe(k, step)`, if given, is called after every control step with its StepRecord,
    carrying the solver's inputs (`step.state`) and solution, e.g. to evaluate another solver in
    lockstep or to stream a live view (built after the step's timed part); `progress(k)`, if
    given, after every step (e.g. wbc.progress.Progress, a progress bar). If anything
    stops the run (an error, Ctrl-C, SIGTERM), RunStopped is raised carrying every completed
    step, with `stop_reason(exception)` as the reason (default: "error: " and the exception).
    """
    K = scenario.steps + 1
    check_log_size(robot, scenario)
    ignored = [t.name for t in scenario.stack.tasks if t.is_constraint]
    if solver == "analytic" and ignored:
        warnings.warn(f"the closed form ignores the inequality tasks {', '.join(ignored)} (their violation is "
                      "reported; the HQP, solver 'hqp' or --solver hqp, honours them)", WbcWarning, stacklevel=2)
    sim = Simulation(robot, scenario, solver)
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
            log["level_active"][k] = st.active
            log["damped"][k], log["saturated"][k] = st.damped, sim.saturated(st.u)
            if st.ff_velocity is not None:
                log["ff_velocity"][k] = st.ff_velocity
            if st.jacobian is not None:
                log["jacobian"][k], log["jacobian_error"][k] = st.jacobian, st.jacobian_error
            done = k + 1
            if observe is not None:
                observe(k, st)
            if progress is not None:
                progress(k)
            if k + 1 < K:
                sim.advance(st)
    except BaseException as exc:   # noqa: BLE001 - every cause keeps the completed steps
        reason, failure = (stop_reason(exc) if stop_reason else f"error: {exc}"), exc
    log = {key: value[:done] for key, value in log.items()}
    x_still = sim.truth.images(sim.q0, log["targets"])
    result = RunResult(robot, scenario, solver, t[:done], x_still=x_still, x_d=sim.x_d, l_d=sim.l_d,
                       footholds=sim.original, level_names=[lvl.name() for lvl in stack.levels],
                       gate_rejections=sim.gate.rejected, stop_reason=reason, **log)
    if failure is not None:
        raise RunStopped(result, failure) from failure
    return result
