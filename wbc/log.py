"""The run log (run.npz), the run summary (summary.json), written atomically.

run.npz holds what is needed to replay and check a run without the code; it loads with
``np.load(path, allow_pickle=False)`` (strings are stored as fixed-width unicode arrays).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import __version__
from .sim import RunResult


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_umask()


def atomic_write(path: Path, write) -> None:
    """Call write(file) on a temporary file beside `path`, then rename it onto `path`
    (with the permissions a plain open() would give), so a crash never leaves half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.fchmod(fd, FILE_MODE)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
        at_limit=res.at_limit, valid=res.valid, stop_reason=np.array(res.stop_reason),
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
    return float(np.max(a)) if np.size(a) else None


def _rms(a) -> float | None:
    return float(np.sqrt(np.mean(np.square(a)))) if np.size(a) else None


def summarize(res: RunResult) -> dict:
    """The figures `wbc sway` prints: error of point 1 in the first (left) camera, stance, slip, u.
    A run stopped early is summarised over its completed steps (None where there are none)."""
    e = np.linalg.norm(res.x_image[:, :2] - res.x_d[:2], axis=1)
    e_still = np.linalg.norm(res.x_still[:, :2] - res.x_d[:2], axis=1)
    limit = res.robot.velocity_limit
    finite = all(np.all(np.isfinite(a)) for a in (res.q, res.u, res.x_image, res.l, res.slip))
    peak, peak_still = _max(e), _max(e_still)
    return {
        "robot": res.robot.name,
        "scenario": res.scenario.name,
        "solver": res.solver,
        "stop_reason": res.stop_reason,
        "steps": int(max(res.t.size - 1, 0)),
        "dt_s": res.scenario.dt,
        "duration_s": float(res.t[-1]) if res.t.size else 0.0,
        "latency_frames": res.scenario.latency_frames,
        "error_peak_px": peak,
        "error_rms_px": _rms(e),
        "still_error_peak_px": peak_still,
        "still_error_rms_px": _rms(e_still),
        "peak_ratio": peak / peak_still if peak is not None and peak_still else None,
        "stance_error_max_m": _max(np.abs(res.l - res.l_d)),
        "foot_slip_max_m": _max(np.linalg.norm(res.slip, axis=2)),
        "u_max_rad_s": _max(np.abs(res.u)),
        "u_over_limit_max": _max(np.abs(res.u) / limit),
        "damped_steps": int(res.damped.any(axis=1).sum()),
        "joint_limit_steps": int(res.at_limit.any(axis=1).sum()),
        "features_used_min": int(res.valid.min()) if res.valid.size else None,
        "gate_rejections": res.gate_rejections,
        "levels": [{"level": name, "objective": res.scenario.stack.levels[i].is_objective,
                    "residual_max": _max(res.level_residual[:, i]),
                    "violation_max": _max(res.level_violation[:, i]),
                    "met_steps": int(res.level_met[:, i].sum())} for i, name in enumerate(res.level_names)],
        "all_finite": bool(finite),
        "step_us_median": float(np.median(res.step_seconds) * 1e6) if res.step_seconds.size else None,
        "wbc_version": __version__,
        "pin_version": pin.__version__,
    }


def write_run(res: RunResult, summary: dict, out: Path) -> dict[str, Path]:
    """Write run.npz and summary.json into `out`; returns their paths."""
    paths = {"run": out / "run.npz", "summary": out / "summary.json"}
    arrays = log_arrays(res)
    atomic_write(paths["run"], lambda fh: np.savez_compressed(fh, **arrays))
    text = json.dumps(summary, indent=2) + "\n"
    atomic_write(paths["summary"], lambda fh: fh.write(text.encode()))
    return paths
