"""The HQP when constraints bind (issue 11): every level's optimum against an independent
cascade (tests/hqp_oracle.py: numpy SVDs and DAQP), on 300 random states per robot with
velocity bounds at 0.5 x and 0.2 x of eq. 14's largest rate and field-of-view rows that bind;
certificates; determinism; the oracle itself against brute-force enumeration."""

import functools
import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import PAPER, binding, usable, within
from hqp_oracle import cascade, level_optima, level_qp
from oracles import level_rows, model_box
from test_kernel import kernel_step, state
from wbc.core.controller import solve_at
from wbc.core.solvers import HierarchicalQP
from wbc.core.tasks import JointPositionLimits, JointVelocityLimits

ROBOTS = ["titan8", "solo12", "hexapod"]
STATES = 300


def level_figures(stack, ctx, u):
    """Each level's (residual, violation, scale) at u: the scale ||b|| + ||A|| ||u|| + ||d|| + ||C|| ||u||."""
    out = []
    for level in stack.levels:
        r = level_rows(level, ctx)
        res = float(np.hypot(np.linalg.norm(r.A @ u - r.b), r.unreachable))
        viol = float(np.linalg.norm(np.maximum(r.C @ u - r.d, 0.0))) if r.d.size else 0.0
        scale = (np.linalg.norm(r.b) + np.linalg.norm(r.A) * np.linalg.norm(u) + np.linalg.norm(r.d)
                 + np.linalg.norm(r.C) * np.linalg.norm(u))
        out.append((res, viol, float(scale)))
    return out


def assert_matches_the_oracle(stack, ctx, u, rtol=1e-6):
    """Every level at u at the oracle's optimum given the levels above as u has them (to 1e-9 of
    the level's scale), and u the oracle cascade's (to 1e-8 of |u|)."""
    rows = [level_rows(lvl, ctx) for lvl in stack.levels]
    box = model_box(ctx.robot, ctx.q, ctx.dt)
    scales = [s for _, _, s in level_figures(stack, ctx, u)]
    for i, ((at_u, best), scale) in enumerate(zip(level_optima(rows, u, rtol, box), scales)):
        assert best <= at_u + 1e-12 * scale, (i, at_u, best)            # the oracle's problem contains u
        assert at_u - best <= 1e-9 * max(scale, 1e-300), (i, at_u, best, scale)
    want = cascade(rows, ctx.robot.n_joints, rtol, box)
    assert within(u, want, 1e-8), np.abs(u - want).max()
    return want


@pytest.mark.slow
@pytest.mark.parametrize("fraction", [0.5, 0.2])
@pytest.mark.parametrize("name", ROBOTS)
def test_binding_levels_match_an_independent_cascade(name, fraction):
    """300 random states: both paths (the Python cascade over the compiled level solver, and the
    kernel's cascade) give every level's optimum to 1e-9 of its scale and u to 1e-8 of |u|."""
    checked = active = 0
    for seed in range(10 * STATES):
        if checked == STATES:
            break
        ctx = state(name, seed)
        if not usable(ctx):
            continue
        stack = binding(ctx, fraction)
        ref = solve_at(HierarchicalQP(), stack, ctx)
        want = assert_matches_the_oracle(stack, ctx, ref.u)
        ctl = kernel_step(ctx, stack, HierarchicalQP())
        assert within(ctl.u, want, 1e-8), (seed, np.abs(ctl.u - want).max())
        assert all(r.status == "solved" or r.status == "minimised" for r in ref.levels), ref.levels
        active += ref.levels[0].active > 0
        checked += 1
    assert checked == STATES and active > 0.9 * STATES    # the bounds did bind


def test_a_binding_state_gives_bitwise_the_same_u_a_thousand_times():
    ctx = state("solo12", 4)
    stack = binding(ctx, 0.2)
    ctl = kernel_step(ctx, stack, HierarchicalQP())
    first = ctl.u.copy()
    assert ctl.solution().levels[0].active > 0
    for _ in range(1000):
        ctl.solve(ctx.x)
        assert np.array_equal(ctl.u, first)
    ref = HierarchicalQP()
    one = solve_at(ref, stack, ctx).u
    assert all(np.array_equal(solve_at(ref, stack, ctx).u, one) for _ in range(100))


def test_each_binding_level_carries_its_certificate():
    """Stationarity to 1e-9 of the gradient's scale, no violation, multipliers >= 0,
    complementarity at rounding level: in the level's own units."""
    ctx = state("titan8", 11, feature_error=20.0)
    stack = binding(ctx, 0.2)
    kernel = kernel_step(ctx, stack, HierarchicalQP()).solution().levels
    reference = solve_at(HierarchicalQP(), stack, ctx).levels
    for levels in (kernel, reference):
        ran = [lv for lv in levels if lv.certificate]
        assert ran, "no level ran its QP"
        for lv in ran:
            stationarity, violation, dual_min, complementarity, scale = lv.certificate
            assert stationarity <= 1e-9 * scale and violation <= 1e-12 and dual_min >= 0.0
            assert complementarity <= 1e-9 * scale
    assert [bool(lv.certificate) for lv in kernel] == [bool(lv.certificate) for lv in reference]


