"""The `wbc` command line.

    wbc sway    [--robot NAME|URDF|RIG] [--rig FILE] [--scenario NAME|FILE] [--out DIR]
                [--duration S] [--solver analytic|hqp] [--json] [--debug]
                [--view [--speed X] [--host H] [--port P] [--wait S]]
    wbc run     SCENARIO [--robot ...] [--solver hqp|closed-form] [--out DIR] [--duration S] [--json] [--check]
                                                   any scenario: a task scenario (an arm among obstacles) or the paper's
    wbc compare [same robot/scenario/out/duration/view flags] [--json] [--debug]
    wbc serve   [SCENARIO] [--robot ...] [--solver ...] [--host H] [--port P] [--speed X]
    wbc stack   [--scenario NAME|FILE] [--robot NAME]     print the scenario's task stack
    wbc soak    [--steps N] [--robot ...] [--scenario ...] [--json]   memory and stance over N steps
    wbc bench   [--calls N] [--rounds R] [--no-peers] [--out DIR] [--json]  step cost, peers, scaling
    wbc plot    RUN [--out DIR]                    a saved run's figures
    wbc variants [--scenario ...] [--robot ...] [--solver ...] [--duration S] [--out DIR] [--json]
                                                   the law's variants (feed-forward, estimation), one plot
    wbc rig     URDF [--out FILE] [--package-dir DIR]... [--srdf FILE] [--feet A,B,..] [--name N] [--force]
                                                   propose a rig file for a robot of one's own
    wbc plants  [--scenario ...] [--robot ...] [--solver ...] [--camera ...]   the kinematic and MuJoCo plants
    wbc sweep   SWEEP [--workers N | --scheduler ADDR] [--resume] [--out DIR]   a study of many runs (Dask)
    wbc schema  [--out DIR]                        the JSON Schemas of scenario, rig and sweep files

Ctrl-C and SIGTERM stop a run or a server cleanly (exit status 130 / 143): the view's server
runs on a thread of this process, so no server outlives it.

Exit status: 0 on success, 2 for usage and input errors, 1 for failures at run time, 141
(128 + SIGPIPE) without a word when stdout is closed by its reader (`wbc sway --json | head`:
the files are written first). Errors are one line on stderr (`wbc: error: ...`); --debug shows
the traceback instead.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import warnings
from pathlib import Path

from ..base.version import __version__
from ..base.errors import InputError, WbcError, WbcWarning
from ..base.text import one_line as _one_line
from ..base.text import table_text as _text


def Progress(label: str, total: int):   # noqa: N802 - the class, imported when a command first draws one
    """wbc.app.progress.Progress (rich), imported on first use: the command line's own imports stay
    light, so that a Ctrl-C at any moment lands under the signal handlers `main` installs."""
    from .progress import Progress as Bar

    return Bar(label, total)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="wbc", description="Vision-guided whole-body control of legged robots.")
    ap.add_argument("--version", action="version", version=f"wbc {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    sway = sub.add_parser("sway", help="run the paper's swaying experiment (closed-form law, eq. 14)",
                          description="Run a swaying scenario; print a summary; write run.npz, "
                                      "summary.json, fig4.png and sway.html (a self-contained recording of "
                                      "the run in meshcat's viewer).")
    comp = sub.add_parser("compare", help="closed form against the hierarchical QP, step by step",
                          description="Run a scenario with both solvers in lockstep and free; print the "
                                      "differences; write compare.json and compare.png.")
    runp = sub.add_parser("run", help="run any scenario: a task scenario (an arm among obstacles, ...) or the paper's",
                          description="Run a scenario of either kind. A task scenario (kind = \"tasks\"): print a "
                                      "summary; write run.npz, summary.json and run.html (the recording in the "
                                      "browser view). The paper's kind: what `wbc sway --scenario SCENARIO` does.")
    runp.add_argument("scenario_pos", metavar="SCENARIO", help="scenario name or TOML file")
    runp.add_argument("--robot", help="the robot (default: the scenario's)")
    runp.add_argument("--solver", choices=["hqp", "closed-form"],
                      help="hqp: the strict hierarchical QP; closed-form: the closed form (the paper's kind: "
                           "eq. 14), refused for a stack with inequality tasks without --ignore-inequalities "
                           "(default: the scenario's; the paper's kind: the HQP where its stack has "
                           "inequality tasks, else the closed form)")
    runp.add_argument("--debug", action="store_true", help="show tracebacks")
    show = sub.add_parser("stack", help="print a scenario's task stack with its row counts")
    serve = sub.add_parser("serve", help="serve a run in the browser, replayed in a loop until Ctrl-C",
                           description="Compute a run, then replay it in the browser view at real time, "
                                       "in a loop, until Ctrl-C or SIGTERM.")
    serve.add_argument("scenario_pos", nargs="?", metavar="SCENARIO", help="scenario name or TOML file")
    soak = sub.add_parser("soak", help="many control steps without a log: memory and stance over time",
                          description="Run the scenario's motion, repeated, for --steps control steps "
                                      "keeping no log; print the resident memory at the start and the end "
                                      "and the largest stance error, foot slip and |u|.")
    soak.add_argument("--steps", type=int, default=1_000_000, help="control steps (default 1000000, at most 10^9)")
    soak.add_argument("--json", action="store_true", help="print the result as JSON on stdout, nothing else")
    plot = sub.add_parser("plot", help="draw a saved run's figures (fig4, every point, stance, joint rates, levels)",
                          description="Load a run.npz (or a folder holding one) and draw fig4.png, points.png, "
                                      "stance.png, rates.png and levels.png, 200 dpi, into --out (default: the "
                                      "run's folder).")
    plot.add_argument("run", metavar="RUN", help="run.npz, or the folder wbc sway wrote it into")
    plot.add_argument("--out", help="output folder (default: the run's folder)")
    plot.add_argument("--debug", action="store_true", help="show tracebacks")
    bench = sub.add_parser("bench", help="time a control step against pink and placo, and its scaling",
                           description="Time wbc's control step (closed form, HQP, HQP with bounds) and the "
                                       "peers' (pink, placo, in environments of their own under .bench/) in "
                                       "alternating rounds; time the scaling in legs and feature points. "
                                       "Writes DIR/bench.json, its tables as DIR/bench.md, and DIR/scaling.png.")
    bench.add_argument("--calls", type=int, default=250, help="calls per round and candidate (default 250, "
                                                              f"at most {MAX_CALLS})")
    bench.add_argument("--rounds", type=int, default=8, help=f"alternating rounds (default 8, at most {MAX_ROUNDS})")
    bench.add_argument("--no-peers", action="store_true", help="skip pink and placo")
    bench.add_argument("--runs", type=int, default=10, help="repeats of the whole-run timings (default 10; "
                       "0: none; the rendered run is timed once)")
    bench.add_argument("--out", default="out", help="output folder (default: out)")
    bench.add_argument("--json", action="store_true", help="print the result as JSON on stdout, nothing else")
    bench.add_argument("--debug", action="store_true", help="show tracebacks")
    variants = sub.add_parser("variants", help="a scenario with its law's variants (feed-forward, estimated "
                                               "Jacobians), on one plot",
                              description="Run the scenario with its law's variants (feedback alone; the "
                                          "moving target's image velocity fed forward; on a miscalibrated rig "
                                          "also the image Jacobian estimated by Broyden, by RLS, and by RLS from "
                                          "exploration); print their figures; write variants.json and "
                                          "variants.png (point 1's error in each).")
    rig = sub.add_parser("rig", help="propose a rig file (feet, cameras, neutral pose) for a URDF of your own",
                         description="List a URDF's joint order and leaf frames, propose its feet (the leaf "
                                     "frames lowest at the neutral pose, one per leg), its cameras, package_dirs "
                                     "and SRDF reference pose, write the rig file and load it back.")
    rig.add_argument("urdf", metavar="URDF", help="the robot's URDF (its base becomes a free flyer)")
    rig.add_argument("--out", help="rig file to write (default: URDF's stem + .toml in the current folder)")
    rig.add_argument("--package-dir", action="append", metavar="DIR",
                     help="a folder holding the packages of package:// meshes (repeatable; default: found "
                          "above the URDF)")
    rig.add_argument("--srdf", help="SRDF with reference poses (default: ../srdf/STEM.srdf or one beside the URDF)")
    rig.add_argument("--feet", help="comma-separated foot frames, instead of the proposed ones")
    rig.add_argument("--name", help="the rig's name (default: the URDF's stem)")
    rig.add_argument("--force", action="store_true", help="replace an existing rig file")
    rig.add_argument("--debug", action="store_true", help="show tracebacks")
    plants = sub.add_parser("plants", help="a scenario on the kinematic and the MuJoCo plant, on one figure",
                            description="Run the scenario on both plants (wbc.lab.plant) and draw both error "
                                        "curves, stance errors and foot slips on one figure: plants.png and "
                                        "plants.json in --out.")
    sweep = sub.add_parser("sweep", help="a scenario over many values of its keys, robots, solvers, plants (Dask)",
                           description="Run a sweep file's runs on Dask (a local cluster, or --scheduler), "
                                       "writing each run's row to DIR/sweep.sqlite as it finishes; then "
                                       "DIR/sweep.csv and DIR/sweep.png, and the best and worst rows.")
    sweep.add_argument("sweep", metavar="SWEEP", help="the sweep file (TOML; see wbc/app/sweep.py)")
    sweep.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    sweep.add_argument("--scheduler", help="a Dask scheduler's address, tls://HOST:PORT (certificates from Dask's "
                       "config) or tcp://HOST:PORT, instead of local workers")
    sweep.add_argument("--dashboard", action="store_true",
                       help="serve Dask's dashboard at http://127.0.0.1:8787 during a local sweep (default: none)")
    sweep.add_argument("--resume", action="store_true", help="complete DIR's sweep: run only the runs it lacks")
    sweep.add_argument("--out", default="out", help="output folder (default: out)")
    sweep.add_argument("--json", action="store_true", help="print the rows as JSON on stdout, nothing else")
    sweep.add_argument("--debug", action="store_true", help="show tracebacks")
    schema = sub.add_parser("schema", help="write the JSON Schemas of the scenario, rig and sweep files",
                            description="Write scenario.schema.json, rig.schema.json and sweep.schema.json "
                                        "into --out, for TOML editors (taplo, Even Better TOML) to complete "
                                        "and check those files.")
    schema.add_argument("--out", default="schemas", help="output folder (default: schemas)")
    schema.add_argument("--debug", action="store_true", help="show tracebacks")
    for p in (sway, comp, show, serve, soak, variants, plants):
        p.add_argument("--robot", help="shipped robot name, rig file (.toml) or URDF (default: the scenario's)")
        p.add_argument("--rig", help="rig file (TOML: feet, cameras, intrinsics) for a URDF given with --robot")
        p.add_argument("--scenario", help="shipped scenario name or TOML file (default: sway_horizontal)")
        p.add_argument("--debug", action="store_true", help="show tracebacks")
    for p in (sway, comp, serve, soak, variants):
        p.add_argument("--plant", choices=["kinematic", "mujoco"],
                       help="the world: kinematic (the closed chain, exact) or mujoco (physics); default: the "
                            "scenario's [plant] type")
    for p in (sway, comp, serve, soak, variants, plants):
        p.add_argument("--camera", choices=["projected", "rendered"],
                       help="the features: the true projection, or detected in MuJoCo's rendered images; "
                            "default: the scenario's [sensing] camera")
    for p in (sway, runp, comp, variants, plants):
        p.add_argument("--out", default="out", help="output folder (default: out)")
        p.add_argument("--duration", type=float, help="run length in s (default: the scenario's)")
        p.add_argument("--json", action="store_true", help="print the result as JSON on stdout, nothing else")
    for p in (sway, serve, soak, variants, plants):
        p.add_argument("--solver", default="auto", choices=["auto", "analytic", "hqp"],
                       help="auto (default): the HQP where the stack has inequality tasks, else the closed form; "
                            "analytic: the closed form, eq. 14; hqp: the strict hierarchical QP")
    for p in (sway, runp, comp, serve, soak, variants, plants):
        p.add_argument("--ignore-inequalities", action="store_true",
                       help="let the closed form solve a stack with inequality tasks without them (they are "
                            "reported as ignored; the model's own joint limits still bound every command)")
    for p in (sway, runp):
        p.add_argument("--check", action="store_true",
                       help="exit 1 if the run fails its verdict (the scenario's [expect] bounds)")
    for p in (sway, runp, comp):
        p.add_argument("--view", action="store_true",
                       help="stream the run into the browser view as it is computed (prints the URL)")
        p.add_argument("--wait", type=float, default=30.0,
                       help=f"with --view: seconds to wait for a browser before starting (default 30, "
                            f"at most {MAX_WAIT:g})")
    for p in (sway, runp, comp, serve):
        p.add_argument("--speed", type=float, default=1.0,
                       help=f"view playback speed, x real time (default 1, {SPEED_RANGE[0]:g} .. {SPEED_RANGE[1]:g})")
        p.add_argument("--host", default="127.0.0.1",
                       help="address the view listens on (default 127.0.0.1; another one is warned about)")
        p.add_argument("--port", type=int, default=7000, help="first port to try (default 7000; the next free one is used)")
    return ap


class _Terminated(Exception):
    """SIGTERM, raised in the main thread so that every `with` block cleans up."""


def _reason(exc: BaseException) -> str:
    """Why a run stopped, for summary.json and run.npz."""
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (Ctrl-C)"
    if isinstance(exc, _Terminated):
        return "SIGTERM"
    return f"error: {exc}"


class _Signals:
    """SIGINT and SIGTERM for the length of one command (installed by `main`).

    The first signal stops what runs: KeyboardInterrupt (SIGINT) or _Terminated (SIGTERM) is
    raised in the main thread, so every `with` block cleans up and a run's completed steps are
    kept. From then on nothing is raised again: the command goes on to put its files in place,
    and every later signal is only counted; it hurries the write (the figures and the recording,
    not yet written, are left out: run.npz and summary.json always come). After `hold()` (a
    completed run about to be written) the first signal is not raised either: the files are
    written, then the command exits 130 / 143. A signal the process ignores (SIGINT under nohup
    or in a background job) stays ignored."""

    def __init__(self):
        self.first: int | None = None
        self.later = 0
        self.holding = False
        self._saved: dict = {}

    def install(self) -> None:
        import threading

        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(sig)
            if handler is not signal.SIG_IGN:
                self._saved[sig] = handler
                signal.signal(sig, self._on_signal)

    def restore(self) -> None:
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)

    def _on_signal(self, signum, frame):
        if self.first is not None:
            self.later += 1
            return
        self.first = signum
        if not self.holding:
            raise self.stop()

    def stop(self) -> BaseException:
        """The exception the first signal stands for."""
        return KeyboardInterrupt() if self.first == signal.SIGINT else _Terminated()

    def hold(self) -> None:
        """From now until the command ends, a signal waits for the files to be in place."""
        self.holding = True

    def hurried(self) -> bool:
        """A signal came while the files were being written (or a second one after a stop)."""
        return self.later > 0 or (self.holding and self.first is not None)


_SIGNALS = _Signals()


MAX_WAIT = 3600.0            # s, --wait
SPEED_RANGE = (1e-3, 1e3)   # x real time, --speed
MAX_CALLS, MAX_ROUNDS = 10**6, 1000


def _check_view_flags(args) -> None:
    """--speed, --port, --host and --wait, checked before any run is computed."""
    lo, hi = SPEED_RANGE
    if not lo <= args.speed <= hi:   # NaN fails too
        raise InputError(f"--speed {args.speed!r}: expected a positive number in {lo:g} .. {hi:g} (x real time)")
    if not 1 <= args.port <= 65535:
        raise InputError(f"--port {args.port}: expected a port number in 1 .. 65535")
    if not args.host.strip():
        raise InputError(f"--host {args.host!r}: expected an address (127.0.0.1, localhost, ::1 or another "
                         "of this machine's)")
    wait = getattr(args, "wait", None)
    if wait is not None and not 0 <= wait <= MAX_WAIT:
        raise InputError(f"--wait {wait!r}: expected a number of seconds in 0 .. {MAX_WAIT:g}")


def _write_outputs(result, out: Path, figures: bool) -> tuple[dict, dict]:
    """The run's summary, and its files written as a set (run.npz, summary.json and, with
    `figures`, fig4.png and sway.html; a signal from here on waits for them, and leaves the
    figures not yet written out); (summary, paths)."""
    from .export import write_html
    from ..base.files import write_set
    from . import plots
    from ..lab.log import run_writers, summarize

    _SIGNALS.hold()
    summary = summarize(result)
    writers = run_writers(result, summary)
    if figures and not _SIGNALS.hurried():
        writers["fig4.png"] = lambda fh: plots.write_fig4(result, fh)
        writers["sway.html"] = lambda fh: write_html(result, fh)
    paths = write_set(out, writers, optional=("fig4.png", "sway.html"), hurried=_SIGNALS.hurried)
    return summary, paths


def _view(args, robot, scenario, solver):
    """A started ViewServer and LiveView for --view / serve, with the URL printed (stderr if --json)."""
    from .server import ViewServer
    from .view import LiveView

    from .server import is_loopback

    from ..lab.taskscenario import TaskScenario
    from .view import TaskLiveView

    server = ViewServer(args.host, args.port)
    if not is_loopback(args.host):
        print(_one_line(f"wbc: warning: --host {args.host} listens beyond this machine's loopback: anyone who "
                        f"can reach port {server.port} there can watch the run"), file=sys.stderr, flush=True)
    try:
        kind = TaskLiveView if isinstance(scenario, TaskScenario) else LiveView
        view = kind(server, robot, scenario, solver, speed=args.speed)
    except BaseException:
        server.stop()
        raise
    out = sys.stderr if getattr(args, "json", False) else sys.stdout
    print(f"view: {server.url}", file=out, flush=True)
    return server, view


def _load(args):
    from ..core.robot import load_robot
    from ..lab.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if getattr(args, "duration", None) is not None:
        scenario = scenario.with_duration(args.duration)
    if getattr(args, "plant", None) is not None:
        scenario = scenario.with_plant(args.plant)
    if getattr(args, "camera", None) is not None:
        scenario = scenario.with_camera(args.camera)
    _check_solver(args, scenario.stack)
    return load_robot(args.robot or scenario.robot, rig=args.rig), scenario


def _check_solver(args, stack) -> None:
    """args.solver resolved for the stack ("auto": the HQP where it has inequality tasks); the
    closed form refused (one line) for a stack with inequality tasks unless --ignore-inequalities."""
    from ..core.solvers import ClosedForm, check_closed_form, resolve_solver

    ignore = getattr(args, "ignore_inequalities", False)
    if getattr(args, "solver", None) is not None:
        args.solver = resolve_solver(args.solver, stack)
    if getattr(args, "solver", "analytic") == "analytic":   # (compare has no --solver: its closed form)
        try:
            check_closed_form(ClosedForm(ignore_inequalities=ignore), stack)
        except InputError as exc:
            raise InputError(str(exc).replace("ClosedForm(ignore_inequalities=True) / ", "")) from None


def _load_for_output(args) -> tuple[Path, object, object]:
    """(the output folder, robot, scenario) of a command that runs and writes: the folder
    checked writable, the run's log checked against its bound, before any work."""
    from ..base.files import check_output_folder
    from ..lab.log import check_log_size

    out = Path(args.out)
    check_output_folder(out)
    robot, scenario = _load(args)
    check_log_size(robot, scenario)
    return out, robot, scenario


