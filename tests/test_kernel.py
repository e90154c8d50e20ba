"""The compiled kernel (wbc.fast) against the Python reference, on random states: to 1e-10.

Every quantity the kernel computes is checked against the module it mirrors: the snapshot
(wbc.kinematics), the level rows and reports (wbc.tasks, wbc.solvers.report), the command of
eq. 14, of the recursive null space and of the HQP (wbc.solvers), the closed-chain step
(wbc.sim.ClosedChain), and whole runs (wbc.sim.run with fast=False).
"""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from conftest import binding, random_state, robot, usable
from wbc.errors import CameraError
from wbc.fast import Chain, Unsupported, compile_controller
from wbc.kinematics import Kinematics
from wbc.scenario import load_scenario
from wbc.sim import ClosedChain, Simulation, run
from wbc.solvers import ClosedForm, HierarchicalQP
from wbc.tasks import (FixedFeet, ImagePoints, JointPositionLimits, JointVelocityLimits, Regularization,
                       StanceDistances, StaticBalance, TaskContext)

ROBOTS = ["titan8", "solo12", "hexapod"]
TOL = 1e-10
STANCE = StanceDistances(name="stance", gain=5.0)
VISION = ImagePoints(name="vision", gain=10.0)
PAPER = STANCE / VISION / Regularization(name="reg")
STACKS = {
    "paper": PAPER,
    "paper, no regularization": STANCE / VISION,
    # velocity bounds that bind now and then at random states (bounds and field of view that bind
    # at every state: test_hqp_with_binding_bounds_and_field_of_view_equals_the_reference)
    "bounded": PAPER << JointVelocityLimits(name="vmax", limit=5.0),
    "position limits": PAPER << JointPositionLimits(name="qlim", margin=0.01),
    "fixed feet": FixedFeet(name="feet") / VISION / Regularization(name="reg", space="joints"),
    "weighted level": STANCE / (VISION + 0.1 * Regularization(name="reg")),
    "one camera": STANCE / ImagePoints(name="left", cameras=["left"], points=[0, 2]) / Regularization(name="reg"),
    "no flexes held": StanceDistances(name="stance", hold_flexes=False) / VISION,
}


def state(name, seed, stance_error=0.002, feature_error=5.0, flat=False, dropped=0.0):
    """A random state and what the law is given there (as tests/test_hqp.py builds it)."""
    rob = robot(name)
    q, pts = random_state(rob, seed, neutral=flat)
    snap = Kinematics(rob).snapshot(q, pts)
    rng = np.random.default_rng(seed + 7)
    l_d = snap.l + rng.normal(scale=stance_error, size=snap.l.size)
    x = snap.x + rng.normal(scale=feature_error, size=snap.x.size)
    x.reshape(-1, 2)[rng.random(x.size // 2) < dropped] = np.nan
    return TaskContext(rob, snap, x, snap.x.copy(), l_d, snap.feet_world.copy(), 0.033)


def leg_ratios(ctx):
    return [np.linalg.svd(ctx.snap.J_rtheta[3 * i:3 * i + 3, cols], compute_uv=False)
            for i, cols in enumerate(ctx.robot.leg_joints)]


def away_from_damping_switch(ctx, rtol=0.1):
    """No leg within 1 % of the damping threshold, where a rounding difference could flip the
    decision to damp (both implementations use the same rule)."""
    return all(abs(s[-1] / s[0] - rtol) > 0.01 * rtol for s in leg_ratios(ctx))


def kernel_step(ctx, stack, solver):
    ctl = compile_controller(ctx.robot, stack, solver, ctx.snap.points.shape[0])
    ctl.set_references(ctx.x_d, ctx.l_d, ctx.footholds, ctx.dt)
    ctl.sense(ctx.snap.q, ctx.snap.points)
    ctl.solve(ctx.x)
    return ctl


def assert_same_solution(ref, ctl):
    """u to 1e-10 rad/s (relative to ||u||, for the random states whose commands exceed 1 rad/s:
    up to 1000 rad/s with three features seen, where 1e-10 absolute is below either side's own
    rounding), the same level statuses, residuals (1e-8 absolute, below) and active counts."""
    got = ctl.solution()
    scale = max(1.0, np.abs(ref.u).max())
    assert np.abs(got.u - ref.u).max() <= TOL * scale, (np.abs(got.u - ref.u).max(), scale)
    assert got.damped_legs == ref.damped_legs
    for a, b in zip(got.levels, ref.levels, strict=True):
        assert (a.name, a.equalities, a.inequalities, a.status, a.met) == (b.name, b.equalities, b.inequalities,
                                                                          b.status, b.met)
        # a met level's residual is rounding noise ~eps |b| cond, and b is in px/s (up to ~1e3)
        # for image rows: 1e-8 absolute, in the rows' units
        assert a.residual == pytest.approx(b.residual, rel=TOL, abs=1e-8)
        assert a.violation == pytest.approx(b.violation, rel=TOL, abs=1e-8)
        assert a.active == b.active


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_snapshot_equals_the_reference(name, seed):
    ctx = state(name, seed)
    ctl = kernel_step(ctx, PAPER, ClosedForm())
    got = ctl.snapshot()
    for key in ("R", "p", "r", "J_rtheta", "l", "J_lr", "J_rp", "J_rp_pinv", "x", "depth", "J_xp", "J_xr"):
        want = getattr(ctx.snap, key)
        scale = max(1.0, np.abs(want).max())
        assert np.abs(np.asarray(got[key]) - want).max() <= 1e-12 * scale, key
    assert np.array_equal(ctl.x_model, ctx.snap.x) or np.abs(ctl.x_model - ctx.snap.x).max() <= 1e-11
    assert np.abs(ctl.l - ctx.snap.l).max() <= 1e-14


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31), dropped=st.sampled_from([0.0, 0.3]))
def test_eq14_equals_the_reference(name, seed, dropped):
    """The fast path of eq. 14 (rigid-motion basis instead of the null space of J_lr, Gram
    eigenvalues instead of SVDs, direct 3 x 3 leg inverses) against wbc.solvers.ClosedForm."""
    ctx = state(name, seed, dropped=dropped)
    assume(away_from_damping_switch(ctx))
    solver = ClosedForm()
    ref = solver.solve(PAPER, ctx)
    assert_same_solution(ref, kernel_step(ctx, PAPER, solver))


