"""`wbc sway` end to end, as a user runs it: files, stdout, exit status and error messages."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

WBC = [sys.executable, "-m", "wbc.app.cli"]
ENV = {k: v for k, v in os.environ.items() if k != "COLUMNS"}

NPZ_KEYS = {"t", "q", "u", "x", "x_d", "targets", "l", "l_d", "slip", "camera_joints", "camera_in_base", "intrinsics",
            "gains", "latency_frames", "dt", "robot", "wbc_version", "pin_version"}


def wbc(*args, cwd=None):
    return subprocess.run([*WBC, *args], capture_output=True, text=True, cwd=cwd, env=ENV, timeout=300)


@pytest.fixture(scope="module")
def sway_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sway")
    proc = wbc("sway", "--out", str(out))
    return proc, out


def test_sway_prints_the_summary_and_writes_its_files(sway_run):
    proc, out = sway_run
    assert proc.returncode == 0, proc.stderr
    for label in ("peak ratio", "stance-distance error", "foot slip", "largest |u|", "per control step"):
        assert label in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robot"] == "titan8" and summary["steps"] == 426
    assert summary["peak_ratio"] <= 0.15
    assert (out / "fig4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(out / "run.npz", allow_pickle=False) as log:
        assert NPZ_KEYS <= set(log.files)
        assert log["q"].shape == (426, 19) and log["x"].shape == (426, 12)
        assert str(log["robot"]) == "titan8"
        # replay check without the code: the logged l matches the logged q's feet... via the distances
        np.testing.assert_allclose(log["l"][0], log["l_d"])
        assert float(log["dt"]) == pytest.approx(0.033)


def test_sway_json_prints_only_json(tmp_path):
    proc = wbc("sway", "--json", "--duration", "1", "--robot", "solo12", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)  # the whole stdout is one JSON document
    assert summary["robot"] == "solo12" and summary["duration_s"] == pytest.approx(1.023)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary


@pytest.mark.parametrize("args, message", [
    (["--robot", "titan9"], "unknown robot 'titan9'"),
    (["--scenario", "nope"], "unknown scenario 'nope'"),
    (["--scenario", "missing.toml"], "missing.toml: no such file"),
    (["--duration", "-1"], "--duration -1.0: expected a positive number"),
    (["--robot", "robots/titan8.urdf", "--rig", "nowhere.toml"], "nowhere.toml: no such file"),
])
def test_bad_input_is_one_line_exit_2_no_traceback(tmp_path, args, message):
    proc = wbc("sway", "--out", str(tmp_path), *args, cwd=Path(__file__).parents[1])
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run.npz").exists()


def test_bad_scenario_key_names_it_with_a_suggestion(tmp_path):
    from wbc.base.resources import shipped_dir

    text = (shipped_dir("tasks") / "sway_horizontal.toml").read_text().replace("latency_frames", "latency_frame")
    (tmp_path / "bad.toml").write_text(text)
    proc = wbc("sway", "--scenario", str(tmp_path / "bad.toml"), "--out", str(tmp_path))
    assert proc.returncode == 2
    assert "unknown key 'latency_frame'; did you mean 'latency_frames'?" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_console_script_is_installed():
    exe = Path(sys.executable).parent / "wbc"
    proc = subprocess.run([str(exe), "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.startswith("wbc ")


def test_a_stdout_closed_by_its_reader_ends_quietly_with_the_files_written(tmp_path):
    """`wbc sway --json | true`: the reader is gone before the summary is printed."""
    done = subprocess.run(f"'{sys.executable}' -m wbc.app.cli sway --json --duration 0.3 --out '{tmp_path}' | true; "
                          "exit ${PIPESTATUS[0]}", shell=True, executable="/bin/bash", capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 141 and done.stderr == "", done.stderr
    assert {p.name for p in tmp_path.iterdir()} == {"run.npz", "summary.json", "fig4.png", "sway.html"}
