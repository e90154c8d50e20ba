"""Figures of a run (matplotlib, Agg backend: no display needed), drawn from the run as its
run.npz holds it (wbc.lab.log.SavedRun), so that `wbc sway` and `wbc plot RUN` draw the same::

    fig4.png      the paper's Fig. 4: ||x - x_d|| of point 1 in the first camera, controlled and still
    points.png    the same for every point in every camera
    stance.png    the stance: max |l - l_d| and the largest foot slip over time
    rates.png     every joint's |u| as a share of its velocity limit, and the largest
    levels.png    each level's residual (and violation) over time
    aids.png      a run with feed-forward or estimation (wbc.lab.aids): the estimated J_xp's error
                  over time, the target's image velocity fed forward against the still robot's view
    compare.png   closed form against the HQP (wbc compare): the error of point 1 in both free
                  runs, and the lockstep difference |u_analytic - u_hqp| step by step
    variants.png  a scenario's variants (wbc variants: feedback, feed-forward, estimated
                  Jacobians): the error of point 1 in each, and the robot still
    physics.png   a run on the MuJoCo plant: each foot's normal force, its friction-cone use
                  |f_t| / (mu f_n), and the error of the law's base estimate (leg odometry)
    detection.png a run with rendered cameras: the detected features' error against the true
                  projection, and the depths the law took from its pixels against the true ones
    plants.png    a scenario on both plants (wbc plants): the error of point 1, the stance error
                  and the largest foot slip on each

Every function takes a run as wbc.run returns it (RunResult) or as wbc.load_run does
(SavedRun). Figures are 200 dpi and name the solver that ran. Values that are not finite (no image: the
target behind a camera; a diverged run) leave gaps in the curves.
"""

from __future__ import annotations

import json

from collections.abc import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..base.errors import InputError  # noqa: E402
from ..lab.log import RunResult, SavedRun, base_estimate_error, cone_use, saved  # noqa: E402
from ..base.text import one_line  # noqa: E402

DPI = 200
SOLVER_LABELS = {"analytic": "closed form (eq. 14)", "hqp": "hierarchical QP"}


def solver_label(solver: str) -> str:
    return SOLVER_LABELS.get(solver, solver)


def _plain(text) -> str:
    """A name from a user's file as matplotlib text: one printable line (wbc.base.text.one_line), its
    dollar signs escaped, so that it is drawn as written and never parsed as mathtext."""
    return one_line(text).replace("$", r"\$")


def as_saved(run: SavedRun | RunResult) -> SavedRun:
    """The run as its run.npz holds it: a SavedRun (wbc.load_run) as it is, a RunResult (wbc.run)
    converted; every figure function takes either."""
    if isinstance(run, SavedRun):
        return run
    if isinstance(run, RunResult):
        return saved(run)
    raise InputError(f"{type(run).__name__}: expected a run (wbc.run's RunResult or wbc.load_run's SavedRun)")


def _run_name(run: SavedRun) -> str:
    return f"{_plain(run.robot.item())}, {_plain(run.scenario_name.item())}"


def _title(run: SavedRun, what: str) -> str:
    return f"{_run_name(run)}, {solver_label(run.solver.item())}: {what}"


def _save(fig, fh) -> None:
    fig.tight_layout()
    try:
        fig.savefig(fh, format="png", dpi=DPI)
    finally:
        plt.close(fig)


def _errors(run: SavedRun, x: np.ndarray) -> np.ndarray:
    """||x_i - x_d,i|| per point (K, cameras * points) of features x (K, m), px."""
    return np.linalg.norm((x - run.x_d).reshape(x.shape[0], -1, 2), axis=2)


def _top(*curves) -> float:
    shown = np.concatenate([np.ravel(c) for c in curves])
    shown = shown[np.isfinite(shown)]
    return 1.3 * max(shown.max(initial=0.0), 1e-9)


PAPER_SCENARIO = "sway_horizontal"   # the paper's experiment: its fig4.png is the paper's Fig. 4


