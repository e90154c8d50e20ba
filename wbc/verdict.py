"""The verdict of a run: its summary (wbc.log.summarize) against declared bounds.

A run passes when it completed, every logged value is finite, and each figure below is within
its bound. The defaults hold for any scenario a stance servo should survive; a scenario may set
its own in an `[expect]` table (a bound of its own replaces the default; the optional ones are
checked only when given)::

    stance_error_max_m      largest |l - l_d|, m                   default 1e-3 (1 mm)
    foot_slip_max_m         largest foot displacement, m           default 1e-3 (1 mm)
    u_over_limit_max        largest |u_j| / the model's limit_j    default 1.0 (within the limit)
    violation_max           largest violation of any inequality    default 1e-6 (in the rows' units:
                            level, including those a solver          rad, rad/s, px, m)
                            ignores (the closed form)
    peak_ratio_max          peak ratio controlled / not moving     optional
    error_peak_px_max       peak |x - x_d| of point 1, px          optional

`wbc sway` prints the verdict under its summary table and `--check` makes a failed one exit 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .config import Table

# each bound of [expect] and the summary figure it bounds (None: the levels' largest violation)
FIGURES = {"stance_error_max_m": "stance_error_max_m", "foot_slip_max_m": "foot_slip_max_m",
           "u_over_limit_max": "u_over_limit_max", "violation_max": None, "peak_ratio_max": "peak_ratio",
           "error_peak_px_max": "error_peak_px"}
EXPECT_KEYS = set(FIGURES)


@dataclass(frozen=True)
class Expect:
    """Upper bounds of a run's figures (None: not checked)."""

    stance_error_max_m: float | None = 1e-3
    foot_slip_max_m: float | None = 1e-3
    u_over_limit_max: float | None = 1.0
    violation_max: float | None = 1e-6
    peak_ratio_max: float | None = None
    error_peak_px_max: float | None = None


def expect_from_table(t: Table) -> Expect:
    """A scenario's [expect] table; every bound a finite number >= 0."""
    default = Expect()
    return Expect(**{f.name: t.number(f.name, getattr(default, f.name), nonnegative=True) for f in fields(Expect)})


def _level_violation(summary: dict) -> float | None:
    values = [lv["violation_max"] for lv in summary["levels"] if lv["violation_max"] is not None]
    return max(values) if values else None


def verdict(summary: dict, expect: Expect) -> dict:
    """{"passed": bool, "checks": [{"figure", "value", "bound", "passed"}, ...]} of one summary.
    A figure that is missing (no completed step) or not finite fails its check."""
    checks = [{"figure": "run completed", "value": summary["stop_reason"], "bound": "completed",
               "passed": summary["stop_reason"] == "completed"},
              {"figure": "all values finite", "value": summary["all_finite"], "bound": True,
               "passed": bool(summary["all_finite"])}]
    for f in fields(Expect):
        bound = getattr(expect, f.name)
        if bound is None:
            continue
        key = FIGURES[f.name]
        value = summary.get(key) if key is not None else (_level_violation(summary) or 0.0)
        ok = value is not None and math.isfinite(value) and value <= bound
        checks.append({"figure": f.name, "value": value, "bound": bound, "passed": bool(ok)})
    return {"passed": all(c["passed"] for c in checks), "checks": checks}
