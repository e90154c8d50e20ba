"""The strict hierarchical QP against the closed form, and its behaviour under constraints."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, example, given, settings, strategies as st

import oracles
from conftest import random_state, robot, wide, within
from wbc.core.controller import solve_at
from wbc.app.compare import compare
from oracles import Kinematics, TaskContext
from wbc.lab.scenario import load_scenario, shipped_scenarios
from wbc.lab.sim import run
from wbc.core.solvers import ClosedForm, HierarchicalQP
from wbc.core.tasks import (FixedFeet, ImagePoints, JointPositionLimits, JointVelocityLimits, Regularization,
                            StanceDistances)

PAPER = StanceDistances(name="stance", gain=5.0) / ImagePoints(name="vision", gain=10.0) / Regularization(name="reg")


def context(name, seed, stance_error=0.002, feature_error=5.0, flat=False):
    """A task context at a random state (or the flat-ground neutral stance with flat=True)."""
    rob = wide(name)
    q, pts = random_state(rob, seed, neutral=flat)
    kin = Kinematics(rob)
    snap = kin.snapshot(q, pts)
    rng = np.random.default_rng(seed + 7)
    l_d = snap.l + rng.normal(scale=stance_error, size=snap.l.size) if stance_error else snap.l.copy()
    x = snap.x + rng.normal(scale=feature_error, size=snap.x.size)
    # dt = 5 ms: the position limits one period ahead (the model's box) leave the random states'
    # rates (up to ~60 rad/s) room; the properties below compare the stacks, not the box
    return TaskContext(rob, snap, x, snap.x, l_d, snap.feet_world.copy(), 0.005)


ROBOTS = ["titan8", "solo12", "hexapod"]


def well_conditioned_legs(ctx, ratio=0.1):
    """Every leg's Jacobian block has s_min / s_max >= ratio: away from leg singularities, where
    u stays in a physical range (near one, eq. 14 damps the leg and the two laws differ by design)."""
    for i, cols in enumerate(ctx.robot.leg_joints):
        s = np.linalg.svd(ctx.snap.J_rtheta[3 * i:3 * i + 3, cols], compute_uv=False)
        if s[-1] < ratio * s[0]:
            return False
    return True


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_hqp_equals_eq14_on_random_states(name, seed):
    """No inequality: u_hqp = u_analytic to 1e-8 of max |u| (at least 1 rad/s), 200 states per robot."""
    ctx = context(name, seed)
    assume(well_conditioned_legs(ctx))
    ua = solve_at(ClosedForm(ignore_inequalities=True), PAPER, ctx).u
    lo, hi = oracles.model_box(ctx.robot, ctx.q, ctx.dt)
    assume(np.all((lo < ua) & (ua < hi)))   # eq. 14's own command inside the model's box
    uh = solve_at(HierarchicalQP(), PAPER, ctx).u
    assert within(ua, uh, 1e-8)


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31))
@example(seed=1321)   # |u| ~ 330 rad/s on solo12: failed an absolute 1e-7 (|du| = 2e-7, 6e-10 relative)
def test_hqp_with_inactive_bounds_goes_through_the_level_qp_and_still_equals_eq14(name, seed):
    ctx = context(name, seed)
    assume(well_conditioned_legs(ctx))
    bounds = JointVelocityLimits(name="vmax", limit=1e3) + JointPositionLimits(name="qlim", margin=0.0)
    cf = solve_at(ClosedForm(ignore_inequalities=True), PAPER << bounds, ctx)
    # the property is about bounds that eq. 14's own solution leaves inactive
    assume(all(r.active == 0 and r.violation == 0 for r in cf.levels))
    sol = solve_at(HierarchicalQP(), PAPER << bounds, ctx)
    assert within(cf.u, sol.u, 1e-8)


@pytest.mark.parametrize("name", ROBOTS)
def test_recursive_null_space_form_equals_eq14(name):
    for seed in range(30):
        ctx = context(name, seed)
        u14 = solve_at(ClosedForm(ignore_inequalities=True), PAPER, ctx).u
        urec = solve_at(ClosedForm(use_eq14=False, ignore_inequalities=True), PAPER, ctx).u
        assert np.abs(u14 - urec).max() <= 1e-9


def test_hqp_equals_eq14_on_every_step_of_the_default_sway():
    result = compare(robot("titan8"), load_scenario()).summary
    assert result["lockstep_u_diff_max_rad_s"] <= 1e-7
    assert result["trajectory_joint_diff_max_rad"] <= 1e-7
    assert result["analytic"]["peak_ratio"] == pytest.approx(result["hqp"]["peak_ratio"], abs=1e-6)


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("flat", [False, True])
def test_distances_and_fixed_feet_agree_when_the_distances_are_at_l_d(name, flat):
    """With l = l_d and the feet on their footholds both formulations leave vision the same
    rigid motions: null(J_lr) = range(J_rp) (plus, on flat ground, the out-of-plane flexes,
    which vision cannot see through J_xr = J_xp J_rp^+ and the lowest level sets to zero).
    So u agrees to rounding: 1e-9 rad/s."""
    fixed = FixedFeet(name="feet", gain=5.0) / ImagePoints(name="vision") / Regularization(name="reg")
    for seed in range(20):
        ctx = context(name, seed, stance_error=0.0, flat=flat)
        for solver in (ClosedForm(ignore_inequalities=True), HierarchicalQP()):
            assert np.abs(solve_at(solver, PAPER, ctx).u - solve_at(solver, fixed, ctx).u).max() <= 1e-9


def test_with_stance_errors_the_formulations_differ():
    """The previous test can fail: off l_d, the fixed-feet rows servo other errors."""
    fixed = FixedFeet(name="feet", gain=5.0) / ImagePoints(name="vision") / Regularization(name="reg")
    ctx = context("titan8", 3, stance_error=0.005)
    assert np.abs(solve_at(HierarchicalQP(), PAPER, ctx).u - solve_at(HierarchicalQP(), fixed, ctx).u).max() > 1e-4


def test_an_infeasible_hard_level_is_met_in_least_squares_and_reported():
    """Hexapod, 15 distance rates of rank 12 asked to follow random errors: no exception, the
    stance level is named as not met, and its residual is the least-squares one."""
    ctx = context("hexapod", 11, stance_error=0.01)
    sol = solve_at(HierarchicalQP(), PAPER, ctx)
    rep = sol.levels[0]
    assert rep.name.startswith("stance") and not rep.met and "NOT met" in rep.line()
    A = ctx.snap.J_lr @ ctx.snap.J_rtheta
    b = 5.0 * (ctx.l_d - ctx.snap.l)
    best = np.linalg.norm(A @ np.linalg.lstsq(A, b, rcond=None)[0] - b)
    assert best > 1e-4 and rep.residual == pytest.approx(best, rel=1e-6)


def _sway_with(stack, solver, scenario="sway_horizontal"):
    return run(robot("titan8"), replace(load_scenario(scenario), stack=stack), solver, ignore_inequalities=True)


def test_velocity_limits_at_half_the_unconstrained_peak():
    free = run(robot("titan8"), load_scenario(), "analytic")
    half = 0.5 * np.abs(free.u).max()
    stack = load_scenario().stack << JointVelocityLimits(name="vmax", limit=half)
    hqp = _sway_with(stack, "hqp")
    cf = _sway_with(stack, "analytic")
    assert np.abs(hqp.u).max() <= half + 1e-6
    assert np.abs(cf.u).max() > 1.5 * half          # the closed form cannot honour them
    assert hqp.level_met[:, 1].all()               # the stance level stays met
    assert np.abs(hqp.l - hqp.l_d).max() < 0.5e-3
    e = np.linalg.norm(hqp.x_image[:, :2] - hqp.x_d[:2], axis=1)
    e_free = np.linalg.norm(free.x_image[:, :2] - free.x_d[:2], axis=1)
    e_still = np.linalg.norm(free.x_still[:, :2] - free.x_d[:2], axis=1)
    # graceful: worse than unconstrained, far better than not moving, and no jump from step to step
    assert e_free.max() < e.max() < 0.5 * e_still.max()
    assert np.abs(np.diff(e)).max() < 1.0


def test_field_of_view_keeps_every_feature_inside_under_the_hqp():
    cf = run(robot("titan8"), load_scenario("fov_edge"), "analytic", ignore_inequalities=True)
    hqp = run(robot("titan8"), load_scenario("fov_edge"), "hqp")
    margin = load_scenario("fov_edge").stack.find("field_of_view").margin
    assert cf.x_image[:, 0::2].min() < 0.0           # eq. 14 loses a template out of the image
    # the rows hold the prediction x + J u dt of the image the law has, one frame old (latency
    # 1): over that frame the target's own motion (unknown to the controller) and the robot's
    # last step may eat into the margin, by at most their per-frame image displacements
    drift = np.abs(np.diff(hqp.x_still, axis=0)).max() + np.abs(np.diff(hqp.x_image, axis=0)).max()
    assert drift < margin
    for res in (hqp,):
        u, v = res.x_image[:, 0::2], res.x_image[:, 1::2]
        assert u.min() >= margin - drift and u.max() <= 256 - margin + drift
        assert v.min() >= margin - drift and v.max() <= 256 - margin + drift


def _com_trajectory(res):
    import pinocchio as pin

    data = res.robot.model.createData()
    return np.array([pin.centerOfMass(res.robot.model, data, q) for q in res.q])


def test_static_balance_keeps_the_com_inside_the_shrunk_support_polygon_under_the_hqp():
    from oracles import support_polygon

    sc = load_scenario("balance_forward")
    margin = sc.stack.find("static_balance").margin
    cf = run(robot("titan8"), sc, "analytic", ignore_inequalities=True)
    hqp = run(robot("titan8"), sc, "hqp")
    N, h = support_polygon(hqp.footholds[:, :2])
    inside = lambda c: (c[:, :2] @ N.T - h - margin).min()  # >= 0: inside the shrunk polygon
    assert inside(_com_trajectory(cf)) < -0.02             # eq. 14 leaves it by over 2 cm
    assert inside(_com_trajectory(hqp)) >= -0.5e-3         # first-order prediction: within 0.5 mm
    assert np.abs(hqp.slip).max() < 1e-3


@pytest.mark.parametrize("scenario", [s for s in shipped_scenarios("servo") if not load_scenario(s).faults.miscalibrated])
@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_every_shipped_stack_keeps_the_feet_on_the_ground(scenario, solver):
    """World foot heights within 0.1 mm over the run. What guarantees it: distances leave the
    n - 3 out-of-plane flexes free; in the paper's stacks nothing above the lowest level sees
    them, and the lowest (min ||r-dot||) sets them to zero; the stacks whose bounds could trade
    them for vision or balance (fov_edge, balance_forward) hold the feet with fixed_feet. On
    the scenarios whose law has a wrong camera model the law commands other motions than these
    stacks' (the feet rise to 0.13 mm on sway_miscalibrated): their feet are held to the
    verdict's 1 mm (tests/test_estimation.py)."""
    res = run(robot("titan8"), load_scenario(scenario), solver, ignore_inequalities=True)
    assert np.abs(res.slip[:, :, 2]).max() <= 1e-4


