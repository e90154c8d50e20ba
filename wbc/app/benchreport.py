"""`wbc bench`'s result as markdown: the tables and lines the pages carry (`bench.md`, written
beside `bench.json`). Each block is made from the stored result alone, so a page's bench figures
can be held against the result they came from (tests/test_figures.py holds README.md and
docs/measurements.md against docs/figures/bench.json). Times in µs (ms, s for whole runs),
distances in mm, ratios as written.
"""

from __future__ import annotations

from .armbench import SAFETY
from .bench import AXES, CLOSED_FORM, HQP, growth


def _us(x: float) -> str:
    """µs with a space between thousands (21 838 µs), one decimal below 1 000."""
    return f"{x:.1f} µs" if x < 1000 else f"{x:,.0f} µs".replace(",", " ")


def _wall(ms: float) -> str:
    return f"{ms:.1f} ms" if ms < 1000 else f"{ms / 1e3:.2f} s"


def _peers(result: dict) -> list[str]:
    return [k for k in result["steps"] if not k.startswith("wbc")]


def _versions(row: dict) -> str:
    return ", ".join(f"{d} {v}" for d, v in row.get("versions", {}).items())


def date_line(result: dict) -> str:
    """When and where the result was measured."""
    m = result["machine"]
    return (f"`wbc bench` on {m['time'][:10]} at {m['time'][11:16]} {m['time'][19:]} ({m['cpus']} CPUs, {m['machine']}, "
            f"Python {m['python']})")


def headline(result: dict) -> str:
    """The two steps users ask about first, with the peers' ratios when they were timed."""
    steps = result["steps"]
    cf, hqp = steps[CLOSED_FORM]["median_us"], steps[HQP]["median_us"]
    peers = {p.split()[0]: steps[p]["median_us"] for p in _peers(result)}
    ratio_cf = f", {cf / peers['placo']:.2f} × placo's step," if "placo" in peers else ""
    ratio_hqp = f", {peers['pink'] / hqp:.0f} × faster than pink" if "pink" in peers else ""
    return f"{_us(cf)} for eq. 14{ratio_cf} and {_us(hqp)} for the HQP{ratio_hqp}"


def _row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def steps_table(result: dict) -> str:
    """Every candidate's step: median, p10–p90, and its ratio to each peer."""
    peers = _peers(result)
    lines = [_row(["candidate", "median", "p10–p90 (µs)", *(f"÷ {p.split()[0]}" for p in peers)]),
             _row(["---"] * (3 + len(peers)))]
    for label, r in result["steps"].items():
        name = f"{label}: {_versions(r)}" if label in peers else label
        lines.append(_row([name, _us(r["median_us"]), f"{r['p10_us']:.1f}–{r['p90_us']:.1f}",
                           *(f"{r[f'ratio_to {p}']:.2f}" for p in peers)]))
    return "\n".join(lines)


def scaling_lines(result: dict) -> str:
    """The step's cost against the legs and the feature points, one line per solver and axis."""
    return "\n".join(f"- {solver} step against {AXES[axis]}: "
                     + ", ".join(f"{k}: {_us(v)}" for k, v in d["median_us"].items()) + f" ({growth(d)})"
                     for axis in AXES for solver, d in result["scaling"][axis].items())


def api_table(result: dict) -> str:
    """The one-call API against the compiled calls it makes."""
    lines = ["| the API / the compiled calls | the API | the compiled calls | ratio (the batches' range) |",
             "|---|---|---|---|"]
    for label, r in result["api"].items():
        lo, hi = r["ratio_range"]
        lines.append(f"| {label} | {_us(r['api_us'])} | {_us(r['compiled_us'])} | {r['ratio']:.2f} ({lo:.2f}–{hi:.2f}) |")
    return "\n".join(lines)


def runs_table(result: dict) -> str:
    """Whole runs of the paper's sway: wall time, per step, against the compiled step and loop."""
    lines = ["| run (titan8, the paper's 14 s) | control steps | runs | median wall time | a step | "
             "÷ its compiled step | ÷ the compiled loop |", "|---|---|---|---|---|---|---|"]
    for label, r in result["runs"].items():
        each = result["per_step"][label]
        lines.append(f"| {label} | {r['steps']} | {r['runs']} | {_wall(r['median_ms'])} | {_us(each['per_step_us'])} "
                     f"| {each['ratio_to_compiled_step']:.2f} | {each['ratio_to_compiled_loop']:.2f} |")
    return "\n".join(lines)


def arm_table(result: dict) -> str:
    """The arm reach: each solver's stated settings, step, final hand error and closest pair."""
    lines = [f"| solver (panda, 300 steps of 10 ms, d_s = {1e3 * SAFETY:g} mm) | settings | step, median | "
             "hand to target at the end | closest pair |",
             "|---|---|---|---|---|"]
    for label, r in result["arm_reach"].items():
        name = f"{label}: {_versions(r)}" if r.get("versions") else label
        failed = f" (failed: {r['failure']})" if r["failure"] else ""
        d = r["distance_min_m"]
        inside = f" ({1e3 * (SAFETY - d):.2f} mm inside d_s)" if d < SAFETY else ""
        lines.append(f"| {name} | {r['settings']} | {_us(r['median_us'])} | {1e3 * r['reach_error_m']:.2f} mm{failed} | "
                     f"{1e3 * d:.2f} mm{inside} |")
    return "\n".join(lines)


def blocks(result: dict) -> dict[str, str]:
    """Every block of the report by name (those of a part that was not timed are left out)."""
    out = {"date": date_line(result), "headline": headline(result), "steps": steps_table(result),
           "scaling": scaling_lines(result), "api": api_table(result)}
    if result["runs"]:
        out["runs"] = runs_table(result)
    out["arm"] = arm_table(result)
    return out


def markdown(result: dict) -> str:
    """bench.md: the blocks under their headings, below a title."""
    titles = {"date": "Measured", "headline": "The step", "steps": "Control steps", "scaling": "Scaling",
              "api": "The API's cost", "runs": "Whole runs", "arm": "The arm reach"}
    return "# wbc bench\n\n" + "\n".join(f"## {titles[k]}\n{v}\n" for k, v in blocks(result).items())