def _sway(args) -> int:
    from ..base.jsonio import strict_json
    from ..lab.sim import run

    _check_view_flags(args)
    out, robot, scenario = _load_for_output(args)
    try:
        if args.view:
            server, view = _view(args, robot, scenario, args.solver)
            with server:
                server.wait_for_browser(args.wait)
                result = run(robot, scenario, args.solver, observe=view.observe, stop_reason=_reason,
                             ignore_inequalities=args.ignore_inequalities)
                _SIGNALS.hold()   # stopping the server and writing: a signal waits for the files
        else:
            with Progress(f"{scenario.name}, {args.solver}", scenario.steps + 1) as tick:
                result = run(robot, scenario, args.solver, stop_reason=_reason, progress=tick,
                             ignore_inequalities=args.ignore_inequalities)
    except WbcError as stopped:
        from ..lab.sim import RunStopped   # (imported with run, above)

        if not isinstance(stopped, RunStopped):
            raise
        # nothing lost: every completed step is written before the stop is reported (in main)
        _, paths = _write_outputs(stopped.result, out, figures=False)
        stopped.note = f"run stopped at t = {stopped.result.t[-1] if stopped.result.t.size else 0:.3f} s; " \
                       f"wrote {paths['run.npz']} and {paths['summary.json']}"
        raise
    summary, paths = _write_outputs(result, out, figures=True)
    if args.json:
        print(strict_json(summary))
    else:
        _print_summary(summary, paths)
    return 1 if args.check and not summary["verdict"]["passed"] else 0


