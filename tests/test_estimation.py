"""On-line image-Jacobian estimation: the estimators on linear maps, their guards, the base
motion they learn from, and J_xp's convention against finite differences of the image."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

from conftest import random_state, robot
from oracles import Kinematics
from wbc.core.controller import solve_at
from wbc.lab.estimation import JacobianEstimator, base_motion, exploration_twist, relative_error
from wbc.core.kinematics import with_base_pose


def linear_map(seed, m=12):
    rng = np.random.default_rng(seed)
    theta = rng.normal(scale=300.0, size=(m, 6))
    return rng, theta


def regressors(rng, n):
    """Full-rank excitation: second differences of base motions of a few mm and mrad."""
    return rng.normal(scale=3e-3, size=(n, 6))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), method=st.sampled_from(["broyden", "rls"]))
def test_the_estimators_recover_a_linear_map_from_full_rank_excitation(seed, method):
    rng, theta = linear_map(seed)
    est = JacobianEstimator(theta * rng.uniform(0.0, 2.0, theta.shape), method, forgetting=0.9,
                            min_excitation=0.0, gate_px=np.inf)
    for phi in regressors(rng, 400 if method == "rls" else 3000):
        assert est.update(theta @ phi, phi)
    assert relative_error(est.theta, theta) <= 1e-9


def test_rls_without_forgetting_is_least_squares_and_broyden_moves_only_along_the_step():
    rng, theta = linear_map(5)
    est = JacobianEstimator(np.zeros_like(theta), "broyden", min_excitation=0.0, gate_px=np.inf)
    phi = regressors(rng, 1)[0]
    est.update(theta @ phi, phi)
    np.testing.assert_allclose(est.theta @ phi, theta @ phi, rtol=1e-12)    # the secant condition
    other = np.linalg.svd(phi[None, :])[2][1:]                               # directions orthogonal to phi
    np.testing.assert_allclose(est.theta @ other.T, 0.0, atol=1e-9)
    rls = JacobianEstimator(np.zeros_like(theta), "rls", forgetting=1.0, min_excitation=0.0, gate_px=np.inf)
    Phi = regressors(rng, 30)
    noisy = Phi @ theta.T + rng.normal(scale=0.5, size=(30, theta.shape[0]))
    for phi, dy in zip(Phi, noisy):
        rls.update(dy, phi)
    lstsq = np.linalg.lstsq(Phi, noisy, rcond=None)[0].T
    assert relative_error(rls.theta, lstsq) <= 1e-5     # the prior P0 = 1e10 I, forgotten by nothing


def test_the_guards_skip_small_motions_outliers_and_missing_features():
    rng, theta = linear_map(9)
    est = JacobianEstimator(theta.copy(), "rls", min_excitation=1e-4, gate_px=5.0)   # |phi| ~ 7e-3
    phi = regressors(rng, 1)[0]
    assert not est.update(theta @ (1e-3 * phi), 1e-3 * phi) and est.skipped == 1
    np.testing.assert_array_equal(est.theta, theta)
    dy = theta @ phi + 1.0           # every row off by 1 px
    dy[0] += 100.0                   # an outlier
    dy[1] = np.nan                   # not measured
    assert est.update(dy, phi)
    np.testing.assert_array_equal(est.theta[:2], theta[:2])
    assert np.all(np.abs(est.theta[2:] - theta[2:]).max(axis=1) > 0)


@pytest.mark.parametrize("seed", range(5))
def test_base_motion_is_the_ground_frame_twist_times_dt(seed):
    rob = robot("titan8")
    q, _ = random_state(rob, seed)
    rng = np.random.default_rng(seed)
    v_world, w_world = rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.3
    dt = 1e-4
    R = pin.XYZQUATToSE3(q[:7]).rotation
    v = np.zeros(rob.model.nv)
    v[:3], v[3:6] = R.T @ v_world, R.T @ w_world    # Pinocchio's free flyer: the base frame's
    q2 = pin.integrate(rob.model, q, v * dt)
    dp = base_motion(q, q2)
    np.testing.assert_allclose(dp[3:], w_world * dt, atol=1e-14)
    # SE(3)'s exponential bends the path by O(|w| dt): the translation to first order
    np.testing.assert_allclose(dp[:3], v_world * dt, atol=np.linalg.norm(w_world) * dt * np.abs(v_world * dt).max())


@pytest.mark.parametrize("name", ["titan8", "solo12"])
@pytest.mark.parametrize("seed", range(10))
def test_J_xp_predicts_the_image_change_of_a_base_motion(name, seed):
    """Central differences: x(q + dp) - x(q - dp) = 2 J_xp dp + O(|dp|^3), the base moved by the
    ground-frame motion dp the estimator learns from, the joints unchanged."""
    rob = robot(name)
    q, pts = random_state(rob, seed)
    kin = Kinematics(rob)
    snap = kin.snapshot(q, pts)
    rng = np.random.default_rng(seed)
    dp = rng.normal(size=6) * 1e-5
    R, p = snap.R, snap.p

    def moved(sign):
        M = pin.SE3(pin.exp3(sign * dp[3:]) @ R, p + sign * dp[:3])
        return with_base_pose(q, M.rotation, M.translation)

    dx = kin.snapshot(moved(1.0), pts).x - kin.snapshot(moved(-1.0), pts).x
    np.testing.assert_allclose(base_motion(moved(-1.0), moved(1.0)), 2 * dp, rtol=1e-6, atol=1e-12)
    scale = np.abs(dx).max()
    assert np.abs(dx - 2 * snap.J_xp @ dp).max() <= 1e-5 * scale


def exploration_path(dt, duration, amplitude, steps):
    """The base's displacement (steps + 1, 6) under the exploration alone, m and rad."""
    twist = np.array([exploration_twist(k * dt, dt, duration, amplitude) for k in range(steps)])
    return np.vstack((np.zeros(6), np.cumsum(twist * dt, axis=0)))


