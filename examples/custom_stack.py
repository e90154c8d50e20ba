"""A stack of one's own: the paper's tasks under joint-velocity limits and a field of view,
solved by the closed form (asked by name to ignore the inequalities: it cannot honour them; the
model's own limits still bound its command) and by the hierarchical QP (which honours them), on
the same scenario.

    python examples/custom_stack.py      # prints only
"""

import numpy as np

import wbc
from wbc.core.tasks import FieldOfView, ImagePoints, JointVelocityLimits, Regularization, StanceDistances

robot = wbc.load_robot("titan8")
stance = StanceDistances(name="stance", gain=5.0)                # K_l, 1/s
vision = ImagePoints(name="vision", gain=10.0)                   # K_x, 1/s
limits = JointVelocityLimits(name="vmax", limit=0.2) + FieldOfView(name="fov", margin=10.0)   # rad/s, px
stack = (stance / vision / Regularization(name="reg")) << limits  # limits bound every level
scenario = wbc.load_scenario().with_stack(stack).with_duration(7.0)
print(stack)

for solver in ("analytic", "hqp"):
    result = wbc.run(robot, scenario, solver, ignore_inequalities=solver == "analytic")
    s = wbc.summarize(result)
    print(f"{solver:8s}: max |u| {np.abs(result.u).max():.3f} rad/s (bound 0.2), peak error "
          f"{s['error_peak_px']:.2f} px, limits level violated by at most {result.level_violation[:, 0].max():.3g}")
