"""The simulated experiment: the law's control loop in a world it only measures.

The world is a plant (wbc.lab.plant): the **kinematic** one (the default) integrates the commanded
rates, theta_{k+1} = theta_k + u_k dt, and does not integrate the base: the feet stand on their
footholds f_i, so after every step the base pose is the rigid fit of the feet (from the joint
angles, r_i in the base frame) onto the footholds, ::

    (R_R, p_R) = argmin sum_i || p_R + R_R r_i - f_i ||^2      (Kabsch / Procrustes),

solved in closed form by an SVD of the 3 x 3 covariance. The residual p_R + R_R r_i - f_i is
the foot slip: what the legs' stance error forces the feet to do, free of integration drift
(integrating a least-squares base twist instead drifts by ~2.4 mm over the paper's run). The
**mujoco** plant (wbc.lab.mujoco_plant) is rigid-body dynamics with contact, friction and servos.

The law gets what a robot has, nothing else: its encoders and its leg odometry (wbc.lab.plant), and
its cameras' measured pixels — the true projection of the target, or the features detected in
rendered images (wbc.lab.render) — delayed, noisy, dropped and gated (wbc.lab.sensing). The target's
depths come from those pixels (wbc.core.depth: triangulated through the law's model cameras). The
truth (the target's points, the base, the feet, the contact forces) reaches the log only.

Every control step is wbc.Controller's: the simulation is the user's control loop with a
simulated world around it (its plant, its cameras, their faults, feet that slide). The world of
the kinematic plant seen through projected cameras with exact encoders, without feed-forward or
estimation, runs in the kernel, many steps a call (`Simulation.run_compiled`:
wbc/kernel/src/world.hpp); the others, and any run with an observer, step in Python around the
compiled law (`Simulation.run_steps`). Both take the camera's measurement, the gate and the law's
points from the kernel, and give the same log (tests/test_world.py).

The joints are velocity controlled: a joint runs at most at its model's velocity limit, so the
applied rate is clip(u, -limit, limit) (`velocity_saturation`, on by default; the log's
`saturated` flags the joints it clipped). A run's log is kept in memory: a run whose log would
exceed MAX_LOG_BYTES is refused before it starts (`wbc soak` keeps no log).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from .. import _kernel
from ..core.controller import Controller, StepState
from ..core.depth import PointsFromPixels
from ..base.errors import InputError, SolverError, WbcError
from .log import RunResult, check_log_size, log_layout
from .faults import check_faults, law_model
from .aids import ImageAids
from .estimation import relative_error
from ..core.kinematics import Kinematics, kernel_robot
from .plant import Fall, KinematicPlant, Odometry, PlantSettings, check_fall
from ..core.robot import Robot
from .scenario import Scenario
from .sensing import Camera, Gate
from ..core.solvers import StackSolution, check_closed_form, make_solver, resolve_solver


def plate_axes(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The target plate's axes (3, 3) at rest, as columns: right, up, and its normal towards the
    cameras (the cameras' mean x, -y and -z axes at q)."""
    axes = np.mean([M.rotation for M in robot.camera_poses(q)], axis=0)
    lengths = np.linalg.norm(axes, axis=0)
    if lengths.min() < 0.5:   # cameras' axes more than 120 deg apart: no common 'ahead' for the plate
        raise InputError(f"robot '{robot.name}': its cameras look in directions too far apart (their mean "
                         f"{('right', 'down', 'optical')[int(lengths.argmin())]} axis has length "
                         f"{lengths.min():.2g}): expected cameras that look the same way, where the target is")
    return (axes / lengths) * np.array([1.0, -1.0, -1.0])


def target_plate(robot: Robot, q: np.ndarray, scenario: Scenario) -> np.ndarray:
    """World positions (p, 3) of the target points at rest.

    The plate centre is `distance` ahead of the cameras' mean optical centre along their mean
    optical axis, with the plate's 'right' and 'up' axes along the cameras' mean x and -y axes.
    """
    centre = np.mean([M.translation for M in robot.camera_poses(q)], axis=0)
    right, up, normal = plate_axes(robot, q).T
    plate = centre - scenario.target_distance * normal
    pts = scenario.target_points
    return plate + pts[:, :1] * right + pts[:, 1:2] * up


