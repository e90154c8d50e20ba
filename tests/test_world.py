"""The simulated world's per-step work in the kernel (wbc/kernel/src/world.hpp, pixels.hpp): the
camera's measurement, the gate and the law's points from its pixels against their numpy oracles
(tests/oracles.py), and the compiled run (KinematicRun) against the same run stepped in Python."""

from __future__ import annotations

import os
import warnings
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import robot
from oracles import GateOracle, PointsOracle, measure_oracle
from wbc.core.depth import PointsFromPixels
from wbc.core.kinematics import Kinematics
from wbc.lab.faults import FootSlide
from wbc.lab.log import log_layout
from wbc.lab.scenario import load_scenario
from wbc.lab.sensing import Camera, Gate, ScheduledDropout, SensingModel
from wbc.lab.sim import RunStopped, Simulation, run

CI = os.environ.get("CI") == "true"
PROPERTY = settings(max_examples=60, deadline=None, derandomize=CI)


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), noise=st.sampled_from([0.0, 0.7]), outliers=st.sampled_from([0.0, 0.2]),
       dropout=st.sampled_from([0.0, 0.3]), rounded=st.booleans())
def test_the_camera_measures_as_its_oracle(seed, noise, outliers, dropout, rounded):
    """Every image's measurement equals the oracle's for the same draws: the bounds (points
    thrown around and beyond the image), the offsets, the rounding, the missing points."""
    rob = robot("titan8")
    model = SensingModel(noise_px=noise, outlier_rate=outliers, dropout=dropout, round_pixels=rounded, seed=seed % 1000,
                         target_lost=((0.2, 0.3),), dropouts=(ScheduledDropout(0.1, 0.4, points=(1,), cameras=("left",)),))
    cam, twin = Camera(model, rob, 3), Camera(model, rob, 3)   # twin: the same random stream, for the draws
    rng = np.random.default_rng(seed)
    for t in (0.0, 0.15, 0.25, 0.5):
        x = rng.uniform(-50, 700, cam.rows * 2)
        offset, missing = twin.draw(t)
        np.testing.assert_array_equal(cam.measure(t, x), measure_oracle(x, cam.size, offset, missing, rounded))


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), gate=st.sampled_from([None, 3.0, 12.0]), reacquire=st.integers(1, 4))
def test_the_gate_accepts_and_rejects_as_its_oracle(seed, gate, reacquire):
    """Sequences of measurements with jumps, losses and predicted motions: the kernel's gate
    gives the oracle's measurements and rejection count, to the last bit."""
    rng = np.random.default_rng(seed)
    m = 8
    kernel, oracle = Gate(SensingModel(gate_px=gate, gate_reacquire=reacquire), m), GateOracle(m, gate, reacquire)
    x = rng.uniform(0, 100, m)
    for _ in range(30):
        x = x + rng.normal(0, 2, m) + (rng.random(m) < 0.1) * rng.normal(0, 30, m)
        seen = x.copy()
        seen.reshape(-1, 2)[rng.random(m // 2) < 0.2] = np.nan
        np.testing.assert_array_equal(kernel.accept(seen), oracle.accept(seen))
        dx = rng.normal(0, 1, m)
        kernel.predict(dx)
        oracle.predict(dx)
    assert kernel.rejected == oracle.rejected


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), policy=st.sampled_from(["triangulated", "desired", 0.9]))
def test_the_points_from_pixels_are_the_oracles_through_every_fallback(seed, policy):
    """Random configurations and target points, features dropped at random (points seen by two
    cameras, one, none) and a step with parallel rays: the kernel's points, depths and fallback
    counts are the oracle's, relative to the scale of the points (1e-9)."""
    rob = robot("titan8")
    rng = np.random.default_rng(seed)
    kin = Kinematics(rob, 3)
    q0 = rob.q_neutral.copy()
    pts0 = np.array([[0.6, 0.0, 0.3], [0.6, 0.1, 0.35], [0.6, -0.1, 0.25]]) + q0[:3]
    depth_d = kin.depths(q0, pts0)
    law, oracle = PointsFromPixels(rob, 3, policy, depth_d), PointsOracle(rob, 3, policy, depth_d)
    x0 = kin.image(q0, pts0)
    law.points(q0, x0), oracle.points(q0, x0)   # a first complete measurement: every point has a good one
    for _ in range(6):
        q = q0.copy()
        q[:3] += rng.normal(0, 0.01, 3)
        pts = pts0 + rng.normal(0, 0.03, (3, 3))
        x = kin.image(q, pts)
        x.reshape(-1, 2)[rng.random(x.size // 2) < 0.35] = np.nan
        got, want = law.points(q, x), oracle.points(q, x)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
        np.testing.assert_allclose(law.depth, oracle.depth, rtol=0, atol=1e-9 * np.abs(oracle.depth).max())
    assert law.fallbacks == oracle.fallbacks


def _variants():
    """Scenarios the kernel runs, chosen to take every branch of the compiled world."""
    base = load_scenario()
    noisy = replace(base, duration=3.0, latency_frames=2, sensing=SensingModel(
        noise_px=0.5, outlier_rate=0.03, outlier_px=30.0, dropout=0.05, round_pixels=True, gate_px=12.0,
        gate_reacquire=3, frame_period=0.066, seed=7, target_lost=((1.0, 1.3),),
        dropouts=(ScheduledDropout(1.6, 2.2, points=(0,), cameras=("left",)),)))
    pushed = replace(base, duration=4.0, faults=replace(base.faults, foot_slides=(
        FootSlide(time=1.0, foot=2, offset=(0.01, 0.0, 0.0)), FootSlide(time=2.5, foot=3, offset=(0.0, -0.008, 0.0)))))
    return {"sway": base, "noisy, gated, late, slow camera": noisy, "two feet pushed": pushed,
            "joint limits": load_scenario("sway_limits"), "field of view": load_scenario("fov_edge"),
            "miscalibrated": replace(load_scenario("sway_miscalibrated"), duration=3.0)}


VARIANTS = _variants()


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
@pytest.mark.parametrize("name", list(VARIANTS))
def test_the_compiled_run_is_the_step_by_step_run(name, solver):
    """The kernel's run (no observer) and the Python loop around the compiled law (an observer
    forces it) give the same log: every array, relative to its scale, to 1e-9 (booleans and
    counts exactly), the same gate rejections and depth fallbacks."""
    scenario, rob = VARIANTS[name], robot("titan8")
    assert Simulation(rob, scenario, solver, ignore_inequalities=True).compiled
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fast = run(rob, scenario, solver, ignore_inequalities=True)
        slow = run(rob, scenario, solver, observe=lambda k, step: None, ignore_inequalities=True)
    assert fast.stop_reason == slow.stop_reason == "completed" and fast.t.size == slow.t.size == scenario.steps + 1
    for key in log_layout(rob, scenario):
        a, b = getattr(fast, key), getattr(slow, key)
        assert a.shape == b.shape, key
        if key == "step_seconds":
            assert np.all(a > 0) and np.all(np.isfinite(a))
        elif a.dtype.kind in "bi":
            np.testing.assert_array_equal(a, b, err_msg=key)
        elif a.size:
            np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=key)
            scale = max(np.nanmax(np.abs(b)), 1e-12)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * scale, equal_nan=True, err_msg=key)
    assert fast.gate_rejections == slow.gate_rejections and fast.depth_fallbacks == slow.depth_fallbacks
    if name.startswith("noisy"):   # the branches were taken
        assert fast.gate_rejections > 0 and fast.depth_fallbacks and not fast.valid.all()