def _compare(args) -> int:
    from .compare import compare
    from ..base.jsonio import strict_json
    from ..lab.log import saved
    from .plots import write_compare

    _check_view_flags(args)
    out, robot, scenario = _load_for_output(args)
    if args.view:
        server, view = _view(args, robot, scenario, "analytic (lockstep with hqp)")
        with server:
            server.wait_for_browser(args.wait)
            comparison = compare(robot, scenario, observe=view.observe, ignore_inequalities=args.ignore_inequalities)
            _SIGNALS.hold()
    else:
        with Progress(f"compare {scenario.name}: lockstep, then both free runs", 3 * (scenario.steps + 1)) as tick:
            comparison = compare(robot, scenario, progress=tick, ignore_inequalities=args.ignore_inequalities)
    _SIGNALS.hold()
    result = comparison.summary
    text = strict_json(result)
    path, figure = out / "compare.json", out / "compare.png"
    analytic, hqp = saved(comparison.analytic), saved(comparison.hqp)
    if _write_result(args, out, "compare", text,
                     lambda fh: write_compare(analytic, hqp, comparison.lockstep_du, fh)):
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"wbc compare: {result['robot']}, {result['scenario']} ({result['steps']} steps)")
    table.add_column("figure")
    table.add_column("value", justify="right")
    fixed = result["fixed_vs_distance_u_diff_max_rad_s"]
    rows = [("lockstep max |u_analytic - u_hqp|", f"{result['lockstep_u_diff_max_rad_s']:.3g} rad/s"),
            ("lockstep max |u_distances - u_fixed_feet| (HQP)", "n/a" if fixed is None else f"{fixed:.3g} rad/s")]
    rows += [(f"max residual, {lv['level']}", f"analytic {lv['analytic_residual_max']:.3g} / "
                                              f"hqp {lv['hqp_residual_max']:.3g}") for lv in result["levels"]]
    rows += [("free runs: max joint-angle difference", f"{result['trajectory_joint_diff_max_rad']:.3g} rad"),
             ("free runs: max base-position difference", f"{result['trajectory_base_diff_max_m']:.3g} m"),
             ("free runs: max feature difference", f"{result['trajectory_feature_diff_max_px']:.3g} px"),
             ("peak |x - x_d| point 1, analytic / hqp",
              f"{result['analytic']['error_peak_px']:.3f} / {result['hqp']['error_peak_px']:.3f} px"),
             ("median step, analytic / hqp",
              f"{result['analytic']['step_us_median']:.0f} / {result['hqp']['step_us_median']:.0f} us")]
    for row in rows:
        table.add_row(*row)
    console = Console(width=None if sys.stdout.isatty() else 120)
    console.print(table)
    console.print(f"wrote {path}")
    console.print(f"wrote {figure}")
    return 0