def write_fig4(run: SavedRun | RunResult, fh) -> None:
    """The paper's Fig. 4 as PNG into the binary file `fh`: ||x - x_d|| of point 1 in the rig's
    first camera versus time, with the controller and with the robot not moving."""
    run = as_saved(run)
    e, e_still = _errors(run, run.x_true)[:, 0], _errors(run, run.x_still)[:, 0]
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    ax.plot(run.t, e_still, color="0.55", lw=1.6, ls="--", label="robot not moving")
    ax.plot(run.t, e, color="tab:red", lw=1.8, label=f"with the controller ({solver_label(run.solver.item())})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(rf"$\|x - x_d\|$ of point 1, camera {_plain(run.camera_names[0])} [px]")
    paper = " (cf. the paper's Fig. 4)" if run.scenario_name.item() == PAPER_SCENARIO else ""
    ax.set_title(f"{_run_name(run)}: visual error{paper}")
    if run.t.size > 1:
        ax.set_xlim(run.t[0], run.t[-1])
    ax.set_ylim(0, _top(e, e_still))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    _save(fig, fh)


def write_points(run: SavedRun | RunResult, fh) -> None:
    """Fig. 4 for every point (columns) in every camera (rows)."""
    run = as_saved(run)
    e, e_still = _errors(run, run.x_true), _errors(run, run.x_still)
    cams = [_plain(c) for c in run.camera_names]
    p = e.shape[1] // len(cams)
    fig, axes = plt.subplots(len(cams), p, figsize=(3.2 * p, 2.4 * len(cams)), squeeze=False, sharex=True)
    top = _top(e, e_still)
    for c, cam in enumerate(cams):
        for i in range(p):
            ax = axes[c, i]
            ax.plot(run.t, e_still[:, c * p + i], color="0.55", lw=1.2, ls="--", label="robot not moving")
            ax.plot(run.t, e[:, c * p + i], color="tab:red", lw=1.4, label="controlled")
            ax.set_title(f"point {i + 1}, {cam} image", fontsize=9)
            ax.set_ylim(0, top)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_ylabel(r"$\|x - x_d\|$ [px]")
            if c == len(cams) - 1:
                ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(_title(run, "visual error of every point"), fontsize=10)
    _save(fig, fh)


def write_stance(run: SavedRun | RunResult, fh) -> None:
    """The stance over time: the largest |l - l_d| (mm) and the largest foot slip (mm)."""
    run = as_saved(run)
    fig, ax = plt.subplots(figsize=(7.0, 3.4))
    ax.plot(run.t, 1e3 * np.abs(run.l - run.l_d).max(axis=1), label=r"max $|l - l_d|$ (stance distances)")
    ax.plot(run.t, 1e3 * np.linalg.norm(run.slip, axis=2).max(axis=1), label="largest foot slip")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[mm]")
    ax.set_title(_title(run, "stance"), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    _save(fig, fh)


def write_rates(run: SavedRun | RunResult, fh) -> None:
    """Every joint's commanded |u_j| as a share of its velocity limit (%), and the largest."""
    run = as_saved(run)
    share = 100.0 * np.abs(run.u) / run.velocity_limit
    fig, ax = plt.subplots(figsize=(7.0, 3.4))
    ax.plot(run.t, share, color="tab:blue", lw=0.6, alpha=0.45)
    ax.plot(run.t, share.max(axis=1), color="black", lw=1.4, label="largest joint")
    ax.axhline(100.0, color="tab:red", lw=1.0, ls="--", label="velocity limit")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$|u_j|$ / limit [%]")
    ax.set_title(_title(run, "joint rates against their limits"), fontsize=10)
    ax.set_ylim(0, max(110.0, 1.1 * float(np.nanmax(share, initial=0.0))))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    _save(fig, fh)


def write_levels(run: SavedRun | RunResult, fh) -> None:
    """Each level's residual (and, for levels with inequalities, its violation) over time."""
    run = as_saved(run)
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    floor = 1e-18   # zero drawn at the floor of the log scale
    for i, name in enumerate(run.level_names):
        line, = ax.semilogy(run.t, np.maximum(run.level_residual[:, i], floor), lw=1.2, label=f"{i}: {_plain(name)}")
        if np.any(run.level_violation[:, i] > 0):
            ax.semilogy(run.t, np.maximum(run.level_violation[:, i], floor), lw=1.0, ls=":", color=line.get_color(),
                        label=f"{i}: violation")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("residual [the level's units]")
    ax.set_title(_title(run, "each level's residual"), fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=7)
    _save(fig, fh)


def _aids_of(run: SavedRun) -> list[str]:
    """What the run had beyond feedback: "estimation" and/or "feedforward" (their logs not empty)."""
    return [name for name, log in (("estimation", run.jacobian_error), ("feedforward", run.ff_velocity)) if log.size]


def write_aids(run: SavedRun | RunResult, fh) -> None:
    """What the image task got beyond feedback (wbc.lab.aids), one panel each where the run had it:
    the estimated J_xp's relative error against the truth's over time (log scale), and the
    fed-forward image velocity of point 1 in the first camera (u and v, px/s) beside the target's
    own image velocity as the robot standing still would see it (finite differences of the
    still robot's features: the filter's quarry, up to the robot's small motion)."""
    run = as_saved(run)
    panels = _aids_of(run)
    if not panels:
        raise InputError(f"aids.png: the run {run!r} had neither feed-forward nor estimation: nothing to draw")
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.0, 2.9 * len(panels)), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        if panel == "estimation":
            ax.semilogy(run.t, 100.0 * run.jacobian_error[:, 0], color="black", lw=1.4)
            ax.set_ylabel(r"$\|\hat J_{xp} - J_{xp}\|_F / \|J_{xp}\|_F$ [%]", fontsize=9)
            ax.set_title(_title(run, "the image Jacobian estimated on line"), fontsize=10)
        else:
            still = np.gradient(run.x_still[:, :2], run.t, axis=0) if run.t.size > 1 else np.zeros((run.t.size, 2))
            for i, (axis, color) in enumerate((("u", "tab:blue"), ("v", "tab:orange"))):
                ax.plot(run.t, still[:, i], color=color, lw=1.0, ls="--", label=f"target, robot still ({axis})")
                ax.plot(run.t, run.ff_velocity[:, i], color=color, lw=1.4, label=f"fed forward ({axis})")
            ax.set_ylabel(f"point 1, camera {_plain(run.camera_names[0])} [px/s]", fontsize=9)
            ax.set_title(_title(run, "the target's image velocity fed forward"), fontsize=10)
            ax.legend(loc="upper right", fontsize=7, ncol=2)
        ax.grid(alpha=0.3, which="both")
    axes[-1, 0].set_xlabel("time [s]")
    _save(fig, fh)




def write_physics(run: SavedRun | RunResult, fh) -> None:
    """physics.png: each foot's normal force (N), its friction-cone use, and the error of the
    law's base estimate (mm) over time."""
    run = as_saved(run)
    fig, (top, mid, bottom) = plt.subplots(3, 1, figsize=(7.0, 7.0), sharex=True)
    use = cone_use(run.contact_force, float(run.friction))
    for i, name in enumerate(run.foot_frames):
        top.plot(run.t, run.contact_force[:, i, 2], lw=1.0, label=_plain(name))
        mid.plot(run.t, use[:, i], lw=1.0)
    top.set_ylabel("normal force [N]")
    top.legend(loc="upper right", fontsize=8, ncol=min(4, len(run.foot_frames)))
    top.set_title(_title(run, f"contact on the {_plain(run.plant.item())} plant"), fontsize=10)
    mid.axhline(1.0, color="0.4", ls="--", lw=1.0)
    mid.set_ylabel(r"cone use $|f_t| / (\mu f_n)$")
    mid.set_ylim(0, max(1.1, float(np.nanmax(use, initial=0.0)) * 1.1))
    bottom.plot(run.t, 1e3 * base_estimate_error(run.base_estimate, run.base_true), color="black", lw=1.0)
    bottom.set_ylabel("base estimate error [mm]")
    bottom.set_xlabel("time [s]")
    for ax in (top, mid, bottom):
        ax.grid(alpha=0.3)
    _save(fig, fh)


def write_detection(run: SavedRun | RunResult, fh) -> None:
    """detection.png: |detected - true projection| of every feature point (px), and the law's
    depths from its pixels against the true depths (m), over time."""
    run = as_saved(run)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True)
    err = np.linalg.norm(run.detection_error.reshape(run.t.size, -1, 2), axis=2)
    top.plot(run.t, err, lw=0.8)
    top.set_ylabel("detection error [px]")
    top.set_title(_title(run, "features detected in rendered images"), fontsize=10)
    for c in range(run.depth.shape[1]):
        for j in range(run.depth.shape[2]):
            line, = bottom.plot(run.t, run.depth[:, c, j], lw=1.0)
            bottom.plot(run.t, run.depth_true[:, c, j], lw=0.8, ls="--", color=line.get_color())
    bottom.set_ylabel("depth [m] (dashed: true)")
    bottom.set_xlabel("time [s]")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    _save(fig, fh)


