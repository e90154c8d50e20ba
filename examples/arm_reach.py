"""An arm as it is: example-robot-data's panda, no rig, no feet, no cameras. Its hand is servoed
to a pose (a position and a quaternion) under its joint limits, the fingers held by a posture,
in a control loop of one's own through the one-call API (no measurement: nothing to see).

    python examples/arm_reach.py
"""

import numpy as np
import pinocchio as pin

import wbc
from wbc.core.tasks import FrameTask, JointPositionLimits, Posture, Regularization

robot = wbc.load_robot("example-robot-data:panda")     # a fixed base: 7 arm joints and 2 fingers
print(robot)
state = wbc.State.standing(robot)                      # at the robot's own q0
model, data = robot.model, robot.model.createData()
hand = model.getFrameId("panda_hand")
pin.framesForwardKinematics(model, data, state.q)
start = data.oMf[hand].copy()

# the target: 15 cm forward and 10 cm down, the hand turned 30 degrees about the vertical
turn = pin.utils.rpyToMatrix(0.0, 0.0, np.radians(30.0))
target = pin.SE3(turn @ start.rotation, start.translation + np.array([0.15, 0.0, -0.10]))
quaternion = pin.Quaternion(target.rotation).coeffs()   # x, y, z, w

stack = (FrameTask(name="hand", frame="panda_hand", position=target.translation, quaternion=quaternion, gain=4.0)
         / Posture(name="fingers", joints=("panda_finger_joint1", "panda_finger_joint2"), target=np.array([0.02, 0.02]))
         / Regularization(name="rest", space="joints")) << JointPositionLimits(name="limits", margin=0.02)
controller = wbc.Controller(robot, stack, "hqp", dt=0.01)
print(stack.describe(robot, 0))

for k in range(300):                                   # 3 s at 100 Hz
    step = controller.step(state)                      # u (rad/s, m/s for the fingers) and a report per level
    state.integrate(step.u, 0.01)

pin.framesForwardKinematics(model, data, state.q)
error = pin.log6(data.oMf[hand].actInv(target)).vector
print(f"hand error after 3 s: {np.linalg.norm(error[:3]) * 1e3:.4f} mm, {np.degrees(np.linalg.norm(error[3:])):.4f} deg "
      f"(from {np.linalg.norm(target.translation - start.translation) * 1e3:.0f} mm and 30 deg)")
margin = np.min(np.minimum(robot.positions(state.q) - robot.joint_lower, robot.joint_upper - robot.positions(state.q)))
print(f"closest joint to its limit: {margin:.3f} (rad or m); levels: " + ", ".join(
    f"{lv.name} {'met' if lv.met else 'not met'}" for lv in step.levels))
