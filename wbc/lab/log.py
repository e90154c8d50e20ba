"""The run log, in one place: what a run records at every step (RunResult), the bound on its
size in memory, its file (run.npz), and the run summary (summary.json).

run.npz holds what is needed to replay and check a run without the code; it loads with
``np.load(path, allow_pickle=False)`` (strings are stored as fixed-width unicode arrays).
summary.json is strict JSON: a figure that is not a finite number is null, and `non_finite`
names it with its value.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields, make_dataclass

import numpy as np
import pinocchio as pin

from ..base.version import __version__
from ..base.errors import InputError
from ..base.jsonio import strict_json
from ..core.robot import Robot
from .runfile import RUN_SCHEMA, read_run
from .scenario import Scenario
from .verdict import verdict


MAX_LOG_BYTES = 2 << 30   # 2 GiB of log in memory: ~2.5 million steps of the default run


def logged(*shape, dtype=float):
    """A RunResult field written at every control step, of per-step `shape` (symbols of
    log_layout, or numbers) and dtype."""
    return field(default=None, metadata={"per_step": shape, "dtype": dtype})


@dataclass
class RunResult:
    """Everything logged over a run: arrays of K = steps + 1 samples at t = k dt. The fields made
    by `logged` are written at every control step (their per-step shape in symbols: nq, nj, m
    features, nl distances, n feet, p target points, L levels; mff: m with feed-forward, else 0;
    mest, est: m and 1 with estimation, else 0; cams cameras; mdet: m with rendered cameras,
    else 0); `log_layout` reads them here. Every field but gate_rejections and depth_fallbacks
    (in the summary) is the run.npz array of its name (wbc.lab.log.log_arrays), and so the
    SavedRun field of that name."""

    robot: Robot  #: the robot (run.npz: its name, and its rig file in robot_source)
    scenario: Scenario  #: the scenario (run.npz: its file in scenario, its name in scenario_name)
    solver: str  #: "analytic" or "hqp"
    t: np.ndarray  #: (K,) s
    q: np.ndarray = logged("nq")  #: (K, nq) the true configuration [p (m), quaternion x y z w, joint angles (rad)]
    u: np.ndarray = logged("nj")  #: (K, nj) rad/s; u[k] is applied over [t_k, t_k+1)
    #: (K, m) px, the camera's image at t_k (between a camera's frames the last frame's; detected)
    x_image: np.ndarray = logged("m")
    #: (K, m) px, the true projection at t_k: what a camera would see then (the summary's error figures)
    x_true: np.ndarray = logged("m")
    #: (K, m) px, the features the law used at t_k (latency; with feed-forward: predicted for t_k)
    x: np.ndarray = logged("m")
    #: (K, m) px/s, the target's estimated image velocity fed forward at t_k ((K, 0) without feed-forward)
    ff_velocity: np.ndarray = logged("mff")
    jacobian: np.ndarray = logged("mest", 6)  #: (K, m, 6) the estimated J_xp at t_k ((K, 0, 6) without estimation)
    jacobian_error: np.ndarray = logged("est")  #: (K, 1) its ||J - J_true||_F / ||J_true||_F ((K, 0) without)
    x_still: np.ndarray = field(default=None)  #: (K, m) px, the image a robot that does not move would take
    x_d: np.ndarray = field(default=None)  #: (m,) px
    targets: np.ndarray = logged("p", 3)  #: (K, p, 3) m, the true target points in the ground frame
    law_points: np.ndarray = logged("p", 3)  #: (K, p, 3) m, the points the law took from its pixels
    l: np.ndarray = logged("nl")  #: (K, nC2) m
    l_d: np.ndarray = field(default=None)  #: (nC2,) m
    slip: np.ndarray = logged("n", 3)  #: (K, n, 3) m, feet's displacement from their footholds
    footholds: np.ndarray = field(default=None)  #: (n, 3) m
    level_names: list[str] = field(default_factory=list)  #: (L,) the stack's levels
    level_residual: np.ndarray = logged("L")  #: (K, L) residual of each level's equalities
    level_violation: np.ndarray = logged("L")  #: (K, L) violation of each level's inequalities
    level_met: np.ndarray = logged("L", dtype=bool)  #: (K, L) bool
    level_active: np.ndarray = logged("L", dtype=int)  #: (K, L) inequality rows active (at their bound)
    damped: np.ndarray = logged("n", dtype=bool)  #: (K, n) bool: leg inverse damped near a singularity
    #: (K, nj) bool: joint stopped at a position limit on the step into t_k
    at_limit: np.ndarray = logged("nj", dtype=bool)
    #: (K, nj) bool: u[k] clipped to the joint's velocity limit when applied
    saturated: np.ndarray = logged("nj", dtype=bool)
    valid: np.ndarray = logged(dtype=int)  #: (K,) number of features the law used
    step_seconds: np.ndarray = logged()  #: (K,) wall time of snapshot + tasks + solve, s
    depth: np.ndarray = logged("cams", "p")  #: (K, cams, p) m, the depths the law took from its pixels
    depth_true: np.ndarray = logged("cams", "p")  #: (K, cams, p) m, the true depths at t_k
    feet_true: np.ndarray = logged("n", 3)  #: (K, n, 3) m, the true feet (the plant's)
    #: (K, n, 3) N, the floor's force on each foot, ground frame (zeros on the kinematic plant)
    contact_force: np.ndarray = logged("n", 3)
    #: (K, n, 3) m, where each foot touches the floor (MuJoCo plant; NaN: off it, or not tracked)
    contact_point: np.ndarray = logged("n", 3)
    base_true: np.ndarray = logged(7)  #: (K, 7) the true base pose [p (m), quaternion x y z w]
    base_estimate: np.ndarray = logged(7)  #: (K, 7) the law's estimate of it (leg odometry)
    #: (K, m) px, detected minus true projection ((K, 0) unless rendered)
    detection_error: np.ndarray = logged("mdet")
    gate_rejections: int = 0  #: measurements the outlier gate rejected
    plant: str = "kinematic"  #: the plant of the run (wbc.lab.plant)
    depth_fallbacks: dict = field(default_factory=dict)  #: point-steps whose depth fell back, by cause
    frames: np.ndarray = field(default=None)  #: (F, cams, h, w, 3) uint8, rendered images kept
    frame_steps: np.ndarray = field(default=None)  #: (F,) the steps they were taken at
    stop_reason: str = "completed"  #: or "interrupted (Ctrl-C)", "SIGTERM", "error: ..."


def log_layout(robot: Robot, scenario: Scenario) -> dict[str, tuple[tuple[int, ...], type]]:
    """Per-step shape and dtype of every array RunResult logs at each step (its `logged` fields)."""
    n, p = robot.n_feet, scenario.target_points.shape[0]
    dims = {"nq": robot.model.nq, "nj": robot.n_joints, "m": 2 * len(robot.cameras) * p, "nl": n * (n - 1) // 2,
            "n": n, "p": p, "L": len(scenario.stack.levels),
            "mff": 2 * len(robot.cameras) * p if scenario.feedforward.enabled else 0,
            "mest": 2 * len(robot.cameras) * p if scenario.estimation.enabled else 0,
            "est": 1 if scenario.estimation.enabled else 0, "cams": len(robot.cameras),
            "mdet": 2 * len(robot.cameras) * p if scenario.sensing.camera == "rendered" else 0}
    return {f.name: (tuple(dims.get(s, s) for s in f.metadata["per_step"]), f.metadata["dtype"])
            for f in fields(RunResult) if "per_step" in f.metadata}


def check_log_size(robot: Robot, scenario: Scenario) -> int:
    """The bytes a run's log takes (its samples and the still-robot projection); an InputError
    naming the bound if that exceeds MAX_LOG_BYTES."""
    per_step = sum(int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
                   for shape, dtype in log_layout(robot, scenario).values())
    per_step += 8 * 2 * len(robot.cameras) * scenario.target_points.shape[0]   # x_still
    samples = scenario.steps + 1
    if samples * per_step > MAX_LOG_BYTES:
        raise InputError(f"duration {scenario.duration:g} s at dt = {scenario.dt:g} s is {samples} steps, whose "
                         f"log would take {samples * per_step / 2**30:.3g} GiB: expected at most "
                         f"{MAX_LOG_BYTES // per_step} steps ({MAX_LOG_BYTES / 2**30:g} GiB; `wbc soak` keeps no log)")
    return samples * per_step



RUN_KEYS = tuple(RUN_SCHEMA)
"""The arrays of run.npz, in order (the README, "run.npz", says what each holds)."""


def log_arrays(res: RunResult) -> dict[str, np.ndarray]:
    """The arrays of run.npz (RUN_KEYS), from a run."""
    robot, sc = res.robot, res.scenario
    cams = robot.cameras
    # a run's own fields under their names; then what run.npz adds of its robot and scenario
    arrays = {f.name: np.asarray(getattr(res, f.name)) for f in fields(RunResult)
              if f.name in RUN_SCHEMA and f.name not in ("robot", "scenario")}   # objects: named below
    arrays.update(
        friction=np.array(sc.plant.friction), velocity_limit=np.asarray(robot.velocity_limit, float),
        camera_names=np.array([c.name for c in cams]),
        camera_joints=np.array([robot.model.names[c.joint] for c in cams]),
        camera_in_base=np.array([c.placement.homogeneous for c in cams]),
        intrinsics=np.array([[c.intrinsics.width, c.intrinsics.height, c.intrinsics.fx, c.intrinsics.fy,
                              c.intrinsics.cx, c.intrinsics.cy] for c in cams]),
        intrinsics_columns=np.array(["width", "height", "fx", "fy", "cx", "cy"]),
        foot_frames=np.array(robot.foot_frames),
        gains=np.array([sc.gain("stance_distances") or np.nan, sc.gain("image_points") or np.nan]),
        gains_columns=np.array(["K_l", "K_x"]),
        stack=np.array(sc.stack.describe()),
        latency_frames=np.array(sc.latency_frames), dt=np.array(sc.dt),
        robot=np.array(robot.name), robot_source=np.array(robot.source), scenario=np.array(sc.source),
        scenario_name=np.array(sc.name), wbc_version=np.array(__version__), pin_version=np.array(pin.__version__),
    )
    return {key: arrays[key] for key in RUN_KEYS}


def _saved_repr(self) -> str:
    return (f"SavedRun({self.robot.item()}, {self.scenario_name.item()}, {self.solver.item()}: {self.t.size} steps, "
            f"{self.stop_reason.item()})")


def _saved_save(self, path) -> None:
    """Write the run back as run.npz (every array as it was loaded)."""
    np.savez_compressed(path, **{key: getattr(self, key) for key in RUN_KEYS})


SavedRun = make_dataclass("SavedRun", [(key, np.ndarray) for key in RUN_KEYS], frozen=True, eq=False,
                          namespace={"__repr__": _saved_repr, "save": _saved_save, "__doc__":
                                     "A run as run.npz holds it: one numpy array per key of RUN_KEYS "
                                     "(strings and scalars as 0-d arrays: `run.solver.item()`). A "
                                     "RunResult field is the array of its name here, in its unit "
                                     "(RunResult); the README's run.npz table lists every array."})


def saved(res: RunResult) -> SavedRun:
    """A run as its run.npz would hold it."""
    return SavedRun(**log_arrays(res))


def load_run(path) -> SavedRun:
    """The run in `path` (a run.npz, or a folder holding one), every array of the file as a field
    (wbc.lab.log.RUN_KEYS); an InputError names a file that is missing, not a run, lacks a key or
    holds an array of another type or shape (wbc.lab.runfile: it is read as an untrusted file)."""
    return SavedRun(**read_run(path))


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


def _roll(points: np.ndarray) -> float | None:
    """The largest horizontal distance (m) a foot's contact point moved along the floor from
    where it first touched, over (K, n, 3) points (NaN: off the floor); None if none touched."""
    first = np.full(points.shape[1:], np.nan)
    best = None
    for k in range(points.shape[0]):
        fresh = np.isnan(first[:, 0]) & ~np.isnan(points[k, :, 0])
        first[fresh] = points[k, fresh]
        d = np.linalg.norm(points[k, :, :2] - first[:, :2], axis=1)
        if np.any(np.isfinite(d)):
            best = max(best or 0.0, float(np.nanmax(d)))
    return best


def cone_use(contact_force: np.ndarray, mu: float) -> np.ndarray:
    """|f_t| / (mu f_n) of each loaded foot (K, n) from the contact forces (K, n, 3) N, NaN
    where a foot carries no load (f_n <= 0)."""
    fn = contact_force[:, :, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(fn > 0, np.linalg.norm(contact_force[:, :, :2], axis=2) / (mu * fn), np.nan)


def base_estimate_error(base_estimate: np.ndarray, base_true: np.ndarray) -> np.ndarray:
    """|p_estimate - p_true| (K,) m of the base positions in poses (K, 7)."""
    return np.linalg.norm(base_estimate[:, :3] - base_true[:, :3], axis=1)


def summarize(res: RunResult) -> dict:
    """The figures `wbc sway` prints, as summary.json holds them: error of point 1 in the rig's
    first camera, stance, slip, u, and the verdict against the scenario's [expect] bounds
    (wbc.lab.verdict). A run stopped early is summarised over its completed steps (None where
    there are none). The keys:

    - robot, scenario, solver, stop_reason ("completed", "interrupted (Ctrl-C)", "SIGTERM",
      "error: ..."); steps (control steps logged, one per sample t_k), dt_s, duration_s,
      latency_frames;
    - error_camera (the camera of the error figures), error_peak_px, error_rms_px (of the true
      projection at every step, x_true), still_error_peak_px, still_error_rms_px (the robot not
      moving), peak_ratio (controlled over not moving); frame_error_peak_px, frame_error_rms_px
      (the same of the images the law was given, x_image: held between a camera's frames,
      detected from rendered pixels);
    - stance_error_max_m (largest abs(l - l_d)), foot_slip_max_m (the largest displacement of a
      foot frame from its foothold), split into foot_slide_max_m (horizontal: the slip) and
      foot_rise_max_m (vertical: on MuJoCo a rounded sole's foot frame rises as the shank
      tilts), contact_roll_max_m (MuJoCo: how far the contact point rolled along the floor),
      u_max_rad_s,
      u_over_limit_max (abs(u) over the model's limit), velocity_saturation, saturated_steps
      (a joint clipped at the model's limit), damped_steps, joint_limit_steps,
      features_used_min, gate_rejections;
    - levels: per level, level, objective, ignored (by the closed form), residual_max,
      violation_max, met_steps, active_steps (a bound active);
    - plant ("kinematic", "mujoco"), camera ("projected", "rendered"), depth (the law's depth
      policy), depth_fallbacks (point-steps whose depth fell back, by cause, wbc.core.depth),
      foot_lift_steps (steps with a foot off the floor: no normal force, MuJoCo plant),
      friction_cone_max (largest |f_t| / (mu f_n) of a loaded foot; None on the kinematic
      plant), base_estimate_error_max_m (the law's odometry against the true base),
      depth_error_max_rel (largest |depth - depth_true| / depth_true), detection_error_rms_px
      (rendered cameras; None otherwise);
    - all_finite, step_us_median, wbc_version, pin_version, and verdict (passed, checks).
    """
    sc = res.scenario
    e = np.linalg.norm(res.x_true[:, :2] - res.x_d[:2], axis=1)
    e_frame = np.linalg.norm(res.x_image[:, :2] - res.x_d[:2], axis=1)
    e_still = np.linalg.norm(res.x_still[:, :2] - res.x_d[:2], axis=1)   # NaN: target behind the camera
    limit = res.robot.velocity_limit
    finite = all(np.all(np.isfinite(a)) for a in (res.q, res.u, res.x_image, res.x_true, res.l, res.slip))
    peak, peak_still = _max(e), _max_seen(e_still)
    ignores = res.solver == "analytic"   # the closed form cannot honour inequalities (wbc.core.solvers)
    summary = {
        "robot": res.robot.name,
        "scenario": sc.name,
        "solver": res.solver,
        "stop_reason": res.stop_reason,
        "steps": int(res.t.size),
        "dt_s": sc.dt,
        "duration_s": float(res.t[-1]) if res.t.size else 0.0,
        "latency_frames": sc.latency_frames,
        "error_camera": res.robot.cameras[0].name,   # the figures below are of point 1 in this camera
        "error_peak_px": peak,
        "error_rms_px": _rms(e),
        "still_error_peak_px": peak_still,
        "still_error_rms_px": _rms_seen(e_still),
        "frame_error_peak_px": _max(e_frame),
        "frame_error_rms_px": _rms(e_frame),
        "peak_ratio": peak / peak_still if peak is not None and peak_still else None,
        "stance_error_max_m": _max(np.abs(res.l - res.l_d)),
        "foot_slip_max_m": _max(np.linalg.norm(res.slip, axis=2)),
        "foot_slide_max_m": _max(np.linalg.norm(res.slip[:, :, :2], axis=2)),
        "foot_rise_max_m": _max(np.abs(res.slip[:, :, 2])),
        "contact_roll_max_m": _roll(res.contact_point) if res.plant == "mujoco" else None,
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
                    "met_steps": int(res.level_met[:, i].sum()),
                    "active_steps": int((res.level_active[:, i] > 0).sum())}
                   for i, (name, lvl) in enumerate(zip(res.level_names, sc.stack.levels))],
        "plant": res.plant,
        "camera": sc.sensing.camera,
        "depth": sc.depth,
        "depth_fallbacks": dict(res.depth_fallbacks),
        "foot_lift_steps": int((res.contact_force[:, :, 2] <= 0).any(axis=1).sum()) if res.plant == "mujoco" else 0,
        "friction_cone_max": _max_seen(cone_use(res.contact_force, sc.plant.friction)) if res.plant == "mujoco" else None,
        "base_estimate_error_max_m": _max(base_estimate_error(res.base_estimate, res.base_true)),
        "depth_error_max_rel": _max_seen(np.abs(res.depth - res.depth_true) / res.depth_true),
        "detection_error_rms_px": _rms_seen(res.detection_error) if res.detection_error.shape[1] else None,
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