def _serve(args) -> int:
    from ..lab.sim import run

    if args.scenario_pos is not None:
        if args.scenario is not None:
            raise InputError("give the scenario once: as SCENARIO or as --scenario")
        args.scenario = args.scenario_pos
    from ..lab.log import check_log_size

    _check_view_flags(args)
    from ..lab.scenario import load_any_scenario
    from ..lab.taskscenario import TaskScenario

    scenario = load_any_scenario(args.scenario)
    if isinstance(scenario, TaskScenario):   # a task scenario: run it, then replay
        from ..core.robot import load_robot
        from ..lab.taskrun import run_tasks

        robot = load_robot(args.robot or scenario.robot)
        solver = "hqp" if args.solver == "hqp" else scenario.solver
        result = run_tasks(robot, scenario, solver, ignore_inequalities=args.ignore_inequalities)
        server, view = _view(args, robot, scenario, solver)
    else:
        robot, scenario = _load(args)
        check_log_size(robot, scenario)
        result = run(robot, scenario, args.solver, ignore_inequalities=args.ignore_inequalities)
        server, view = _view(args, robot, scenario, args.solver)
    with server:
        print("replaying in a loop; Ctrl-C to stop", flush=True)
        while True:
            view.replay(result)


def _soak(args) -> int:
    from .soak import soak

    from .soak import MAX_SOAK_STEPS

    if not 1 <= args.steps <= MAX_SOAK_STEPS:
        raise InputError(f"--steps {args.steps}: expected a positive number of control steps, at most "
                         f"{MAX_SOAK_STEPS}")
    robot, scenario = _load(args)
    report = None if args.json else (lambda k, rss: print(f"  {k:>9} steps, RSS {rss:.1f} MiB", flush=True))
    with Progress(f"soak {scenario.name}", args.steps) as tick:
        result = soak(robot, scenario, args.steps, args.solver, report=report, progress=tick)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{result['steps']} steps in {result['seconds']:.1f} s: RSS {result['rss_start_mib']:.1f} MiB "
              f"at the start, {result['rss_end_mib']:.1f} MiB at the end (max {result['rss_max_mib']:.1f}); "
              f"stance error max {result['stance_error_max_m'] * 1e3:.4f} mm, foot slip max "
              f"{result['foot_slip_max_m'] * 1e3:.4f} mm, |u| max {result['u_max_rad_s']:.3f} rad/s")
    return 0


