"""The posture task (wbc/kernel/src/tasks/posture.cpp): its rows against a numpy oracle and
central differences of the joint angles, set_target, the law under the HQP, TOML and names."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import compiled_task, robot, task_context, under_the_stance, within
from oracles import TaskContext
from test_jacobians import central, rel_err
from wbc.core.controller import Controller
from wbc.base.errors import InputError
from wbc.core.solvers import HierarchicalQP
from wbc.core.stack_toml import task_from_table
from wbc.core.task import Rows, Stack
from wbc.core.tasks import Posture


def columns(task: Posture, robot) -> list[int]:
    """The joints' columns in u, from the model's joint names."""
    names = [robot.model.names[2 + j] for j in range(robot.n_joints)]
    return list(range(robot.n_joints)) if task.joints is None else [names.index(j) for j in task.joints]


def oracle_rows(task: Posture, ctx: TaskContext) -> Rows:
    """u_j = K (theta_d,j - theta_j), in numpy: rows of the identity at the joints' columns."""
    cols = columns(task, ctx.robot)
    target = ctx.robot.q_neutral[7:][cols] if task.target is None else np.asarray(task.target)
    return Rows.make(ctx.robot.n_joints, np.eye(ctx.robot.n_joints)[cols], task.gain * (target - ctx.q[7:][cols]))


@pytest.mark.parametrize("name", ["titan8", "solo12", "hexapod"])
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), pick=st.lists(st.integers(0, 11), min_size=1, max_size=4, unique=True),
       neutral=st.booleans())
def test_the_rows_equal_the_oracle(name, seed, pick, neutral):
    ctx = task_context(name, seed)
    names = [ctx.robot.model.names[2 + j] for j in pick]
    task = Posture(name="p", gain=3.0, joints=names, target=None if neutral else [0.1 * j for j in pick])
    A, b, C, d, _ = compiled_task(task, ctx).level_rows(0, ctx.x)
    want = oracle_rows(task, ctx)
    assert within(A, want.A, 0.0) and within(b, want.b, 1e-14) and C.shape[0] == 0
    # A is d theta_chosen / d theta (the angles do not depend on the base)
    assert rel_err(A, central(lambda th: th[columns(task, ctx.robot)], ctx.q[7:].copy())) < 1e-9


def test_set_target_and_the_law_under_the_stance():
    ctx = task_context("titan8", 3, stance_error=1e-3)
    knee = "LF_knee"
    task = Posture(name="knee", joints=[knee], target=[-1.0])
    ctl = compiled_task(task, ctx)
    task.set_target([-1.2])
    assert ctl.level_rows(0, ctx.x)[1][0] == pytest.approx(2.0 * (-1.2 - ctx.q[7:][columns(task, ctx.robot)[0]]))
    sol = under_the_stance(task, ctx)
    assert sol.levels[1].met   # one joint of a leg: the other legs and the base take up the stance


def test_toml_and_bad_names_are_clear_errors():
    task = task_from_table("p", {"type": "posture", "joints": ["LF_knee"], "target": [-1.2]}, "tasks.p")
    assert isinstance(task, Posture) and task.target == (-1.2,)
    with pytest.raises(InputError, match="has no joint 'LF_kne'; did you mean 'LF_knee'"):
        Posture(name="p", joints=["LF_kne"]).counts(robot("titan8"), 12)
    with pytest.raises(InputError, match="2 target angles, expected 1"):
        Controller(robot("titan8"), Stack([Posture(name="p", joints=["LF_knee"], target=[0.0, 1.0])]),
                   HierarchicalQP(), 3)
    with pytest.raises(InputError, match=r"target = \[9\.0\]: expected numbers in \[-6\.28319, 6\.28319\] rad"):
        task_from_table("p", {"type": "posture", "target": [9.0]}, "tasks.p")
