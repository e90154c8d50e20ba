"""The run log (run.npz) and the run summary (summary.json).

run.npz holds what is needed to replay and check a run without the code; it loads with
``np.load(path, allow_pickle=False)`` (strings are stored as fixed-width unicode arrays).
summary.json is strict JSON: a figure that is not a finite number is null, and `non_finite`
names it with its value.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from . import __version__
from .jsonio import strict_json
from .sim import RunResult
from .verdict import verdict


def log_arrays(res: RunResult) -> dict[str, np.ndarray]:
    """The arrays of run.npz (keys documented in the README, "What `wbc sway` writes")."""
    robot, sc = res.robot, res.scenario
    cams = robot.cameras
    return dict(
        t=res.t, q=res.q, u=res.u,
        x=res.x_used, x_image=res.x_image, x_still=res.x_still, x_d=res.x_d,
        targets=res.targets, l=res.l, l_d=res.l_d, slip=res.slip, footholds=res.footholds,
        level_names=np.array(res.level_names), level_residual=res.level_residual,
        level_violation=res.level_violation, level_met=res.level_met, damped=res.damped,
        at_limit=res.at_limit, saturated=res.saturated, valid=res.valid, stop_reason=np.array(res.stop_reason),
        step_seconds=res.step_seconds,
        camera_names=np.array([c.name for c in cams]),
        camera_in_base=np.array([c.placement.homogeneous for c in cams]),
        intrinsics=np.array([[c.intrinsics.width, c.intrinsics.height, c.intrinsics.fx, c.intrinsics.fy,
                              c.intrinsics.cx, c.intrinsics.cy] for c in cams]),
        intrinsics_columns=np.array(["width", "height", "fx", "fy", "cx", "cy"]),
        foot_frames=np.array(robot.foot_frames),
        gains=np.array([sc.gain("stance_distances") or np.nan, sc.gain("image_points") or np.nan]),
        gains_columns=np.array(["K_l", "K_x"]), solver=np.array(res.solver),
        stack=np.array(sc.stack.describe()),
        latency_frames=np.array(sc.latency_frames), dt=np.array(sc.dt),
        robot=np.array(robot.name), robot_source=np.array(robot.source), scenario=np.array(sc.source),
        wbc_version=np.array(__version__), pin_version=np.array(pin.__version__),
    )


def _max(a) -> float | None:
    """The largest value (NaN if any is NaN: a non-finite run says so), None if there is none."""
    return float(np.max(a)) if np.size(a) else None


def _max_seen(a) -> float | None:
    """The largest value where one exists (NaN marks no image: a point behind the camera)."""
    a = np.asarray(a, dtype=float)
    return float(np.nanmax(a)) if np.size(a) and not np.all(np.isnan(a)) else None


def _rms(a) -> float | None:
    return float(np.sqrt(np.mean(np.square(a)))) if np.size(a) else None


def _rms_seen(a) -> float | None:
    a = np.asarray(a, dtype=float)
    return float(np.sqrt(np.nanmean(np.square(a)))) if np.size(a) and not np.all(np.isnan(a)) else None


def summarize(res: RunResult) -> dict:
    """The figures `wbc sway` prints: error of point 1 in the first (left) camera, stance, slip, u,
    and the verdict against the scenario's [expect] bounds (wbc.verdict). `steps` counts the
    control steps (solves) logged, one per sample t_k. A run stopped early is summarised over
    its completed steps (None where there are none)."""
    sc = res.scenario
    e = np.linalg.norm(res.x_image[:, :2] - res.x_d[:2], axis=1)
    e_still = np.linalg.norm(res.x_still[:, :2] - res.x_d[:2], axis=1)   # NaN: target behind the camera
    limit = res.robot.velocity_limit
    finite = all(np.all(np.isfinite(a)) for a in (res.q, res.u, res.x_image, res.l, res.slip))
    peak, peak_still = _max(e), _max_seen(e_still)
    ignores = res.solver == "analytic"   # the closed form cannot honour inequalities (wbc.solvers)
    summary = {
        "robot": res.robot.name,
        "scenario": sc.name,
        "solver": res.solver,
        "stop_reason": res.stop_reason,
        "steps": int(res.t.size),
        "dt_s": sc.dt,
        "duration_s": float(res.t[-1]) if res.t.size else 0.0,
        "latency_frames": sc.latency_frames,
        "error_peak_px": peak,
        "error_rms_px": _rms(e),
        "still_error_peak_px": peak_still,
        "still_error_rms_px": _rms_seen(e_still),
        "peak_ratio": peak / peak_still if peak is not None and peak_still else None,
        "stance_error_max_m": _max(np.abs(res.l - res.l_d)),
        "foot_slip_max_m": _max(np.linalg.norm(res.slip, axis=2)),
        "u_max_rad_s": _max(np.abs(res.u)),
        "u_over_limit_max": _max(np.abs(res.u) / limit),
        "velocity_saturation": sc.velocity_saturation,
        "saturated_steps": int(res.saturated.any(axis=1).sum()),
        "damped_steps": int(res.damped.any(axis=1).sum()),
        "joint_limit_steps": int(res.at_limit.any(axis=1).sum()),
        "features_used_min": int(res.valid.min()) if res.valid.size else None,
        "gate_rejections": res.gate_rejections,
        "levels": [{"level": name, "objective": lvl.is_objective,
                    "ignored": ignores and any(t.is_constraint for t in lvl.tasks),
                    "residual_max": _max(res.level_residual[:, i]),
                    "violation_max": _max(res.level_violation[:, i]),
                    "met_steps": int(res.level_met[:, i].sum())}
                   for i, (name, lvl) in enumerate(zip(res.level_names, sc.stack.levels))],
        "all_finite": bool(finite),
        "step_us_median": float(np.median(res.step_seconds) * 1e6) if res.step_seconds.size else None,
        "wbc_version": __version__,
        "pin_version": pin.__version__,
    }
    summary["verdict"] = verdict(summary, sc.expect)
    return summary


def run_writers(res: RunResult, summary: dict) -> dict[str, Callable]:
    """Writers of run.npz and summary.json (for write_set)."""
    arrays = log_arrays(res)
    text = strict_json(summary) + "\n"
    return {"run.npz": lambda fh: np.savez_compressed(fh, **arrays),
            "summary.json": lambda fh: fh.write(text.encode())}
