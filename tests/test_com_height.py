"""The com_height task (wbc/kernel/src/tasks/com_height.cpp): its row against a numpy oracle
and central differences through the closed chain, the law it gives under the HQP, TOML."""

import copy

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given, settings, strategies as st

from conftest import compiled_task, robot, task_context, under_the_stance, within
from oracles import TaskContext
from test_jacobians import central, rel_err
from wbc.core.controller import Controller
from wbc.base.errors import InputError
from wbc.core.state import State
from wbc.core.solvers import HierarchicalQP
from wbc.core.stack_toml import task_from_table
from wbc.core.task import Rows, Stack
from wbc.core.tasks import ComHeight

ROBOTS = ["titan8", "solo12", "hexapod"]


def oracle_rows(task: ComHeight, ctx: TaskContext) -> Rows:
    """The row in numpy: J_com,z u = K (height - c_z), J_com the oracle's (Pinocchio's Python
    API, through the closed chain)."""
    snap = ctx.snap
    return Rows.make(ctx.robot.n_joints, snap.J_com[2:3], np.array([task.gain * (task.height - snap.com[2])]))


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), height=st.floats(0.05, 1.0))
def test_the_row_equals_the_oracle(name, seed, height):
    ctx = task_context(name, seed)
    task = ComHeight(name="h", gain=3.0, height=height)
    A, b, C, d, unreachable = compiled_task(task, ctx).level_rows(0, ctx.x)
    want = oracle_rows(task, ctx)
    assert within(A, want.A, 1e-12) and within(b, want.b, 1e-12, scale_floor=1e-3)
    assert C.shape == (0, ctx.robot.n_joints) and d.size == 0 and unreachable == 0.0


@pytest.mark.parametrize("name", ["titan8", "solo12"])
@pytest.mark.parametrize("seed", range(10))
def test_the_row_is_the_closed_chain_derivative_of_the_com_height(name, seed):
    """A = d c_z / d theta with the feet on their footholds: c_z after a joint increment and the
    rigid refit of the base (what the simulator does), by central differences."""
    ctx = task_context(name, seed)
    rob, q = ctx.robot, ctx.q
    data = rob.model.createData()

    def height(theta):
        qq = q.copy()
        qq[7:] = theta
        return pin.centerOfMass(rob.model, data, State(rob, qq, ctx.footholds).refit().q)[2:3]

    A = compiled_task(ComHeight(name="h", height=0.3), ctx).level_rows(0, ctx.x)[0]
    assert rel_err(A, central(height, q[7:].copy())) < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31), dz=st.floats(-0.02, 0.02))
@example(seed=0, dz=0.0)   # found by exploration: every level at rounding level (see the docstring)
def test_under_the_stance_the_hqp_moves_the_com_as_asked(name, seed, dz):
    """stance / com_height / regularization: the stance level as well served as without the com
    task (strict priority), and the com level met (one row, J_com,z not all in the stance
    rows): c_z-dot = K (height - c_z) to 1e-8 of its scale. The stance is given an error to
    servo (1 mm): with l_d = l and the CoM at its target, every residual is rounding and no
    level has a scale to be met against (a level is met only relative to its own scale)."""
    ctx = task_context(name, seed, stance_error=1e-3)
    task = ComHeight(name="h", gain=2.0, height=float(ctx.snap.com[2] + dz))
    sol = under_the_stance(task, ctx)
    assert sol.levels[1].met, [r.line() for r in sol.levels]
    want = oracle_rows(task, ctx)
    assert abs(float((want.A @ sol.u)[0] - want.b[0])) <= 1e-8 * (abs(want.b[0]) + np.linalg.norm(want.A) * np.linalg.norm(sol.u))


def test_it_reads_from_toml_and_a_missing_height_is_a_clear_error():
    task = task_from_table("h", {"type": "com_height", "height": 0.25, "gain": 4.0}, "tasks.h")
    assert isinstance(task, ComHeight) and (task.height, task.gain) == (0.25, 4.0)
    with pytest.raises(InputError, match="height is missing"):
        task_from_table("h", {"type": "com_height"}, "tasks.h")
    with pytest.raises(InputError, match=r"height = -0.1: expected a number in \(0, 10\] m"):
        task_from_table("h", {"type": "com_height", "height": -0.1}, "tasks.h")
    # a model without inertias has no centre of mass to servo
    massless = copy.copy(robot("titan8"))
    massless.__dict__.pop("_kernel_robot", None)
    massless.model = pin.Model(massless.model)
    for i in range(massless.model.njoints):
        massless.model.inertias[i] = pin.Inertia.Zero()
    with pytest.raises(InputError, match="task 'h': the robot's model has no mass, expected inertias"):
        Controller(massless, Stack([ComHeight(name="h", height=0.3)]), HierarchicalQP(), 3)
