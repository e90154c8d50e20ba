"""placo's KinematicsSolver: 4 hard foot position tasks + a soft base frame task (see wbc.peers)."""

import json
import sys
import time

import numpy as np
import placo


def main():
    setup = json.loads(sys.stdin.readline())
    robot = placo.RobotWrapper("", 0, setup["urdf"])
    q = np.asarray(setup["q"])
    robot.state.q = q.copy()
    robot.update_kinematics()
    solver = placo.KinematicsSolver(robot)
    solver.mask_fbase(False)
    solver.enable_joint_limits(False)
    solver.enable_velocity_limits(False)
    for foot in setup["feet"]:
        task = solver.add_position_task(foot, robot.get_T_world_frame(foot)[:3, 3].copy())
        task.configure(foot, "hard", 1.0)
    base = solver.add_frame_task(setup["base"], robot.get_T_world_frame(setup["base"]).copy())
    base.configure("base", "soft", 1.0)
    print(json.dumps({"ready": placo.__name__}), flush=True)
    for line in sys.stdin:
        msg = json.loads(line)
        if msg.get("quit"):
            return
        times = []
        for _ in range(msg["calls"]):
            robot.state.q = q.copy()
            tic = time.perf_counter_ns()
            robot.update_kinematics()
            solver.solve(True)
            times.append((time.perf_counter_ns() - tic) / 1e3)
        print(json.dumps(times), flush=True)


if __name__ == "__main__":
    main()
