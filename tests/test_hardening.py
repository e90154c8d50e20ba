"""Issue 10's reproductions, each as a test that fails with the defect: runs that go wrong say
so (verdict, saturation, ignored constraints, one step count), nothing computed is lost
(run-time failures, the output folder, signals during the write, outputs as a set, strict JSON),
declared dependencies, and behavioural tests for bugs only the kernel comparison used to catch."""

import ast
import copy
import errno
import importlib.metadata
import io
import json
import os
import signal
import sys
import time
import tomllib
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import given, settings, strategies as st

from conftest import random_state, robot
from wbc.core.controller import solve_at
from wbc.app.cli import _Signals, _Terminated, main
from wbc.base.errors import InputError
from wbc.base.files import atomic_write, write_set
from wbc.base.jsonio import strict_json
from oracles import Kinematics, TaskContext, kabsch
from wbc.lab.log import summarize
from wbc.base.resources import shipped_dir
from wbc.lab.scenario import load_scenario
from wbc.lab.sensing import Camera, SensingModel
from wbc.lab.sim import run
from wbc.core.solvers import ClosedForm, HierarchicalQP
from wbc.core.solvers.hqp import polish
from wbc.core.task import Stack
from oracles import task_rows
from wbc.core.task import Rows
from wbc.core.tasks import FieldOfView, PythonTask

ROOT = Path(__file__).parents[1]
BASE = load_scenario()
SCENARIO = tomllib.loads((shipped_dir("tasks") / "sway_horizontal.toml").read_text())


def cli(*args):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def scenario_file(tmp_path, edits, name="s.toml") -> str:
    data = copy.deepcopy(SCENARIO)
    for path, value in edits:
        node = data
        for key in path[:-1]:
            node = node.setdefault(key, {})
        node[path[-1]] = value
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return str(path)


# -- 3. runs that go wrong say so ---------------------------------------------------------
def test_a_wild_sway_fails_its_verdict_and_check_exits_1(tmp_path):
    """A 0.6 m sway: stance error of centimetres (the command held within the model's limits);
    the summary says so."""
    wild = scenario_file(tmp_path, [(["motion", "amplitude"], 0.6)])
    code, out, err = cli("sway", "--scenario", wild, "--duration", "2", "--out", str(tmp_path / "a"), "--check")
    assert code == 1, err
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    failed = {c["figure"] for c in summary["verdict"]["checks"] if not c["passed"]}
    assert not summary["verdict"]["passed"] and "stance_error_max_m" in failed and "u_over_limit_max" not in failed
    assert "verdict: FAILED" in out and "stance_error_max_m" in out
    code, out, err = cli("sway", "--scenario", wild, "--duration", "2", "--out", str(tmp_path / "b"))
    assert code == 0                                        # without --check the run is reported, not failed
    code, out, err = cli("sway", "--duration", "2", "--out", str(tmp_path / "c"), "--check")
    assert code == 0 and "verdict: passed" in out


def test_a_scenario_sets_its_own_bounds(tmp_path):
    strict = scenario_file(tmp_path, [(["expect", "peak_ratio_max"], 0.01)])
    s = summarize(run(robot("titan8"), load_scenario(strict)))
    check = {c["figure"]: c for c in s["verdict"]["checks"]}["peak_ratio_max"]
    assert check["bound"] == 0.01 and check["value"] == pytest.approx(s["peak_ratio"]) and not check["passed"]
    with pytest.raises(InputError, match="expect: unknown key 'stance_max'"):
        load_scenario(scenario_file(tmp_path, [(["expect", "stance_max"], 1.0)], "bad.toml"))


def test_the_command_stays_within_the_velocity_limit_where_the_law_would_ask_several_times_it():
    """Latency 3 and K_x = 20: eq. 14 alone would ask for several times the limit; the command,
    scaled into the model's box, never exceeds it, with the plant's saturation or without."""
    sc = replace(BASE, latency_frames=3, duration=3.0,
                 stack=BASE.stack.replace(BASE.stack.find("image_points"),
                                          replace(BASE.stack.find("image_points"), gain=20.0)))
    rob = robot("titan8")
    limit = rob.velocity_limit
    res = run(rob, sc)
    s = summarize(res)
    applied = np.abs(np.diff(res.q[:, 7:], axis=0)) / sc.dt       # the joints' real rates
    assert np.all(applied <= limit * (1 + 1e-9))
    assert 1 - 1e-9 <= s["u_over_limit_max"] <= 1 + 1e-12 and s["saturated_steps"] == 0   # at the limit, never past
    assert np.array_equal(res.saturated, np.abs(res.u) > limit)
    free = run(rob, replace(sc, plant=replace(sc.plant, velocity_saturation=False)))
    assert (np.abs(np.diff(free.q[:, 7:], axis=0)) / sc.dt).max() <= limit.max() * (1 + 1e-9)
    assert summarize(free)["saturated_steps"] == 0


