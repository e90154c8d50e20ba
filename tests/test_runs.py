"""Runs to look at again: wbc.lab.log.load_run, `wbc plot`, compare.png, progress bars, and the
README's commands table as Markdown renders it."""

import io
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from markdown_it import MarkdownIt
from PIL import Image
from rich.console import Console

import wbc.app.plots
from conftest import robot
from wbc.app.cli import _parser, main
from wbc.base.errors import InputError
from wbc.lab.log import RUN_KEYS, load_run, saved
from wbc.app.progress import Progress
from wbc.lab.scenario import load_scenario
from wbc.lab.sim import Simulation, run

README = Path(__file__).parent.parent / "README.md"


def cli(*args):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f":
        return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)


@pytest.fixture(scope="module")
def sway_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("sway")
    code, _, err = cli("sway", "--scenario", "sway_noisy", "--solver", "hqp", "--duration", "1", "--out", str(out))
    assert code == 0, err
    return out


def test_load_run_round_trips_every_array_of_run_npz(sway_dir, tmp_path):
    with np.load(sway_dir / "run.npz", allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    assert set(arrays) == set(RUN_KEYS)
    loaded = load_run(sway_dir)                         # the folder, or the file itself
    assert all(same(getattr(loaded, k), arrays[k]) for k in RUN_KEYS)
    assert same(load_run(sway_dir / "run.npz").q, arrays["q"])
    loaded.save(tmp_path / "again.npz")
    again = load_run(tmp_path / "again.npz")
    assert all(same(getattr(again, k), arrays[k]) for k in RUN_KEYS)
    assert loaded.solver.item() == "hqp" and repr(loaded).startswith("SavedRun(titan8, sway_noisy, hqp: ")
    assert np.isnan(loaded.x).any()                     # the noisy scenario's dropouts survive as NaN


def test_a_run_saved_in_memory_is_the_file(sway_dir):
    res = run(robot("titan8"), replace(load_scenario(), duration=0.3))
    mem = saved(res)
    assert mem.t.size == res.t.size and same(mem.u, res.u) and same(mem.x, res.x)
    assert same(mem.velocity_limit, robot("titan8").velocity_limit)


def test_load_run_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_run(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(InputError, match="not a run.npz"):
        load_run(tmp_path / "text.npz")
    np.savez(tmp_path / "other.npz", t=np.zeros(3))
    with pytest.raises(InputError, match="a run.npz without q, u, "):
        load_run(tmp_path / "other.npz")
    code, out, err = cli("plot", str(tmp_path / "other.npz"))
    assert code == 2 and err.startswith("wbc: error:") and len(err.strip().splitlines()) == 1


def test_wbc_plot_draws_every_figure_at_200_dpi(sway_dir, tmp_path):
    code, out, err = cli("plot", str(sway_dir), "--out", str(tmp_path))
    assert code == 0, err
    sizes = {"fig4.png": (7.0, 3.6), "points.png": (9.6, 4.8), "stance.png": (7.0, 3.4), "rates.png": (7.0, 3.4),
             "levels.png": (7.0, 3.8)}
    for name, (w, h) in sizes.items():
        assert f"wrote {tmp_path / name}" in out
        with Image.open(tmp_path / name) as img:
            assert img.size == (round(200 * w), round(200 * h)), (name, img.size)
            assert round(img.info["dpi"][0]) == 200


def test_wbc_plot_draws_the_aids_of_a_run_that_had_them_and_only_then(sway_dir, tmp_path, monkeypatch):
    """aids.png: the estimate's error and the fed-forward velocity, for a run with both; a run
    without either gets none, and a stale one from an earlier run in its folder is removed."""
    sc = load_scenario("sway_miscalibrated_rls").with_duration(1.5)
    sc = replace(sc, feedforward=replace(sc.feedforward, enabled=True))
    res = run(robot("titan8"), sc)
    saved(res).save(tmp_path / "run.npz")
    code, out, err = cli("plot", str(tmp_path))
    assert code == 0, err
    assert f"wrote {tmp_path / 'aids.png'}" in out
    with Image.open(tmp_path / "aids.png") as img:
        assert img.size == (1400, 1160) and round(img.info["dpi"][0]) == 200   # two panels
    seen = []
    monkeypatch.setattr(wbc.app.plots, "_save", lambda fig, fh: seen.append(fig))
    wbc.app.plots.write_aids(load_run(tmp_path), None)
    top, bottom = seen[0].axes
    np.testing.assert_array_equal(top.lines[0].get_ydata(), 100.0 * res.jacobian_error[:, 0])
    np.testing.assert_array_equal(bottom.lines[1].get_ydata(), res.ff_velocity[:, 0])
    code, out, err = cli("plot", str(sway_dir), "--out", str(tmp_path))     # no aids in sway_noisy
    assert code == 0, err
    assert "aids.png" not in out and not (tmp_path / "aids.png").exists()
    with pytest.raises(InputError, match=r"aids.png: the run SavedRun\(titan8, sway_noisy, hqp: .* had neither"):
        wbc.app.plots.write_aids(load_run(sway_dir), None)


def test_the_figures_name_the_solver_that_ran(sway_dir, monkeypatch):
    seen = []
    monkeypatch.setattr(wbc.app.plots, "_save", lambda fig, fh: seen.append(fig))
    run_ = load_run(sway_dir)
    wbc.app.plots.write_fig4(run_, None)
    wbc.app.plots.write_levels(run_, None)
    legend = [t.get_text() for t in seen[0].axes[0].get_legend().get_texts()]
    assert "with the controller (hierarchical QP)" in legend
    assert "hierarchical QP" in seen[1].axes[0].get_title()
    assert [t.get_text() for t in seen[1].axes[0].get_legend().get_texts()][0].startswith("0: ")


def test_wbc_compare_writes_compare_png(tmp_path):
    code, out, err = cli("compare", "--duration", "1", "--out", str(tmp_path))
    assert code == 0, err
    assert f"wrote {tmp_path / 'compare.png'}" in out
    with Image.open(tmp_path / "compare.png") as img:
        assert img.size == (1400, 1120) and round(img.info["dpi"][0]) == 200


def test_progress_draws_only_on_a_terminal_after_its_delay():
    ticks = []   # told the last step done, at least every Simulation.CHUNK steps (every step in Python)
    res = run(robot("titan8"), replace(load_scenario(), dt=0.001, duration=0.6), progress=ticks.append)
    assert ticks[-1] == res.t.size - 1 and all(a < b <= a + Simulation.CHUNK for a, b in zip([-1] + ticks, ticks))
    ticks = []
    res = run(robot("titan8"), replace(load_scenario(), duration=0.2), observe=lambda k, st: None, progress=ticks.append)
    assert ticks == list(range(res.t.size))
    term = io.StringIO()
    with Progress("a run", 10, after=0.0, console=Console(file=term, force_terminal=True, width=80)) as tick:
        for k in range(10):
            tick(k + 1)
    assert "a run" in term.getvalue()
    pipe = io.StringIO()
    with Progress("a run", 10, after=0.0, console=Console(file=pipe, force_terminal=False)) as tick:
        tick(5)
    late = io.StringIO()
    with Progress("a run", 10, after=60.0, console=Console(file=late, force_terminal=True)) as tick:
        tick(5)
    assert pipe.getvalue() == "" and late.getvalue() == ""


def test_the_readme_commands_table_renders_as_one_table():
    """Parsed as Markdown (markdown-it, CommonMark + tables): the Commands section is one table
    with a row per command, none of them lost to a blank line or a stray pipe."""
    text = README.read_text()
    section = text[text.index("## Commands"):text.index("\n## ", text.index("## Commands") + 1)]
    tokens = MarkdownIt("commonmark").enable("table").parse(section)
    tables = [t for t in tokens if t.type == "table_open"]
    assert len(tables) == 1
    rows = [tokens[i + 2].content for i, t in enumerate(tokens) if t.type == "tr_open"
            and tokens[i + 1].type == "td_open"]
    commands = [r.split()[1] for r in rows]
    assert commands == ["sway", "run", "compare", "stack", "serve", "bench", "soak", "variants", "plants",
                        "sweep", "rig", "plot", "schema"], commands
    assert set(commands) == set(_parser()._subparsers._group_actions[0].choices)   # every command, no other
    assert len(rows) == section.count("\n| `wbc ")


def test_help_and_names_a_new_user_meets(tmp_path):
    code, out, err = cli("sway", "--scenario", "sway_horizonal", "--out", str(tmp_path))
    assert code == 2 and "did you mean 'sway_horizontal'?" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(SystemExit), redirect_stdout(io.StringIO()) as help_text:
        main(["sway", "--help"])
    assert "sway.html" in help_text.getvalue()
    with pytest.raises(SystemExit), redirect_stdout(io.StringIO()) as help_text:
        main(["serve", "--help"])
    assert "hierarchical QP" in help_text.getvalue()


def test_figures_take_what_wbc_run_returns_and_labels_follow_the_rig_and_the_motion(tmp_path):
    import matplotlib.pyplot as plt

    from wbc.lab.log import summarize
    from wbc.lab.motion import CircleMotion
    from wbc.app.plots import write_fig4

    rob = robot("titan8")
    rob = replace(rob, cameras=tuple(replace(c, name=f"eye{i}") for i, c in enumerate(rob.cameras)))
    sc = load_scenario().with_motion(CircleMotion(0.02, 0.3, axis=np.array([1.0, 0.0, 0.0])))
    assert sc.name == "sway_horizontal (circle motion)" and sc.duration == pytest.approx(0.3)
    res = run(rob, sc)
    assert summarize(res)["error_camera"] == "eye0"
    texts = []
    original = plt.Figure.savefig

    def capture(fig, *a, **k):
        texts.extend(t.get_text() for ax in fig.axes for t in (ax.title, ax.yaxis.label))
        return original(fig, *a, **k)

    plt.Figure.savefig = capture
    try:
        with open(tmp_path / "fig4.png", "wb") as fh:
            write_fig4(res, fh)                       # a RunResult, as wbc.run returns it
    finally:
        plt.Figure.savefig = original
    assert (tmp_path / "fig4.png").read_bytes()[:4] == b"\x89PNG"
    assert any("camera eye0" in t for t in texts) and not any("left" in t or "Fig. 4" in t for t in texts), texts


def test_a_logged_quantity_has_one_name_from_the_step_to_the_file(tmp_path):
    """Each quantity a step records keeps its name in RunResult, run.npz and SavedRun: the step's
    fields are the log's (those the run derives named in FROM_STEP's comment), every RunResult
    array is the run.npz array of its name, and a saved and reloaded run holds the same values."""
    from dataclasses import fields

    from wbc.lab.log import RunResult
    from wbc.lab.sim import FROM_STEP, StepRecord

    logged = {f.name for f in fields(RunResult) if "per_step" in f.metadata}
    derived = {"valid", "slip", "at_limit", "saturated", "base_true", "base_estimate"}
    assert set(FROM_STEP) == logged - derived
    assert set(FROM_STEP) <= {f.name for f in fields(StepRecord)}
    kept = {f.name for f in fields(RunResult)} - {"robot", "scenario", "solver", "depth_fallbacks", "gate_rejections"}
    assert kept <= set(RUN_KEYS)
    res = run(robot("titan8"), load_scenario().with_duration(0.2), "hqp")
    path = tmp_path / "run.npz"
    saved(res).save(path)
    back = load_run(path)
    for name in sorted(kept):   # (NaN where a value is not tracked: the kinematic plant's contact points)
        a, b = np.asarray(getattr(res, name)), getattr(back, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
    assert back.solver.item() == res.solver and back.robot.item() == res.robot.name


@pytest.mark.parametrize("scenario", ["sway_horizontal", "sway_feedforward"])
def test_every_figure_takes_a_run_result_and_a_saved_run_alike(tmp_path, scenario):
    res = run(robot("titan8"), load_scenario(scenario).with_duration(0.2), "hqp")
    saved(res).save(tmp_path / "run.npz")
    back = load_run(tmp_path / "run.npz")
    assert set(wbc.app.plots.figures_of(res)) == set(wbc.app.plots.figures_of(back))
    for name, draw in wbc.app.plots.figures_of(res).items():
        for r, file in ((res, "result.png"), (back, "saved.png")):
            with open(tmp_path / file, "wb") as fh:
                draw(r, fh)
        assert (tmp_path / "result.png").read_bytes() == (tmp_path / "saved.png").read_bytes(), name
