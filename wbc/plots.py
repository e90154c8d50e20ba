"""Figures of a run (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .log import atomic_write  # noqa: E402
from .sim import RunResult  # noqa: E402


def fig4(res: RunResult, path: Path) -> Path:
    """The paper's Fig. 4: ||x - x_d|| of point 1 in the left image versus time, with the
    controller and with the robot not moving."""
    e = np.linalg.norm(res.x_image[:, :2] - res.x_d[:2], axis=1)
    e_still = np.linalg.norm(res.x_still[:, :2] - res.x_d[:2], axis=1)
    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=120)
    ax.plot(res.t, e_still, color="0.55", lw=1.6, ls="--", label="robot not moving")
    ax.plot(res.t, e, color="tab:red", lw=1.8, label="with the controller (eq. 14)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\|x - x_d\|$ of point 1, left image [px]")
    ax.set_title(f"{res.robot.name}, {res.scenario.name}: visual error (cf. the paper's Fig. 4)")
    ax.set_xlim(res.t[0], res.t[-1])
    ax.set_ylim(0, 1.3 * max(e.max(), e_still.max(), 1e-9))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    atomic_write(path, lambda fh: fig.savefig(fh, format="png"))
    plt.close(fig)
    return path