def write_plants(runs: dict[str, SavedRun | RunResult], fh) -> None:
    """plants.png: the same scenario on each plant (label: run): the error of point 1 with the
    robot still, the largest |l - l_d| and the largest true foot slip over time (mm)."""
    runs = {label: as_saved(r) for label, r in runs.items()}
    fig, (top, mid, bottom) = plt.subplots(3, 1, figsize=(7.0, 7.4), sharex=True)
    _point1_errors(top, runs, VARIANT_STYLES)
    first = next(iter(runs.values()))
    top.set_title(f"{_run_name(first)}, {solver_label(first.solver.item())}: kinematic and physics plants",
                  fontsize=10)
    for (label, r), (color, ls, lw) in zip(runs.items(), VARIANT_STYLES):
        mid.plot(r.t, 1e3 * np.abs(r.l - r.l_d).max(axis=1), color=color, ls=ls, lw=lw, label=label)
        bottom.plot(r.t, 1e3 * np.linalg.norm(r.slip, axis=2).max(axis=1), color=color, ls=ls, lw=lw, label=label)
    mid.set_ylabel(r"max $|l - l_d|$ [mm]")
    bottom.set_ylabel("largest foot slip [mm]")
    bottom.set_xlabel("time [s]")
    for ax in (mid, bottom):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    _save(fig, fh)