@pytest.mark.parametrize("name", ROBOTS)
def test_eq14_on_flat_ground_where_the_stance_rank_drops(name):
    ctx = state(name, 3, flat=True)
    solver = ClosedForm()
    ctl = kernel_step(ctx, PAPER, solver)
    n = ctx.robot.n_feet
    assert ctl.ranks[0] == 2 * n - 3          # coplanar feet (docs/method.md's trap)
    assert_same_solution(solver.solve(PAPER, ctx), ctl)


@pytest.mark.parametrize("stack_name", sorted(STACKS))
@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_hqp_equals_the_reference(name, stack_name, seed):
    ctx = state(name, seed)
    stack = STACKS[stack_name]
    if stack_name == "one camera" and name != "titan8":
        stack = STANCE / ImagePoints(name="one", cameras=[ctx.robot.cameras[0].name], points=[0, 2])
    solver = HierarchicalQP()
    ref = solver.solve(stack, ctx)
    assume(all(r.status == "solved" or r.status == "minimised" for r in ref.levels))
    assert_same_solution(ref, kernel_step(ctx, stack, solver))


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_recursive_null_space_equals_the_reference(name, seed):
    """A stack that is not the paper's: the closed form takes the recursive null-space form."""
    ctx = state(name, seed)
    stack = STACKS["fixed feet"]
    solver = ClosedForm()
    assert solver.paper_law(stack, ctx.robot) is None
    assert_same_solution(solver.solve(stack, ctx), kernel_step(ctx, stack, solver))


def test_active_bounds_run_the_level_qps_in_the_kernel_too():
    """Velocity limits far below what eq. 14 asks: the levels' QPs run, and agree."""
    ctx = state("titan8", 11, feature_error=20.0)
    stack = PAPER << JointVelocityLimits(name="vmax", limit=0.02)
    solver = HierarchicalQP()
    ref = solver.solve(stack, ctx)
    assert ref.levels[0].active > 0
    ctl = kernel_step(ctx, stack, solver)
    assert np.abs(ctl.u).max() <= 0.02 + 1e-9
    assert_same_solution(ref, ctl)


@pytest.mark.parametrize("fraction", [0.5, 0.2])
@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_hqp_with_binding_bounds_and_field_of_view_equals_the_reference(name, fraction, seed):
    """Velocity bounds at a fraction of eq. 14's largest rate and field-of-view rows that bind
    (tests/test_hqp_exact.py's stack): the kernel's cascade and the reference's, over the same
    exact level solver, agree to 1e-10."""
    ctx = state(name, seed)
    assume(usable(ctx))
    stack = binding(ctx, fraction)
    ref = HierarchicalQP().solve(stack, ctx)
    assert ref.levels[0].active > 0
    assert_same_solution(ref, kernel_step(ctx, stack, HierarchicalQP()))


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_closed_chain_step_equals_the_reference(name, seed):
    rob = robot(name)
    q, _ = random_state(rob, seed)
    rng = np.random.default_rng(seed)
    kin = Kinematics(rob)
    holds = kin.feet_world(q) + rng.normal(scale=0.002, size=(rob.n_feet, 3))
    u = rng.normal(scale=2.0, size=rob.n_joints)
    # the first joint of every leg starts 0.01 rad below its upper limit and is pushed past it
    pushed = [int(cols[0]) for cols in rob.leg_joints]
    q[7 + np.array(pushed)] = rob.joint_upper[pushed] - 0.01
    u[pushed] = 2.0
    ref = ClosedChain(kin, holds, fast=False)
    fast = ClosedChain(kin, holds)
    assert fast.kernel is not None and ref.kernel is None
    q_ref, slip_ref, lim_ref = ref.step_reference(q, u, 0.033)
    q_fast, slip_fast, lim_fast = fast.step(q, u, 0.033)
    sign = 1.0 if q_ref[3:7] @ q_fast[3:7] > 0 else -1.0   # a quaternion and its negative are one rotation
    assert np.abs(q_fast[:3] - q_ref[:3]).max() <= 1e-12
    assert np.abs(sign * q_fast[3:7] - q_ref[3:7]).max() <= 1e-12
    assert np.abs(q_fast[7:] - q_ref[7:]).max() <= 1e-15
    assert np.abs(slip_fast - slip_ref).max() <= 1e-12
    assert lim_ref[pushed].all() and np.array_equal(lim_fast, lim_ref)


