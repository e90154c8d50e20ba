"""The compiled core (wbc.core.controller) against the tests' oracles, on random states.

Every quantity the kernel computes is checked against its numpy oracle (tests/oracles.py):
the snapshot, the level rows and reports, the command of eq. 14 and of the recursive null
space (to 1e-10), the HQP's (against the independent cascade of tests/hqp_oracle.py, to 1e-8 of
|u|, the bar of tests/test_hqp_exact.py), the closed-chain step, and whole runs step by step.
"""

import copy
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, given, settings, strategies as st

import oracles
from conftest import binding, random_state, robot, usable, wide, within
from oracles import Kinematics, TaskContext, chain_step, closed_form, reports_at
from wbc.core.controller import Controller, Unsupported
from wbc.core.state import Chain
from wbc.core.state import State
from wbc.base.errors import CameraError
from wbc.core.kinematics import kernel_robot
from wbc.lab.scenario import load_scenario
from wbc.lab.sim import Simulation, run
from wbc.core.solvers import ClosedForm, HierarchicalQP
from wbc.core.tasks import (FixedFeet, ImagePoints, JointPositionLimits, JointVelocityLimits, Regularization,
                            StanceDistances, StaticBalance)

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
    rob = wide(name)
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
    ctl = Controller(ctx.robot, stack, solver, ctx.snap.points.shape[0])
    ctl.set_references(ctx.x_d, ctx.l_d, ctx.footholds, ctx.dt)
    ctl.sense(ctx.snap.q, ctx.snap.points)
    ctl.solve(ctx.x)
    return ctl


def assert_hqp_matches_the_oracle(stack, ctx, ctl, rtol=1e-6):
    """u the independent cascade's to 1e-8 of |u| (tests/test_hqp_exact.py's bar), and every
    level's report the oracle's at the kernel's u (to 1e-10), statuses solved or minimised."""
    got = ctl.solution()
    want = oracles.hqp(stack, ctx, rtol)
    assert within(got.u, want, 1e-8), np.abs(got.u - want).max()
    statuses = [r.status for r in got.levels]
    assert all(st in ("solved", "minimised") for st in statuses), statuses
    assert_same_reports(got.levels, reports_at(stack, ctx, got.u))


def assert_same_reports(got, ref):
    for a, b in zip(got, ref, strict=True):
        assert (a.name, a.equalities, a.inequalities, a.status, a.met) == (b.name, b.equalities, b.inequalities,
                                                                          b.status, b.met)
        # a met level's residual is rounding noise ~eps |b| cond, and b is in px/s (up to ~1e3)
        # for image rows: 1e-8 absolute, in the rows' units
        assert a.residual == pytest.approx(b.residual, rel=TOL, abs=1e-8)
        assert a.violation == pytest.approx(b.violation, rel=TOL, abs=1e-8)
        assert a.active == b.active
        assert a.conflicts == b.conflicts