FIGURES: dict[str, Callable[[SavedRun, object], None]] = {
    "fig4.png": write_fig4, "points.png": write_points, "stance.png": write_stance, "rates.png": write_rates,
    "levels.png": write_levels, "aids.png": write_aids, "physics.png": write_physics,
    "detection.png": write_detection}
"""The figures `wbc plot` draws, by file name (aids.png only for a run with feed-forward or
estimation, physics.png for a run on the MuJoCo plant, detection.png for rendered cameras:
`figures_of`)."""


def figures_of(run: SavedRun | RunResult) -> dict[str, Callable[[SavedRun, object], None]]:
    """The figures of FIGURES this run has something to draw in."""
    run = as_saved(run)
    has = {"aids.png": bool(_aids_of(run)), "physics.png": run.plant.item() == "mujoco",
           "detection.png": run.detection_error.shape[1] > 0}
    return {name: draw for name, draw in FIGURES.items() if has.get(name, True)}


def write_compare(analytic: SavedRun | RunResult, hqp: SavedRun | RunResult, du: np.ndarray, fh) -> None:
    """compare.png: point 1's error in both free runs (and the still robot's), and the lockstep
    |u_analytic - u_hqp| per step (rad/s, log scale)."""
    analytic, hqp = as_saved(analytic), as_saved(hqp)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True)
    _point1_errors(top, {solver_label("analytic"): analytic, solver_label("hqp"): hqp},
                   [("tab:red", "-", 1.8), ("tab:blue", "-.", 1.0)])
    top.set_title(f"{_run_name(analytic)}: closed form against the HQP",
                  fontsize=10)
    bottom.semilogy(analytic.t[:du.size], np.maximum(du, 1e-18), color="black", lw=1.0)
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel(r"lockstep $|u_{cf} - u_{hqp}|$ [rad/s]")
    bottom.grid(alpha=0.3, which="both")
    _save(fig, fh)


def _point1_errors(ax, runs: dict[str, SavedRun], styles) -> None:
    """On `ax`: ||x - x_d|| of point 1 in the first camera over time in each run (label: run, each
    with its style (colour, line style, width)), and with the robot not moving (the first run's)."""
    first = next(iter(runs.values()))
    e_still = _errors(first, first.x_still)[:, 0]
    ax.plot(first.t, e_still, color="0.55", lw=1.4, ls="--", label="robot not moving")
    curves = [e_still]
    for (label, r), (color, ls, lw) in zip(runs.items(), styles):
        curves.append(_errors(r, r.x_true)[:, 0])
        ax.plot(r.t, curves[-1], color=color, ls=ls, lw=lw, label=label)
    ax.set_ylabel(rf"$\|x - x_d\|$ of point 1, camera {_plain(first.camera_names[0])} [px]")
    ax.set_ylim(0, _top(*curves))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)


VARIANT_STYLES = [("tab:red", "-", 1.8), ("tab:blue", "-", 1.4), ("tab:green", "-.", 1.2), ("tab:purple", ":", 1.6),
                  ("tab:orange", "--", 1.2)]