def _plot(args) -> int:
    from ..base.files import check_output_folder, write_set
    from ..lab.log import load_run
    from .plots import FIGURES, figures_of

    run = load_run(args.run)
    source = Path(args.run)
    out = Path(args.out) if args.out else (source if source.is_dir() else source.parent)
    check_output_folder(out)
    paths = write_set(out, {name: (lambda fh, draw=draw: draw(run, fh)) for name, draw in figures_of(run).items()},
                      family=tuple(FIGURES))
    print(f"{run!r}")
    for path in paths.values():
        print(f"wrote {path}")
    return 0


def _bench(args) -> int:
    import tempfile

    from . import bench

    if not (1 <= args.calls <= MAX_CALLS and 1 <= args.rounds <= MAX_ROUNDS):
        raise InputError(f"--calls {args.calls} --rounds {args.rounds}: expected 1 .. {MAX_CALLS} calls and "
                         f"1 .. {MAX_ROUNDS} rounds")
    if not 0 <= args.runs <= MAX_ROUNDS:
        raise InputError(f"--runs {args.runs}: expected 0 .. {MAX_ROUNDS} repeats")
    from ..base.files import check_output_folder

    check_output_folder(Path(args.out))
    say = (lambda text: print(text, file=sys.stderr)) if args.json else print
    with Progress("bench: alternating rounds", args.rounds) as tick:
        steps = bench.benchmark(args.calls, args.rounds, not args.no_peers, say=say, progress=tick)
    result = {"machine": bench.machine(), "steps": steps}
    with tempfile.TemporaryDirectory() as tmp:
        result["scaling"] = bench.scaling(Path(tmp))
    from .armbench import ARM_PEERS, MINK_PACKAGES, arm_reach

    envs = {**{env: packages for env, packages, _ in bench.PEERS.values()}, "mink": MINK_PACKAGES}
    arm_pythons = {} if args.no_peers else {label: bench.peer_python(env, envs[env], Path(".bench"), say)
                                            for label, (env, _) in ARM_PEERS.items()}
    result["arm_reach"] = arm_reach(arm_pythons)
    result["runs"] = bench.runs(args.runs)
    result["api"] = bench.api_costs(args.calls * args.rounds)
    result["per_step"] = bench.per_step(result["runs"], result["api"])
    from .benchreport import markdown
    from ..base.files import write_set

    out = Path(args.out)
    text = json.dumps(result, indent=2)
    files = ("bench.json", "bench.md", "scaling.png")
    write_set(out, {"bench.json": lambda fh: fh.write((text + "\n").encode()),
                    "bench.md": lambda fh: fh.write(markdown(result).encode()),
                    "scaling.png": lambda fh: bench.plot_scaling(result["scaling"], fh)}, family=files)
    if args.json:
        print(text)
        return 0
    print(f"medians over {args.rounds} alternating rounds of {args.calls} calls\n")
    print(markdown(result))
    print(f"wrote {', '.join(str(out / f) for f in files)}")
    return 0


def _write_result(args, out: Path, stem: str, text: str, draw) -> bool:
    """STEM.json (the result's JSON text) and STEM.png (drawn by `draw(fh)`) into `out`, as a
    set; with --json the text on stdout too, and True: nothing more is to be printed."""
    from ..base.files import write_set

    write_set(out, {f"{stem}.json": lambda fh: fh.write((text + "\n").encode()), f"{stem}.png": draw},
              family=(f"{stem}.json", f"{stem}.png"))
    if args.json:
        print(text)
    return bool(args.json)


def _sweep(args) -> int:
    from ..base.files import check_output_folder
    from .plots import write_sweep
    from .sweep import DASHBOARD, DASK_LOG, load_sweep, log_dask_to, run_sweep

    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise InputError(f"--workers {args.workers}: expected 1 .. 1024 worker processes")
    if args.workers is not None and args.scheduler is not None:
        raise InputError("--workers and --scheduler: expected one (local workers, or a cluster's scheduler)")
    if args.dashboard and args.scheduler is not None:
        raise InputError("--dashboard and --scheduler: the dashboard is the local cluster's (a cluster's scheduler "
                         "serves its own)")
    out = Path(args.out)
    check_output_folder(out)
    sweep = load_sweep(args.sweep)
    out.mkdir(parents=True, exist_ok=True)
    log_dask_to(out / DASK_LOG)   # to the command's end: Dask's loop outlives the cluster
    total = sweep.count
    label = f"sweep {Path(args.sweep).name}"
    with Progress(label, total) as tick:
        done = [0]

        def progress(n, n_failed):   # runs done and failed (stopped), the time left
            tick.describe(f"{label}: {n_failed} stopped")
            done[0] += n
            tick(done[0])

        if args.dashboard:
            print(f"Dask's dashboard: http://{DASHBOARD}/status", flush=True)
        rows = run_sweep(sweep, out, args.workers, args.scheduler, args.resume, progress, dashboard=args.dashboard)
    _SIGNALS.hold()
    axes = list(sweep.axes)
    from ..base.files import write_set

    # the table first, on its own: whatever the figure does, the rows are written
    # (the earlier sweep's figure goes with it), then the figure
    write_set(out, {"sweep.csv": lambda fh: fh.write(rows.to_csv(index=False).encode())},
              family=("sweep.csv", "sweep.png"))
    write_set(out, {"sweep.png": lambda fh: write_sweep(rows, axes, fh)}, family=())
    if args.json:
        print(rows.to_json(orient="records"))
        return 0
    shown = rows.sort_values("peak_ratio", na_position="last")
    cols = [*axes, "robot", "solver", "plant", "seed", "peak_ratio", "stance_error_max_m", "passed", "error"]
    ran, seconds, n = rows.attrs["ran"], rows.attrs["seconds"], rows.attrs["workers"]
    if ran:
        overhead = seconds * n / ran - rows["seconds"].mean()
        print(f"{ran} runs in {seconds:.2f} s on {n} worker(s): {1e3 * seconds * n / ran:.1f} ms of worker time a run, "
              f"{1e3 * rows['seconds'].mean():.1f} ms of it the run itself (overhead {1e3 * overhead:.1f} ms)")
    print(f"{len(rows)} runs ({int((rows['error'] != '').sum())} stopped, "
          f"{int((~rows['passed'].astype(bool)).sum())} failed their verdict); best and worst by peak ratio:")
    for part in (shown[cols].head(5), shown[cols].tail(5)):
        for line in part.to_string(index=False).splitlines():
            print(_text(line))
    print(f"wrote {out / 'sweep.sqlite'}, {out / 'sweep.csv'} and {out / 'sweep.png'}")
    return 0


