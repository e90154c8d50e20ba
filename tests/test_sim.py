"""The closed-chain simulator, the target motion, the sensing latency and the swaying runs."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_state, robot
from oracles import Kinematics, kabsch, rank_pinv
from wbc.core.kinematics import base_pose
from wbc.lab.scenario import load_scenario
from wbc.lab.sim import run
from wbc.core.state import State


@pytest.mark.parametrize("seed", range(20))
def test_kabsch_recovers_a_rigid_transform(seed):
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(5, 3))
    R = pin.exp3(rng.normal(size=3))
    p = rng.normal(size=3)
    R_fit, p_fit = kabsch(r, r @ R.T + p)
    np.testing.assert_allclose(R_fit, R, atol=1e-12)
    np.testing.assert_allclose(p_fit, p, atol=1e-12)


@pytest.mark.parametrize("name", ["titan8", "solo12"])
@pytest.mark.parametrize("seed", range(10))
def test_base_fit_puts_consistent_feet_on_their_footholds_with_zero_slip(name, seed):
    """Joint angles whose feet are a rigid image of the footholds: the fit finds that base pose
    and reports no slip (integration drift can never show up as slip)."""
    rob = robot(name)
    q, _ = random_state(rob, seed)
    kin = Kinematics(rob)
    R_true, p_true = base_pose(q)
    start = rob.q_neutral.copy()
    start[7:] = q[7:]
    state = State(rob, start, kin.feet_world(q)).refit()
    fitted, slip = state.q, state.slip
    R, p = base_pose(fitted)
    np.testing.assert_allclose(R, R_true, atol=1e-12)
    np.testing.assert_allclose(p, p_true, atol=1e-12)
    assert np.abs(slip).max() < 1e-12


def test_sway_motion_profile():
    m = load_scenario().motion
    assert m.duration == pytest.approx(14.0)
    t = np.linspace(0, 14, 2801)
    y = np.array([m.offset(tk)[1] for tk in t])
    assert y.max() == pytest.approx(0.07, abs=1e-9) and y.min() == pytest.approx(-0.07, abs=1e-9)
    # left at 1.75 s and 8.75 s, right at 5.25 s and 12.25 s, back at rest every 3.5 s
    for tk, want in [(1.75, 0.07), (5.25, -0.07), (8.75, 0.07), (12.25, -0.07), (3.5, 0), (7, 0), (14, 0)]:
        assert m.offset(tk)[1] == pytest.approx(want, abs=1e-12)
    # smooth: no jump in position or velocity
    v = np.diff(y) / np.diff(t)
    assert np.abs(np.diff(v)).max() < 0.01
    assert np.abs(v).max() == pytest.approx(0.07 * np.pi / 3.5, rel=1e-3)


@pytest.mark.parametrize("latency", [0, 1, 3])
def test_the_law_sees_the_image_of_latency_frames_ago(latency):
    sc = replace(load_scenario(), latency_frames=latency, duration=1.0)
    res = run(robot("titan8"), sc)
    k = np.arange(res.t.size)
    np.testing.assert_array_equal(res.x, res.x_image[np.maximum(k - latency, 0)])


def test_a_thousand_steps_from_flat_ground_without_a_jump_in_u():
    """docs/method.md's trap: a naive eq. 14 ran 24 steps, then gave ~1e6 rad/s in one step."""
    sc = load_scenario()
    sc = replace(sc, motion=replace(sc.motion, pattern=sc.motion.pattern * 3), duration=42.0)
    res = run(robot("titan8"), sc)
    assert res.t.size >= 1000
    assert np.all(np.isfinite(res.u))
    kin = Kinematics(robot("titan8"))
    ranks = {rank_pinv(kin.distances(kin.foot_positions_base(q))[1], 1e-3).rank for q in res.q[::10]}
    assert ranks == {5}  # the feet stay coplanar: J_lr of rank 2n - 3 throughout
    du = np.abs(np.diff(res.u, axis=0)).max()
    assert du < 0.1 * np.abs(res.u).max()
    assert np.abs(res.u).max() < robot("titan8").velocity_limit.min()


@pytest.mark.parametrize("name", ["titan8", "solo12"])
def test_sway_meets_the_papers_bars(name):
    """Default scenario, one frame of latency: ratio <= 0.15, stance <= 0.5 mm, slip <= 1 mm."""
    from wbc.lab.log import summarize

    rob = robot(name)
    s = summarize(run(rob, load_scenario()))
    assert s["all_finite"]
    assert s["peak_ratio"] <= 0.15
    assert s["still_error_peak_px"] > 15.0  # the target really moves in the image
    assert s["stance_error_max_m"] <= 0.5e-3
    assert s["foot_slip_max_m"] <= 1e-3
    assert s["u_over_limit_max"] <= 1.0
    assert s["damped_steps"] == 0


@pytest.mark.parametrize("name", ["go1", "anymal"])
def test_sway_runs_on_other_quadrupeds(name):
    from wbc.lab.log import summarize

    s = summarize(run(robot(name), load_scenario()))
    assert s["all_finite"] and s["peak_ratio"] <= 0.15 and s["foot_slip_max_m"] <= 1e-3


@pytest.mark.parametrize("compiled", [True, False])
def test_the_error_figures_are_of_the_true_projection_not_the_held_frames(tmp_path, compiled):
    """A camera of one frame in 10 s over a 3 s run: the law is given its first image only, so
    the robot never moves while the target's image does. The logged x_true is the true
    projection at every step (the oracle's, from the logged q and targets), on the compiled
    world and step by step; the summary's figures come from it (peak ratio 1: no better than
    standing still), the held frames' own beside them (0 px), and `--check` fails."""
    import wbc
    from wbc.app.cli import main
    from wbc.lab.log import summarize

    path = tmp_path / "slow_camera.toml"
    path.write_text('extends = "sway_horizontal"\n[sensing]\nframe_period = 10.0\n[timing]\nduration = 3.0\n')
    sc = load_scenario(str(path))
    seen = []
    res = run(wbc.load_robot(sc.robot), sc, observe=None if compiled else lambda k, step: seen.append(k))
    assert bool(seen) != compiled
    oracle = Kinematics(res.robot)
    for k in range(0, res.t.size, 7):
        np.testing.assert_allclose(res.x_true[k], oracle.project_points(res.q[k], res.targets[k]), rtol=0, atol=1e-9)
    s = summarize(res)
    assert s["peak_ratio"] == pytest.approx(1.0, rel=1e-12) and s["error_peak_px"] == pytest.approx(19.6, rel=1e-3)
    assert s["frame_error_peak_px"] == 0.0 and not s["verdict"]["passed"]
    assert main(["sway", "--scenario", str(path), "--check", "--out", str(tmp_path / "o"), "--json"]) == 1