def write_variants(runs: dict[str, SavedRun | RunResult], fh) -> None:
    """variants.png: ||x - x_d|| of point 1 in the first camera over time in every variant (label:
    run), with the robot still, and each variant's peak ratio in its label."""
    runs = {label: as_saved(r) for label, r in runs.items()}
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    first = next(iter(runs.values()))
    peak = np.nanmax(_errors(first, first.x_still)[:, 0])

    def labelled(label, r):
        return f"{label}, peak ratio {np.nanmax(_errors(r, r.x_true)[:, 0]) / peak:.3f}" if peak > 0 else label

    _point1_errors(ax, {labelled(label, r): r for label, r in runs.items()}, VARIANT_STYLES * len(runs))
    ax.set_xlabel("time [s]")
    ax.set_title(f"{_run_name(first)}, {solver_label(first.solver.item())}: "
                 "the law's variants", fontsize=10)
    _save(fig, fh)


def _axis_positions(column) -> tuple[list, list[str], bool]:
    """A sweep axis' values as plot positions: (each row's position, the tick labels, numeric?).
    Numbers (not booleans) are their own positions; anything else (a string, a table, a list)
    is a category, placed in the order it first appears and labelled by its text."""
    values = list(column)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        ticks = sorted(set(values))
        return values, [f"{v:.3g}" for v in ticks], True
    labels = [v if isinstance(v, str) else json.dumps(v, sort_keys=True) for v in values]
    order = list(dict.fromkeys(labels))
    return [order.index(v) for v in labels], order, False


def write_sweep(rows, axes: list[str], fh) -> None:
    """sweep.png: the peak ratio over a sweep's axes (wbc.app.sweep), a panel per solver (and
    robot and plant): a heat map over two axes (log colours; a run that failed its verdict or
    stopped marked x), a line over one (points over a category axis), the runs in order
    otherwise. A run without a peak ratio (it stopped) is drawn as its x alone."""
    import matplotlib.colors as mcolors

    groups = list(rows.groupby(["solver", "robot", "plant"], sort=False))
    fig, panels = plt.subplots(1, len(groups), figsize=(4.6 * len(groups) + 0.8, 3.9), squeeze=False)
    ratio = rows["peak_ratio"].astype(float).to_numpy()
    finite = ratio[np.isfinite(ratio) & (ratio > 0)]
    low, top = (float(finite.min()), float(finite.max())) if finite.size else (1.0, 1.0)
    norm = mcolors.LogNorm(vmin=max(min(low, 1.0), 1e-3), vmax=max(top, 1.0))
    image = None
    for ax, ((solver, robot, plant), g) in zip(panels[0], groups):
        bad = (~g["passed"].astype(bool) | (g["error"] != "")).to_numpy()
        r = g["peak_ratio"].astype(float).to_numpy()
        if len(axes) == 2:
            (px, xs, _), (py, ys, _) = _axis_positions(g[axes[0]]), _axis_positions(g[axes[1]])
            ix = [sorted(set(px)).index(v) for v in px]
            iy = [sorted(set(py)).index(v) for v in py]
            grid = np.full((len(ys), len(xs)), np.nan)
            for x, y, v in zip(ix, iy, r):   # the worst repetition of each cell
                if np.isfinite(v):
                    grid[y, x] = v if np.isnan(grid[y, x]) else max(grid[y, x], v)
            image = ax.imshow(grid, origin="lower", aspect="auto", norm=norm, cmap="viridis")
            ax.set_xticks(range(len(xs)), xs, fontsize=7)
            ax.set_yticks(range(len(ys)), ys, fontsize=7)
            ax.plot(np.array(ix)[bad], np.array(iy)[bad], "x", color="red", ms=9, mew=2, ls="none")
            ax.set_xlabel(_plain(axes[0]))
            ax.set_ylabel(_plain(axes[1]))
        else:
            x, labels, numeric = _axis_positions(g[axes[0]]) if axes else (list(g["run"]), [], True)
            x = np.asarray(x, dtype=float)
            ax.set_yscale("log")
            ax.plot(x, r, "o-" if numeric else "o", ms=3)
            ax.plot(x[bad], np.where(np.isfinite(r[bad]), r[bad], norm.vmax), "x", color="red", ms=8, mew=2, ls="none")
            if not numeric:
                ax.set_xticks(range(len(labels)), labels, fontsize=7)
            ax.set_xlabel(_plain(axes[0]) if axes else "run")
            ax.set_ylabel("peak ratio")
            ax.grid(alpha=0.3, which="both")
        ax.set_title(f"{_plain(robot)}, {solver_label(solver)}, {_plain(plant)}", fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=panels[0].tolist(), label="peak ratio (x: verdict failed or stopped)")
    else:
        fig.tight_layout()
    fig.savefig(fh, format="png", dpi=DPI)
    plt.close(fig)
