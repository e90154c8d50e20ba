"""`wbc run` on a task scenario (wbc.lab.taskscenario): the run, its files and its table.

Writes into the output folder, as one set (wbc.base.files.write_set): run.npz (the log: t, q, u,
each servo task's error, the closest pair and its distance, the levels met, the step times),
summary.json (wbc.lab.taskrun.TaskRun.summary, the verdict) and run.html (the recording in the
browser view: the robot, its obstacles and targets, the error and distance curves).
"""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import numpy as np

from ..base.jsonio import strict_json
from ..base.text import table_text as _shown
from ..lab.taskrun import TaskRun, run_tasks

TASK_RUN_FILES = ("run.npz", "summary.json", "run.html")


def write_run_npz(run: TaskRun, fh) -> None:
    """The log as arrays (module doc), the names as string arrays."""
    buf = io.BytesIO()
    np.savez(buf, t=run.t, q=run.q, u=run.u, errors=run.errors, servo_names=np.array(run.servo_names, dtype=str),
             closest=run.closest, closest_pair=run.closest_pair, pair_names=np.array(run.pair_names, dtype=str),
             met=run.met, level_names=np.array(run.level_names, dtype=str), step_time=run.step_time,
             stop_reason=np.array(run.stop_reason))
    fh.write(buf.getvalue())


def write_outputs(run: TaskRun, summary: dict, out: Path, hurried) -> dict[str, Path]:
    """run.npz, summary.json and (unless hurried) run.html into `out`, as one set; their paths."""
    from ..base.files import write_set
    from .export import write_task_html

    writers = {"run.npz": lambda fh: write_run_npz(run, fh),
               "summary.json": lambda fh: fh.write((json.dumps(summary, indent=2, allow_nan=False) + "\n").encode()),
               "run.html": lambda fh: write_task_html(run, fh)}
    return write_set(out, writers, family=TASK_RUN_FILES, optional=("run.html",), hurried=hurried)


def run_and_write(robot, scenario, solver: str, out: Path, progress, hurried, observe=None,
                  ignore_inequalities: bool = False, stop_reason=None) -> tuple[dict, dict]:
    """The scenario's run with its files written: (summary, paths); `observe`: a live view's;
    `stop_reason(exception)`: what a stopped run's reason says (the CLI's: which signal)."""
    run = run_tasks(robot, scenario, solver, progress=progress, observe=observe, ignore_inequalities=ignore_inequalities,
                    stop_reason=stop_reason)
    summary = run.summary()
    return summary, write_outputs(run, summary, out, hurried)


def print_summary(s: dict, paths: dict, as_json: bool) -> None:
    """The summary as a table (or JSON), then the files written."""
    if as_json:
        print(strict_json(s))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=_shown(f"wbc run: {s['robot']}, {s['scenario']}, {s['solver']} ({s['steps']} steps, "
                               f"t = 0 .. {s['duration_s']:.3f} s)"))
    table.add_column("figure")
    table.add_column("value", justify="right")
    for name, e in s["final_error"].items():
        table.add_row(_shown(f"{name}: error at the start, at the end"), f"{s['initial_error'][name]:.4g}, {e:.4g}")
    if s["pairs_watched"]:
        table.add_row(f"closest of {s['pairs_watched']} watched pairs", _shown(
            f"{s['distance_min_m'] * 1e3:.3f} mm ({s['distance_min_pair']}, t = {s['distance_min_t_s']:.3f} s)"))
    if s["pairs_not_watched"]:
        names = s["pairs_not_watched"]
        table.add_row(_shown(f"{len(names)} pairs not watched (within 1 mm at the neutral pose)"),
                      _shown(", ".join(names[:4]) + (f", … ({len(names) - 4} more: summary.json)" if len(names) > 4 else "")))
    table.add_row("largest |u| / its limit", f"{s['u_over_limit_max']:.4f}")
    for name, share in s["levels_met"].items():
        worst = s["violation_max"][name]
        conflict = s["conflicts"].get(name)
        table.add_row(_shown(f"level {name}"), _shown(f"met {100 * share:.1f} % of the steps" + (
            f"; violated by up to {worst:.3g}" + (f" ({', '.join(conflict[:3])})" if conflict else "") if worst > 1e-9
            else "")))
    table.add_row("median controller step", "n/a" if s["step_time_median_us"] is None
                  else f"{s['step_time_median_us']:.1f} us")
    verdict = s["verdict"]
    over = s.get("over_bounds", {})
    failed = [k + (f" ({'; '.join(over[k])})" if k in over else "") for k, ok in verdict["checks"].items() if not ok]
    table.add_row("verdict", "passed" if verdict["passed"] else f"[bold red]FAILED[/]: {_shown(', '.join(failed))}")
    Console(width=None if sys.stdout.isatty() else 120).print(table)
    for path in paths.values():
        print(path)