@pytest.mark.parametrize("scenario,solver", [("sway_horizontal", "analytic"), ("sway_horizontal", "hqp"),
                                             ("sway_limits", "hqp"), ("fov_edge", "hqp"),
                                             ("sway_noisy", "analytic")])
def test_a_whole_run_on_the_kernel_equals_the_reference_run(scenario, solver):
    sc = load_scenario(scenario)
    sc = replace(sc, duration=min(sc.duration, 6.0))
    fast = run(robot("titan8"), sc, solver)
    ref = run(robot("titan8"), sc, solver, fast=False)
    assert np.abs(fast.u - ref.u).max() <= 1e-9
    assert np.abs(fast.q[:, 7:] - ref.q[:, 7:]).max() <= 1e-9
    assert np.abs(fast.slip - ref.slip).max() <= 1e-9
    assert np.array_equal(fast.level_met, ref.level_met)
    assert np.array_equal(np.isnan(fast.x_used), np.isnan(ref.x_used))
    assert np.abs(fast.x_still - ref.x_still).max() <= 1e-9


def test_what_the_kernel_does_not_do_falls_back_to_the_reference_with_the_reason():
    sc = load_scenario("balance_forward")
    assert any(isinstance(t, StaticBalance) for t in sc.stack.tasks)
    assert Simulation(robot("titan8"), sc, "hqp").fast is not None   # static_balance runs compiled
    with pytest.raises(Unsupported, match="qpsolvers"):
        compile_controller(robot("titan8"), PAPER, HierarchicalQP(backend="qpsolvers:daqp"), 3)
    assert Simulation(robot("titan8"), load_scenario()).fast is not None


def test_outputs_are_views_that_the_next_step_overwrites_and_solution_copies():
    ctx_a, ctx_b = state("titan8", 1), state("titan8", 2)
    ctl = kernel_step(ctx_a, PAPER, ClosedForm())
    u_view, kept = ctl.u, ctl.solution()
    first = u_view.copy()
    ctl.step(ctx_b.snap.q, ctx_b.snap.points, ctx_b.x)
    assert not np.allclose(u_view, first)          # the same buffer, new values
    assert np.array_equal(kept.u, first)           # the copy kept the old step


def test_bad_sizes_and_a_point_behind_the_camera_are_clear_errors():
    ctx = state("titan8", 1)
    ctl = kernel_step(ctx, PAPER, ClosedForm())
    with pytest.raises(ValueError, match="q has 18 values, expected 19"):
        ctl.sense(ctx.snap.q[:-1], ctx.snap.points)
    with pytest.raises(ValueError, match="points has 2 values, expected 3"):
        ctl.sense(ctx.snap.q, ctx.snap.points[:2])
    with pytest.raises(ValueError, match="x has 11 values, expected 12"):
        ctl.solve(ctx.x[:-1])
    with pytest.raises(ValueError, match="dt = -0.1.* expected a positive period"):
        ctl.set_references(ctx.x_d, ctx.l_d, ctx.footholds, -0.1)
    fresh = compile_controller(ctx.robot, PAPER, ClosedForm(), 3)
    with pytest.raises(ValueError, match="call set_references"):
        fresh.step(ctx.snap.q, ctx.snap.points, ctx.x)
    cam = ctx.snap.camera_world[0]
    behind = np.repeat((cam.translation - 0.5 * cam.rotation[:, 2])[None], 3, axis=0)
    with pytest.raises(CameraError, match="behind the camera"):
        ctl.sense(ctx.snap.q, behind)


def test_the_kernel_chain_rejects_a_wrong_configuration_size():
    chain = Chain(robot("titan8"))
    with pytest.raises(ValueError, match="q has 3 values, expected 19"):
        chain.step(np.zeros(3), np.zeros(12), 0.01, np.zeros((4, 3)))
