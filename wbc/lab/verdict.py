"""The verdict of a run: its summary (wbc.lab.log.summarize) against declared bounds.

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
    peak_ratio_max          peak ratio controlled / not moving     default 0.9 (the law follows its
                            (the true projection at every step,      target: a robot that stays
                            not the held frames)                     still has 1)
    error_peak_px_max       peak |x - x_d| of point 1, px          optional
    foot_lift_steps_max     steps with a foot off the floor        default 0
    friction_cone_max       largest |f_t| / (mu f_n) of a foot     optional; MuJoCo plant: 0.5
    base_estimate_error_max_m  largest |p_estimate - p_true|, m     optional
    detection_error_rms_px_max RMS detected - true projection, px   optional

On the MuJoCo plant (wbc.lab.plant) the defaults that the scenario does not set are those of
PLANT_DEFAULTS["mujoco"]: a foot slip of 2 mm (the foot frame's displacement: on MuJoCo a rounded
sole rolls as the shank tilts, its frame rising by most of a millimetre while it slides by a
tenth: summary's foot_rise_max_m and foot_slide_max_m; the paper's point feet never move) and
half the friction cone.

`wbc sway` prints the verdict under its summary table and `--check` makes a failed one exit 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..base.schema import number, setting

# each bound of [expect] and the summary figure it bounds (None: the levels' largest violation)
FIGURES = {"stance_error_max_m": "stance_error_max_m", "foot_slip_max_m": "foot_slip_max_m",
           "u_over_limit_max": "u_over_limit_max", "violation_max": None, "peak_ratio_max": "peak_ratio",
           "error_peak_px_max": "error_peak_px", "foot_lift_steps_max": "foot_lift_steps",
           "friction_cone_max": "friction_cone_max", "base_estimate_error_max_m": "base_estimate_error_max_m",
           "detection_error_rms_px_max": "detection_error_rms_px"}
BOUND, BOUND_M = number(0.0, None), number(0.0, None, "m")
PLANT_DEFAULTS = {"kinematic": {"foot_slip_max_m": 1e-3, "friction_cone_max": None},
                  "mujoco": {"foot_slip_max_m": 2e-3, "friction_cone_max": 0.5}}


@dataclass(frozen=True)
class Expect:
    """Upper bounds of a run's figures (None: not checked)."""

    stance_error_max_m: float | None = setting(1e-3, BOUND_M, "the largest stance error")
    foot_slip_max_m: float | None = setting(1e-3, BOUND_M, "the largest foot slip (default on MuJoCo: 2e-3)")
    u_over_limit_max: float | None = setting(1.0, BOUND, "the largest joint rate over its limit")
    violation_max: float | None = setting(1e-6, BOUND, "the levels' largest violation")
    peak_ratio_max: float | None = setting(0.9, BOUND, "the largest peak ratio (1: no better than a robot that "
                                                         "stays still)")
    error_peak_px_max: float | None = setting(None, number(0.0, None, "px"), "the largest image error peak")
    foot_lift_steps_max: float | None = setting(0, BOUND, "the most steps with a foot lifted")
    friction_cone_max: float | None = setting(None, BOUND, "the largest friction-cone use (default on MuJoCo: 0.5)")
    base_estimate_error_max_m: float | None = setting(None, BOUND_M, "the base estimate's largest error")
    detection_error_rms_px_max: float | None = setting(None, number(0.0, None, "px"),
                                                       "the detector's largest RMS error")
    given: frozenset = field(default=frozenset(), repr=False)   # the bounds the scenario set itself

    def on_plant(self, kind: str) -> "Expect":
        """These bounds with the plant's defaults (PLANT_DEFAULTS) where the scenario set none."""
        return replace(self, **{k: v for k, v in PLANT_DEFAULTS[kind].items() if k not in self.given})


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
    for name, key in FIGURES.items():
        bound = getattr(expect, name)
        if bound is None:
            continue
        value = summary.get(key) if key is not None else (_level_violation(summary) or 0.0)
        ok = value is not None and math.isfinite(value) and value <= bound
        checks.append({"figure": name, "value": value, "bound": bound, "passed": bool(ok)})
    return {"passed": all(c["passed"] for c in checks), "checks": checks}
