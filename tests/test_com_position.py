"""The com_position task (wbc/kernel/src/tasks/com_position.cpp): its rows against a numpy
oracle and central differences through the closed chain, set_target, the law, TOML."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

from conftest import compiled_task, task_context, under_the_stance, within
from oracles import TaskContext
from test_jacobians import central, rel_err
from wbc.base.errors import InputError
from wbc.core.state import State
from wbc.core.stack_toml import task_from_table
from wbc.core.task import Rows
from wbc.core.tasks import ComPosition


def oracle_rows(task: ComPosition, ctx: TaskContext) -> Rows:
    """J_com,axes u = K (c_d - c)_axes in numpy (the oracle's J_com through the closed chain)."""
    idx = ["xyz".index(a) for a in task.axes]
    snap = ctx.snap
    return Rows.make(ctx.robot.n_joints, snap.J_com[idx], task.gain * (np.asarray(task.position)[idx] - snap.com[idx]))


@pytest.mark.parametrize("name", ["titan8", "solo12", "hexapod"])
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), axes=st.sampled_from(["xy", "xyz", "z", "yx"]),
       target=st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3))
def test_the_rows_equal_the_oracle(name, seed, axes, target):
    ctx = task_context(name, seed)
    task = ComPosition(name="c", gain=3.0, position=target, axes=axes)
    A, b, C, d, _ = compiled_task(task, ctx).level_rows(0, ctx.x)
    want = oracle_rows(task, ctx)
    assert within(A, want.A, 1e-12) and within(b, want.b, 1e-12) and C.shape[0] == 0


@pytest.mark.parametrize("seed", range(8))
def test_the_rows_are_the_closed_chain_derivative_of_the_com(seed):
    ctx = task_context("titan8", seed)
    rob, q = ctx.robot, ctx.q
    data = rob.model.createData()
    com = lambda th: pin.centerOfMass(rob.model, data, State(rob, np.concatenate((q[:7], th)), ctx.footholds).refit().q)
    A = compiled_task(ComPosition(name="c", position=[0, 0, 0], axes="xyz"), ctx).level_rows(0, ctx.x)[0]
    assert rel_err(A, central(com, q[7:].copy())) < 1e-6


def test_set_target_and_the_law_under_the_stance():
    ctx = task_context("solo12", 2, stance_error=1e-3)
    task = ComPosition(name="over", position=list(ctx.snap.com + [0.01, -0.01, 0.0]))
    ctl = compiled_task(task, ctx)
    task.set_target(ctx.snap.com + [0.02, 0.0, 0.0])
    assert ctl.level_rows(0, ctx.x)[1] == pytest.approx([2.0 * 0.02, 0.0], abs=1e-12)
    sol = under_the_stance(task, ctx)
    assert sol.levels[1].met


def test_toml_and_bad_input():
    task = task_from_table("c", {"type": "com_position", "position": [0.01, 0, 0.2], "axes": "xyz"}, "tasks.c")
    assert isinstance(task, ComPosition) and task.axes == "xyz"
    with pytest.raises(InputError, match="position is missing"):
        task_from_table("c", {"type": "com_position"}, "tasks.c")
    with pytest.raises(InputError, match="axes = 'xw', expected some of 'x', 'y', 'z' once each"):
        ComPosition(name="c", position=[0, 0, 0], axes="xw")