def test_the_exploration_moves_one_base_direction_out_and_back_at_a_time_then_stops():
    dt, T, a = 0.033, 1.0, 0.001
    p = exploration_path(dt, T, a, 40)
    np.testing.assert_allclose(p[1:31:2], a * np.eye(6)[np.arange(15) % 6], atol=1e-15)   # out
    np.testing.assert_allclose(p[0:31:2], 0.0, atol=1e-15)   # and back, at every test motion's end
    assert not np.diff(p[30:], axis=0).any()            # fifteen whole test motions in 1 s, then nothing
    d2p = np.diff(p, 2, axis=0)
    assert np.linalg.matrix_rank(d2p[:11]) == 6         # one cycle excites every base direction
    assert np.abs(d2p[:28]).max(axis=1).min() >= a - 1e-15   # every second difference of it counts
    # a duration that ends inside a test motion ends with the last whole one: the base left in place
    np.testing.assert_allclose(exploration_path(dt, 3 * dt, a, 6)[-1], 0.0, atol=1e-15)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), amplitude=st.floats(1e-4, 1e-2))
def test_broyden_on_the_exploration_converges_to_a_linear_map(seed, amplitude):
    """The exploration's own regressors (its second differences, repeated cycles of it) excite
    every direction often enough for Broyden's secant steps to converge to a linear map."""
    rng, theta = linear_map(seed)
    est = JacobianEstimator(theta * rng.uniform(-1.0, 3.0, theta.shape), "broyden",
                            min_excitation=0.0, gate_px=np.inf)
    d2p = np.diff(exploration_path(0.033, 100.0, amplitude, 400), 2, axis=0)
    for phi in d2p:
        assert est.update(theta @ phi, phi)
    assert relative_error(est.theta, theta) <= 1e-9


