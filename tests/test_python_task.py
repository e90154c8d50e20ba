"""Tasks written in Python (wbc.core.tasks.PythonTask) run inside the compiled solvers: their rows
come from a numpy callback at every step, with the step's context."""

from dataclasses import replace

import numpy as np
import pytest

from conftest import random_state, robot, within
from oracles import Kinematics, TaskContext
from wbc.core.controller import Controller, solve_at
from wbc.lab.log import summarize
from wbc.lab.scenario import load_scenario
from wbc.lab.sim import run
from wbc.core.solvers import ClosedForm, HierarchicalQP
from wbc.core.task import Rows, Stack
from wbc.core.tasks import ImagePoints, PythonTask, Regularization, StanceDistances


def python_image_points(points, gain=10.0):
    """ImagePoints for some points of the first camera, rewritten in numpy from the context."""
    idx = np.array([[2 * p, 2 * p + 1] for p in points]).reshape(-1)

    def rows(ctx):
        J = ctx.snap.J_xr[idx] @ ctx.snap.J_rtheta
        return Rows.make(J.shape[1], J, gain * (ctx.x_d[idx] - ctx.x[idx]))
    return PythonTask(name="vision_py", rows_fn=rows, n_rows=lambda robot, m: (idx.size, 0), unit="px/s")


def context(name, seed):
    rob = robot(name)
    q, pts = random_state(rob, seed)
    snap = Kinematics(rob).snapshot(q, pts)
    rng = np.random.default_rng(seed)
    x = snap.x + rng.normal(scale=5.0, size=snap.x.size)
    return TaskContext(rob, snap, x, snap.x, snap.l + rng.normal(scale=1e-3, size=snap.l.size),
                       snap.feet_world.copy(), 0.033)


@pytest.mark.parametrize("solver", [HierarchicalQP(), ClosedForm(ignore_inequalities=True)])
@pytest.mark.parametrize("name", ["titan8", "solo12", "hexapod"])
@pytest.mark.parametrize("seed", range(5))
def test_a_python_task_gives_what_the_compiled_task_gives(name, seed, solver):
    ctx = context(name, seed)
    stance, reg = StanceDistances(name="stance"), Regularization(name="reg")
    vision = ImagePoints(name="vision", cameras=[ctx.robot.cameras[0].name], points=[0, 2])
    compiled = solve_at(solver, stance / vision / reg, ctx)
    python = solve_at(solver, stance / python_image_points([0, 2]) / reg, ctx)
    assert within(python.u, compiled.u, 1e-12)
    assert [r.met for r in python.levels] == [r.met for r in compiled.levels]
    assert python.levels[1].residual == pytest.approx(compiled.levels[1].residual, rel=1e-9, abs=1e-9)


def test_a_run_with_a_python_task_reports_its_step_time():
    sc = load_scenario()
    levels = sc.stack.levels
    stack = Stack([levels[0], python_image_points([0, 1, 2]), *levels[2:]])
    res = run(robot("titan8"), replace(sc, stack=stack, duration=1.0), "hqp")
    summary = summarize(res)
    assert res.stop_reason == "completed" and np.all(np.isfinite(res.u))
    assert res.step_seconds.size == res.t.size and summary["step_us_median"] > 0
    assert "vision_py" in " ".join(res.level_names) and summary["levels"][1]["level"].startswith("vision_py")


def test_a_context_kept_past_its_call_raises_and_bad_rows_are_clear_errors():
    ctx = context("titan8", 1)
    kept = []

    def keep(view):
        kept.append(view)
        return Rows.make(ctx.robot.n_joints, np.zeros((1, ctx.robot.n_joints)), np.zeros(1))
    solve_at(HierarchicalQP(), StanceDistances(name="s") / PythonTask(name="k", rows_fn=keep), ctx)
    with pytest.raises(RuntimeError, match="valid only during the call"):
        kept[0].snap.J_rtheta
    bad = PythonTask(name="bad", rows_fn=lambda c: Rows.make(3, np.zeros((1, 3)), np.zeros(1)))
    with pytest.raises(ValueError, match="task 'bad': rows of shapes A 1x3, b 1.* expected 12 columns"):
        solve_at(HierarchicalQP(), Stack([bad]), ctx)

    def fails(view):
        raise KeyError("from the user's code")
    with pytest.raises(KeyError, match="from the user's code"):
        solve_at(HierarchicalQP(), Stack([PythonTask(name="f", rows_fn=fails)]), ctx)


def test_a_python_constraint_is_honoured_by_the_hqp():
    """|u_0| <= 0.01 written in Python as two inequality rows."""
    ctx = context("titan8", 3)
    nj = ctx.robot.n_joints
    C = np.zeros((2, nj))
    C[0, 0], C[1, 0] = 1.0, -1.0
    box = PythonTask(name="u0", constraint=True, rows_fn=lambda c: Rows.make(nj, C=C, d=np.full(2, 0.01)))
    free = solve_at(HierarchicalQP(), StanceDistances(name="s") / ImagePoints(name="v") / Regularization(name="r"), ctx)
    assert abs(free.u[0]) > 0.02
    stack = (StanceDistances(name="s") / ImagePoints(name="v") / Regularization(name="r")) << box
    sol = solve_at(HierarchicalQP(), stack, ctx)
    assert abs(sol.u[0]) <= 0.01 + 1e-9 and sol.levels[0].active == 1
    assert Controller(ctx.robot, Stack([box]), ClosedForm(ignore_inequalities=True), 3).form == "recursive null space"