def _plants(args) -> int:
    from ..base.jsonio import strict_json
    from ..lab.log import saved
    from .plants import run_plants, plants_summary
    from .plots import write_plants

    out, robot, scenario = _load_for_output(args)
    with Progress(f"{scenario.name} on both plants, {args.solver}", 2 * (scenario.steps + 1)) as tick:
        runs = run_plants(robot, scenario, args.solver, progress=tick)
    _SIGNALS.hold()
    result = plants_summary(robot, scenario, args.solver, runs)
    text = strict_json(result)
    shown = {kind: saved(r) for kind, r in runs.items()}
    if _write_result(args, out, "plants", text, lambda fh: write_plants(shown, fh)):
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=_text(f"wbc plants: {robot.name}, {scenario.name}, {args.solver}"))
    for col in ("plant", "peak ratio", "stance mm", "foot slide / rise mm", "contact roll mm", "feet off steps",
                "cone use", "odometry mm", "verdict"):
        table.add_column(col, justify="left" if col == "plant" else "right")
    for kind, v in result["plants"].items():
        table.add_row(kind, _figure(v["peak_ratio"], ".4f"), _figure(v["stance_error_max_m"], ".3f", 1e3),
                      f'{_figure(v["foot_slide_max_m"], ".3f", 1e3)} / {_figure(v["foot_rise_max_m"], ".3f", 1e3)}',
                      _figure(v["contact_roll_max_m"], ".2f", 1e3), str(v["foot_lift_steps"]),
                      _figure(v["friction_cone_max"], ".3f"), _figure(v["base_estimate_error_max_m"], ".3f", 1e3),
                      "passed" if v["verdict_passed"] else "failed")
    Console().print(table)
    print(f"wrote {out / 'plants.json'}\nwrote {out / 'plants.png'}")
    return 0


def _variants(args) -> int:
    from ..base.jsonio import strict_json
    from ..lab.log import saved, summarize
    from .plots import write_variants
    from .variants import jacobian_error_end, run_variants, variant_scenarios

    out, robot, scenario = _load_for_output(args)
    n = len(variant_scenarios(scenario))
    with Progress(f"variants of {scenario.name}, {args.solver}", n * (scenario.steps + 1)) as tick:
        runs = run_variants(robot, scenario, args.solver, progress=tick)
    _SIGNALS.hold()
    keys = ("peak_ratio", "error_peak_px", "error_rms_px", "stance_error_max_m", "foot_slip_max_m", "u_max_rad_s")
    scenarios = variant_scenarios(scenario)
    result = {"robot": robot.name, "scenario": scenario.name, "solver": args.solver, "variants": {}}
    for label, r in runs.items():
        error, whose = jacobian_error_end(robot, scenarios[label], r)
        result["variants"][label] = {**{k: summarize(r)[k] for k in keys}, "jacobian_error_end": error,
                                     "jacobian_of": whose, "stop_reason": r.stop_reason}
    text = strict_json(result)
    shown = {label: saved(r) for label, r in runs.items()}
    if _write_result(args, out, "variants", text, lambda fh: write_variants(shown, fh)):
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=_text(f"wbc variants: {robot.name}, {scenario.name}, {args.solver}"))
    for col in ("variant", "peak ratio", "peak error px", "RMS error px", "stance mm", "max |u| rad/s",
                "J_xp error at the end"):
        table.add_column(col, justify="left" if col == "variant" else "right")
    for label, v in result["variants"].items():
        table.add_row(label, _figure(v["peak_ratio"], ".4f"), _figure(v["error_peak_px"], ".3f"),
                      _figure(v["error_rms_px"], ".3f"), _figure(v["stance_error_max_m"], ".4f", 1e3),
                      _figure(v["u_max_rad_s"], ".4f"),
                      f"{100 * v['jacobian_error_end']:.1f} % ({'the estimate' if v['jacobian_of'] == 'estimate' else 'the model'})")
    console = Console(width=None if sys.stdout.isatty() else 120)
    console.print(table)
    for label, v in result["variants"].items():
        if v["stop_reason"] != "completed":
            console.print(_text(f"{label}: stopped, {v['stop_reason']}"))
    console.print(f"wrote {_text(out / 'variants.json')} and {_text(out / 'variants.png')}")
    return 0