def taught_points(robot: Robot, n_points: int, q: np.ndarray, x: np.ndarray, distance: float) -> np.ndarray:
    """The target points (p, 3) m the law believes in at the start, from its first image x (px)
    at its configuration q and nothing else: triangulated through its model cameras (two or more;
    wbc.core.depth), or at the scenario's stated target distance (m) along each ray (one camera)."""
    policy = "triangulated" if len(robot.cameras) >= 2 else float(distance)
    return PointsFromPixels(robot, n_points, policy).points(q, x)


def make_plant(robot: Robot, settings: PlantSettings):
    """The plant of `settings.type` for `robot` (the truth), standing at its neutral stance."""
    if settings.type == "kinematic":
        return KinematicPlant(robot, settings)
    from .mujoco_plant import MujocoPlant   # imports mujoco: only for a run on it

    return MujocoPlant(robot, settings)


class RunStopped(WbcError):
    """A run that stopped before its end; `result` holds every completed step."""

    def __init__(self, result: RunResult, cause: BaseException):
        super().__init__(f"run stopped at t = {result.t[-1] if result.t.size else 0:.3f} s: {result.stop_reason}")
        self.result, self.cause = result, cause
        self.note = ""   # what the caller did about it (the CLI: the files it wrote)


@dataclass(slots=True)
class StepRecord:
    """One control step (its arrays are its own). A field logged at every step has the name of
    its RunResult field and its run.npz array (wbc.lab.log), which stack these records."""

    u: np.ndarray  #: (nj,) rad/s, the command (the law's, plus an estimation's exploration)
    x_image: np.ndarray  #: (m,) px, the camera's image at this step (the last frame's between frames)
    x_true: np.ndarray  #: (m,) px, the true projection at this step (the log's; the law never sees it)
    x: np.ndarray  #: (m,) px, the features the law used (NaN: not measured)
    l: np.ndarray  #: (nC2,) m
    targets: np.ndarray  #: (p, 3) m, the true target points (the log's; the law never sees them)
    level_residual: np.ndarray  #: (L,) each level's residual
    level_violation: np.ndarray  #: (L,) each level's violation
    level_met: np.ndarray  #: (L,) bool
    level_active: np.ndarray  #: (L,) the inequality rows active at each level (at their bound)
    damped: np.ndarray  #: (n,) bool
    xdot: np.ndarray  #: (m,) px/s, the feature rates J_xr J_rtheta u the law predicts
    step_seconds: float  #: s, wall time of odometry + sensing + depths + (feed-forward) + tasks + solve
    q: np.ndarray  #: (nq,) the plant's true configuration
    q_estimate: np.ndarray  #: (nq,) the configuration the law solved at (its encoders and odometry)
    state: StepState | None = None  #: the solver's inputs (a step asked for its context)
    solution: StackSolution | None = None  #: the same: the solution with its level reports
    ff_velocity: np.ndarray | None = None  #: (m,) px/s, the target's image velocity fed forward
    jacobian: np.ndarray | None = None  #: (m, 6) the estimated J_xp the law used (estimation)
    jacobian_error: float | None = None  #: its relative error against the truth's J_xp now
    depth: np.ndarray | None = None  #: (cameras, p) m, the depths the law took from its pixels
    depth_true: np.ndarray | None = None  #: (cameras, p) m, the true depths now
    law_points: np.ndarray | None = None  #: (p, 3) m, the points the law took from its pixels
    detection_error: np.ndarray | None = None  #: (m,) px, detected minus true projection (rendered)
    frames: list | None = None  #: the rendered images of this step (rendered cameras)
    feet_true: np.ndarray | None = None  #: (n, 3) m, the plant's true feet after the step's sensing
    contact_force: np.ndarray | None = None  #: (n, 3) N, the floor's force on each foot (MuJoCo plant)
    contact_point: np.ndarray | None = None  #: (n, 3) m, where each foot touches the floor (MuJoCo plant)