def test_a_compiled_run_stopped_between_two_calls_keeps_its_steps():
    """Ctrl-C reaches a compiled run between two of its calls (the progress callback raises it
    here): the result holds exactly the steps done, each as the full run recorded it."""
    rob, scenario = robot("titan8"), replace(load_scenario(), dt=0.001, duration=1.0)

    def interrupt(k):
        if k >= Simulation.CHUNK:
            raise KeyboardInterrupt

    with pytest.raises(RunStopped) as stopped:
        run(rob, scenario, progress=interrupt)
    part, full = stopped.value.result, run(rob, scenario)
    assert part.t.size == 2 * Simulation.CHUNK and part.stop_reason.startswith("error")
    np.testing.assert_array_equal(part.q, full.q[:part.t.size])
    np.testing.assert_array_equal(part.u, full.u[:part.t.size])


def test_worlds_the_kernel_does_not_run_step_in_python():
    """The kernel runs the kinematic plant through projected cameras with exact encoders and no
    aids; a noisy encoder, the feed-forward, an estimation or another plant stay in Python."""
    rob, base = robot("titan8"), load_scenario()
    assert Simulation(rob, base).compiled
    assert not Simulation(rob, base.with_plant("mujoco")).compiled
    assert not Simulation(rob, replace(base, plant=replace(base.plant, encoder_noise_rad=1e-4))).compiled
    assert not Simulation(rob, load_scenario("sway_feedforward")).compiled
    assert not Simulation(rob, load_scenario("sway_miscalibrated_rls")).compiled
