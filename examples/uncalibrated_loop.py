"""Your own control loop with a camera model that is badly wrong: the image Jacobian estimated
on line (RLS, after a second of small test motions of the body) and the target's motion fed
forward, by wbc.lab.aids.ImageAids around a Controller — against the wrong model alone.

    python examples/uncalibrated_loop.py [OUT]      # prints both loops' figures, writes OUT/uncalibrated.npz
"""

import sys
from pathlib import Path

import numpy as np

import wbc
from wbc.lab.aids import ImageAids
from wbc.lab.estimation import Estimation, relative_error
from wbc.lab.faults import Faults, law_model
from wbc.lab.feedforward import FeedForward
from wbc.core.kinematics import Kinematics
from wbc.core.tasks import ImagePoints, Regularization, StanceDistances

robot = wbc.load_robot("titan8")                         # the robot as it is
believed = law_model(robot, Faults(focal_scale=2.0,      # the law's model: focal lengths x 2,
                                   camera_rotation_deg=(0.0, 0.0, 15.0),   # cameras turned 15 deg
                                   camera_offset=(0.03, 0.0, 0.0)))        # and moved 3 cm
stack = (StanceDistances(name="stance", gain=5.0)        # K_l (1/s)
         / ImagePoints(name="vision", gain=10.0)         # K_x (1/s)
         / Regularization(name="reg"))
dt = 0.033                                               # s, the control period (the camera's frame period)
camera = Kinematics(robot, n_points=3)                   # the true cameras: what the robot sees
model = Kinematics(believed, n_points=3)                 # the cameras as the law believes them


def loop(aided: bool):
    """300 steps of the sway: (the largest feature error of each step px, the final state, the
    aids, the final target points)."""
    state = wbc.State.standing(robot)
    R, p = state.base_pose
    ahead = p + R @ np.mean([c.position for c in robot.cameras], axis=0) + [1.0, 0.0, 0.0]
    plate = ahead + np.array([[0.0, 0.0, 0.05], [0.0, 0.05, -0.03], [0.0, -0.05, -0.03]])
    x_d = camera.image(state.q, plate)                   # hold the features where they are seen now
    controller = wbc.Controller(believed, stack, "hqp", n_points=3, dt=dt, x_d=x_d)
    aids = None
    if aided:
        J_model = model.snapshot(state.q, plate)["J_xp"]                        # the wrong model's
        aids = ImageAids(controller, x_d, dt, feedforward=FeedForward(enabled=True),
                         estimation=Estimation(method="rls"), J_model=J_model)
    errors = []
    for k in range(300):
        t = k * dt
        points = plate + [0.0, 0.07 * np.sin(np.pi * t / 3.0), 0.0]     # sways 7 cm, 6 s period
        x = camera.image(state.q, points)                               # measured now (no latency)
        measurement = wbc.Measurement(x)                                # pixels only: depths through the model
        solution = aids.step(t, state, measurement) if aided else controller.step(state, measurement)
        errors.append(np.abs(x - x_d).max())
        state.integrate(solution.u, dt)
    return errors, state, aids, points


errors, state, aids, points = loop(aided=True)
errors_fixed, _, _, _ = loop(aided=False)
J_true = camera.snapshot(state.q, points)["J_xp"]
J_model = model.snapshot(state.q, points)["J_xp"]
print(f"J_xp error at the end: the model's {relative_error(J_model, J_true):.1%}, "
      f"the estimate's {relative_error(aids.estimation.J, J_true):.1%} "
      f"({aids.estimation.estimator.updates} updates)")
late = slice(int(2.0 / dt), None)                        # after the exploration's second and its transient
print(f"largest feature error after 2 s: {max(errors[late]):.2f} px estimated and fed forward, "
      f"{max(errors_fixed[late]):.2f} px with the wrong model alone")

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
np.savez(out / "uncalibrated.npz", error_px=np.array(errors), error_fixed_px=np.array(errors_fixed),
         J_estimate=aids.estimation.J, J_true=J_true)
print(f"wrote {out / 'uncalibrated.npz'}")