def test_qpsolvers_backend_gives_the_same_solution():
    ctx = context("titan8", 5)
    free = np.abs(solve_at(HierarchicalQP(), PAPER, ctx).u).max()
    stack = PAPER << JointVelocityLimits(name="vmax", limit=0.5 * free)
    ref = solve_at(HierarchicalQP(), stack, ctx)
    assert ref.levels[0].active > 0
    other = solve_at(HierarchicalQP(backend="qpsolvers:proxqp"), stack, ctx)
    assert np.abs(ref.u - other.u).max() < 1e-5
    assert np.abs(ref.u - solve_at(HierarchicalQP(backend="proxsuite"), stack, ctx).u).max() < 1e-5
    # daqp (an active-set solver, a test dependency) through qpsolvers
    assert np.abs(ref.u - solve_at(HierarchicalQP(backend="qpsolvers:daqp"), stack, ctx).u).max() < 1e-5


def test_active_bounds_are_reported():
    ctx = context("titan8", 5)
    limit = 0.5 * np.abs(solve_at(HierarchicalQP(), PAPER, ctx).u).max()
    sol = solve_at(HierarchicalQP(), PAPER << JointVelocityLimits(name="vmax", limit=limit), ctx)
    assert np.abs(sol.u).max() <= limit + 1e-8
    assert sol.levels[0].active >= 1 and sol.levels[0].met
    assert "inequalities active" in sol.levels[0].line()