def assert_same_solution(ref, ctl):
    """u to 1e-10 rad/s (relative to ||u||, for the random states whose commands exceed 1 rad/s:
    up to 1000 rad/s with three features seen, where 1e-10 absolute is below either side's own
    rounding), the same level statuses, residuals (1e-8 absolute, below) and active counts."""
    got = ctl.solution()
    scale = max(1.0, np.abs(ref.u).max())
    assert np.abs(got.u - ref.u).max() <= TOL * scale, (np.abs(got.u - ref.u).max(), scale)
    assert got.damped_legs == ref.damped_legs
    assert_same_reports(got.levels, ref.levels)


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_snapshot_equals_the_reference(name, seed):
    ctx = state(name, seed)
    ctl = kernel_step(ctx, PAPER, ClosedForm(ignore_inequalities=True))
    got = ctl.snapshot()
    for key in ("R", "p", "r", "J_rtheta", "l", "J_lr", "J_rp", "J_rp_pinv", "x", "depth", "J_xp", "J_xr"):
        want = getattr(ctx.snap, key)
        scale = max(1.0, np.abs(want).max())
        assert np.abs(np.asarray(got[key]) - want).max() <= 1e-12 * scale, key
    assert np.array_equal(ctl.x_model, ctx.snap.x) or np.abs(ctl.x_model - ctx.snap.x).max() <= 1e-11
    assert np.abs(ctl.l - ctx.snap.l).max() <= 1e-14


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_the_centre_of_mass_and_its_closed_chain_jacobian_equal_the_reference(name, seed):
    """The kernel's model carries every body's inertia: c and J_com (through the closed chain)
    against the oracle's (Pinocchio's Python API), and against the simulated world's kinematics."""
    from wbc.core.kinematics import Kinematics as KernelKinematics

    rob = robot(name)
    q, pts = random_state(rob, seed)
    want = Kinematics(rob).snapshot(q, pts, with_com=True)
    got = KernelKinematics(rob, pts.shape[0], com=True).snapshot(q, pts)
    assert np.abs(got["com"] - want.com).max() <= 1e-12 * max(1.0, np.abs(want.com).max())
    assert np.abs(got["J_com"] - want.J_com).max() <= 1e-12 * max(1.0, np.abs(want.J_com).max())


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31), dropped=st.sampled_from([0.0, 0.3]))
def test_eq14_equals_the_reference(name, seed, dropped):
    """The fast path of eq. 14 (rigid-motion basis instead of the null space of J_lr, Gram
    eigenvalues instead of SVDs, direct 3 x 3 leg inverses)
    against the oracle's numpy eq. 14 (SVDs, the null space of J_lr)."""
    ctx = state(name, seed, dropped=dropped)
    assume(away_from_damping_switch(ctx))
    ctl = kernel_step(ctx, PAPER, ClosedForm(ignore_inequalities=True))
    assert ctl.form == "eq14"
    assert_same_solution(closed_form(PAPER, ctx), ctl)


@pytest.mark.parametrize("name", ROBOTS)
def test_eq14_on_flat_ground_where_the_stance_rank_drops(name):
    ctx = state(name, 3, flat=True)
    solver = ClosedForm(ignore_inequalities=True)
    ctl = kernel_step(ctx, PAPER, solver)
    n = ctx.robot.n_feet
    assert ctl.ranks[0] == 2 * n - 3          # coplanar feet (docs/method.md's trap)
    assert_same_solution(closed_form(PAPER, ctx), ctl)


@pytest.mark.parametrize("stack_name", sorted(STACKS))
@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_hqp_equals_the_reference(name, stack_name, seed):
    ctx = state(name, seed)
    stack = STACKS[stack_name]
    if stack_name == "one camera" and name != "titan8":
        stack = STANCE / ImagePoints(name="one", cameras=[ctx.robot.cameras[0].name], points=[0, 2])
    ctl = kernel_step(ctx, stack, HierarchicalQP())
    if not isinstance(stack.levels[-1].tasks[0], Regularization):
        # no last level of full rank: where the model's box binds, the optimum is a set, of which
        # the kernel and the oracle may take different points (both optimal)
        assume(not ctl.limited.any())
    assert_hqp_matches_the_oracle(stack, ctx, ctl)


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_recursive_null_space_equals_the_reference(name, seed):
    """A stack that is not the paper's: the closed form takes the recursive null-space form."""
    ctx = state(name, seed)
    stack = STACKS["fixed feet"]
    assert oracles.paper_law(stack, ctx.robot) is None
    ctl = kernel_step(ctx, stack, ClosedForm(ignore_inequalities=True))
    assert ctl.form == "recursive null space"
    assert_same_solution(closed_form(stack, ctx), ctl)


