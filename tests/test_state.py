"""The one-call API: State integrates itself, Controller(robot, stack).step(state, measurement)."""

import re
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import wbc
from conftest import PAPER, random_state, robot, within
from oracles import Kinematics, TaskContext, chain_step, closed_form, hqp
from wbc.base.errors import InputError
from wbc.lab.sim import run, target_plate
from wbc.core.tasks import JointVelocityLimits


def pairwise(f: np.ndarray) -> np.ndarray:
    n = f.shape[0]
    return np.array([np.linalg.norm(f[i] - f[j]) for i in range(n) for j in range(i + 1, n)])


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(["titan8", "solo12", "hexapod"]), seed=st.integers(0, 10_000),
       scale=st.floats(0.1, 20.0), dt=st.floats(1e-3, 0.1))
def test_integrate_is_the_closed_chain_of_the_oracle(name, seed, scale, dt):
    """theta += u dt stopped at the limits, the base the Kabsch fit onto the footholds (oracle);
    large rates drive joints into their limits."""
    rob = robot(name)
    q, _ = random_state(rob, seed)
    rng = np.random.default_rng(seed)
    holds = Kinematics(rob).feet_world(q) + rng.normal(scale=1e-3, size=(rob.n_feet, 3))
    state = wbc.State(rob, q, holds, t=1.0)
    u = rng.normal(scale=scale, size=rob.n_joints)
    q_ref, slip_ref, at_limit_ref = chain_step(Kinematics(rob), q, u, dt, holds)
    assert state.integrate(u, dt) is state
    np.testing.assert_allclose(state.q[7:], q_ref[7:], atol=1e-12 * max(1.0, np.abs(q_ref[7:]).max()))
    np.testing.assert_allclose(state.q[:3], q_ref[:3], atol=1e-9)
    R, _ = state.base_pose
    R_ref = Kinematics(rob).snapshot(q_ref, np.zeros((0, 3))).R
    np.testing.assert_allclose(R, R_ref, atol=1e-9)
    np.testing.assert_array_equal(state.at_limit, at_limit_ref)
    np.testing.assert_allclose(state.slip, slip_ref, atol=1e-9)
    assert state.t == pytest.approx(1.0 + dt)


def test_a_standing_state_has_its_feet_on_its_footholds():
    rob = robot("titan8")
    state = wbc.State.standing(rob)
    np.testing.assert_allclose(state.feet, Kinematics(rob).feet_world(rob.q_neutral), atol=1e-12)
    assert np.abs(state.slip).max() == 0.0 and state.t == 0.0
    np.testing.assert_array_equal(state.joints, rob.q_neutral[7:])
    assert repr(state) == "State(titan8 at t = 0.000 s: base at [0.0, 0.0, 0.1505] m, 4 footholds)"


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_one_step_is_the_oracles_solution_at_the_state(solver):
    """Features as measured, references given: u is the oracle's (eq. 14 / the HQP oracle)."""
    rob = robot("titan8")
    q, pts = random_state(rob, 7)
    snap = Kinematics(rob).snapshot(q, pts)
    x = snap.x + np.random.default_rng(7).normal(scale=2.0, size=snap.x.size)
    l_d = snap.l * 1.001
    ctx = TaskContext(rob, snap, x, snap.x, l_d, snap.feet_world.copy(), 0.033)
    ctl = wbc.Controller(rob, PAPER, solver, x_d=snap.x, l_d=l_d)
    step = ctl.step(wbc.State(rob, q, ctx.footholds), wbc.Measurement(x, points=pts))
    expected = closed_form(PAPER, ctx).u if solver == "analytic" else hqp(PAPER, ctx)
    assert within(step.u, expected, 1e-8)
    assert [lv.name for lv in step.levels] == [lvl.name() for lvl in PAPER.levels]
    assert step.xdot.shape == x.shape and step.levels[0].met   # stance met; 12 features on 6 DOF: vision is not
    assert not step.met


