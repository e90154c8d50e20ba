"""The base_height task (wbc/kernel/src/tasks/base_height.cpp): its row against a numpy oracle
and central differences through the closed chain, the law it gives under the HQP, its target
moved between steps, TOML and bad input."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import compiled_task, robot, task_context, under_the_stance, within
from oracles import TaskContext
from test_jacobians import central, rel_err
from wbc.base.errors import InputError
from wbc.core.stack_toml import task_from_table
from wbc.core.state import State
from wbc.core.task import Rows
from wbc.core.tasks import BaseHeight

ROBOTS = ["titan8", "solo12", "hexapod"]


def oracle_rows(task: BaseHeight, ctx: TaskContext) -> Rows:
    """The row in numpy: the base's z rate with the feet fixed, (J_rp^+ J_rtheta)_z u = K (h - p_z),
    from the oracle's kinematics (Pinocchio's Python API)."""
    snap = ctx.snap
    return Rows.make(ctx.robot.n_joints, (snap.J_rp_pinv @ snap.J_rtheta)[2:3],
                     np.array([task.gain * (task.height - snap.p[2])]))


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), height=st.floats(0.05, 1.0))
def test_the_row_equals_the_oracle(name, seed, height):
    ctx = task_context(name, seed)
    task = BaseHeight(name="h", gain=3.0, height=height)
    A, b, C, d, unreachable = compiled_task(task, ctx).level_rows(0, ctx.x)
    want = oracle_rows(task, ctx)
    assert within(A, want.A, 1e-12) and within(b, want.b, 1e-12, scale_floor=1e-3)
    assert C.shape == (0, ctx.robot.n_joints) and d.size == 0 and unreachable == 0.0


@pytest.mark.parametrize("name", ["titan8", "solo12", "hexapod"])
@pytest.mark.parametrize("seed", range(8))
def test_the_row_is_the_closed_chain_derivative_of_the_base_height(name, seed):
    """A = d p_z / d theta with the feet on their footholds: p_z after a joint increment and the
    rigid refit of the base (what the simulator does), by central differences."""
    ctx = task_context(name, seed)
    rob, q = ctx.robot, ctx.q

    def height(theta):
        qq = q.copy()
        qq[7:] = theta
        return State(rob, qq, ctx.footholds).refit().q[2:3]

    A = compiled_task(BaseHeight(name="h", height=0.3), ctx).level_rows(0, ctx.x)[0]
    assert rel_err(A, central(height, q[7:].copy())) < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31), dz=st.floats(-0.02, 0.02).filter(lambda v: abs(v) > 1e-4))
def test_under_the_stance_the_hqp_moves_the_base_as_asked(name, seed, dz):
    """stance / base_height / regularization: the stance level as well served as without the
    task (strict priority), and the height row met: p_z-dot = K (height - p_z) to 1e-8 of its
    scale (one row, not in the stance rows' span: the body rises on its legs)."""
    ctx = task_context(name, seed, stance_error=1e-3)
    task = BaseHeight(name="h", gain=2.0, height=float(ctx.snap.p[2] + dz))
    sol = under_the_stance(task, ctx)
    assert sol.levels[1].met, [r.line() for r in sol.levels]
    want = oracle_rows(task, ctx)
    assert abs(float((want.A @ sol.u)[0] - want.b[0])) <= 1e-8 * (abs(want.b[0]) + np.linalg.norm(want.A) * np.linalg.norm(sol.u))


def test_set_target_moves_every_controller_built_from_the_task():
    ctx = task_context("titan8", 4)
    task = BaseHeight(name="h", gain=2.0, height=0.3)
    first, second = compiled_task(task, ctx), compiled_task(task, ctx)
    task.set_target(0.25)
    for ctl in (first, second):
        assert ctl.level_rows(0, ctx.x)[1][0] == pytest.approx(2.0 * (0.25 - ctx.snap.p[2]), rel=1e-12)
    assert task.height == 0.25
    with pytest.raises(InputError, match="task 'h': height = nan"):   # a target from Python: any finite height
        task.set_target(float("nan"))
    assert task.height == 0.25


def test_it_reads_from_toml_and_bad_values_are_clear_errors():
    task = task_from_table("h", {"type": "base_height", "height": 0.25, "gain": 4.0}, "tasks.h")
    assert isinstance(task, BaseHeight) and (task.height, task.gain) == (0.25, 4.0)
    assert task.counts(robot("titan8"), 12) == (1, 0)
    with pytest.raises(InputError, match="height is missing"):
        task_from_table("h", {"type": "base_height"}, "tasks.h")
    with pytest.raises(InputError, match=r"tasks.h.height = -0.1: expected a number in \(0, 10\] m"):
        task_from_table("h", {"type": "base_height", "height": -0.1}, "tasks.h")
    with pytest.raises(InputError, match="tasks.h: unknown key 'hieght'; did you mean 'height'"):
        task_from_table("h", {"type": "base_height", "hieght": 0.3}, "tasks.h")


def test_a_compiled_copy_goes_with_the_last_controller_that_holds_it():
    """set_target reaches every live controller, and a task built into many controllers keeps no
    copy of those gone (it held all of them once: 50 controllers, 50 copies)."""
    import gc

    from wbc.core.controller import Controller
    from wbc.core.solvers import HierarchicalQP
    from wbc.core.task import Stack

    ctx = task_context("titan8", 1)
    task = BaseHeight(name="h", height=0.3)
    kept = compiled_task(task, ctx)
    for _ in range(50):
        Controller(ctx.robot, Stack([task]), HierarchicalQP(), ctx.points.shape[0])
    gc.collect()
    assert len(task.__dict__["_built"]) == 1
    task.set_target(0.2)
    assert kept.level_rows(0, ctx.x)[1][0] == pytest.approx(2.0 * (0.2 - ctx.snap.p[2]), rel=1e-12)