def test_the_closed_form_refuses_inequalities_unless_asked_then_reports_their_violation(tmp_path):
    text = (shipped_dir("tasks") / "sway_limits.toml").read_text()
    assert "scale = 1.0" in text
    path = tmp_path / "tight.toml"
    path.write_text(text.replace("scale = 1.0", "limit = 0.2"))
    code, out, err = cli("sway", "--scenario", str(path), "--duration", "3", "--solver", "analytic",
                         "--out", str(tmp_path / "o"))
    assert code == 2 and err.count("\n") == 1 and "the closed form cannot honour the inequality tasks" in err
    assert "--ignore-inequalities" in err and not (tmp_path / "o" / "run.npz").exists()
    code, out, err = cli("sway", "--scenario", str(path), "--duration", "3", "--solver", "analytic",
                         "--ignore-inequalities", "--out", str(tmp_path / "o"), "--check")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    level0 = summary["levels"][0]
    assert level0["ignored"] and level0["violation_max"] > 0.05          # |u| of 0.32 against 0.2 rad/s
    assert code == 1 and "ignored by the closed form: max violation" in out
    code, out, err = cli("sway", "--scenario", str(path), "--duration", "3", "--solver", "hqp",
                         "--out", str(tmp_path / "h"))
    hqp = json.loads((tmp_path / "h" / "summary.json").read_text())["levels"][0]
    assert "ignores" not in err and not hqp["ignored"]
    assert hqp["active_steps"] > 0 and "a bound active on" in out   # the task's 0.2 rad/s limit binds, and says so


def test_one_step_count_everywhere(tmp_path):
    code, out, err = cli("sway", "--duration", "1", "--out", str(tmp_path))
    summary = json.loads((tmp_path / "summary.json").read_text())
    with np.load(tmp_path / "run.npz", allow_pickle=False) as log:
        assert summary["steps"] == log["t"].size == 32                 # ceil(1 / 0.033) + 1 solves
    assert f"({summary['steps']} control steps" in out and f"met {summary['steps']}/{summary['steps']} steps" in out


def test_names_from_a_file_cannot_drive_the_terminal(tmp_path):
    """A scenario name with ESC, a newline and rich markup is printed as text, on one line."""
    name = "evil\x1b[2J\nnext [bold red]loud[/]"
    code, out, err = cli("sway", "--scenario", scenario_file(tmp_path, [(["name"], name)]), "--duration", "0.3",
                         "--out", str(tmp_path / "o"))
    assert code == 0, err
    assert "\x1b" not in out and "evil\\x1b[2J\\nnext [bold red]loud[/]" in out


