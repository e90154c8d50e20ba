"""Task scenarios: a stack on any robot from a TOML file (kind = "tasks"), run by `wbc run`, its
stack shown by `wbc stack`, its recording in the browser view. The obstacle scenario's bar: with
the collision level every watched pair stays at d_s - 0.1 mm or farther at every step (measured
here by Pinocchio, not by the run's own log), and without it the arm comes closer than d_s."""

from __future__ import annotations

import base64
import functools
import io
import json
from contextlib import redirect_stdout

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import wbc
from test_collision import oracle_distances, oracle_geometry
from test_matrix import scene_paths
from test_view import CHROMIUM, CHROMIUM_ARGS, READY, free_port, needs_chromium, robot_pixels
from wbc.app.cli import main
from wbc.base.errors import InputError
from wbc.core.task import Stack
from wbc.lab.scenario import load_any_scenario, load_scenario
from wbc.lab.taskrun import run_tasks
from wbc.lab.taskscenario import TaskScenario, task_scenario_from_data

SAFETY = 0.005   # m, the scenario's collision d_s


@pytest.fixture(scope="module")
def browser():
    needs_chromium()   # a skip here, a failure under CI
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@functools.lru_cache(maxsize=None)
def obstacle_runs():
    """arm_obstacle as shipped, and the same without its collision task (limits kept)."""
    sc = load_any_scenario("arm_obstacle")
    robot = wbc.load_robot(sc.robot)
    free = sc.with_stack(Stack(sc.stack.levels[1:]) << (sc.stack.find("joint_position_limits")
                                                         + sc.stack.find("joint_velocity_limits")))
    return sc, run_tasks(robot, sc), run_tasks(robot, free)


def oracle_closest(run) -> np.ndarray:
    """The least distance of a watched pair at each logged state, by pinocchio.computeDistances."""
    geom, _ = oracle_geometry(run.robot)
    return np.array([oracle_distances(run.robot, geom, q).min() for q in run.q])


def test_the_collision_level_keeps_every_pair_clear_at_every_step():
    sc, guarded, _ = obstacle_runs()
    assert isinstance(sc, TaskScenario) and sc.stack.find("collision_avoidance").safety == SAFETY
    assert guarded.stop_reason == "completed" and guarded.t.size == sc.steps + 1
    assert len(guarded.pair_names) >= 20
    closest = oracle_closest(guarded)
    assert closest.min() >= SAFETY - 1e-4
    np.testing.assert_allclose(guarded.closest, closest, rtol=0, atol=1e-9)   # the log's own, as Pinocchio
    s = guarded.summary()
    assert s["verdict"]["passed"], s["verdict"]
    assert s["final_error"]["reach"] <= 1e-3 and s["initial_error"]["reach"] == pytest.approx(0.4, rel=1e-9)
    assert s["u_over_limit_max"] <= 1 + 1e-6   # the velocity limits, strictly above the reach


def test_without_the_collision_level_the_arm_comes_closer_than_d_s():
    _, guarded, free = obstacle_runs()
    assert oracle_closest(free).min() < SAFETY
    assert free.summary()["distance_min_m"] < 0 < guarded.summary()["distance_min_m"]   # through the ball
    assert free.summary()["final_error"]["reach"] <= 1e-3


def test_a_legged_robot_crouches_over_a_rock_with_its_stance_held():
    """crouch_rock: titan8 (a floating base on its feet, its cameras seeing nothing here) lowers its
    body towards a rock; the collision rows, through the closed chain, stop it at d_s (measured by
    Pinocchio) with the stance held; without them the body goes into the rock."""
    sc = load_any_scenario("crouch_rock")
    robot = wbc.load_robot(sc.robot)
    guarded = run_tasks(robot, sc)
    safety = sc.stack.find("collision_avoidance").safety
    assert oracle_closest(guarded).min() >= safety - 1e-4 and guarded.summary()["verdict"]["passed"]
    stance = guarded.errors[:, guarded.servo_names.index("stance")]   # m: |l - l_d|
    assert stance.max() < 1e-3 and stance[-1] < 1e-6   # the paper's bar at every step (the crouch's first order: 0.1 mm)
    free = run_tasks(robot, sc.with_stack(Stack(sc.stack.levels[1:]) << sc.stack.find("joint_velocity_limits")))
    assert free.summary()["distance_min_m"] < 0 and free.summary()["final_error"]["crouch"] < 1e-3