@pytest.mark.parametrize("name", ROBOTS)
def test_eq14_is_chosen_from_the_tasks_flags_not_their_names(name):
    """Eq. 14 where the structure allows it, whatever the tasks are called; the null space where a
    level holds two tasks, a weight, a subset of the features, or the joints' regularization."""
    ctx = state(name, 5)
    renamed = StanceDistances(name="a") / ImagePoints(name="b") / Regularization(name="c")
    assert kernel_step(ctx, renamed, ClosedForm(ignore_inequalities=True)).form == "eq14"
    assert kernel_step(ctx, renamed << JointVelocityLimits(name="v"), ClosedForm(ignore_inequalities=True)).form == "eq14"
    assert kernel_step(ctx, STANCE / VISION, ClosedForm(ignore_inequalities=True)).form == "eq14"
    assert kernel_step(ctx, PAPER, ClosedForm(use_eq14=False, ignore_inequalities=True)).form == "recursive null space"
    for other in (STANCE / (VISION + 0.1 * Regularization(name="r")), STANCE / (2.0 * VISION),
                  STANCE / ImagePoints(name="one", points=[0]),
                  STANCE / VISION / Regularization(name="r", space="joints"), VISION / STANCE):
        assert oracles.paper_law(other, ctx.robot) is None
        assert kernel_step(ctx, other, ClosedForm(ignore_inequalities=True)).form == "recursive null space"


def test_active_bounds_run_the_level_qps_in_the_kernel_too():
    """Velocity limits far below what eq. 14 asks: the levels' QPs run, and agree."""
    ctx = state("titan8", 11, feature_error=20.0)
    stack = PAPER << JointVelocityLimits(name="vmax", limit=0.02)
    ctl = kernel_step(ctx, stack, HierarchicalQP())
    assert ctl.solution().levels[0].active > 0
    assert np.abs(ctl.u).max() <= 0.02 + 1e-9
    assert_hqp_matches_the_oracle(stack, ctx, ctl)


@pytest.mark.parametrize("fraction", [0.5, 0.2])
@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_hqp_with_binding_bounds_and_field_of_view_equals_the_reference(name, fraction, seed):
    """Velocity bounds at a fraction of eq. 14's largest rate and field-of-view rows that bind
    (tests/test_hqp_exact.py's stack): the kernel's cascade and the independent one agree."""
    ctx = state(name, seed)
    assume(usable(ctx))
    stack = binding(ctx, fraction)
    ctl = kernel_step(ctx, stack, HierarchicalQP())
    assert ctl.solution().levels[0].active > 0
    assert_hqp_matches_the_oracle(stack, ctx, ctl)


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
    q_ref, slip_ref, lim_ref = chain_step(kin, q, u, 0.033, holds)
    state = State(rob, q, holds).integrate(u, 0.033)
    q_fast, slip_fast, lim_fast = state.q, state.slip, state.at_limit
    sign = 1.0 if q_ref[3:7] @ q_fast[3:7] > 0 else -1.0   # a quaternion and its negative are one rotation
    assert np.abs(q_fast[:3] - q_ref[:3]).max() <= 1e-12
    assert np.abs(sign * q_fast[3:7] - q_ref[3:7]).max() <= 1e-12
    assert np.abs(q_fast[7:] - q_ref[7:]).max() <= 1e-15
    assert np.abs(slip_fast - slip_ref).max() <= 1e-12
    assert lim_ref[pushed].all() and np.array_equal(lim_fast, lim_ref)


@pytest.mark.parametrize("scenario,solver", [("sway_horizontal", "analytic"), ("sway_horizontal", "hqp"),
                                             ("sway_limits", "hqp"), ("fov_edge", "hqp"),
                                             ("sway_noisy", "analytic"), ("balance_forward", "hqp")])
def test_a_whole_run_steps_as_the_oracles_do(scenario, solver):
    """Every 10th step of a run: its command the oracle's at the logged state (what the law
    saw: q, the points it took from its pixels, the features it used), and the next configuration
    the oracle chain's."""
    sc = load_scenario(scenario)
    sc = replace(sc, duration=min(sc.duration, 6.0))
    rob = robot("titan8")
    res = run(rob, sc, solver)
    kin = Kinematics(rob)
    vlimit = rob.velocity_limit if sc.velocity_saturation else np.inf
    for k in range(0, res.t.size - 1, 10):
        snap = kin.snapshot(res.q[k], res.law_points[k], with_com=sc.stack.needs_com)
        ctx = TaskContext(rob, snap, res.x[k], res.x_d, res.l_d, res.footholds, sc.dt)
        if solver == "analytic":
            want = closed_form(sc.stack, ctx, rtol=sc.rank_rtol, leg_singular_rtol=sc.leg_singular_rtol).u
            assert within(res.u[k], want, 1e-10), (k, np.abs(res.u[k] - want).max())
        else:
            want = oracles.hqp(sc.stack, ctx, sc.rank_rtol)
            assert within(res.u[k], want, 1e-8), (k, np.abs(res.u[k] - want).max())
        q_next = chain_step(kin, res.q[k], np.clip(res.u[k], -vlimit, vlimit), sc.dt, res.footholds)[0]
        sign = 1.0 if q_next[3:7] @ res.q[k + 1, 3:7] > 0 else -1.0
        assert np.abs(res.q[k + 1, 7:] - q_next[7:]).max() <= 1e-12
        assert np.abs(res.q[k + 1, :3] - q_next[:3]).max() <= 1e-12
        assert np.abs(sign * res.q[k + 1, 3:7] - q_next[3:7]).max() <= 1e-12
    x_still = kin.project_points_many(res.q[0], res.targets)
    assert np.array_equal(np.isnan(x_still), np.isnan(res.x_still))
    assert np.nanmax(np.abs(x_still - res.x_still)) <= 1e-9