def test_names_from_a_file_are_drawn_as_written_in_every_figure(tmp_path):
    """Dollar signs would make matplotlib parse a name as mathtext (and '$\\frac$' fail to
    draw, losing the run's files); ESC has no glyph. Scenario, task and level names in every
    figure of `wbc sway` and `wbc plot` are drawn as text, with no warning."""
    import warnings

    data = copy.deepcopy(SCENARIO)
    data["name"] = "cost $\\frac$ \x1b[2J"
    data["tasks"]["vi$ion"] = data["tasks"].pop("vision")
    data["stack"]["levels"] = [["stance"], ["vi$ion"], ["smallest_feet_motion"]]
    path = tmp_path / "dollars.toml"
    path.write_text(tomli_w.dumps(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)   # matplotlib's "Glyph ... missing"
        code, out, err = cli("sway", "--scenario", str(path), "--duration", "0.3", "--out", str(tmp_path / "o"))
        assert code == 0, err
        code, out, err = cli("plot", str(tmp_path / "o" / "run.npz"))
        assert code == 0, err
    for png in ("fig4", "points", "stance", "rates", "levels"):
        assert (tmp_path / "o" / f"{png}.png").stat().st_size > 0
    from wbc.app.plots import _plain

    assert _plain("cost $\\frac$ \x1b") == "cost \\$\\frac\\$ \\x1b"


# -- 4. nothing computed is lost ----------------------------------------------------------
def through_the_plane(tmp_path) -> str:
    """The target flies 0.8 m at the cameras from 0.4 m away: through their image plane, past what
    the body, its rates within the model's limits, can back away."""
    return scenario_file(tmp_path, [(["target", "distance"], 0.4), (["motion", "direction"], [-1.0, 0.0, 0.0]),
                                    (["motion", "amplitude"], 0.8)], "through.toml")


def test_a_target_through_the_image_plane_is_not_seen_and_the_law_holds_its_depth(tmp_path):
    """The points pass behind the cameras: their features are missing, the law keeps the last
    depth it had and commands finite rates throughout."""
    code, _, err = cli("sway", "--scenario", through_the_plane(tmp_path), "--out", str(tmp_path / "o"))
    with np.load(tmp_path / "o" / "run.npz", allow_pickle=False) as log:
        assert log["t"].size == 426 and np.isfinite(log["u"]).all() and np.isfinite(log["law_points"]).all()
        assert log["valid"].min() == 0 and np.isnan(log["x_still"]).any()


def test_a_failure_at_run_time_keeps_the_steps_exits_1_and_clears_the_old_figures(tmp_path):
    """A robot whose servos cannot hold it up (kp 2 N m/rad) falls on the MuJoCo plant."""
    out = tmp_path / "out"
    assert cli("sway", "--duration", "1", "--out", str(out))[0] == 0
    assert {"fig4.png", "sway.html", "run.npz", "summary.json"} <= {p.name for p in out.iterdir()}
    weak = scenario_file(tmp_path, [(["plant", "type"], "mujoco"), (["plant", "kp"], 2.0), (["plant", "kv"], 0.1)],
                         "weak.toml")
    code, _, err = cli("sway", "--scenario", weak, "--out", str(out))
    assert code == 1 and "fall: the base is" in err and "wrote" in err and len(err.strip().splitlines()) == 1
    with np.load(out / "run.npz", allow_pickle=False) as log:
        assert 1 <= log["t"].size < 426 and str(log["stop_reason"]).startswith("error: fall")
        assert log["x_still"].shape == (log["t"].size, 12)
    assert not (out / "fig4.png").exists() and not (out / "sway.html").exists()   # not the previous run's
    assert json.loads((out / "summary.json").read_text())["stop_reason"].startswith("error:")
    assert not list(out.glob(".*"))


def test_the_still_robot_record_never_fails():
    """Points behind a camera have no image: NaN, not an exception after the loop."""
    rob = robot("titan8")
    kin = Kinematics(rob)
    behind = np.array([[[-1.0, 0.0, 0.3]] * 3, [[2.0, 0.0, 0.3]] * 3])
    x = kin.project_points_many(rob.q_neutral, behind)
    assert np.isnan(x[0]).all() and np.isfinite(x[1]).all()


@pytest.mark.parametrize("where, message", [("a_file", "not a folder"), ("a_file/sub", "cannot write there")])
def test_a_bad_output_folder_is_refused_before_the_run(tmp_path, where, message):
    (tmp_path / "a_file").write_text("a file")
    code, out, err = cli("sway", "--out", str(tmp_path / where))
    assert code == 2 and message in err and out == "" and len(err.strip().splitlines()) == 1
    assert (tmp_path / "a_file").read_text() == "a file"


def test_signals_after_the_first_only_count_and_a_held_write_waits():
    """The first signal stops (raised); every later one is counted, never raised; after hold()
    (a completed run being written) even the first waits, and hurries the write."""
    before = signal.getsignal(signal.SIGINT)
    guard = _Signals()
    guard.install()
    try:
        with pytest.raises(_Terminated):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(100):
                pass
        assert guard.first == signal.SIGTERM and not guard.hurried()
        # SIGTERM twice (a test runner in the background inherits SIGINT ignored, and _Signals
        # leaves an ignored signal ignored); one at a time, as standard signals do not queue
        for _ in range(2):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(100):                           # the handler runs between bytecodes
                time.sleep(0.001)
        done = "written"                                   # not interrupted
        assert done and guard.later == 2 and guard.hurried()
        held = _Signals()
        held.holding = True
        held._on_signal(signal.SIGINT, None)               # no raise while held
        assert held.first == signal.SIGINT and held.hurried() and isinstance(held.stop(), KeyboardInterrupt)
    finally:
        guard.restore()
    assert signal.getsignal(signal.SIGINT) is before                      # handlers put back


def test_a_hurried_write_leaves_the_optional_files_out_and_the_old_ones_gone(tmp_path):
    (tmp_path / "fig4.png").write_text("an old figure")
    paths = write_set(tmp_path, {"run.npz": lambda fh: fh.write(b"log"), "fig4.png": lambda fh: fh.write(b"new")},
                      optional=("fig4.png",), hurried=lambda: True)
    assert set(paths) == {"run.npz"} and (tmp_path / "run.npz").read_bytes() == b"log"
    assert not (tmp_path / "fig4.png").exists()                           # no figure of another run


def test_a_failed_write_leaves_the_old_file_whole(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text("old")

    def half(fh):
        fh.write(b"new, half")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError) as info:
        atomic_write(path, half)
    assert path.read_text() == "old" and info.value.filename == str(path)
    assert list(tmp_path.iterdir()) == [path]


def test_a_full_disk_mid_set_names_the_file_and_changes_nothing(tmp_path):
    for name, text in (("run.npz", "old run"), ("fig4.png", "old figure")):
        (tmp_path / name).write_text(text)

    def full(fh):
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError) as info:
        write_set(tmp_path, {"run.npz": lambda fh: fh.write(b"new"), "summary.json": full})
    assert info.value.filename == str(tmp_path / "summary.json") and info.value.strerror == "No space left on device"
    assert (tmp_path / "run.npz").read_text() == "old run" and (tmp_path / "fig4.png").read_text() == "old figure"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig4.png", "run.npz"]


