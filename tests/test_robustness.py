"""Faults a real robot meets: sensing, calibration, a sliding foot, a singular leg, joint stops;
runs that are stopped keep every completed step; long runs keep flat memory."""

import json
import os
import pty
import re
import select
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from conftest import robot
from wbc.lab.faults import Faults, FootSlide
from wbc.lab.log import summarize
from wbc.lab.scenario import load_scenario
from wbc.lab.sensing import Camera, Gate, SensingModel
from wbc.lab.sim import run
from wbc.app.soak import soak

BASE = load_scenario()


def error(res):
    return np.linalg.norm(res.x_image[:, :2] - res.x_d[:2], axis=1)


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_noisy_rounded_late_and_dropping_camera(solver):
    """sigma = 1 px, whole pixels, one frame late, 30 % dropouts (tasks/sway_noisy.toml)."""
    sc = load_scenario("sway_noisy")
    assert sc.sensing.noise_px == 1.0 and sc.sensing.round_pixels and sc.sensing.dropout == 0.3
    assert sc.latency_frames == 1
    s = summarize(run(robot("titan8"), sc, solver))
    assert s["peak_ratio"] <= 0.3
    assert s["stance_error_max_m"] <= 1e-3
    assert s["features_used_min"] < 12          # the dropouts really happened


def test_without_the_rank_cut_noise_is_chased_along_what_the_cameras_cannot_see():
    """The same camera with the paper's noise-free tolerance (1e-6): the law servoes the
    sway/yaw ambiguity and the stance is lost. This is why sway_noisy cuts at 5 %."""
    sc = replace(load_scenario("sway_noisy"), rank_rtol=1e-6, duration=3.0)
    s = summarize(run(robot("titan8"), sc))
    assert s["stance_error_max_m"] > 1e-3


@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_focal_length_off_by_20_percent_still_converges(scale):
    res = run(robot("titan8"), replace(BASE, faults=Faults(focal_scale=scale)))
    s = summarize(res)
    assert s["peak_ratio"] <= 0.15
    e = error(res)
    # at the end of every out-and-back segment the error has come back down
    for t_end in (3.5, 7.0, 10.5, 14.0):
        k = int(round(t_end / BASE.dt))
        assert e[min(k, e.size - 1)] < 0.5


def test_camera_pose_off_by_1cm_and_2deg_still_converges():
    res = run(robot("titan8"), replace(BASE, faults=Faults(camera_offset=(0.01, 0.01, 0.01),
                                                          camera_rotation_deg=(2.0, 2.0, 0.0))))
    s = summarize(res)
    assert s["peak_ratio"] <= 0.15 and s["stance_error_max_m"] <= 0.5e-3


def test_target_lost_for_one_second():
    lost = (5.0, 6.0)
    res = run(robot("titan8"), replace(BASE, sensing=SensingModel(target_lost=(lost,))))
    ref = run(robot("titan8"), BASE)
    t = res.t
    during = (t >= lost[0] + BASE.dt * BASE.latency_frames) & (t < lost[1])
    assert res.valid[during].max() == 0
    # the stance servo alone acts: its own range for stance errors up to the 0.5 mm bar is
    # K_l * 0.5 mm / (smallest leg singular value, 0.14 m/rad) = 0.018 rad/s
    assert np.abs(res.u[during]).max() <= 5.0 * 0.5e-3 / 0.14
    e, e_ref = error(res), error(ref)
    assert e[during].max() > 5.0                     # the target kept moving meanwhile
    after = (t >= lost[1] + 1.0) & (t < lost[1] + 3.0)
    assert np.abs(e[after] - e_ref[after]).max() < 0.5   # recovered within 1 s
    assert np.abs(res.u).max() < robot("titan8").velocity_limit.min()
    assert np.abs(res.l - res.l_d).max() < 0.5e-3


def test_outliers_are_gated():
    sensing = SensingModel(outlier_rate=0.05, outlier_px=40.0, seed=2)
    gated = run(robot("titan8"), replace(BASE, sensing=replace(sensing, gate_px=15.0)))
    s = summarize(gated)
    assert gated.gate_rejections > 50 and s["peak_ratio"] <= 0.15 and s["stance_error_max_m"] <= 0.5e-3
    ungated = summarize(run(robot("titan8"), replace(BASE, sensing=sensing, duration=3.0)))
    # without the gate, 40 px jumps shake the robot: at its velocity limits (the model's box bounds
    # the shaking; 0.163 against 0.090 here)
    assert ungated["peak_ratio"] > 1.5 * s["peak_ratio"] and ungated["u_max_rad_s"] > 2 * s["u_max_rad_s"]


