"""A humanoid from its Pinocchio model, no rig file: example-robot-data's TALOS standing on the
four corners of each sole (flat feet: 8 contact points), its right hand sent 35 cm ahead. The
soles' contact rows come first, then its centre of mass held over where it stands, then the
reach, then its rest posture; joint limits and rates strictly above all.

    python examples/humanoid.py
"""

import contextlib
import io

import numpy as np
import pinocchio as pin
from example_robot_data.robots_loader import ROBOTS

import wbc
from wbc.core.tasks import (ComPosition, FixedFeet, FrameTask, JointPositionLimits, JointVelocityLimits,
                            Posture)

with contextlib.redirect_stdout(io.StringIO()):     # the loader talks
    talos = ROBOTS["talos"]().robot
half_sitting = next(np.array(e.data()) for e in talos.model.referenceConfigurations if e.key() == "half_sitting")
corners = [[0.10, 0.065, 0.0], [0.10, -0.065, 0.0], [-0.11, 0.065, 0.0], [-0.11, -0.065, 0.0]]   # m, sole frame
robot = wbc.robot_from_model(talos.model, "talos", talos.visual_model, q=half_sitting,
                             feet=["left_sole_link", "right_sole_link"], sole=corners)
print(robot)
state = wbc.State.standing(robot)
data = robot.model.createData()
com0 = pin.centerOfMass(robot.model, data, state.q).copy()
stack = (FixedFeet(name="feet") / ComPosition(name="com", position=com0, axes="xy", gain=5.0)
         / FrameTask(name="reach", frame="gripper_right_base_link", position=np.array([0.46, -0.23, 0.90]), gain=2.0)
         / Posture(name="rest", gain=1.0)) << (JointPositionLimits(name="limits", margin=0.01)
                                               + JointVelocityLimits(name="speed"))
controller = wbc.Controller(robot, stack, "hqp", dt=0.01)
drift = 0.0
for k in range(300):                                   # 3 s at 100 Hz
    step = controller.step(state)
    state.integrate(step.u, 0.01)
    drift = max(drift, np.abs(pin.centerOfMass(robot.model, data, state.q)[:2] - com0[:2]).max())

pin.framesForwardKinematics(robot.model, data, state.q)
hand = data.oMf[robot.model.getFrameId("gripper_right_base_link")].translation
print(f"hand {np.linalg.norm(hand - [0.46, -0.23, 0.90]) * 1e3:.2f} mm from its target; "
      f"centre of mass within {drift * 1e3:.3f} mm of where it stood")
print(", ".join(f"{lv.name} {'met' if lv.met else 'not met'}" for lv in step.levels[1:3]))