def test_the_cli_names_the_file_a_full_disk_stopped(tmp_path, monkeypatch):
    import wbc.app.plots

    def full(res, fh):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(wbc.app.plots, "write_fig4", full)
    code, out, err = cli("sway", "--duration", "0.5", "--out", str(tmp_path))
    assert code == 1 and err.strip() == f"wbc: error: {tmp_path / 'fig4.png'}: No space left on device"


def test_summaries_are_strict_json():
    text = strict_json({"u_max_rad_s": float("inf"), "levels": [{"residual_max": float("nan")}], "ok": 1.0})
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert data["u_max_rad_s"] is None and data["levels"][0]["residual_max"] is None and data["ok"] == 1.0
    assert data["non_finite"] == {"u_max_rad_s": "inf", "levels[0].residual_max": "nan"}


# -- 2. crashes: a run too long for memory, a zoom of a direction ---------------------------
def test_a_direction_of_huge_components_is_a_direction(tmp_path):
    big = load_scenario(scenario_file(tmp_path, [(["motion", "direction"], [1e300, 1e300, 0.0])]))
    unit = load_scenario(scenario_file(tmp_path, [(["motion", "direction"], [1.0, 1.0, 0.0])], "unit.toml"))
    np.testing.assert_allclose(big.motion.direction, unit.motion.direction, rtol=1e-15)
    np.testing.assert_allclose(big.motion.direction, [2 ** -0.5, 2 ** -0.5, 0.0], rtol=1e-15)


def test_a_run_whose_log_would_not_fit_is_refused_before_it_starts():
    with pytest.raises(InputError, match=r"is 30303032 steps, whose log would take .* GiB: expected at most \d+ steps"):
        run(robot("titan8"), BASE.with_duration(1e6))


# -- 6. dependencies ------------------------------------------------------------------------
def _module_owners() -> dict[str, set[str]]:
    """Top-level module -> the installed distributions that provide it (cmeel's prefix included,
    which importlib.metadata.packages_distributions does not see)."""
    owners: dict[str, set[str]] = {}
    for dist in importlib.metadata.distributions():
        for f in dist.files or []:
            parts = Path(str(f)).parts
            if "site-packages" in parts:
                parts = parts[parts.index("site-packages") + 1:]
            if parts and not parts[0].endswith((".dist-info", ".pth")):
                owners.setdefault(parts[0].removesuffix(".py").split(".")[0], set()).add(dist.metadata["Name"].lower())
    return owners


def test_every_imported_distribution_is_declared():
    declared = {d.split(">")[0].split("=")[0].split("<")[0].split("[")[0].strip().lower()
                for d in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]}
    owners = _module_owners()
    imported = set()
    for path in (ROOT / "wbc").rglob("*.py"):
        if "peers" in path.parts:    # run in the peers' own environments
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else []
            imported |= {n.split(".")[0] for n in names}
    third_party = {m for m in imported if m not in sys.stdlib_module_names and m != "wbc"}
    assert {"tornado", "umsgpack", "numpy", "pinocchio"} <= third_party
    for module in sorted(third_party):
        dists = owners.get(module, set())
        assert dists & declared, f"wbc imports {module} ({sorted(dists)}) but pyproject.toml does not declare it"


