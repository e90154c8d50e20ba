"""The control loop written out: a State that integrates itself and a Controller stepped with
each Measurement — the pixels the cameras measured, from which the controller triangulates the
target's depths — as one would run it on a robot (wbc.run does the same, with sensing faults).

    python examples/control_loop.py [OUT]      # prints the loop's figures, writes OUT/loop.npz
"""

import sys
from pathlib import Path

import numpy as np

import wbc
from wbc.core.kinematics import Kinematics
from wbc.core.tasks import ImagePoints, JointVelocityLimits, Regularization, StanceDistances

robot = wbc.load_robot("titan8")
stack = (StanceDistances(name="stance", gain=5.0)        # K_l (1/s): hold the pairwise foot distances
         / ImagePoints(name="vision", gain=10.0)         # K_x (1/s): hold the features where they are
         / Regularization(name="reg")                    # the smallest joint rates left
         ).with_constraints(JointVelocityLimits(name="vmax", limit=0.5))   # |u_j| <= 0.5 rad/s
dt = 0.033                                               # s, the control period
controller = wbc.Controller(robot, stack, "hqp", dt=dt)
state = wbc.State.standing(robot)                        # neutral stance, feet on their footholds

# three target points on a plate 1 m ahead of the cameras (ground frame, m)
R, p = state.base_pose
ahead = p + R @ np.mean([c.position for c in robot.cameras], axis=0) + [1.0, 0.0, 0.0]
plate = ahead + np.array([[0.0, 0.0, 0.05], [0.0, 0.05, -0.03], [0.0, -0.05, -0.03]])

camera = Kinematics(robot, n_points=3)                   # stands in for the cameras: the points' image, px
q0 = state.q.copy()
errors, errors_still, rates = [], [], []
for k in range(200):
    points = plate + [0.0, 0.07 * np.sin(np.pi * k * dt / 3.0), 0.0]    # sways 7 cm, 6 s period
    x = camera.image(state.q, points)                    # the measured features, px
    step = controller.step(state, wbc.Measurement(x))    # depths triangulated from the two cameras
    errors.append(np.abs(x - controller.x_d).max())
    errors_still.append(np.abs(camera.image(q0, points) - controller.x_d).max())   # a robot standing still
    rates.append(np.abs(step.u).max())
    state.integrate(step.u, dt)                          # theta += u dt; the base refits onto the feet

print(controller)
print(step)
print(state)
print(f"largest feature error {max(errors):.2f} px ({max(errors_still):.2f} px standing still), largest |u| {max(rates):.3f} rad/s (bound 0.5), "
      f"foot slip {np.abs(state.slip).max() * 1e3:.4f} mm")

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
np.savez(out / "loop.npz", error_px=np.array(errors), u_max=np.array(rates), q=state.q)
print(f"wrote {out / 'loop.npz'}")