def test_the_first_step_sets_the_references_to_hold_stance_and_image():
    rob = robot("titan8")
    state = wbc.State.standing(rob)
    sc = wbc.load_scenario()
    pts = target_plate(rob, state.q, sc)
    ctl = wbc.Controller(rob, PAPER)
    assert ctl.x_d is None and ctl.l_d is None and ctl.n_points is None
    step = ctl.step(state, wbc.Measurement(points=pts))
    np.testing.assert_allclose(ctl.x_d, Kinematics(rob).snapshot(state.q, pts).x, atol=1e-9)
    np.testing.assert_allclose(ctl.l_d, pairwise(state.footholds), atol=1e-12)
    assert ctl.n_points == pts.shape[0]
    assert np.abs(step.u).max() < 1e-9 and step.met   # nothing to correct yet


def test_a_loop_of_steps_is_the_simulated_run():
    """The user's loop (State, Controller, Measurement) reproduces wbc.run with a perfect camera,
    no latency and no saturation, step for step."""
    rob = robot("titan8")
    sc = replace(wbc.load_scenario(), latency_frames=0, plant=replace(wbc.load_scenario().plant, velocity_saturation=False)).with_duration(1.0)
    stack = sc.stack << JointVelocityLimits(name="vmax", limit=0.5)
    sc = sc.with_stack(stack)
    logged = run(rob, sc, "hqp")
    state = wbc.State.standing(rob)
    rest = target_plate(rob, state.q, sc)
    ctl = wbc.Controller(rob, stack, "hqp", dt=sc.dt)
    for k in range(sc.steps + 1):
        np.testing.assert_allclose(state.q, logged.q[k], atol=1e-9)
        step = ctl.step(state, wbc.Measurement(points=sc.motion.points(rest, k * sc.dt)))
        assert within(step.u, logged.u[k], 1e-8)
        state.integrate(step.u, sc.dt)
    assert np.abs(logged.u).max() > 0.05   # the target moved and the robot followed it