def _rig(args) -> int:
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from .rig import propose, write_rig

    from ..base.files import check_output_folder
    from ..base.limits import MAX_NAME

    urdf = Path(args.urdf)
    out = Path(args.out) if args.out else Path(f"{urdf.stem}.toml")
    if out.suffix != ".toml" or (args.out or "").endswith("/"):
        raise InputError(f"--out {_one_line(args.out or out)}: expected a rig file name ending in .toml")
    if out.is_dir():
        raise InputError(f"--out {out}: a folder: expected a rig file name ending in .toml")
    if out.exists() and not args.force:
        raise InputError(f"{out} exists: expected a new file (--force replaces it)")
    check_output_folder(out.parent, "--out")
    if args.name is not None and not 0 < len(args.name) <= MAX_NAME:
        raise InputError(f"--name of {len(args.name)} characters: expected 1 .. {MAX_NAME}")
    feet = [f.strip() for f in args.feet.split(",") if f.strip()] if args.feet else None
    proposal = propose(urdf, args.package_dir, args.srdf, feet, args.name)
    console = Console(width=None if sys.stdout.isatty() else 120)
    table = Table(title=_text(f"joint order of {urdf.name}: u[i], neutral.joints[i]"))
    for col in ("i", "joint", "type", "lower", "upper", "velocity limit", "neutral"):
        table.add_column(col, justify="left" if col in ("joint", "type") else "right")
    for j in proposal.joints:
        table.add_row(str(j.index), _text(j.name), j.kind, f"{j.lower:.4g}", f"{j.upper:.4g}", f"{j.velocity:.4g}",
                      f"{proposal.positions[j.index]:.4g}")
    console.print(table)
    pose = f"SRDF reference '{proposal.reference}'" if proposal.reference else "q = 0 within the limits"
    console.print(f"neutral pose: {_text(pose)}; leaf frames by height there: " + ", ".join(
        _text(f"{n} {z:+.3f} m") for n, z in proposal.leaves))
    console.print("feet: " + _text(", ".join(proposal.feet)))
    for cam in proposal.cameras:
        console.print(_text(f"camera {cam.name}: at {np.round(cam.position, 4).tolist()} m, looking along "
                            f"{np.round(cam.optical_axis, 3).tolist()} in the base frame"
                            + (f" (frame {cam.frame})" if cam.frame else " (proposed)")))
    if proposal.package_dirs:
        console.print("package_dirs: " + _text(", ".join(str(d) for d in proposal.package_dirs)))
    for note in proposal.notes:
        console.print("note: " + _text(note))
    robot = write_rig(proposal, out)
    console.print(_text(f"wrote {out}: {robot!r}"))
    console.print(_text(f"next: wbc sway --robot {out} --check"))
    return 0


def _schema(args) -> int:
    from .schemas import write_schemas

    for path in write_schemas(Path(args.out)):
        print(path)
    return 0


def _run(args) -> int:
    """`wbc run`: a task scenario here (wbc.app.taskcli), the paper's kind as `wbc sway`."""
    from ..base.files import check_output_folder
    from ..core.robot import load_robot
    from ..lab.scenario import load_any_scenario
    from ..lab.taskscenario import TaskScenario

    scenario = load_any_scenario(args.scenario_pos)
    if not isinstance(scenario, TaskScenario):
        sway = _parser().parse_args(["sway"])
        for key in ("robot", "out", "duration", "json", "check", "debug", "view", "wait", "speed", "host", "port",
                    "ignore_inequalities"):
            setattr(sway, key, getattr(args, key))
        sway.scenario = args.scenario_pos
        sway.solver = {"hqp": "hqp", "closed-form": "analytic", None: "auto"}[args.solver]
        return _sway(sway)
    from .taskcli import print_summary, run_and_write

    _check_view_flags(args)
    out = Path(args.out)
    check_output_folder(out)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)
    robot = load_robot(args.robot or scenario.robot)
    solver = args.solver or scenario.solver
    _check_solver(argparse.Namespace(solver={"closed-form": "analytic"}.get(solver, solver),
                                     ignore_inequalities=args.ignore_inequalities), scenario.stack)
    if args.view:
        server, view = _view(args, robot, scenario, solver)
        with server:
            server.wait_for_browser(args.wait)
            summary, paths = run_and_write(robot, scenario, solver, out, None, _SIGNALS.hurried, view.observe,
                                           args.ignore_inequalities, _reason)
            _SIGNALS.hold()
    else:
        with Progress(f"{scenario.name}, {solver}", scenario.steps + 1) as tick:
            summary, paths = run_and_write(robot, scenario, solver, out, tick, _SIGNALS.hurried,
                                           ignore_inequalities=args.ignore_inequalities, stop_reason=_reason)
    _SIGNALS.hold()
    print_summary(summary, paths, args.json)
    if summary["stop_reason"] != "completed" and _SIGNALS.first is None:
        raise WbcError(f"the run stopped: {summary['stop_reason']} (its steps are in {paths['run.npz']})")
    return 1 if args.check and not summary["verdict"]["passed"] else 0


def _stack(args) -> int:
    from ..lab.scenario import load_any_scenario
    from ..lab.taskscenario import TaskScenario

    scenario = load_any_scenario(args.scenario)
    if isinstance(scenario, TaskScenario):
        from ..core.robot import load_robot

        robot = load_robot(args.robot or scenario.robot).with_obstacles(scenario.obstacles)
        print(f"{scenario.name} on {robot.name}")
        print(scenario.stack.describe(robot, 0))
        return 0
    robot, scenario = _load(args)
    n_features = 2 * len(robot.cameras) * scenario.target_points.shape[0]
    print(f"{scenario.name} on {robot.name}")
    print(scenario.stack.describe(robot, n_features))
    return 0


def _level_row(lv: dict, steps: int) -> str:
    if lv["objective"]:
        return f"minimised, max {lv['residual_max']:.2g}"
    if lv["ignored"]:
        return f"[bold red]ignored by the closed form[/]: max violation {lv['violation_max']:.2g}" \
            if lv["violation_max"] else "ignored by the closed form, never violated"
    text = f"met {lv['met_steps']}/{steps} steps, max residual {lv['residual_max']:.2g}"
    if lv["active_steps"]:
        text += f", a bound active on {lv['active_steps']} steps"
    return text + (f", max violation {lv['violation_max']:.2g}" if lv["violation_max"] else "")


def _figure(value, fmt: str, scale: float = 1.0) -> str:
    return "n/a" if value is None else format(value * scale, fmt)