# -- 7. behaviours the planted bugs broke unseen --------------------------------------------
def _Linear(name, A=None, b=None, C=None, d=None, weight=1.0) -> PythonTask:
    """A test task of given rows: A u = b (or C u <= d), a Python task on the compiled solvers."""
    return PythonTask(name=name, weight=weight, rows_fn=lambda ctx: Rows.make(ctx.snap.J_rtheta.shape[1], A, b, C, d),
                      constraint=C is not None)


def _ctx():
    rob = robot("titan8")
    q, pts = random_state(rob, 3)
    snap = Kinematics(rob).snapshot(q, pts)
    return TaskContext(rob, snap, snap.x, snap.x, snap.l, snap.feet_world.copy(), 0.033)


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_the_hqp_decides_rank_the_same_at_any_scale_of_a_level(scale):
    """A level whose rows have singular values 1 and 1e-8 (below rtol = 1e-6 of its norm): the
    weak direction is cut whatever the rows' units, so u does not depend on their scale."""
    ctx = _ctx()
    nj = ctx.robot.n_joints
    rng = np.random.default_rng(1)
    Q, _ = np.linalg.qr(rng.normal(size=(nj, nj)))
    A = np.diag([1.0, 1e-8]) @ Q[:2]
    b = np.array([1.0, 1.0])
    u = solve_at(HierarchicalQP(rtol=1e-6), Stack([_Linear("t", scale * A, scale * b)]), ctx).u
    np.testing.assert_allclose(u, Q[0], atol=1e-9)       # the strong direction only: |u| = 1, not 1e8


def test_a_feature_on_the_far_border_is_outside_the_image():
    rob = robot("titan8")
    cam = Camera(SensingModel(), rob, 1)
    w, h = rob.cameras[0].intrinsics.width, rob.cameras[0].intrinsics.height
    x = cam.measure(0.0, np.array([w, 10.0, w - 1e-9, 10.0 + 0 * h]))
    assert np.isnan(x[:2]).all() and np.isfinite(x[2:]).all()
    x = cam.measure(0.0, np.array([0.0, h, 0.0, h - 1e-9]))
    assert np.isnan(x[:2]).all() and np.isfinite(x[2:]).all()


@pytest.mark.parametrize("latency, ok", [(10, True), (11, False)])
def test_latency_is_at_most_ten_frames(tmp_path, latency, ok):
    path = scenario_file(tmp_path, [(["timing", "latency_frames"], latency)])
    if ok:
        assert load_scenario(path).latency_frames == 10
    else:
        with pytest.raises(InputError, match="latency_frames = 11: expected 0 .. 10 frames"):
            load_scenario(path)


def test_foot_slip_is_the_length_of_each_foot_displacement():
    res = run(robot("titan8"), BASE.with_duration(0.2))
    slip = np.zeros_like(res.slip)
    slip[2, 1] = [0.003, 0.004, 0.0]           # foot 1 moved 3 mm by 4 mm: 5 mm
    slip[3, 0] = [0.0, 0.0, 0.001]
    s = summarize(replace(res, slip=slip))
    assert s["foot_slip_max_m"] == pytest.approx(0.005, rel=1e-12)


def test_the_upper_template_is_higher_in_the_image():
    """Templates at (0, 0.08) (up), (-0.07, -0.05) (left, down), (0.07, -0.05) (right, down)."""
    res = run(robot("titan8"), BASE.with_duration(0.1))
    for cam in range(2):
        uv = res.x_d.reshape(2, 3, 2)[cam]
        assert uv[0, 1] < uv[1, 1] and uv[0, 1] < uv[2, 1]       # v runs down: up is smaller v
        assert uv[1, 0] < uv[0, 0] < uv[2, 0]                    # u runs right


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_kabsch_returns_a_rotation_even_for_mirrored_points(seed):
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(5, 3))
    f = r * np.array([1.0, -1.0, 1.0]) + rng.normal(size=3)   # a mirror image: no rotation maps r onto it
    R, _ = kabsch(r, f)
    assert abs(np.linalg.det(R) - 1.0) < 1e-12 and np.allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_the_field_of_view_margin_keeps_features_that_far_inside():
    """u = 0: a feature 3 px inside the border violates a 5 px margin by 2 px; one 8 px inside is fine."""
    ctx = _ctx()
    w = ctx.robot.cameras[0].intrinsics.width
    snap = replace(ctx.snap, x=np.full_like(ctx.snap.x, 100.0))
    snap.x[0] = w - 3.0
    snap.x[2] = 8.0
    rows = task_rows(FieldOfView(name="fov", margin=5.0), replace(ctx, snap=snap))
    gap = rows.C @ np.zeros(ctx.robot.n_joints) - rows.d
    m = snap.x.size
    assert gap[0] == pytest.approx(2.0) and gap[m + 2] == pytest.approx(-3.0)
    assert np.sum(gap > 0) == 1