def test_what_the_kernel_cannot_model_is_a_clear_error():
    """static_balance and the other backends run compiled; a joint the kernel has no model of is
    an InputError naming it."""
    sc = load_scenario("balance_forward")
    assert any(isinstance(t, StaticBalance) for t in sc.stack.tasks)
    Simulation(robot("titan8"), sc, "hqp")                                 # compiles
    Controller(robot("titan8"), PAPER, HierarchicalQP(backend="qpsolvers:daqp"), 3)
    odd = copy.copy(robot("titan8"))
    odd.__dict__.pop("_kernel_robot", None)
    odd.model = pin.Model()
    odd.model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    odd.model.addJoint(1, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(Unsupported, match="joint ball is a JointModelSpherical, expected one-DOF revolute, continuous "
                                          "or prismatic joints"):
        kernel_robot(odd)


def test_outputs_are_views_that_the_next_step_overwrites_and_solution_copies():
    ctx_a, ctx_b = state("titan8", 1), state("titan8", 2)
    ctl = kernel_step(ctx_a, PAPER, ClosedForm(ignore_inequalities=True))
    u_view, kept = ctl.u, ctl.solution()
    first = u_view.copy()
    ctl.sense_and_solve(ctx_b.snap.q, ctx_b.snap.points, ctx_b.x)
    assert not np.allclose(u_view, first)          # the same buffer, new values
    assert np.array_equal(kept.u, first)           # the copy kept the old step


def test_bad_sizes_and_a_point_behind_the_camera_are_clear_errors():
    ctx = state("titan8", 1)
    ctl = kernel_step(ctx, PAPER, ClosedForm(ignore_inequalities=True))
    with pytest.raises(ValueError, match="q has 18 values, expected 19"):
        ctl.sense(ctx.snap.q[:-1], ctx.snap.points)
    with pytest.raises(ValueError, match="points has 2 values, expected 3"):
        ctl.sense(ctx.snap.q, ctx.snap.points[:2])
    with pytest.raises(ValueError, match="x has 11 values, expected 12"):
        ctl.solve(ctx.x[:-1])
    with pytest.raises(ValueError, match="dt = -0.1.* expected a positive period"):
        ctl.set_references(ctx.x_d, ctx.l_d, ctx.footholds, -0.1)
    fresh = Controller(ctx.robot, PAPER, ClosedForm(ignore_inequalities=True), 3)
    with pytest.raises(ValueError, match="call set_references"):
        fresh.sense_and_solve(ctx.snap.q, ctx.snap.points, ctx.x)
    cam = ctx.snap.camera_world[0]
    behind = np.repeat((cam.translation - 0.5 * cam.rotation[:, 2])[None], 3, axis=0)
    with pytest.raises(CameraError, match="behind the camera"):
        ctl.sense(ctx.snap.q, behind)


def test_the_kernel_chain_rejects_a_wrong_configuration_size():
    chain = Chain(robot("titan8"))
    with pytest.raises(ValueError, match="q has 3 values, expected 19"):
        chain.step(np.zeros(3), np.zeros(12), 0.01, np.zeros((4, 3)))