def test_a_quadruped_carrying_an_arm_reaches_past_a_ball_with_its_stance_and_body_held():
    """quadruped_arm_reach: b1z1 (example-robot-data's b1_z1 on a rig of ours) reaches with its
    gripper past a ball, the stance and the body's pose held; the arm's pairs with the ball stay at
    d_s - 0.1 mm or more, by Pinocchio on the meshes (their hulls, the kernel's, closer still)."""
    sc = load_any_scenario("quadruped_arm_reach")
    robot = wbc.load_robot(sc.robot)
    run = run_tasks(robot, sc)
    s = run.summary()
    assert s["verdict"]["passed"], s["verdict"]
    assert run.pair_names and all(p.endswith(" - ball") for p in run.pair_names)   # the task's pairs only
    geom, names = oracle_geometry(run.robot)
    geom.removeAllCollisionPairs()   # the ball's pairs alone (the arm's meshes against it)
    for a, b in names:
        if b == "ball":
            geom.addCollisionPair(pin.CollisionPair(geom.getGeometryId(a), geom.getGeometryId(b)))
    meshes = np.array([oracle_distances(run.robot, geom, q).min() for q in run.q])
    safety = sc.stack.find("collision_avoidance").safety
    # a hull is never farther than its mesh, up to the precision of coal's GJK (gjk_tolerance, 1e-6 m)
    assert meshes.min() >= safety - 1e-4 and np.all(meshes >= run.closest - 1e-6)
    errors = dict(zip(run.servo_names, run.errors.max(axis=0)))
    assert errors["stance"] < 1e-6 and errors["body.position"] < 1e-4 and errors["body.orientation"] < 1e-4
    assert s["final_error"]["reach"] < 5e-3   # m (body: 5 µm, 0 rad measured)


def test_the_log_holds_the_errors_the_frame_gives():
    _, guarded, _ = obstacle_runs()
    model, data = guarded.robot.model, guarded.robot.model.createData()
    target = np.asarray(guarded.scenario.stack.find("frame_task").position)
    frame = model.getFrameId("panda_hand")
    for k in (0, 50, 150, guarded.t.size - 1):
        pin.framesForwardKinematics(model, data, guarded.q[k])
        assert guarded.errors[k, 0] == pytest.approx(np.linalg.norm(target - data.oMf[frame].translation), rel=1e-9,
                                                     abs=1e-12)


def test_wbc_run_writes_the_log_the_summary_and_the_recording(tmp_path):
    buf = io.StringIO()
    with redirect_stdout(buf):
        status = main(["run", "arm_obstacle", "--duration", "0.3", "--out", str(tmp_path), "--json", "--check"])
    s = json.loads(buf.getvalue())
    assert status == 1 and not s["verdict"]["passed"]   # 0.3 s: the hand is still on its way
    assert s["verdict"]["checks"] == {"completed": True, "finite": True, "distance_min_m": True,
                                      "error_max_m": False, "u_over_limit_max": True, "violation_max": True}
    assert s["steps"] == 30 and s["pairs_watched"] >= 20
    with np.load(tmp_path / "run.npz") as log:
        assert log["q"].shape == (31, 9) and log["u"].shape == (30, 9) and log["met"].shape == (30, 3)
        assert list(log["servo_names"]) == ["reach"] and log["pair_names"].size == s["pairs_watched"]
        assert log["closest"].min() == pytest.approx(s["distance_min_m"])
    assert json.loads((tmp_path / "summary.json").read_text()) == s
    page = (tmp_path / "run.html").read_text()
    recording = json.loads(page.split("window.wbc_recording = ", 1)[1].split(";</script>", 1)[0])
    drawn = {umsgpack.unpackb(base64.b64decode(c)).get("path") for c in recording["scene"]}
    assert {"/meshcat/obstacles/ball", "/meshcat/goals/reach"} <= drawn
    assert len(recording["messages"]) == 1 + 31 and recording["messages"][0]["curve"]["unit"] == "mm"
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["stack", "--scenario", "arm_obstacle"]) == 0
    text = buf.getvalue()
    assert "collision: 0 equality rows, up to 67 inequality rows" in text
    assert "panda_hand_capsule_0 - ball" in text and "panda_leftfinger_1 - panda_link5_capsule_0" in text


def played(browser, tmp_path, scenario: str, duration: float, at: float):
    """`wbc run SCENARIO` for `duration` s, its run.html opened in Chromium and sought to `at`
    s: (the page, the page errors so far, the status line)."""
    with redirect_stdout(io.StringIO()):
        assert main(["run", scenario, "--duration", str(duration), "--out", str(tmp_path)]) == 0
    page = browser.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto((tmp_path / "run.html").as_uri())
    page.wait_for_function("() => document.documentElement.dataset.wbcReady === '1'", timeout=180000)
    page.evaluate(f"() => window.wbc.seek({at})")
    return page, errors, page.inner_text("#status")