def test_gate_rule():
    gate = Gate(SensingModel(gate_px=10.0, gate_reacquire=2), 4)
    assert np.array_equal(gate.accept(np.array([10.0, 10.0, 50.0, 50.0])), [10.0, 10.0, 50.0, 50.0])
    gate.predict(np.array([3.0, 0.0, 0.0, 0.0]))                 # the model expects point 0 to move 3 px
    out = gate.accept(np.array([13.5, 10.0, 75.0, 50.0]))       # point 1 jumped 25 px
    assert np.array_equal(out[:2], [13.5, 10.0]) and np.all(np.isnan(out[2:]))
    for _ in range(3):                                          # missing long enough: re-acquired as it is
        gate.accept(np.array([13.5, 10.0, np.nan, np.nan]))
    assert np.array_equal(gate.accept(np.array([13.5, 10.0, 80.0, 50.0]))[2:], [80.0, 50.0])


def test_camera_model_drops_what_leaves_the_image_and_schedules():
    from wbc.lab.sensing import ScheduledDropout

    rob = robot("titan8")
    model = SensingModel(dropouts=(ScheduledDropout(1.0, 2.0, (1,), ("right",)),))
    cam = Camera(model, rob, 3)
    x = np.array([10.0, 10.0, 300.0, 20.0, 30.0, 30.0, 10.0, 10.0, 20.0, 20.0, 30.0, 30.0])  # left point 1 outside
    out = cam.measure(0.5, x)
    assert np.all(np.isnan(out[2:4])) and np.isfinite(out).sum() == 10
    out = cam.measure(1.5, x)
    assert np.all(np.isnan(out[8:10])) and np.isfinite(out).sum() == 8
    noisy = Camera(SensingModel(noise_px=1.0, round_pixels=True, seed=3), rob, 3).measure(0.0, x + 0.3)
    assert np.all(noisy[np.isfinite(noisy)] == np.round(noisy[np.isfinite(noisy)]))


def test_a_foot_slides_and_the_stance_servo_brings_the_distances_back():
    offset = np.array([0.003, 0.0, 0.0])
    res = run(robot("titan8"), replace(BASE, faults=Faults(foot_slides=(FootSlide(5.0, 0, offset),))))
    k = int(np.ceil(5.0 / BASE.dt))
    # the slide moves the foot (slip logged from the original foothold) ...
    assert np.linalg.norm(res.slip[k + 1, 0]) > 2e-3
    # ... the stance servo (K_l = 5 1/s) restores the distances within 1 s
    assert np.abs(res.l[k + int(1.0 / BASE.dt):] - res.l_d).max() < 1e-4
    assert np.all(np.isfinite(res.u))


def test_a_leg_driven_to_its_singularity_is_damped_and_flagged():
    """A sway of 0.25 m stretches the right legs to full reach: the law damps them, the log and
    the summary say so, and nothing blows up. The law's own commands are the point here: the
    plant does not saturate the joints (the model's box in the law bounds them)."""
    sc = replace(BASE, motion=replace(BASE.motion, amplitude=0.25, pattern=(-1.0,)), duration=3.5,
                 plant=replace(BASE.plant, velocity_saturation=False))
    res = run(robot("titan8"), sc)
    s = summarize(res)
    assert s["damped_steps"] > 0 and res.damped.any()
    limit = robot("titan8").velocity_limit.max()            # 2 rad/s
    assert s["all_finite"] and s["u_max_rad_s"] <= limit * (1 + 1e-12)
    # the same run with the damping switched off (it blew up past 50 x the limit before the box):
    # damped on fewer steps, its command still within the model's limit
    undamped = summarize(run(robot("titan8"), replace(sc, leg_singular_rtol=1e-9)))
    assert undamped["damped_steps"] < s["damped_steps"] and undamped["all_finite"]
    assert undamped["u_max_rad_s"] <= limit * (1 + 1e-12)


def test_joint_limits_are_reached_and_held():
    """A joint whose limit is 0.01 rad from its start reaches it and stays on it: the law's own
    command stops there (the model's box), so the plant never has to stop it."""
    rob = robot("titan8")
    model = rob.model.copy()
    upper = model.upperPositionLimit.copy()
    upper[7 + 1] = rob.q_neutral[7 + 1] + 0.01     # LF hip pitch may rise by 0.01 rad only
    model.upperPositionLimit = upper
    tight = replace(rob, model=model)
    res = run(tight, BASE)
    s = summarize(res)
    assert s["joint_limit_steps"] == 0 and s["all_finite"]
    assert res.q[:, 7 + 1].max() <= upper[7 + 1] + 1e-12
    assert np.count_nonzero(res.q[:, 7 + 1] >= upper[7 + 1] - 1e-12) > 20   # held on its limit


