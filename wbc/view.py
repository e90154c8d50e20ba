"""Live view of a run: the scene and the data streamed into wbc.server as steps are computed.

`LiveView.observe` is a wbc.sim.run observer: after every control step it paces the run to
real time (times `speed`), places the scene and sends the step's features and errors to the
page. `replay` plays a finished run the same way.
"""

from __future__ import annotations

import time

import numpy as np

from .kinematics import Kinematics
from .robot import Robot
from .scenario import Scenario
from .scene import RunScene
from .server import ViewServer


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
        s = self.scenario
        self.x_d = np.asarray(x_d, dtype=float)
        self.server.publish_data({
            "type": "meta", "robot": self.robot.name, "scenario": s.name, "solver": self.solver,
            "dt": s.dt, "duration": s.steps * s.dt, "n_points": int(s.target_points.shape[0]),
            "cameras": [{"name": c.name, "width": c.intrinsics.width, "height": c.intrinsics.height}
                        for c in self.robot.cameras],
            "x_d": self.x_d.tolist()}, reset=True)
        self._t0 = time.monotonic()

    def show(self, k: int, q: np.ndarray, x_image: np.ndarray, targets: np.ndarray) -> None:
        """Pace to real time, then show step k (configuration q, its image, the target)."""
        if self._t0 is None:
            self.start(x_image)
        delay = self._t0 + k * self.scenario.dt / self.speed - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        self.server.publish(self.scene.state_commands(q, targets))
        x_still = self.kin.image(self.q0, targets)   # NaN: behind a camera
        self.server.publish_data({
            "type": "step", "k": k, "t": k * self.scenario.dt, "x": x_image.tolist(),
            "e": float(np.linalg.norm(x_image[:2] - self.x_d[:2])),
            "e_still": float(np.linalg.norm(x_still[:2] - self.x_d[:2]))})

    def observe(self, k, step) -> None:
        """wbc.sim.run observer (step: a StepRecord with its state)."""
        if k == 0:
            self.start(step.state.x_d)
        self.show(k, step.q, step.image, step.points)

    def replay(self, result) -> None:
        """Show a finished run once, at real time times `speed`."""
        self.start(result.x_d)
        for k in range(result.t.size):
            self.show(k, result.q[k], result.x_image[k], result.targets[k])
