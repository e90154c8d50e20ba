"""A non-editable install finds the shipped robots/ and tasks/ (package data) and the compiled kernel."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.mark.slow
def test_wheel_ships_robots_and_tasks_and_runs_from_site_packages(tmp_path):
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    # builds the C++ kernel too (reusing build/ when the editable install has compiled it already)
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path / "dist"), str(ROOT)],
                   check=True, capture_output=True, timeout=900)
    wheel = next((tmp_path / "dist").glob("wbc-*.whl"))
    site = tmp_path / "site"
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)],
                   check=True, capture_output=True, timeout=300)
    code = (
        # the development install's import hook (an editable install) would find the source tree
        "import sys; sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in type(f).__module__];"
        "import wbc, wbc.lab.scenario, wbc.core.robot, wbc.core.controller;"
        "print(wbc.__file__);"
        "print(wbc.load_robot('titan8').source);"
        "print(wbc.lab.scenario.load_scenario().source);"
        "print(wbc._kernel.__file__)"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split("\n")
    for line in lines[:4]:
        assert line.startswith(str(site)), lines
    assert lines[1].endswith("wbc/robots/titan8.urdf")
    assert lines[2].endswith("wbc/tasks/sway_horizontal.toml")
    assert "/wbc/_kernel." in lines[3]
