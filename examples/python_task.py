"""A task written in Python, run inside the compiled solvers: keep the base 1 cm lower while
the body sways. Its rows come from a numpy function of the step's context (the snapshot:
J_rtheta, J_rp^+, the base pose p ...): the base's z rate with the feet fixed is the third row of
p-dot = J_rp^+ J_rtheta u, and the task asks J u = K (z_d - z).

    python examples/python_task.py
"""

import numpy as np

import wbc
from wbc.core.task import Rows, Stack
from wbc.core.tasks import PythonTask

robot = wbc.load_robot("titan8")
scenario = wbc.load_scenario().with_duration(3.5)
z0 = robot.q_neutral[2]


def base_height(ctx, z_d=z0 - 0.01, gain=2.0):
    J = (ctx.snap.J_rp_pinv @ ctx.snap.J_rtheta)[2:3]
    return Rows.make(J.shape[1], J, np.array([gain * (z_d - ctx.snap.p[2])]))


lower = PythonTask(name="base_height", rows_fn=base_height, n_rows=lambda robot, m: (1, 0), unit="m/s")
stance, vision, reg = scenario.stack.levels
stack = Stack([stance, lower, vision, reg])       # stance first, then the height, then vision
result = wbc.run(robot, scenario.with_stack(stack), "hqp")
s = wbc.summarize(result)
print(stack)
print(f"base height {result.q[0, 2]:.4f} -> {result.q[-1, 2]:.4f} m (asked {z0 - 0.01:.4f}); "
      f"median step {s['step_us_median']:.1f} us with the Python task")