Observer = Callable[[int, StepRecord], None]

KEPT_FRAMES = 6   # rendered images kept with a run (both cameras each), evenly over it

# the logged quantities a step records under their log names; the run derives the others
# (valid, slip, at_limit, saturated, base_true, base_estimate) from the step and the plant
_LOGGED = {f.name for f in fields(RunResult) if "per_step" in f.metadata}
FROM_STEP = tuple(f.name for f in fields(StepRecord) if f.name in _LOGGED)


class Simulation:
    """One run's state, advanced a control step at a time (see `run`, and `soak` for long runs).

    The plant (wbc.lab.plant) is the world; the law works on its own model (wbc.lab.faults) with its
    encoders and odometry (`state`, a wbc.State it believes) and the measurements of
    wbc.lab.sensing, delayed by the latency, from the true or rendered images. Every control step
    runs in the compiled controller (wbc.core.controller), built on the law's model. A foot in
    `sliding` is free to slide (kinematic plant): after every step its foothold moves to where
    the foot is (wbc.lab.faults: a foot displaced mid-run); `slip` is the true feet's displacement
    from their footholds at the start (`original`).
    """

    def __init__(self, robot: Robot, scenario: Scenario, solver: str = "auto", ignore_inequalities: bool = False):
        if not robot.floating:
            raise InputError(f"robot '{robot.name}': the simulated experiment is a legged robot's, standing on its "
                             "feet and seeing through its cameras: expected a rig naming them (`wbc rig URDF`), not "
                             "a fixed-base robot")
        if not robot.cameras:
            raise InputError(f"robot '{robot.name}' has no camera: the simulated experiment servoes what its cameras "
                             "see: expected a rig with [[cameras]] (a task scenario runs it without: `wbc run`)")
        check_faults(scenario.faults, robot)
        n_points = scenario.target_points.shape[0]
        n_features = 2 * len(robot.cameras) * n_points
        for task in scenario.stack.tasks:   # the stack fits this robot (cameras, points) before any step
            task.counts(robot, n_features)
        settings = scenario.plant
        if settings.type != "kinematic" and scenario.faults.foot_slides:
            raise InputError("faults.foot_slides: a push that displaces a foot is modelled on the kinematic plant "
                             "only: expected [plant] type = \"kinematic\" or no foot_slides")
        solver = resolve_solver(solver, scenario.stack)   # "auto": the HQP where the stack has inequalities
        self.robot, self.scenario, self.solver = robot, scenario, solver
        self.truth = Kinematics(robot, n_points)
        model_robot = law_model(robot, scenario.faults)
        self.kin = self.truth if model_robot is robot else Kinematics(model_robot, n_points)
        self.law = make_solver(solver, rtol=scenario.rank_rtol, **(
            {"leg_singular_rtol": scenario.leg_singular_rtol, "ignore_inequalities": ignore_inequalities}
            if solver == "analytic" else {}))
        check_closed_form(self.law, scenario.stack)
        self.plant = make_plant(robot, settings)
        self.original = self.plant.feet.copy()          # the true feet at the start
        self.floor_z = float(self.original[:, 2].mean())
        self.height0 = float(self.plant.q[2] - self.floor_z)
        self.believed = self.original.copy()            # the footholds the law believes in
        self.odometry = Odometry(robot, self.plant, settings)
        self.state = self.odometry.measure(self.believed)
        self.sliding: set[int] = set()
        self.slip = self.plant.feet - self.original
        self.q0 = self.plant.q.copy()
        self.vlimit = robot.velocity_limit if scenario.velocity_saturation else None
        self.rest = target_plate(robot, self.q0, scenario)
        self.renderer = None
        if scenario.sensing.camera == "rendered":
            from .render import RenderedCameras, check_renderable
            check_renderable(robot, n_points, scenario.motion)
            self.renderer = RenderedCameras(robot, settings, self.q0, self.floor_z, self.rest,
                                            plate_axes(robot, self.q0))
        self.camera = Camera(scenario.sensing, robot, n_points, scenario.latency_frames)
        x_true0 = self.truth.image(self.q0, self.target(0.0))
        self.x_d = x_true0 if self.renderer is None else self._detect(0.0)[0]   # the image at the start
        if not np.all(np.isfinite(self.x_d)):
            raise InputError("the target is not fully seen at the start: expected every point in every camera's "
                             "image (the desired image is the first one)")
        # the desired pose's depths and image Jacobian (taught), from the first image alone
        law0 = self.kin.snapshot(self.state.q, taught_points(model_robot, n_points, self.state.q, self.x_d,
                                                              scenario.target_distance))
        self.l_d = law0["l"]
        self.controller = Controller(model_robot, scenario.stack, self.law, n_points, depth=scenario.depth,
                                     depth_d=law0["depth"])
        self.gate = Gate(scenario.sensing, self.x_d.size)
        self.slides = sorted(scenario.faults.foot_slides, key=lambda s: s.time)
        self._used = self._image = None        # the law's measurement and the image, between frames
        self.done = 0                          # steps recorded by run_steps or run_compiled
        self.frames: list[np.ndarray] = []     # the rendered images kept (run_steps), and their steps
        self.frame_steps: list[int] = []
        period = scenario.sensing.frame_period
        aided = scenario.feedforward.enabled or scenario.estimation.enabled
        if period is not None and period > scenario.dt and aided:
            raise InputError(f"sensing.frame_period = {period:g} s is longer than dt = {scenario.dt:g} s: the "
                             "feed-forward and the estimation expect an image every control period")
        # wbc.lab.aids: the target's image motion fed forward, the image Jacobian learnt on line
        est = scenario.estimation
        self.aids = ImageAids(self.controller, self.x_d, scenario.dt, scenario.latency_frames, scenario.feedforward,
                              est, law0["J_xp"] if est.enabled else None,
                              scenario.sensing.noise_px, scenario.sensing.round_pixels)
        self.controller.set_references(self.x_d, self.l_d, self.believed, scenario.dt)

    @property
    def q(self) -> np.ndarray:
        """The law's configuration now (its encoders and odometry)."""
        return self.state.q

    @property
    def at_limit(self) -> np.ndarray:
        """The joints the last step stopped at a position limit."""
        return self.plant.at_limit

    def close(self) -> None:
        """Release the renderer's OpenGL context (rendered cameras)."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def _moved(self) -> None:
        """After a step: the sliding feet's footholds follow them (kinematic plant); the law's
        believed footholds are the world's there; the true slip from the originals."""
        feet = self.plant.feet
        if self.plant.name == "kinematic":
            for i in self.sliding:
                self.plant.footholds[i] = feet[i]
            self.believed[:] = self.plant.footholds
        self.slip = feet - self.original

    def _slide(self, event) -> None:
        """A push displaces one foot by event.offset (ground frame): its leg gives way (the
        joints move by J_leg^+ R^T offset), its foothold moves with it, and from then on the
        foot is free to slide, so that the stance servo can pull it back (wbc.lab.faults)."""
        world = self.plant.world
        cols = self.robot.leg_joints[event.foot]
        snap = self.truth.snapshot(world.q, self.rest)
        J = snap["J_rtheta"][3 * event.foot:3 * event.foot + 3, cols]
        world.q[7 + cols] += np.linalg.pinv(J) @ (snap["R"].T @ event.offset)
        world.footholds[event.foot] += event.offset
        self.sliding.add(event.foot)
        world.refit()
        self._moved()

    def target(self, t: float) -> np.ndarray:
        """The target points (p, 3) in the ground frame at time t."""
        return self.scenario.motion.points(self.rest, t)

    def _detect(self, t: float) -> tuple[np.ndarray, list]:
        """The features detected in the rendered images at t (m,) px, and the images."""
        from .render import detect
        frames = self.renderer.render(self.plant.q, self.scenario.motion.pose(self.rest, t))
        return np.concatenate([detect(f, self.rest.shape[0]).ravel() for f in frames]), frames

    def frames_due(self, steps: np.ndarray) -> np.ndarray:
        """Whether the camera takes an image at each of the steps (every step, or every
        frame_period s: at step 0 and where floor(k dt / period) increases)."""
        steps = np.asarray(steps)
        period = self.scenario.sensing.frame_period
        if period is None or period <= self.scenario.dt:
            return np.ones(steps.shape, bool)
        frame = np.floor(steps * self.scenario.dt / period + 1e-9)
        return (steps == 0) | (frame > np.floor((steps - 1) * self.scenario.dt / period + 1e-9))

    def _sense(self, t: float, image: np.ndarray, new: bool = True) -> np.ndarray:
        """The measurement of `image` at t, delayed by the latency and gated: what the law uses
        (between the camera's images, the last one's)."""
        if new or self._used is None:
            self._used = self.gate.accept(self.camera.take(t, image))
        return self._used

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
        q_true = self.plant.q
        new = bool(self.frames_due(np.array([k]))[0])
        detection_error = frames = None
        x_true = self.truth.image(q_true, targets)
        if new:
            if self.renderer is None:
                image = x_true
            else:
                image, frames = self._detect(t)
                detection_error = image - x_true
            self._image = (image, detection_error)
        image, detection_error = self._image
        aids = self.aids
        used_J = None if aids.J_law is None else aids.J_law.copy()   # what this step's sense takes
        tic = time.perf_counter()
        q = self.odometry.measure(self.believed).q
        x_used, x_d = aids.prepare(t, self._sense(t, image, new), q)
        points = ctl.points_from_pixels(q, x_used)
        ctl.sense(q, points)
        if self.sliding or aids.velocity is not None:   # a sliding foot moves its foothold every step
            ctl.set_references(x_d, self.l_d, self.believed, self.scenario.dt)
        ctl.solve(x_used)
        u, xdot = aids.finish(t)
        seconds = time.perf_counter() - tic
        jacobian = jacobian_error = None
        if aids.estimation is not None:
            jacobian = aids.estimation.J.copy()
            jacobian_error = relative_error(jacobian, self.truth.snapshot(q_true, targets)["J_xp"])
        self._check(u, t)
        state = sol = None
        if context:
            state = StepState(self.controller.robot, q.copy(), points.copy(), x_used, x_d, self.l_d,
                              self.believed.copy(), self.scenario.dt, used_J)
            sol = ctl.solution()
        return StepRecord(u=u, x_image=image, x_true=x_true, x=x_used, l=ctl.l.copy(), targets=targets,
                          level_residual=ctl.residual.copy(), level_violation=ctl.violation.copy(),
                          level_met=ctl.met.copy(), level_active=ctl.active.copy(), damped=ctl.damped.copy(),
                          xdot=xdot, step_seconds=seconds, q=q_true, q_estimate=q.copy(), state=state, solution=sol,
                          ff_velocity=aids.velocity, jacobian=jacobian, jacobian_error=jacobian_error,
                          depth=ctl.depth.copy(), depth_true=self.truth.depths(q_true, targets), law_points=points.copy(),
                          detection_error=detection_error, frames=frames, feet_true=self.plant.feet,
                          contact_force=self.plant.contact_force.copy(),
                          contact_point=self.plant.contact_point.copy())

    CHUNK = 256   # steps per compiled call: between calls Ctrl-C and SIGTERM are handled, progress is told

    @property
    def compiled(self) -> bool:
        """Whether the kernel runs this world's steps (run_compiled): the kinematic plant seen
        through projected cameras, with exact encoders and without feed-forward or estimation."""
        return (self.plant.name == "kinematic" and self.renderer is None and self.odometry.exact
                and self.aids.filter is None and self.aids.estimation is None)

    def run_compiled(self, log: dict[str, np.ndarray], progress: Callable[[int], None] | None = None) -> None:
        """Every step of the run in the kernel (wbc/kernel/src/world.hpp, KinematicRun: the same
        steps as `step` and `advance`), written into the log's arrays (K rows each) in place; a
        foot slide is applied between two compiled calls, before its step's image. `done`: the
        steps recorded (also when an exception stops the run)."""
        K, dt = log["q"].shape[0], self.scenario.dt
        t = np.arange(K) * dt
        log["targets"][:] = self.scenario.motion.trajectory(self.rest, t)
        due = self.frames_due(np.arange(K))
        log["slip"][0], log["at_limit"][0] = self.slip, self.at_limit
        feet, sliding = np.ascontiguousarray(self.plant.feet), np.zeros(self.robot.n_feet, bool)
        ctl = self.controller
        loop = _kernel.KinematicRun(ctl.kernel, ctl.pixels.kernel, kernel_robot(self.robot), self.camera.kernel,
                                    self.gate.kernel, dt, self.vlimit, {**log, "K": K, "due": due},
                                    {"q": self.plant.q, "footholds": self.plant.footholds, "believed": self.believed,
                                     "feet": feet, "original": self.original, "sliding": sliding})
        k = 0
        try:
            while k < K:
                if self.slides and self.slides[0].time <= t[k]:
                    self._targets(k)   # the pushes due now (the foot's world moves in place)
                    sliding[sorted(self.sliding)] = True
                    feet[:] = self.plant.feet
                k1 = min(K, k + self.CHUNK)
                if self.slides:   # the next push starts a new call
                    later = np.flatnonzero(t[k + 1:k1] >= self.slides[0].time)
                    k1 = k + 1 + int(later[0]) if later.size else k1
                loop.run(k, k1, *self.camera.draws_for(t[k:k1], due[k:k1]))
                k = loop.done
                if progress is not None:
                    progress(k - 1)
        finally:
            self.done = loop.done
            self.plant.world.at_limit = loop.at_limit
            self.slip = feet - self.original
            # the true projection: the image itself at a frame (projected, noiseless: the same
            # call), projected here between frames
            framed = due[:self.done]
            log["x_true"][:self.done][framed] = log["x_image"][:self.done][framed]
            for k in np.flatnonzero(~framed):
                log["x_true"][k] = self.truth.image(log["q"][k], log["targets"][k])

    def run_steps(self, log: dict[str, np.ndarray], observe: Observer | None = None,
                  progress: Callable[[int], None] | None = None) -> None:
        """Every step of the run in Python around the compiled law (`step`, `advance`), written
        into the log's arrays (K rows each); `observe(k, step)` after each, with its context.
        `done`: the steps recorded; `frames`, `frame_steps`: the rendered images kept."""
        K = log["q"].shape[0]
        keep = sorted(set(np.linspace(0, K - 1, KEPT_FRAMES).round().astype(int).tolist()))
        for k in range(K):
            slip, at_limit = self.slip, self.at_limit
            st = self.step(k, context=observe is not None)
            for name in FROM_STEP:   # the step's fields of the log's names
                value = getattr(st, name)
                if value is not None:
                    log[name][k] = value
            log["valid"][k], log["slip"][k], log["at_limit"][k] = np.isfinite(st.x).sum(), slip, at_limit
            log["base_true"][k], log["base_estimate"][k] = st.q[:7], st.q_estimate[:7]
            log["saturated"][k] = self.saturated(st.u)
            if st.frames is not None and keep and k >= keep[0]:   # the first image at or after each
                self.frames.append(np.stack(st.frames))
                self.frame_steps.append(k)
                keep = [j for j in keep if j > k]
            self.done = k + 1
            if observe is not None:
                observe(k, st)
            if progress is not None:
                progress(k)
            if k + 1 < K:
                self.advance(st)

    def saturated(self, u: np.ndarray) -> np.ndarray:
        """The joints whose |u| exceeds the velocity limit (none without velocity_saturation)."""
        return np.zeros(u.size, bool) if self.vlimit is None else np.abs(u) > self.vlimit

    def advance(self, step: StepRecord) -> None:
        """Apply the step's u over one period, clipped to the velocity limits: the plant moves.
        The gate predicts the motion the law commanded. Fall when the truth passes a bound."""
        dt = self.scenario.dt
        self.gate.predict(step.xdot * dt)
        u = step.u if self.vlimit is None else np.clip(step.u, -self.vlimit, self.vlimit)
        self.plant.apply(u, dt)
        self._moved()
        if self.plant.name == "mujoco":   # the kinematic plant's feet stand on their footholds by construction
            reason = check_fall(self.plant, self.scenario.plant, self.original, self.floor_z, self.height0,
                                self.sliding)
            if reason is not None:
                raise Fall(reason)