def test_an_estimate_counts_as_excited_once_every_direction_was():
    rng, theta = linear_map(4)
    est = JacobianEstimator(np.zeros_like(theta), "rls", min_excitation=1e-3, gate_px=np.inf)
    for i in range(6):
        assert not est.excited
        phi = 2e-3 * np.eye(6)[i] + 1e-4 * rng.normal(size=6)
        est.update(theta @ phi, phi)
    assert est.excited
    weak = JacobianEstimator(np.zeros_like(theta), "rls", min_excitation=1e-3, gate_px=np.inf)
    for phi in 1.5e-3 * np.eye(6)[:5]:
        weak.update(theta @ phi, phi)
    weak.update(theta @ np.full(6, 5e-4), np.full(6, 5e-4))   # |phi| above the guard, little along the sixth
    assert weak.updates == 6 and not weak.excited


def test_the_controller_uses_the_image_jacobian_it_is_given():
    """Given the model's own J_xp the command is the model's; given another, the vision rows are
    the other's (J_xr = J_xp J_rp^+) and the stance rows are untouched."""
    import wbc
    from conftest import PAPER, measured_state

    rob = robot("titan8")
    snap, state, meas = measured_state(rob, 3, noise_px=3.0)
    plain = wbc.Controller(rob, PAPER, "hqp", x_d=snap.x, l_d=snap.l * 1.001)
    u_model = plain.step(state, meas).u
    given = wbc.Controller(rob, PAPER, "hqp", x_d=snap.x, l_d=snap.l * 1.001, n_points=meas.points.shape[0])
    given.set_image_jacobian(np.ascontiguousarray(snap.J_xp))
    np.testing.assert_allclose(given.step(state, meas).u, u_model, atol=1e-10 * max(1.0, np.abs(u_model).max()))
    given.set_image_jacobian(np.ascontiguousarray(2.0 * snap.J_xp))
    twice = given.step(state, meas)
    np.testing.assert_allclose(given.snapshot()["J_xr"], 2.0 * snap.J_xr, rtol=1e-10, atol=1e-9)
    assert np.abs(twice.u - u_model).max() > 1e-3 and twice.levels[0].met
    given.set_image_jacobian(None)
    np.testing.assert_allclose(given.step(state, meas).u, u_model, atol=1e-10 * max(1.0, np.abs(u_model).max()))
    with pytest.raises(ValueError, match="J_xp rows has 5 values, expected 12"):
        given.set_image_jacobian(np.zeros((5, 6)))


@pytest.fixture(scope="module")
def miscalibrated():
    import wbc
    from wbc.lab.scenario import load_scenario
    from wbc.lab.sim import run

    rob = wbc.load_robot("titan8")
    return {name: run(rob, load_scenario(name), "analytic")
            for name in ("sway_horizontal", "sway_miscalibrated", "sway_miscalibrated_rls",
                         "sway_miscalibrated_broyden", "sway_miscalibrated_exploration")}


@pytest.mark.slow
def test_on_a_badly_calibrated_rig_the_estimators_restore_the_sway(miscalibrated):
    """Focal x 2, cameras turned 15 deg and moved 3 cm: the fixed model's ratio is more than twice
    the calibrated one's (its depths, triangulated through the wrong cameras, are wrong too: the
    body swings harder than the target moves and the stance gives); RLS and Broyden from the wrong model bring it to <= 0.15 with J_xp within
    15 % of the truth's after two sway cycles; from no model at all (exploration) to <= 0.2,
    converged."""
    import wbc

    calibrated = wbc.summarize(miscalibrated["sway_horizontal"])["peak_ratio"]
    fixed = wbc.summarize(miscalibrated["sway_miscalibrated"])
    assert fixed["peak_ratio"] > 2 * calibrated
    for name, bar in (("sway_miscalibrated_rls", 0.15), ("sway_miscalibrated_broyden", 0.15),
                      ("sway_miscalibrated_exploration", 0.2)):
        res = miscalibrated[name]
        s = wbc.summarize(res)
        assert s["peak_ratio"] <= bar and s["verdict"]["passed"], name   # the feet within 1 mm
        assert res.jacobian_error[-1, 0] <= 0.15 and res.jacobian_error.shape == (res.t.size, 1)
        assert res.jacobian.shape == (res.t.size, 12, 6)
        late = res.t >= 7.0   # the second cycle: as good as the calibrated law
        e = np.linalg.norm(res.x_image[late, :2] - res.x_d[:2], axis=1).max()
        e_cal = np.linalg.norm(miscalibrated["sway_horizontal"].x_image[late, :2] - res.x_d[:2], axis=1).max()
        assert e <= 1.1 * e_cal, name