def test_bad_steps_and_states_are_one_line_errors():
    rob = robot("titan8")
    state = wbc.State.standing(rob)
    pts = target_plate(rob, state.q, wbc.load_scenario())
    ctl = wbc.Controller(rob, PAPER)
    with pytest.raises(InputError, match="the first measurement misses features"):
        ctl.step(state, wbc.Measurement(np.full(4 * pts.shape[0], np.nan), points=pts))
    ctl.step(state, wbc.Measurement(points=pts))
    with pytest.raises(InputError, match="2 target points: expected 3"):
        ctl.step(state, wbc.Measurement(points=pts[:2]))
    with pytest.raises(InputError, match="5 measured features: expected 12"):
        ctl.step(state, wbc.Measurement(np.zeros(5), points=pts))
    with pytest.raises(InputError, match=r"Measurement.points of shape \(3,\)"):
        wbc.Measurement(points=np.zeros(3))
    with pytest.raises(InputError, match=r"State.q of shape \(5,\): expected 19 finite numbers"):
        wbc.State(rob, np.zeros(5), state.footholds)
    with pytest.raises(InputError, match=r"State.footholds of shape \(3, 3\): expected \(4, 3\)"):
        wbc.State(rob, state.q, state.footholds[:3])
    with pytest.raises(InputError, match=r"integrate: u of shape \(3,\): expected 12"):
        state.integrate(np.zeros(3), 0.03)
    with pytest.raises(InputError, match="integrate: dt = -1"):
        state.integrate(np.zeros(12), -1)
    with pytest.raises(InputError, match="solver 'qp'"):
        wbc.Controller(rob, PAPER, "qp")
    with pytest.raises(InputError, match="a state of robot 'solo12'"):
        ctl.step(wbc.State.standing(robot("solo12")), wbc.Measurement(points=pts))


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_a_steps_solution_stays_that_steps_after_the_next(solver):
    """A step's solution is built from copies of that step's outputs (its reports when first
    read): a later step changes neither its command nor its levels, and each equals a solve of
    its own state alone."""
    rob = robot("titan8")
    q1, pts = random_state(rob, 3)
    q2 = q1.copy()
    q2[7:] += np.linspace(-0.05, 0.05, rob.n_joints)
    ctl = wbc.Controller(rob, PAPER, solver)
    s1 = wbc.State(rob, q1, Kinematics(rob).feet_world(q1))
    s2 = wbc.State(rob, q2, Kinematics(rob).feet_world(q2))
    x1 = Kinematics(rob).snapshot(q1, pts).x + 3.0
    first = ctl.step(s1, wbc.Measurement(points=pts))   # the references: this state's
    one = ctl.step(s1, wbc.Measurement(x1, points=pts))
    u1 = one.u.copy()
    two = ctl.step(s2, wbc.Measurement(Kinematics(rob).snapshot(q2, pts).x, points=pts))
    assert not np.allclose(two.u, u1)
    np.testing.assert_array_equal(one.u, u1)
    alone = wbc.Controller(rob, PAPER, solver, x_d=ctl.x_d, l_d=ctl.l_d).step(s1, wbc.Measurement(x1, points=pts))
    np.testing.assert_array_equal(one.u, alone.u)
    assert [(lv.residual, lv.met, lv.status) for lv in one.levels] == \
        [(lv.residual, lv.met, lv.status) for lv in alone.levels]
    assert first.met and np.array_equal(one.xdot, alone.xdot)


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_a_held_solution_keeps_its_step_through_raw_calls_and_its_controllers_end(solver):
    """A step's outputs are copied only when read or when the controller is about to overwrite
    them (wbc/kernel/src/controller.hpp, lazy_outputs): a solution held across raw compiled
    calls, and one that outlives its controller, still reads its own step; one read first
    reads the same."""
    rob = robot("titan8")
    q1, pts = random_state(rob, 11)
    q2 = q1.copy()
    q2[7:] += 0.04
    state = wbc.State(rob, q1, Kinematics(rob).feet_world(q1))
    x = Kinematics(rob).snapshot(q1, pts).x + 2.0

    def reading(sol):
        return sol.u.tolist(), sol.xdot.tolist(), [(lv.residual, lv.violation, lv.met, lv.status) for lv in sol.levels]

    ctl = wbc.Controller(rob, PAPER, solver, x_d=Kinematics(rob).snapshot(q1, pts).x)
    read_first = reading(ctl.step(state, wbc.Measurement(x, points=pts)))
    held = ctl.step(state, wbc.Measurement(x, points=pts))
    ctl.sense_and_solve(q2, pts, x - 5.0)              # a raw call overwrites the buffers
    assert not np.allclose(ctl.u, held.u) and reading(held) == read_first
    kept = ctl.step(state, wbc.Measurement(x, points=pts))
    del ctl                                            # the controller ends before its solution is read
    assert reading(kept) == read_first


def test_references_set_between_steps_take_effect_at_the_next_step():
    """x_d and l_d set on the controller (or by the raw set_references) are those of the next
    step: a controller stepped once, then given new references, answers as one built with them."""
    rob = robot("titan8")
    q, pts = random_state(rob, 5)
    state, meas = wbc.State(rob, q, Kinematics(rob).feet_world(q)), wbc.Measurement(points=pts)
    snap = Kinematics(rob).snapshot(q, pts)
    ctl = wbc.Controller(rob, PAPER)
    ctl.step(state, meas)
    ctl.l_d = snap.l * 1.01
    ctl.set_target(snap.x + 5.0)
    fresh = wbc.Controller(rob, PAPER, x_d=snap.x + 5.0, l_d=snap.l * 1.01)
    np.testing.assert_array_equal(ctl.step(state, meas).u, fresh.step(state, meas).u)
    ctl.set_references(snap.x, snap.l, state.footholds, 0.033)   # raw: the next step sets its own again
    np.testing.assert_array_equal(ctl.step(state, meas).u, fresh.step(state, meas).u)
    with pytest.raises(ValueError, match="read-only"):   # an edit in place would never reach the kernel
        ctl.x_d[0] += 1.0