@pytest.mark.parametrize("solver", [HierarchicalQP(), ClosedForm(ignore_inequalities=True)])
def test_task_weights_share_a_level(solver):
    """Two tasks on one level asking u = a and u = b with weights 1 and 3: u = (a + 3 b) / 4."""
    ctx = _ctx()
    nj = ctx.robot.n_joints
    a, b = np.linspace(-1, 1, nj), np.linspace(2, 0, nj)
    level = _Linear("a", np.eye(nj), a) + 3.0 * _Linear("b", np.eye(nj), b)
    np.testing.assert_allclose(solve_at(solver, Stack([level]), ctx).u, (a + 3 * b) / 4, atol=1e-10)


def _qp_oracle(H, g, C, upper):
    """The exact optimum of min 1/2 z'Hz + g'z s.t. C z <= upper (H positive definite) by
    enumerating active sets: the feasible KKT point with nonnegative multipliers."""
    from itertools import combinations

    n, m = H.shape[0], C.shape[0]
    for k in range(min(n, m) + 1):
        for act in combinations(range(m), k):
            A = C[list(act)]
            K = np.block([[H, A.T], [A, np.zeros((k, k))]])
            try:
                sol = np.linalg.solve(K, np.concatenate((-g, upper[list(act)])))
            except np.linalg.LinAlgError:
                continue
            z, lam = sol[:n], sol[n:]
            if np.all(C @ z <= upper + 1e-9) and np.all(lam >= -1e-9):
                return z
    raise AssertionError("no optimum")


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_polish_never_returns_an_infeasible_point(seed):
    """From any feasible iterate (a wrong active-set guess included), polish gives a feasible
    point no worse than the iterate; from a near-optimal one, the exact optimum."""
    rng = np.random.default_rng(seed)
    n, m = 3, 6
    L = rng.normal(size=(n, n))
    H = L @ L.T + 0.1 * np.eye(n)
    g = rng.normal(size=n) * 3
    C = rng.normal(size=(m, n))
    upper = rng.uniform(0.1, 1.0, m)                      # z = 0 is feasible
    cost = lambda z: 0.5 * z @ H @ z + g @ z
    z_star = _qp_oracle(H, g, C, upper)
    guess = rng.uniform(0, 1) * z_star                     # feasible (a convex combination with 0)
    out = polish(H, g, C, upper, guess)
    assert np.all(C @ out <= upper + 1e-7)
    assert cost(out) <= cost(guess) + 1e-9 * max(1.0, abs(cost(guess)))
    near = polish(H, g, C, upper, z_star + 1e-10 * rng.normal(size=n))
    np.testing.assert_allclose(near, z_star, atol=1e-8 * max(1.0, np.abs(z_star).max()))


def test_a_default_run_writes_nothing_on_stderr(tmp_path):
    code, out, err = cli("sway", "--duration", "1", "--out", str(tmp_path / "o"))
    assert code == 0 and err == ""


def test_compare_runs_on_the_kernel_in_lockstep(tmp_path):
    code, out, err = cli("compare", "--duration", "2", "--out", str(tmp_path), "--json")
    result = json.loads(out)
    assert code == 0 and err == ""
    assert result["lockstep_u_diff_max_rad_s"] <= 1e-8 * 1.0   # of max |u| (~0.3 rad/s), floor 1 rad/s


def test_the_library_refuses_the_closed_form_on_inequalities_unless_asked_by_name():
    from wbc.base.errors import InputError

    sc = load_scenario("sway_limits").with_duration(0.2)
    with pytest.raises(InputError, match="the closed form cannot honour the inequality tasks joint_limits, "
                                         "velocity_limits, field_of_view, balance"):
        run(robot("titan8"), sc, "analytic")
    assert run(robot("titan8"), sc, "analytic", ignore_inequalities=True).solver == "analytic"
    assert run(robot("titan8"), sc).solver == "hqp"   # the default follows the stack
