"""Moving-target feed-forward: the estimator on synthetic targets, and the bars of the sways."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import wbc
from wbc.base.errors import InputError
from wbc.lab.feedforward import FeedForward, TargetMotionFilter, check_feedforward, measurement_sigma
from wbc.lab.scenario import load_scenario
from wbc.lab.sim import run
from wbc.core.task import Stack
from wbc.core.tasks import Regularization, StanceDistances


def synthetic(m, steps, dt, latency, velocity, rng, noise=0.0, missing=0.0):
    """A target of constant image velocity `velocity` (m,) px/s, moving so since before t = 0,
    seen by a robot whose own image motion (random from t = 0, known) the law predicted; the
    filter gets the image of L frames ago, as the law does. Returns the true features now
    (steps, m) and the filter's (x_now, v) at every step."""
    f = TargetMotionFilter(m, dt, latency, acceleration_px_s2=100.0, measurement_px=max(noise, 0.1))
    robot_rates = rng.normal(scale=20.0, size=(steps, m))      # px/s
    seen = [rng.uniform(50.0, 200.0, m)]                         # the image at t_{-L}, t_{1-L}, ...
    for j in range(-latency, steps - 1):
        seen.append(seen[-1] + dt * (velocity + (robot_rates[j] if j >= 0 else 0.0)))
    seen = np.array(seen)
    out = []
    for k in range(steps):
        y = seen[k] + (rng.normal(scale=noise, size=m) if noise else 0.0)
        y[rng.random(m) < missing] = np.nan
        out.append(f.estimate(y))
        f.commanded(robot_rates[k])
    return seen[latency:], out


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), latency=st.integers(0, 3), dt=st.floats(0.005, 0.05))
def test_a_constant_velocity_target_is_estimated_and_predicted_exactly_without_noise(seed, latency, dt):
    rng = np.random.default_rng(seed)
    m, steps = 6, 40
    velocity = rng.uniform(-80.0, 80.0, m)
    truth, out = synthetic(m, steps, dt, latency, velocity, rng)
    x_now, v = out[-1]
    scale = np.abs(velocity).max() + 1.0
    assert np.abs(v - velocity).max() <= 1e-9 * scale
    assert np.abs(x_now - truth[-1]).max() <= 1e-9 * np.abs(truth[-1]).max()


def test_the_estimator_is_unbiased_on_a_noisy_constant_velocity_target():
    """2 000 independent features of one velocity, 1 px noise, 30 % missing: the mean estimate
    is the true velocity within 4 standard errors of the mean."""
    rng = np.random.default_rng(3)
    m, velocity = 2000, 35.0
    truth, out = synthetic(m, 150, 0.033, 1, np.full(m, velocity), rng, noise=1.0, missing=0.3)
    v = out[-1][1]
    assert abs(v.mean() - velocity) <= 4 * v.std() / np.sqrt(m)
    assert v.std() < 0.5 * velocity        # and it is an estimate, not noise
    x_now = out[-1][0]
    assert abs(np.mean(x_now - truth[-1])) <= 4 * np.std(x_now - truth[-1]) / np.sqrt(m)


def test_a_feature_never_seen_is_not_predicted_and_a_missing_one_is():
    f = TargetMotionFilter(4, 0.033, 1, 100.0, 0.1)
    x, v = f.estimate(np.array([10.0, np.nan, 30.0, 40.0]))
    assert np.isnan(x[1]) and v[1] == 0.0 and np.isfinite(x[[0, 2, 3]]).all()
    f.commanded(np.zeros(4))
    x, v = f.estimate(np.array([11.0, np.nan, np.nan, 41.0]))
    assert np.isnan(x[1]) and np.isfinite(x[2])


def test_measurement_sigma_comes_from_the_sensing_model():
    assert measurement_sigma(FeedForward(enabled=True), 1.0, True) == pytest.approx(np.sqrt(1 + 1 / 12))
    assert measurement_sigma(FeedForward(enabled=True), 0.0, False) == 0.1
    assert measurement_sigma(FeedForward(enabled=True, measurement_px=2.0), 1.0, True) == 2.0


