"""Figures of a run (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .files import atomic_write  # noqa: E402
from .log import RunResult  # noqa: E402


SOLVER_LABELS = {"analytic": "closed form (eq. 14)", "hqp": "hierarchical QP"}


def write_fig4(res: RunResult, fh) -> None:
    """The paper's Fig. 4 as PNG into the binary file `fh`: ||x - x_d|| of point 1 in the left
    image versus time, with the controller and with the robot not moving. Values that are not
    finite (no image: the target behind a camera; a diverged run) leave gaps in the curves."""
    e = np.linalg.norm(res.x_image[:, :2] - res.x_d[:2], axis=1)
    e_still = np.linalg.norm(res.x_still[:, :2] - res.x_d[:2], axis=1)
    shown = np.concatenate((e, e_still))
    shown = shown[np.isfinite(shown)]
    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=120)
    ax.plot(res.t, e_still, color="0.55", lw=1.6, ls="--", label="robot not moving")
    ax.plot(res.t, e, color="tab:red", lw=1.8,
            label=f"with the controller ({SOLVER_LABELS.get(res.solver, res.solver)})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\|x - x_d\|$ of point 1, left image [px]")
    ax.set_title(f"{res.robot.name}, {res.scenario.name}: visual error (cf. the paper's Fig. 4)")
    if res.t.size > 1:
        ax.set_xlim(res.t[0], res.t[-1])
    ax.set_ylim(0, 1.3 * max(shown.max(initial=0.0), 1e-9))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    try:
        fig.savefig(fh, format="png")
    finally:
        plt.close(fig)


def fig4(res: RunResult, path: Path) -> Path:
    """Write Fig. 4 (write_fig4) to `path`, atomically."""
    atomic_write(path, lambda fh: write_fig4(res, fh))
    return path
