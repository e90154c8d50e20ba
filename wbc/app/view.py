"""Live view of a run: the scene and the data streamed into wbc.app.server as steps are computed.

`LiveView.observe` is a wbc.lab.sim.run observer: after every control step it paces the run to
real time (times `speed`) and sends the step to the page (its features, errors and the moving
objects' matrices: wbc.app.scene's messages, the same the recording holds). `replay` plays a
finished run the same way.
"""

from __future__ import annotations

import time

import numpy as np

from ..core.kinematics import Kinematics
from ..core.robot import Robot
from ..lab.scenario import Scenario
from .scene import RunScene, forces_of, task_scene
from .server import ViewServer


FRAME_EVERY = 15   # a live rendered run sends its images every 15 steps (~0.5 s at 33 ms)


class LiveView:
    def __init__(self, server: ViewServer, robot: Robot, scenario: Scenario, solver: str, speed: float = 1.0):
        self.server, self.robot, self.scenario, self.speed = server, robot, scenario, speed
        kin = Kinematics(robot, scenario.target_points.shape[0])
        self.q0 = robot.q_neutral.copy()
        self.kin = kin
        self.scene = RunScene(robot, kin.feet_world(self.q0), scenario.target_points.shape[0])
        self.solver = solver
        server.publish(self.scene.setup_commands())
        self._t0 = None

    def start(self, x_d: np.ndarray) -> None:
        """Announce a (new) run to the page and reset the clock."""
        self.x_d = np.asarray(x_d, dtype=float)
        self.server.publish_data(self.scene.meta_message(self.scenario, self.solver, self.x_d), reset=True)
        self._t0 = time.monotonic()

    def show(self, k: int, q: np.ndarray, x_image: np.ndarray, targets: np.ndarray,
             forces: np.ndarray | None = None, images: np.ndarray | None = None) -> None:
        """Pace to real time, then send step k (the true configuration q, its image, the target,
        the contact forces, rendered images): the page places the scene from the step's
        matrices (viz/wbc.js)."""
        if self._t0 is None:
            self.start(x_image)
        delay = self._t0 + k * self.scenario.dt / self.speed - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        x_still = self.kin.image(self.q0, targets)   # NaN: behind a camera
        self.server.publish_data(self.scene.step_message(k, k * self.scenario.dt, q, x_image, targets, self.x_d,
                                                         x_still, forces, images))

    def observe(self, k, step) -> None:
        """wbc.lab.sim.run observer (step: a StepRecord with its state)."""
        if k == 0:
            self.start(step.state.x_d)
        images = np.stack(step.frames) if step.frames is not None and k % FRAME_EVERY == 0 else None
        self.show(k, step.q, step.x_image, step.targets, step.contact_force, images)

    def replay(self, result) -> None:
        """Show a finished run once, at real time times `speed`."""
        self.start(result.x_d)
        kept = dict(zip(result.frame_steps.tolist(), result.frames))
        for k in range(result.t.size):
            self.show(k, result.q[k], result.x_image[k], result.targets[k], forces_of(result, k), kept.get(k))


class TaskLiveView:
    """The live view of a task scenario's run (wbc.lab.taskrun): `observe` is run_tasks'
    observer, `replay` plays a finished TaskRun; the messages are the recording's
    (wbc.app.scene.task_scene)."""

    def __init__(self, server: ViewServer, robot: Robot, scenario, solver: str, speed: float = 1.0):
        from ..lab.taskrun import scenario_robot, servo_tasks

        self.server, self.scenario, self.solver, self.speed = server, scenario, solver, speed
        self.robot = scenario_robot(robot, scenario)
        servo = servo_tasks(scenario.stack)   # (the curve's: the first one's error)
        self.first = servo[0].name if servo else None
        self.scene = task_scene(self.robot, scenario)
        server.publish(self.scene.setup_commands())
        self._t0 = None

    def observe(self, k: int, t: float, q: np.ndarray, errors: np.ndarray, closest: float) -> None:
        """Step k at t (s): paced to real time (times `speed`), then sent to the page."""
        if k == 0 or self._t0 is None:
            self.server.publish_data(self.scene.task_meta_message(self.scenario, self.solver, self.first), reset=True)
            self._t0 = time.monotonic()
        delay = self._t0 + t / self.speed - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        e = errors[0] * 1e3 if self.first else float("nan")
        self.server.publish_data(self.scene.task_step_message(k, t, q, e, closest * 1e3))

    def replay(self, run) -> None:
        """Show a finished TaskRun once, at real time times `speed`."""
        self._t0 = None
        for k in range(run.t.size):
            self.observe(k, run.t[k], run.q[k], run.errors[k], run.closest[k])