def test_integrate_works_in_place_and_takes_what_a_user_hands_it():
    rob = robot("titan8")
    state = wbc.State.standing(rob)
    q = state.q
    u = np.linspace(-0.2, 0.2, 2 * rob.n_joints)[::2]    # a strided view
    state.integrate(u, 0.01)
    assert state.q is q and not np.array_equal(q, rob.q_neutral)
    expected = wbc.State.standing(rob).integrate(u.copy(), 0.01).q
    np.testing.assert_array_equal(state.q, expected)
    state.q = list(rob.q_neutral)                        # replaced by a list
    np.testing.assert_array_equal(state.integrate(u, 0.01).q, expected)
    before = state.at_limit
    state.integrate(np.full(rob.n_joints, 1e3), 0.1)
    assert before.sum() == 0 and state.at_limit.all()    # at_limit is the last step's, copied out
    with pytest.raises(InputError, match=r"u\[2\] = nan: expected a finite number"):
        state.integrate(np.where(np.arange(rob.n_joints) == 2, np.nan, 0.0), 0.01)


def test_a_measurement_of_lists_or_other_types_is_converted_and_checked_alike():
    """Arrays of doubles in C order are checked in one compiled call; lists, float32, 2-D
    features and strided arrays are converted first and checked the same."""
    good = wbc.Measurement(np.arange(4.0), points=np.ones((2, 3)))
    for features, points in (([0.0, 1.0, 2.0, 3.0], [[1.0] * 3] * 2), (np.arange(4, dtype=np.float32), None),
                             (np.arange(4.0).reshape(2, 2), np.ones((3, 2)).T),
                             (np.arange(8.0)[::2] * 0 + np.arange(4.0), np.ones((2, 3)))):
        m = wbc.Measurement(features, points=points)
        assert m.features.dtype == np.float64 and m.features.flags.c_contiguous and m.features.ndim == 1
        np.testing.assert_array_equal(m.features, good.features)
        assert m.points is None or (m.points.shape[1] == 3 and m.points.flags.c_contiguous)
    with pytest.raises(InputError, match=r"Measurement.features\[1\] = inf"):
        wbc.Measurement([0.0, np.inf])
    with pytest.raises(InputError, match=r"Measurement.points of shape \(2, 2\)"):
        wbc.Measurement(points=[[0.0, 1.0], [2.0, 3.0]])


@pytest.mark.parametrize("bad", [np.inf, -np.inf, 1e151, -1e200])
def test_infinite_and_absurd_features_are_refused_by_name_and_missing_ones_kept(bad):
    kept = np.array([1e150, 3.0, np.nan, -1e150])
    np.testing.assert_array_equal(wbc.Measurement(kept).features, kept)
    message = rf"Measurement.features\[2\] = {re.escape(str(bad))}: expected finite pixels within \+-1e\+150"
    with np.errstate(over="ignore"), pytest.raises(InputError, match=message):
        wbc.Measurement(np.array([np.nan, 1.0, bad, 1.0]))


def test_a_pixels_only_step_takes_its_points_from_the_pixels_once_for_any_state(monkeypatch):
    """A step from pixels alone triangulates once, also when the state's arrays were replaced by
    lists (the compiled call refuses those; the step converts them and does not triangulate
    again: a point's depth fallback would be counted twice); the answer is the array state's."""
    from wbc.core.depth import PointsFromPixels

    rob = robot("titan8")
    q, pts = random_state(rob, 6)
    state = wbc.State(rob, q, Kinematics(rob).feet_world(q))
    x = Kinematics(rob).snapshot(q, pts).x
    ctl = wbc.Controller(rob, PAPER, x_d=x + 2.0)
    expected = ctl.step(state, wbc.Measurement(x)).u.copy()
    calls = []
    original = PointsFromPixels.points
    monkeypatch.setattr(PointsFromPixels, "points", lambda self, q, x: calls.append(1) or original(self, q, x))
    state.footholds = state.footholds.tolist()
    np.testing.assert_array_equal(ctl.step(state, wbc.Measurement(x)).u, expected)
    assert len(calls) == 1