def _print_summary(s: dict, files: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"wbc sway: {_text(s['robot'])}, {_text(s['scenario'])}, {s['solver']} "
                        f"({s['steps']} control steps of {s['dt_s'] * 1e3:.3g} ms, t = 0 .. {s['duration_s']:.3f} s, "
                        f"latency {s['latency_frames']} frame)")
    table.add_column("figure")
    table.add_column("value", justify="right")
    image = f"point 1, camera {_text(s['error_camera'])}"
    rows = [
        (f"{image}: peak |x - x_d|, controlled", _figure(s["error_peak_px"], ".3f") + " px"),
        (f"{image}: RMS |x - x_d|, controlled", _figure(s["error_rms_px"], ".3f") + " px"),
        (f"{image}: peak |x - x_d|, robot not moving", _figure(s["still_error_peak_px"], ".3f") + " px"),
        (f"{image}: RMS |x - x_d|, robot not moving", _figure(s["still_error_rms_px"], ".3f") + " px"),
        (f"{image}: peak |x - x_d| in the images the law was given (held frames, detected)",
         _figure(s["frame_error_peak_px"], ".3f") + " px"),
        ("peak ratio controlled / not moving", _figure(s["peak_ratio"], ".4f")),
        ("largest stance-distance error |l - l_d|", _figure(s["stance_error_max_m"], ".4f", 1e3) + " mm"),
        ("largest foot slip (displacement): its slide (horizontal), rise", _figure(s["foot_slip_max_m"], ".4f", 1e3)
         + f" mm: {_figure(s['foot_slide_max_m'], '.4f', 1e3)}, {_figure(s['foot_rise_max_m'], '.4f', 1e3)} mm"
         + (f"; the contact rolled {_figure(s['contact_roll_max_m'], '.2f', 1e3)} mm"
            if s.get("contact_roll_max_m") is not None else "")),
        ("largest |u| commanded", f"{_figure(s['u_max_rad_s'], '.4f')} rad/s "
                                  f"({_figure(s['u_over_limit_max'], '.1f', 100)} % of the model's limit)"),
        ("steps with a joint at the model's velocity limit (applied rate clipped)",
         str(s["saturated_steps"]) if s["velocity_saturation"] else "saturation off"),
        ("steps with a joint stopped at its position limit", str(s["joint_limit_steps"])),
        ("steps with a damped (near-singular) leg", str(s["damped_steps"])),
        ("all values finite", "yes" if s["all_finite"] else "[bold red]NO[/]"),
        ("median time per control step", _figure(s["step_us_median"], ".1f") + " us"),
    ]
    rows += [(f"level {i}: {_text(lv['level'])}", _level_row(lv, s["steps"])) for i, lv in enumerate(s["levels"])]
    for row in rows:
        table.add_row(*row)
    console = Console(width=None if sys.stdout.isatty() else 120)
    console.print(table)
    failed = [c for c in s["verdict"]["checks"] if not c["passed"]]
    if failed:
        console.print("[bold red]verdict: FAILED[/] " + "; ".join(
            _text(f"{c['figure']} = {c['value']:.4g} > {c['bound']:g}" if isinstance(c["value"], float)
                  else f"{c['figure']}: {c['value']}") for c in failed))
    else:
        console.print(f"verdict: passed ({len(s['verdict']['checks'])} checks of the scenario's bounds)")
    for path in files.values():
        console.print(f"wrote {_text(path)}")


def _note(message, category, filename, lineno, file=None, line=None) -> None:
    """wbc's own warnings (WbcWarning) as one `wbc: note: ...` line on stderr; others as Python shows them."""
    if issubclass(category, WbcWarning):
        print(_one_line(f"wbc: note: {message}"), file=sys.stderr, flush=True)
    else:
        _show_warning(message, category, filename, lineno, file, line)


_show_warning = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    global _SIGNALS
    try:   # (before the handlers are in place: a Ctrl-C while the arguments are read)
        args = _parser().parse_args(argv)
    except KeyboardInterrupt:
        print("wbc: interrupted", file=sys.stderr)
        return 130
    _SIGNALS = _Signals()
    _SIGNALS.install()
    try:
        with warnings.catch_warnings():   # filters and showwarning put back after the command
            warnings.simplefilter("always", WbcWarning)
            warnings.showwarning = _note
            return _command(args)
    finally:
        _SIGNALS.restore()


def _stopped(stopped, args) -> int:
    """The exit status of a run that stopped (wbc.lab.sim.RunStopped), its cause in one line."""
    cause, note = stopped.cause, getattr(stopped, "note", "")
    if isinstance(cause, KeyboardInterrupt):
        print(_one_line(f"wbc: interrupted (Ctrl-C): {note}"), file=sys.stderr)
        return 130
    if isinstance(cause, _Terminated):
        print(_one_line(f"wbc: stopped by SIGTERM: {note}"), file=sys.stderr)
        return 143
    if args.debug:
        raise cause
    if isinstance(cause, WbcError):   # found at run time: exit 1, whatever its kind
        print(_one_line(f"wbc: error: {cause} ({note})"), file=sys.stderr)
        return 1
    print(_one_line(f"wbc: internal error: {cause.__class__.__name__}: {cause} ({note}; run with --debug "
                    "for the traceback)"), file=sys.stderr)
    return 1


def _command(args) -> int:
    """The command's exit status; every error as one line (the traceback with --debug)."""
    try:
        status = {"sway": _sway, "run": _run, "compare": _compare, "stack": _stack, "serve": _serve,
                  "soak": _soak, "bench": _bench, "plot": _plot, "rig": _rig,
                  "variants": _variants, "plants": _plants, "sweep": _sweep, "schema": _schema}[args.command](args)
        if _SIGNALS.first is not None:   # came while the files were written: they are complete
            raise _SIGNALS.stop()
        return status
    except _Terminated:
        print("wbc: stopped by SIGTERM", file=sys.stderr)
        return 143
    except WbcError as exc:
        from ..lab.sim import RunStopped   # (a run stopped: the module that raised it is loaded)

        if isinstance(exc, RunStopped):
            return _stopped(exc, args)
        if args.debug:
            raise
        print(_one_line(f"wbc: error: {exc}"), file=sys.stderr)
        return 2 if isinstance(exc, InputError) else 1
    except BrokenPipeError:   # stdout closed by its reader (`wbc sway --json | head -1`): end quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())   # no second error at exit's flush
        return 128 + signal.SIGPIPE
    except OSError as exc:   # an output folder that cannot be written, a full disk
        if args.debug:
            raise
        print(_one_line(f"wbc: error: {exc.filename or ''}: {exc.strerror or exc}"), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("wbc: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:   # a bug: still one line, the traceback with --debug
        if args.debug:
            raise
        print(_one_line(f"wbc: internal error: {exc.__class__.__name__}: {exc} (run with --debug for the "
                        "traceback)"), file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