def _frames(frames: list, robot: Robot) -> np.ndarray:
    """The kept rendered images (F, cameras, h, w, 3) uint8 ((0, cameras, 0, 0, 3) for none)."""
    if frames:
        return np.stack(frames)
    return np.zeros((0, len(robot.cameras), 0, 0, 3), np.uint8)


def run(robot: Robot, scenario: Scenario, solver: str = "auto", observe: Observer | None = None,
        stop_reason: Callable[[BaseException], str] | None = None,
        progress: Callable[[int], None] | None = None, ignore_inequalities: bool = False) -> RunResult:
    """The scenario's experiment from the robot's neutral stance, driven by `solver`
    ('auto': the HQP where the stack has inequality tasks, else the closed form; 'analytic': eq.
    14 / recursive null space, refused for a stack with inequality tasks unless
    `ignore_inequalities`; 'hqp': the strict hierarchical QP).

    `observe(k, step)`, if given, is called after every control step with its StepRecord,
    carrying the solver's inputs (`step.state`) and solution, e.g. to evaluate another solver in
    lockstep or to stream a live view (built after the step's timed part); `progress(k)`, if
    given, with the last step done (e.g. wbc.app.progress.Progress, a progress bar): after every
    step, or every Simulation.CHUNK steps where the kernel runs them. Without `observe`, a world
    the kernel can run (Simulation.compiled) runs there, else step by step in Python. If anything
    stops the run (an error, Ctrl-C, SIGTERM), RunStopped is raised carrying every completed
    step, with `stop_reason(exception)` as the reason (default: "error: " and the exception).
    """
    K = scenario.steps + 1
    check_log_size(robot, scenario)
    sim = Simulation(robot, scenario, solver, ignore_inequalities)
    solver = sim.solver
    stack = scenario.stack
    t = np.arange(K) * scenario.dt
    log = {key: np.zeros((K, *shape), dtype) for key, (shape, dtype) in log_layout(robot, scenario).items()}
    log["contact_point"][:] = np.nan   # (the kinematic plant's feet stand on their footholds: not tracked)
    reason, failure = "completed", None
    try:
        if observe is None and sim.compiled:   # the kernel runs the steps (no Python between them)
            sim.run_compiled(log, progress)
        else:
            sim.run_steps(log, observe, progress)
    except BaseException as exc:   # noqa: BLE001 - every cause keeps the completed steps
        reason, failure = (stop_reason(exc) if stop_reason else f"error: {exc}"), exc
    finally:
        sim.close()
    done, frames, frame_steps = sim.done, sim.frames, sim.frame_steps
    log = {key: value[:done] for key, value in log.items()}
    x_still = sim.truth.images(sim.q0, log["targets"])
    result = RunResult(robot, scenario, solver, t[:done], x_still=x_still, x_d=sim.x_d, l_d=sim.l_d,
                       footholds=sim.original, level_names=[lvl.name() for lvl in stack.levels],
                       gate_rejections=sim.gate.rejected, stop_reason=reason, plant=sim.plant.name,
                       depth_fallbacks=sim.controller.depth_fallbacks, frames=_frames(frames, robot),
                       frame_steps=np.array(frame_steps, int), **log)
    if failure is not None:
        raise RunStopped(result, failure) from failure
    return result