SAMPLES = 363_638   # 12 000 s at 33 ms: 363 637 steps, their 363 638 logged states
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


class _Sway:
    """12 000 s of the paper's motion (some 20 s on the compiled kernel), its stderr a terminal so
    that it draws its progress bar: the event the tests wait on (the run is stepping), whatever
    the machine's load. Started with SIGINT at its default, as from a terminal: a test runner
    started in the background (CI) inherits SIGINT ignored, and Python then keeps ignoring it."""

    def __init__(self, tmp_path, *extra):
        self.master, slave = pty.openpty()
        self.proc = subprocess.Popen([sys.executable, "-m", "wbc.app.cli", "sway", "--duration", "12000", "--out",
                                      str(tmp_path), *extra], stdout=subprocess.PIPE, stderr=slave, text=True,
                                     preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        os.close(slave)
        self.seen = b""

    def _read(self, timeout: float) -> bool:
        if select.select([self.master], [], [], timeout)[0]:
            try:
                chunk = os.read(self.master, 65536)
            except OSError:   # the child closed its terminal (it ended)
                return False
            self.seen += chunk
            return bool(chunk)
        return True

    def wait_stepping(self) -> None:
        """Until the bar shows a count of the run's samples (a deadline only for a run that hangs)."""
        end = time.monotonic() + 600
        while f"/{SAMPLES}".encode() not in self.seen:
            assert self.proc.poll() is None and time.monotonic() < end, self.seen.decode(errors="replace")
            self._read(1.0)

    def finish(self) -> str:
        """The exit, then stderr's lines with the bar's frames and escapes taken out."""
        self.proc.communicate(timeout=120)
        while self._read(1.0):
            pass
        os.close(self.master)
        text = ANSI.sub("", self.seen.decode(errors="replace")).replace("\r", "\n")
        return "\n".join(line for line in text.splitlines() if line.strip() and f"/{SAMPLES}" not in line)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.mark.parametrize("sig, status, reason", [(signal.SIGTERM, 143, "SIGTERM"),
                                                 (signal.SIGINT, 130, "interrupted (Ctrl-C)")])
def test_a_signal_mid_run_leaves_every_completed_step(tmp_path, sig, status, reason):
    sway = _Sway(tmp_path)
    try:
        sway.wait_stepping()
        sway.proc.send_signal(sig)
        err = sway.finish()
    finally:
        sway.kill()
    assert sway.proc.returncode == status, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    with np.load(tmp_path / "run.npz", allow_pickle=False) as log:
        t, q = log["t"], log["q"]
        assert 10 < t.size < SAMPLES                       # stopped mid-run
        np.testing.assert_allclose(t, np.arange(t.size) * 0.033)
        assert q.shape[0] == t.size and np.all(np.isfinite(q)) and np.all(np.isfinite(log["u"]))
        assert str(log["stop_reason"]) == reason
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stop_reason"] == reason and summary["steps"] == t.size
    assert not list(tmp_path.glob(".*"))                   # no half-written temporary file left


@pytest.mark.slow
@pytest.mark.parametrize("first, second, gap", [(signal.SIGINT, signal.SIGINT, 0.1), (signal.SIGINT, signal.SIGINT, 0.2),
                                                (signal.SIGINT, signal.SIGINT, 0.5), (signal.SIGTERM, signal.SIGINT, 0.2)])
def test_a_second_signal_soon_after_the_first_loses_nothing(tmp_path, first, second, gap):
    """Ctrl-C twice (or SIGTERM then Ctrl-C): the second signal lands while the stopped run is
    summarised and written, and must only wait for it."""
    sway = _Sway(tmp_path)
    try:
        sway.wait_stepping()
        sway.proc.send_signal(first)
        time.sleep(gap)   # (a spacing between two signals, not a wait for the child: any gap must do)
        if sway.proc.poll() is None:
            sway.proc.send_signal(second)
        err = sway.finish()
    finally:
        sway.kill()
    assert sway.proc.returncode == (130 if first == signal.SIGINT else 143), err
    assert "Traceback" not in err, err
    with np.load(tmp_path / "run.npz", allow_pickle=False) as log:
        steps = log["t"].size
        assert steps > 10 and log["q"].shape[0] == steps and np.all(np.isfinite(log["u"]))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["steps"] == steps
    assert not list(tmp_path.glob(".*"))


@pytest.mark.slow
def test_soak_a_hundred_thousand_steps_with_flat_memory():
    """CI's version of `wbc soak` (10^6 steps: see the README)."""
    result = soak(robot("titan8"), BASE, 100_000)
    assert result["rss_end_mib"] - result["rss_start_mib"] < 5.0
    assert result["stance_error_max_m"] < 1e-3 and result["foot_slip_max_m"] < 1e-3
