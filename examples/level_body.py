"""Frame targets under vision: the paper's sway servoing one point in one camera (2 of the
body's 6 motions), the body kept level (roll and pitch of the base, a frame task masked to two
axes, its target a quaternion) and at its height (base_height) by a lower level, under the HQP.

    python examples/level_body.py      # prints only
"""

import numpy as np
import pinocchio as pin

import wbc
from wbc.core.tasks import BaseHeight, FrameTask, ImagePoints, Regularization, StanceDistances

robot = wbc.load_robot("titan8")
height = float(robot.q_neutral[2])                                      # m, the base's height standing
level = FrameTask(name="level", frame="base_link", quaternion=[0.0, 0.0, 0.0, 1.0], orientation_axes="xy",
                  gain=5.0)                                             # roll and pitch to 0, yaw free
stack = (StanceDistances(name="stance") / ImagePoints(name="vision", cameras=["left"], points=[0])
         / (level + BaseHeight(name="height", height=height)) / Regularization(name="reg"))
scenario = wbc.load_scenario().with_duration(7.0)


def tilt(result) -> float:
    """The base's largest roll-and-pitch over the run (deg)."""
    return max(np.degrees(np.linalg.norm(pin.rpy.matrixToRpy(pin.Quaternion(q[6], *q[3:6]).toRotationMatrix())[:2]))
               for q in result.q)


result = wbc.run(robot, scenario.with_stack(stack), "hqp")
free = wbc.run(robot, scenario.with_stack(stack.without("level").without("height")), "hqp")
s = wbc.summarize(result)
met = ", ".join(f"{lv['level']} {lv['met_steps']}/{s['steps']}" for lv in s["levels"] if not lv["objective"])
print(stack)
print(f"point 1 in the left camera: peak error {s['error_peak_px']:.2f} px; the body's largest tilt "
      f"{tilt(result):.4f} deg ({tilt(free):.3f} deg without the level), its height within "
      f"{1e3 * np.abs(result.q[:, 2] - height).max():.3f} mm ({1e3 * np.abs(free.q[:, 2] - height).max():.2f} mm)")
print(f"levels met on: {met}")
