"""Every shipped robot on every shipped scenario with both solvers, end to end through the CLI:
a short run, its summary, figure and self-contained export (whose scene is the browser view's)."""

import base64
import io
import json
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest
import umsgpack

from wbc.cli import main
from wbc.robot import load_robot, shipped_robots
from wbc.scenario import shipped_scenarios


def test_the_matrix_covers_what_ships():
    assert {"titan8", "solo12", "go1", "anymal", "hexapod"} <= set(shipped_robots())
    assert len(shipped_scenarios()) >= 6


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["analytic", "hqp"])
@pytest.mark.parametrize("scenario", shipped_scenarios())
@pytest.mark.parametrize("robot", shipped_robots())
def test_every_robot_scenario_and_solver_runs_end_to_end(tmp_path, robot, scenario, solver):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["sway", "--robot", robot, "--scenario", scenario, "--solver", solver, "--duration", "0.3",
                     "--out", str(tmp_path)])
    assert code == 0, err.getvalue()
    assert "Traceback" not in err.getvalue() and "internal error" not in err.getvalue()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["robot"] == robot and summary["steps"] == 11 and summary["all_finite"]
    assert summary["stop_reason"] == "completed" and summary["stance_error_max_m"] < 1e-3
    with np.load(tmp_path / "run.npz", allow_pickle=False) as log:
        assert log["t"].size == 11 and np.all(np.isfinite(log["u"]))
    assert (tmp_path / "fig4.png").read_bytes()[:4] == b"\x89PNG"
    paths = scene_paths((tmp_path / "sway.html").read_text())
    assert sum(1 for p in paths if p.startswith("/meshcat/footholds/")) == load_robot(robot).n_feet
    assert {"/meshcat/support_polygon", "/meshcat/com", "/meshcat/target/plate"} <= paths
    assert any(p.startswith("/meshcat/robot/visuals/") for p in paths)


def scene_paths(html: str) -> set[str]:
    """The paths of the objects the export's meshcat commands create."""
    start = html.index("window.wbc_recording = ") + len("window.wbc_recording = ")
    encoded = json.loads(html[start:html.index(";</script>", start)])["scene"]
    commands = [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]
    return {c["path"] for c in commands if c["type"] == "set_object"}