def test_the_recording_plays_in_the_browser(tmp_path, browser):
    page, errors, status = played(browser, tmp_path, "arm_obstacle", 0.5, 0.4)
    assert errors == []
    assert status.startswith("t = 0.40 s · reach error = ") and "closest pair: " in status
    assert page.inner_text("#legend-dashed") == "┅ closest pair"
    objects = page.evaluate("() => window.viewer.scene_tree.find(['meshcat', 'obstacles', 'ball']).object !== null")
    assert objects
    page.close()


def test_the_humanoid_reach_plays_in_the_browser_with_its_eight_footholds(tmp_path, browser):
    page, errors, status = played(browser, tmp_path, "humanoid_reach", 0.3, 0.2)
    assert errors == [] and status.startswith("t = 0.20 s · feet error = ")
    page.close()
    paths = scene_paths((tmp_path / "run.html").read_text())
    assert sum(1 for p in paths if p.startswith("/meshcat/footholds/")) == 8 and "/meshcat/support_polygon" in paths


def test_wbc_run_view_serves_on_the_loopback_and_still_writes(tmp_path, capsys):
    assert main(["run", "arm_obstacle", "--view", "--wait", "0", "--speed", "1000", "--duration", "0.2",
                 "--port", str(free_port()), "--out", str(tmp_path), "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["steps"] == 20 and "view: http://127.0.0.1:" in out.err
    assert {p.name for p in tmp_path.iterdir()} == {"run.npz", "summary.json", "run.html"}


def test_the_live_view_streams_a_task_run(browser):
    """`wbc run --view` and `wbc serve` on a task scenario: the page gets the run as it comes
    (here replayed at 1000 x), draws the arm and names its curves; the server on 127.0.0.1."""
    from wbc.app.server import ViewServer
    from wbc.app.view import TaskLiveView

    sc = load_any_scenario("arm_obstacle").with_duration(0.5)
    robot = wbc.load_robot(sc.robot)
    run = run_tasks(robot, sc)
    with ViewServer("127.0.0.1", free_port()) as server:
        view = TaskLiveView(server, robot, sc, "hqp", speed=1000.0)
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(server.url)
        view.replay(run)
        page.wait_for_function(READY, timeout=180000)
        page.wait_for_function(f"() => window.wbc.steps.length === {run.t.size}", timeout=180000)
        assert page.inner_text("#legend-solid") == "━ reach error"
        assert "reach error = " in page.inner_text("#status") and errors == []
        assert robot_pixels(page) > 500
        page.close()


@pytest.mark.parametrize("change, message", [
    (lambda d: d.pop("robot"), "missing key 'robot'"),
    (lambda d: d.update(target={"distance": 1.0}), "unknown key 'target'"),
    (lambda d: d["timing"].update(dt=-1.0), ".timing.dt = -1.0: expected a number in"),
    (lambda d: d["obstacles"][0].update(shape="cone"), ".obstacles[0].shape = 'cone'"),
    (lambda d: d.update(solver="qp"), ".solver = 'qp': expected one of hqp, closed-form"),
    (lambda d: d["stack"].update(levels=[["nowhere"]]), "nowhere"),
])
def test_a_bad_task_scenario_is_one_line_naming_the_key(change, message):
    import tomllib

    from wbc.base.resources import shipped_dir

    path = shipped_dir("tasks") / "arm_obstacle.toml"
    data = tomllib.loads(path.read_text())
    change(data)
    with pytest.raises(InputError) as err:
        task_scenario_from_data(data, path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_closed_form_runs_a_task_scenario_and_leaves_its_inequalities_out_only_if_asked():
    sc = load_any_scenario("arm_obstacle").with_duration(1.0)
    with pytest.raises(InputError, match="the closed form cannot honour the inequality tasks limits, speed, collision"):
        run_tasks(wbc.load_robot(sc.robot), sc, "closed-form")
    run = run_tasks(wbc.load_robot(sc.robot), sc, "closed-form", ignore_inequalities=True)
    s = run.summary()
    assert run.solver == "closed-form" and s["stop_reason"] == "completed"
    assert s["levels_met"][run.level_names[0]] == 0.0   # ignored by the closed form, never "met"
    assert s["final_error"]["reach"] < s["initial_error"]["reach"] / 10
    assert s["u_over_limit_max"] <= 1 + 1e-12   # the model's limits bound it all the same


@pytest.mark.parametrize("reach, failing", [
    ({"position": [3.0, 3.0, 3.0], "rpy": [3.14159, 0.0, 0.0]}, "reach.position"),
    ({"position": [3.0, 3.0, 3.0], "rpy": [3.14159, 0.0, 0.0], "error": "log6"}, "reach.position"),
    ({"rpy": [3.14159, 0.0, 0.0]}, "reach"),   # an orientation alone: judged in rad
])
def test_every_servo_error_is_judged_in_its_own_unit_against_its_own_bound(tmp_path, reach, failing):
    """The hand's target 4.2 m away and turned over (a position and an orientation, each part
    its own error: m and rad): `wbc run --check` fails (exit 1) naming the error past its bound."""
    import tomllib

    import tomli_w

    from wbc.base.resources import shipped_dir

    data = tomllib.loads((shipped_dir("tasks") / "arm_obstacle.toml").read_text())
    data["tasks"]["reach"] = {k: v for k, v in data["tasks"]["reach"].items() if k != "position"} | reach
    data["expect"]["error_max_rad"] = 0.01
    path = tmp_path / "far.toml"
    path.write_text(tomli_w.dumps(data))
    buf = io.StringIO()
    with redirect_stdout(buf):
        status = main(["run", str(path), "--duration", "0.5", "--out", str(tmp_path / "o"), "--check"])
    text = " ".join(buf.getvalue().split())
    assert status == 1 and "FAILED" in text and failing in text
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    bound = "error_max_rad" if failing == "reach" else "error_max_m"
    assert not s["verdict"]["checks"][bound] and any(e.startswith(failing + " ") for e in s["over_bounds"][bound])
    del data["expect"]["error_max_rad"]   # one unit bounded, the other servoed: refused before the run
    path.write_text(tomli_w.dumps(data))
    if "position" in reach:
        with pytest.raises(InputError, match="bounds the servo errors but not 'reach.orientation' \\(in rad\\): "
                                             "expected error_max_rad as well"):
            run_tasks(wbc.load_robot(load_any_scenario(str(path)).robot), load_any_scenario(str(path)))


def test_the_two_kinds_are_told_apart():
    with pytest.raises(InputError, match="a task scenario \\(kind = \"tasks\"\\).*`wbc run`"):
        load_scenario("arm_obstacle")
    assert not isinstance(load_any_scenario("sway_horizontal"), TaskScenario)
    sc = load_any_scenario("arm_obstacle")
    from wbc.core.tasks import ImagePoints

    with pytest.raises(InputError, match="needs target points in its cameras' images; this controller has none"):
        run_tasks(wbc.load_robot("titan8"), load_any_scenario("crouch_rock").with_stack(Stack([ImagePoints(name="v")])))
    with pytest.raises(InputError, match="solver 'qp'"):
        run_tasks(wbc.load_robot(sc.robot), sc, "qp")


def far_scenario(tmp_path, change) -> str:
    """arm_obstacle changed by `change(tables)`, written to a file: its path."""
    import tomllib

    import tomli_w

    from wbc.base.resources import shipped_dir

    data = tomllib.loads((shipped_dir("tasks") / "arm_obstacle.toml").read_text())
    change(data)
    path = tmp_path / "changed.toml"
    path.write_text(tomli_w.dumps(data))
    return str(path)


def test_a_task_run_whose_log_would_not_fit_is_refused_before_it_starts(tmp_path, capsys):
    path = far_scenario(tmp_path, lambda d: d["timing"].update(dt=1e-5, duration=1e5))
    assert main(["run", path, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "10000000001 steps (duration / dt) of " in err and "expected at most " in err and "(2 GiB)" in err
    assert len(err.strip().splitlines()) == 1 and not any((tmp_path / "o").glob("*"))   # nothing written


def test_a_stopped_task_run_says_which_signal_stopped_it():
    from wbc.app.cli import _reason, _Terminated

    sc = load_any_scenario("arm_obstacle").with_duration(0.5)

    def progress(k):
        if k == 5:
            raise _Terminated()

    run = run_tasks(wbc.load_robot(sc.robot), sc, progress=progress, stop_reason=_reason)
    assert run.stop_reason == "SIGTERM" and run.t.size == 5 and not run.summary()["verdict"]["passed"]


def test_a_name_with_terminal_controls_is_printed_escaped(tmp_path, capsys):
    evil = "\u001b[2J\u001b[31mRED\u0007"
    path = far_scenario(tmp_path, lambda d: d["obstacles"][0].update(name=evil))
    assert main(["run", path, "--duration", "1.5", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out   # the ball is the closest pair's at t = 1.01 s
    assert "\x1b" not in out and "\x07" not in out and "\\x1b[2J\\x1b[31mRED" in out
