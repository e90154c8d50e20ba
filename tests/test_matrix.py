"""Every shipped robot on every shipped scenario with both solvers, through the library: a short
run and its summary, log and run.npz; then each robot once end to end through the CLI, with its
figure and its self-contained export (whose scene is the browser view's). The CLI's flags and
errors are tested on their own (test_cli, test_bad_input); here the command is run once per robot
because only a whole run writes a robot's figure and meshes."""

import base64
import io
import json
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest
import umsgpack

import wbc
from conftest import robot as load
from wbc.app.cli import main
from wbc.core.robot import load_robot, shipped_robots
from wbc.lab.log import load_run, saved
from wbc.lab.scenario import shipped_scenarios


def test_the_matrix_covers_what_ships():
    assert {"titan8", "solo12", "go1", "anymal", "hexapod"} <= set(shipped_robots())
    assert len(shipped_scenarios("servo")) >= 6


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
@pytest.mark.parametrize("scenario", shipped_scenarios("servo"))
@pytest.mark.parametrize("robot", shipped_robots())
def test_every_robot_scenario_and_solver_runs(tmp_path, robot, scenario, solver):
    rig, sc = load(robot), wbc.load_scenario(scenario).with_duration(0.3)
    if not rig.cameras:   # a humanoid without camera: the paper's experiment is refused by name
        with pytest.raises(wbc.InputError, match=f"robot '{robot}' has no camera"):
            wbc.run(rig, sc, solver)
        return
    if sc.estimation.enabled and any(c.on_link for c in rig.cameras):   # J_xp is per base velocity
        with pytest.raises(wbc.InputError, match="estimation with camera 'left' on a link"):
            wbc.run(rig, sc, solver)
        return
    result = wbc.run(rig, sc, solver, ignore_inequalities=True)   # (the closed form's: asked for by name)
    summary = wbc.summarize(result)
    assert summary["robot"] == robot and summary["steps"] == 11 and summary["all_finite"]
    assert summary["stop_reason"] == "completed" and summary["stance_error_max_m"] < 1e-3
    assert summary["u_over_limit_max"] <= 1.0   # the model's limits, exactly, under every stack and solver
    saved(result).save(tmp_path / "run.npz")
    log = load_run(tmp_path / "run.npz")
    assert log.t.size == 11 and np.all(np.isfinite(log.u)) and np.array_equal(log.u, result.u)


@pytest.mark.slow
@pytest.mark.parametrize("robot", shipped_robots())
def test_every_robot_runs_end_to_end_through_the_cli(tmp_path, robot):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["sway", "--robot", robot, "--solver", "hqp", "--duration", "0.3", "--out", str(tmp_path)])
    if not load_robot(robot).cameras:   # refused in one line (its task scenarios: test_flat_feet)
        assert code == 2 and f"robot '{robot}' has no camera" in err.getvalue() and "Traceback" not in err.getvalue()
        assert not (tmp_path / "run.npz").exists()
        return
    assert code == 0, err.getvalue()
    assert "Traceback" not in err.getvalue() and "internal error" not in err.getvalue()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["robot"] == robot and summary["steps"] == 11 and summary["all_finite"]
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
