"""placo's KinematicsSolver on the arm reach (see wbc.app.peers): a soft position task whose
target is moved each step to K dt of the remaining error (wbc's exponential rate K: placo's tasks
have no gain), joint and velocity limits, placo's self-collision constraint (hard) on the same
pairs with margin d_s and trigger d_i; placo integrates (solve(True))."""

import json
import os
import sys
import tempfile

import numpy as np
import placo
from protocol import read_setup, serve


def main():
    setup = read_setup()
    # placo prints its own warnings on stdout, which carries the protocol: stderr while it loads
    out = os.dup(1)
    os.dup2(2, 1)
    robot = placo.RobotWrapper("", 0, setup["urdf"])
    names = [o.name for o in robot.collision_model.geometryObjects]
    pairs = [[names.index(a), names.index(b)] for a, b in setup["pairs"]]
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump(pairs, fh)
    robot.load_collision_pairs(fh.name)
    # placo's model has a floating base: held fixed at the origin (mask_fbase)
    q0 = np.concatenate(([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], setup["q"]))
    dt, gain = setup["dt"], setup["gain"]
    target = np.asarray(setup["target"])
    solver = placo.KinematicsSolver(robot)
    solver.dt = dt
    solver.mask_fbase(True)
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(True)
    reach = solver.add_position_task(setup["frame"], target.copy())
    reach.configure("reach", "soft", 1.0)
    avoid = solver.add_avoid_self_collisions_constraint()
    avoid.configure("self", "hard", 1.0)
    avoid.self_collisions_margin = setup["safety"]
    avoid.self_collisions_trigger = setup["influence"]

    def step():
        robot.update_kinematics()
        p = robot.get_T_world_frame(setup["frame"])[:3, 3]
        reach.target_world = p + gain * dt * (target - p)
        solver.solve(True)

    def reset():
        robot.state.q = q0.copy()

    robot.state.q = q0.copy()
    robot.update_kinematics()
    sys.stdout.flush()
    os.dup2(out, 1)
    serve(step, "placo", (reset, step, lambda: robot.state.q[7:].tolist()))


if __name__ == "__main__":
    main()
