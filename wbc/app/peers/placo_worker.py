"""placo's KinematicsSolver: 4 hard foot position tasks + a soft base frame task (see wbc.app.peers)."""

import numpy as np
import placo
from protocol import read_setup, serve


def main():
    setup = read_setup()
    robot = placo.RobotWrapper("", 0, setup["urdf"])
    q = np.asarray(setup["q"])
    robot.state.q = q.copy()
    robot.update_kinematics()
    solver = placo.KinematicsSolver(robot)
    solver.mask_fbase(False)
    for foot in setup["feet"]:
        task = solver.add_position_task(foot, robot.get_T_world_frame(foot)[:3, 3].copy())
        task.configure(foot, "hard", 1.0)
    base = solver.add_frame_task(setup["base"], robot.get_T_world_frame(setup["base"]).copy())
    base.configure("base", "soft", 1.0)

    def step():
        robot.state.q = q.copy()
        robot.update_kinematics()
        solver.solve(True)

    serve(step, "placo")


if __name__ == "__main__":
    main()