def test_feedforward_needs_one_image_task_gain():
    with pytest.raises(InputError, match=r"the stack has 0 image_points gain\(s\)"):
        check_feedforward(Stack([StanceDistances(name="s"), Regularization(name="r")]), FeedForward(enabled=True))
    assert check_feedforward(load_scenario().stack, FeedForward(enabled=True)) == 10.0


@pytest.fixture(scope="module")
def sways():
    rob = wbc.load_robot("titan8")
    return {(name, solver): run(rob, load_scenario(name), solver)
            for name in ("sway_horizontal", "sway_feedforward") for solver in ("analytic", "hqp")}


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_feedforward_meets_the_sways_bars(sways, solver):
    """Peak ratio <= 0.04 (feedback: 0.0898), stance <= 0.5 mm, max |u| <= 1.2 x feedback's."""
    fb, ff = wbc.summarize(sways["sway_horizontal", solver]), wbc.summarize(sways["sway_feedforward", solver])
    assert fb["peak_ratio"] == pytest.approx(0.0898, abs=5e-4)
    assert ff["peak_ratio"] <= 0.04 and ff["stance_error_max_m"] <= 0.5e-3
    assert ff["u_max_rad_s"] <= 1.2 * fb["u_max_rad_s"]
    assert ff["verdict"]["passed"]


@pytest.mark.slow
def test_the_logged_velocity_is_the_targets_image_velocity(sways):
    """The estimate of point 1 (left image) against the still robot's image rate of the target
    (central differences of x_still): within 10 % of its RMS once the filter has seen a second."""
    res = sways["sway_feedforward", "analytic"]
    dt = res.scenario.dt
    true_rate = np.gradient(res.x_still[:, :2], dt, axis=0)
    lagged = true_rate[:-res.scenario.latency_frames]          # the estimate is of the image L frames ago
    est = res.ff_velocity[res.scenario.latency_frames:, :2]
    start = int(1.0 / dt)
    err = np.sqrt(np.mean((est[start:] - lagged[start:]) ** 2))
    assert err <= 0.1 * np.sqrt(np.mean(lagged[start:] ** 2))
    assert np.all(sways["sway_horizontal", "analytic"].ff_velocity == 0.0)


@pytest.mark.slow
def test_feedforward_under_noise_meets_its_bar_without_stance_drift():
    """sway_noisy_feedforward: ratio <= 0.10 (feedback: 0.125), the stance error does not grow."""
    rob = wbc.load_robot("titan8")
    fb = wbc.summarize(run(rob, load_scenario("sway_noisy"), "analytic"))
    res = run(rob, load_scenario("sway_noisy_feedforward"), "analytic")
    ff = wbc.summarize(res)
    assert fb["peak_ratio"] > 0.12 and ff["peak_ratio"] <= 0.10
    err = np.abs(res.l - res.l_d).max(axis=1)
    quarter = err.size // 4
    assert ff["stance_error_max_m"] <= 0.5e-3 and err[-quarter:].mean() <= 2 * err[:quarter].mean() + 1e-6


def test_wbc_variants_prints_both_and_draws_them(tmp_path):
    from contextlib import redirect_stdout
    import io
    import json

    from PIL import Image

    from wbc.app.cli import main

    out = io.StringIO()
    with redirect_stdout(out):
        code = main(["variants", "--scenario", "sway_vertical", "--out", str(tmp_path)])
    assert code == 0
    result = json.loads((tmp_path / "variants.json").read_text())
    v = result["variants"]
    assert list(v) == ["feedback", "feed-forward"] and result["scenario"] == "sway_vertical"
    assert v["feed-forward"]["peak_ratio"] < 0.5 * v["feedback"]["peak_ratio"]
    assert "feed-forward" in out.getvalue() and "variants.png" in out.getvalue()
    with Image.open(tmp_path / "variants.png") as im:
        assert im.info["dpi"][0] == pytest.approx(200, abs=1)
