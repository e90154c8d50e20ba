"""The `wbc` command line.

    wbc sway [--robot NAME|URDF|RIG] [--rig FILE] [--scenario NAME|FILE] [--out DIR]
             [--duration S] [--json] [--debug]

Exit status: 0 on success, 2 for usage and input errors, 1 for failures at run time. Errors
are one line on stderr (`wbc: error: ...`); --debug shows the traceback instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import __version__
from .errors import InputError, WbcError


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="wbc", description="Vision-guided whole-body control of legged robots.")
    ap.add_argument("--version", action="version", version=f"wbc {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    sway = sub.add_parser("sway", help="run the paper's swaying experiment (closed-form law, eq. 14)",
                          description="Run a swaying scenario; print a summary; write fig4.png, run.npz "
                                      "and summary.json.")
    sway.add_argument("--robot", help="shipped robot name, rig file (.toml) or URDF (default: the scenario's)")
    sway.add_argument("--rig", help="rig file (TOML: feet, cameras, intrinsics) for a URDF given with --robot")
    sway.add_argument("--scenario", help="shipped scenario name or TOML file (default: sway_horizontal)")
    sway.add_argument("--out", default="out", help="output folder (default: out)")
    sway.add_argument("--duration", type=float, help="run length in s (default: the scenario's)")
    sway.add_argument("--json", action="store_true", help="print the summary as JSON on stdout, nothing else")
    sway.add_argument("--debug", action="store_true", help="show tracebacks")
    return ap


def _sway(args) -> int:
    from .log import summarize, write_run
    from .plots import fig4
    from .robot import load_robot
    from .scenario import load_scenario
    from .sim import run

    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)
    robot = load_robot(args.robot or scenario.robot, rig=args.rig)
    result = run(robot, scenario)
    summary = summarize(result)
    out = Path(args.out)
    paths = write_run(result, summary, out)
    paths["fig4"] = fig4(result, out / "fig4.png")
    summary_files = {k: str(v) for k, v in paths.items()}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_summary(summary, summary_files)
    return 0


def _print_summary(s: dict, files: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"wbc sway: {s['robot']}, {s['scenario']} ({s['duration_s']:.2f} s, "
                        f"{s['steps']} steps of {s['dt_s'] * 1e3:.0f} ms, latency {s['latency_frames']} frame)")
    table.add_column("figure")
    table.add_column("value", justify="right")
    rows = [
        ("point 1, left image: peak |x - x_d|, controlled", f"{s['error_peak_px']:.3f} px"),
        ("point 1, left image: RMS |x - x_d|, controlled", f"{s['error_rms_px']:.3f} px"),
        ("point 1, left image: peak |x - x_d|, robot not moving", f"{s['still_error_peak_px']:.3f} px"),
        ("point 1, left image: RMS |x - x_d|, robot not moving", f"{s['still_error_rms_px']:.3f} px"),
        ("peak ratio controlled / not moving", f"{s['peak_ratio']:.4f}" if s["peak_ratio"] is not None else "n/a"),
        ("largest stance-distance error |l - l_d|", f"{s['stance_error_max_m'] * 1e3:.4f} mm"),
        ("largest foot slip", f"{s['foot_slip_max_m'] * 1e3:.4f} mm"),
        ("largest |u|", f"{s['u_max_rad_s']:.4f} rad/s ({s['u_over_limit_max'] * 100:.1f} % of limit)"),
        ("steps with a damped (near-singular) leg", str(s["damped_steps"])),
        ("all values finite", "yes" if s["all_finite"] else "NO"),
        ("median time per control step", f"{s['step_us_median']:.1f} us"),
    ]
    for row in rows:
        table.add_row(*row)
    console = Console()
    console.print(table)
    for kind, path in files.items():
        console.print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "sway":
            return _sway(args)
    except WbcError as exc:
        if args.debug:
            raise
        print(f"wbc: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, InputError) else 1
    except KeyboardInterrupt:
        print("wbc: interrupted", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