def test_estimation_keys_are_checked():
    from wbc.base import schema
    from wbc.base.errors import InputError
    from wbc.lab.estimation import Estimation

    with pytest.raises(InputError, match=r"e.method = 'kalman': expected one of broyden, rls"):
        schema.read(Estimation, {"method": "kalman"}, "e")
    with pytest.raises(InputError, match="e.forgetting = 1.5: expected a number in"):
        schema.read(Estimation, {"method": "rls", "forgetting": 1.5}, "e")
    with pytest.raises(InputError, match=r"Estimation.step = 2.0: expected a number in \(0, 1\]"):
        Estimation(step=2.0)
    cfg = schema.read(Estimation, {"method": "rls", "start": "exploration"}, "e")
    assert (cfg.exploration_s, cfg.exploration_amplitude) == (1.0, 0.001) and cfg.enabled


def test_wbc_variants_of_a_miscalibrated_rig_compares_the_estimators(tmp_path):
    import io
    import json
    from contextlib import redirect_stdout

    from wbc.app.cli import main

    with redirect_stdout(io.StringIO()):
        assert main(["variants", "--scenario", "sway_miscalibrated", "--out", str(tmp_path)]) == 0
    v = json.loads((tmp_path / "variants.json").read_text())["variants"]
    assert list(v) == ["feedback", "feed-forward", "Broyden", "RLS", "RLS from exploration"]
    # the fixed wrong model's error is the model's (README: 117.8 %), not left out
    assert v["feedback"]["jacobian_of"] == "model" and v["feedback"]["jacobian_error_end"] > 0.5
    assert v["RLS"]["jacobian_of"] == "estimate"
    for label in ("Broyden", "RLS"):
        assert v[label]["jacobian_error_end"] <= 0.15 and v[label]["peak_ratio"] < v["feedback"]["peak_ratio"]
    assert (tmp_path / "variants.png").is_file()


def test_a_step_state_carries_the_estimated_jacobian_the_law_used():
    """Solving a logged step again (solve_at(solver, stack, state), as `wbc compare` does) gives the
    law's own command: the state carries the estimate, and without it the model's is used."""
    from dataclasses import replace

    import wbc
    from wbc.lab.scenario import load_scenario
    from wbc.lab.sim import Simulation
    from wbc.core.solvers import ClosedForm

    sc = load_scenario("sway_miscalibrated_rls")
    sim = Simulation(wbc.load_robot("titan8"), sc, "analytic")
    for k in range(40):
        st = sim.step(k, context=True)
        sim.advance(st)
    assert st.state.J_xp is not None and not np.allclose(st.state.J_xp, st.jacobian * 0)
    law = ClosedForm(rtol=sc.rank_rtol, leg_singular_rtol=sc.leg_singular_rtol)
    again = solve_at(law, sc.stack, st.state).u
    np.testing.assert_allclose(again, st.solution.u, atol=1e-12 * max(1.0, np.abs(st.solution.u).max()))
    model = solve_at(law, sc.stack, replace(st.state, J_xp=None)).u
    assert np.abs(model - st.solution.u).max() > 1e-3