def _enumerate(H, g, C, upper, cost=None):
    """Brute force: the feasible KKT point with multipliers >= 0, over every active set; its
    value 1/2 z^T H z + g^T z, or cost(z) if given (the objective in a form without cancellation)."""
    n, m = H.shape[0], C.shape[0]
    best = None
    for k in range(min(n, m) + 1):
        for act in itertools.combinations(range(m), k):
            A = C[list(act)]
            K = np.block([[H, A.T], [A, np.zeros((k, k))]])
            rhs = np.concatenate((-g, upper[list(act)]))
            sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
            z, lam = sol[:n], sol[n:]
            if np.allclose(K @ sol, rhs, atol=1e-10) and np.all(C @ z <= upper + 1e-10) and np.all(lam >= -1e-10):
                value = cost(z) if cost is not None else 0.5 * z @ H @ z + g @ z
                if best is None or value < best:
                    best = value
    return best


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_the_oracles_qp_solver_is_exact_on_semidefinite_problems(seed):
    """DAQP with proximal iterations, as the oracle calls it, against enumeration (rank-2
    Hessians in 4 variables, 6 rows): the optimal value to 1e-10 of its scale."""
    rng = np.random.default_rng(seed)
    M, c = rng.normal(size=(2, 4)), rng.normal(size=2) * 3
    C, upper = rng.normal(size=(6, 4)), rng.uniform(0.1, 1.0, 6)
    y = level_qp(M, c, C, upper, np.zeros((0, 4)), np.zeros(0))
    assert np.all(C @ y <= upper + 1e-9)
    value = 0.5 * np.sum((M @ y - c) ** 2)
    # 1/2 ||M z - c||^2 itself: its expansion 1/2 z^T H z + g^T z + 1/2 c^T c loses ~1e-9 to
    # cancellation where the optimum is 0 (a feasible least-squares point, found exactly)
    best = _enumerate(M.T @ M, -M.T @ c, C, upper, cost=lambda z: 0.5 * np.sum((M @ z - c) ** 2))
    assert abs(value - best) <= 1e-10 * max(1.0, 0.5 * c @ c)


def test_an_infeasible_hard_level_is_met_in_least_squares_and_names_its_conflict():
    """Joint 1 sits 0.05 rad past its (margin-shrunk) upper limit, which asks for -1.5 rad/s over
    one period; the velocity bound allows -0.5: the constraint level cannot hold. It is met in
    least squares (u_1 halfway between the two bounds), reported not met, with both rows named."""
    ctx = state("titan8", 3)
    rob = ctx.robot
    margin = float(rob.joint_upper[1] - ctx.snap.q[7 + 1]) + 0.05
    limits = JointPositionLimits(name="qlim", margin=margin) + JointVelocityLimits(name="vmax", limit=0.5)
    sol = solve_at(HierarchicalQP(), PAPER << limits, ctx)
    top = sol.levels[0]
    assert not top.met and top.violation > 0
    # u_1 <= -0.05 / dt and -u_1 <= 0.5, both violated: the least squares of the two is their midpoint
    assert sol.u[1] == pytest.approx((-0.05 / ctx.dt - 0.5) / 2, rel=1e-9)
    names = " | ".join(top.conflicts)
    assert f"qlim: {rob.model.names[3]} upper bound" in names and f"vmax: {rob.model.names[3]} lower bound" in names
    assert "violated: " in top.line()
    # the kernel's cascade: the same u, and the same rows named in the same order
    kernel = kernel_step(ctx, PAPER << limits, HierarchicalQP()).solution()
    assert within(kernel.u, sol.u, 1e-8)
    assert kernel.levels[0].conflicts == top.conflicts
    assert not kernel.levels[0].met and all(not lvl.conflicts for lvl in kernel.levels[1:])


@pytest.mark.parametrize("seed", range(40))
def test_levels_whose_own_rows_conflict_match_the_cascade(seed):
    """Random levels of mixed rows on a 9-joint arm (PythonTask rows): a first level of
    inequalities alone, some violated at u = 0 and conflicting with each other, then equalities
    with inequalities of their own that the optimum trades against them, then a regularization.
    The kernel's slacks only where an optimum needs them (level_qp) give the independent
    cascade's u (every row with a slack, DAQP) to 1e-8 of |u|."""
    import wbc
    from wbc.core.task import Rows, Stack
    from wbc.core.tasks import PythonTask, Regularization

    rng = np.random.default_rng(seed)
    robot = _arm()
    nj = robot.n_joints
    C0 = rng.standard_normal((12, nj))
    d0 = rng.standard_normal(12) * 0.5        # about half violated at u = 0
    A1, b1 = rng.standard_normal((4, nj)), rng.standard_normal(4)
    C1, d1 = rng.standard_normal((6, nj)), rng.standard_normal(6) * 0.3
    level0 = PythonTask(name="walls", rows_fn=lambda ctx: Rows.make(nj, C=C0, d=d0), constraint=True)
    level1 = PythonTask(name="mixed", rows_fn=lambda ctx: Rows.make(nj, A1, b1, C1, d1))
    stack = Stack([level0]) / level1 / Regularization(name="rest", space="joints")
    c = wbc.Controller(robot, stack, "hqp", dt=0.01)
    state = wbc.State.standing(robot)
    u = c.step(state).u
    rows = [Rows.make(nj, *c.level_rows(i, np.zeros(0))[:4]) for i in range(3)]
    want = cascade(rows, nj, 1e-6, model_box(robot, state.q, 0.01))
    assert np.linalg.norm(u - want) <= 1e-8 * max(np.linalg.norm(want), 1.0), np.abs(u - want).max()


@functools.lru_cache(maxsize=None)
def _arm():
    from wbc.core.robot import load_robot

    return load_robot("example-robot-data:panda")
