"""What the cameras deliver and what the law accepts: the sensing model and the outlier gate.

The image taken at step k is the true projection of the target points (``camera =
"projected"``, the default) or the features detected in the rig's rendered images (``camera =
"rendered"``, wbc.lab.render: a dot hidden, cut by the border or merged is not measured). Its
measurement (px):

  1. a feature outside its image (u not in [0, width), v not in [0, height)) is not measured;
  2. the whole target is not seen during a `target_lost` interval;
  3. scheduled dropouts remove chosen points of chosen cameras over an interval; random
     dropouts remove each feature point with probability `dropout` at every image;
  4. an outlier (probability `outlier_rate` per feature point and image) jumps by
     `outlier_px` px in a random direction;
  5. Gaussian pixel noise of standard deviation `noise_px`, then rounding to whole pixels
     (`round_pixels`).

A missing feature is NaN. The camera takes an image every control step, or every
``frame_period`` s where that is longer than the control period (a control loop faster than its
camera: between images the law keeps the last measurement it had). The law uses the
measurement of the image taken latency_frames images before the latest.

The gate (on the law's side): a measured point whose distance from its reference exceeds
`gate_px` is rejected as an outlier (treated as missing). The reference is the last accepted
measurement of that point moved by the image motion the model predicts from the commands
since (J_xr J_rtheta u dt, step by step); a point missing for more than `gate_reacquire`
images is accepted again as it comes (the target may have moved meanwhile).
All of this is off by default: noise 0, no rounding, no dropouts, no outliers, no gate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError
from ..base.limits import MAX_NOISE_PX
from ..base.schema import REQUIRED, Invalid, Tables, choice, indices, integer, matrix, names, number, setting
from ..base.text import did_you_mean
from ..core.robot import Robot

CAMERAS = ("projected", "rendered")
MAX_TIME = 1e6   # s, a time of the sensing's schedules
PROBABILITY = number(0.0, 1.0, what="a probability")
INTERVALS = "[start, end] in s with start < end"


@dataclass(frozen=True)
class ScheduledDropout:
    """Target points hidden from some cameras over [start, end) s."""

    start: float = setting(REQUIRED, number(-MAX_TIME, MAX_TIME, "s"), "when they disappear")
    end: float = setting(REQUIRED, number(-MAX_TIME, MAX_TIME, "s"), "when they come back")
    points: tuple[int, ...] | None = setting(None, indices("point"), "the points hidden (default: every point)")
    cameras: tuple[str, ...] | None = setting(None, names("camera"), "the cameras that lose them (default: every camera)")

    def __post_init__(self):
        if not self.start < self.end:
            raise Invalid(self, "end", self.end, f"an end after the start ({self.start:g} s): {INTERVALS}")


@dataclass(frozen=True)
class SensingModel:
    """[sensing]: what the cameras deliver to the law (module doc)."""

    camera: str = setting("projected", choice(*CAMERAS), "the truth's projection, or features detected in "
                          "MuJoCo's images")
    frame_period: float | None = setting(None, number(0.0, 10.0, "s", open_low=True),
                                         "time between the camera's images (default: every control step)")
    noise_px: float = setting(0.0, number(0.0, MAX_NOISE_PX, "px"), "Gaussian pixel noise, standard deviation")
    round_pixels: bool = setting(False, bool, "features rounded to whole pixels")
    dropout: float = setting(0.0, PROBABILITY, "the chance a feature is missing from an image")
    outlier_rate: float = setting(0.0, PROBABILITY, "the chance a feature is an outlier")
    outlier_px: float = setting(40.0, number(0.0, 1e5, "px"), "an outlier's offset, standard deviation")
    gate_px: float | None = setting(None, number(0.0, 1e5, "px", open_low=True),
                                    "features farther than this from their prediction are dropped")
    gate_reacquire: int = setting(5, integer(1, 10**6), "images of all features gated out before the gate reopens")
    seed: int = setting(0, integer(0, 2**63 - 1), "the noise's random seed")
    target_lost: tuple[tuple[float, float], ...] = setting((), matrix(2, MAX_TIME, "s"),
                                                           "intervals [start, end] in which the target is unseen")
    dropouts: tuple[ScheduledDropout, ...] = setting((), Tables(ScheduledDropout), "scheduled dropouts")

    def __post_init__(self):
        lost = [[float(a), float(b)] for a, b in self.target_lost]
        if not all(a < b for a, b in lost):
            raise Invalid(self, "target_lost", lost, INTERVALS)

    def lost(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.target_lost)




class Camera:
    """Turns true images into measurements (steps 1-5 of the module doc)."""

    def __init__(self, model: SensingModel, robot: Robot, n_points: int):
        self.model = model
        self.rng = np.random.default_rng(model.seed)
        self.n_points = n_points
        names = [c.name for c in robot.cameras]
        self.size = np.concatenate([np.tile([c.intrinsics.width, c.intrinsics.height], n_points)
                                    for c in robot.cameras]).astype(float)
        self.names = names
        for d in model.dropouts:
            for c in d.cameras or ():
                if c not in names:
                    raise InputError(f"sensing.dropouts: camera '{c}' is not in the rig{did_you_mean(c, names)}")
            for p in d.points or ():
                if p >= n_points:
                    raise InputError(f"sensing.dropouts: point {p} does not exist, expected 0 .. {n_points - 1}")

    def measure(self, t: float, x_true: np.ndarray) -> np.ndarray:
        m = self.model
        x = np.array(x_true, dtype=float, copy=True)
        pts = x.reshape(-1, 2)          # rows: (camera, point)
        n_rows = pts.shape[0]
        missing = np.zeros(n_rows, bool)
        missing |= np.any((pts < 0) | (pts >= self.size.reshape(-1, 2)), axis=1)
        if m.lost(t):
            missing[:] = True
        for d in m.dropouts:
            if d.start <= t < d.end:
                cams = range(len(self.names)) if d.cameras is None else [self.names.index(c) for c in d.cameras]
                points = range(self.n_points) if d.points is None else d.points
                for c in cams:
                    for p in points:
                        missing[c * self.n_points + p] = True
        if m.dropout > 0:
            missing |= self.rng.random(n_rows) < m.dropout
        if m.outlier_rate > 0:
            jump = self.rng.random(n_rows) < m.outlier_rate
            angle = self.rng.uniform(0, 2 * np.pi, n_rows)
            pts += jump[:, None] * m.outlier_px * np.column_stack((np.cos(angle), np.sin(angle)))
        if m.noise_px > 0:
            pts += self.rng.normal(scale=m.noise_px, size=pts.shape)
        if m.round_pixels:
            np.round(pts, out=pts)
        pts[missing] = np.nan
        return x


class Gate:
    """The law's outlier gate (module doc). Without gate_px it accepts every measurement."""

    def __init__(self, model: SensingModel, m: int):
        self.gate = model.gate_px
        self.reacquire = model.gate_reacquire
        self.reference = np.full(m, np.nan)
        self.age = np.zeros(m // 2, int)
        self.rejected = 0

    def predict(self, dx: np.ndarray) -> None:
        """Move every reference by the image motion dx (px) predicted for the last step."""
        self.reference += dx

    def accept(self, x: np.ndarray) -> np.ndarray:
        if self.gate is None:
            return x
        x = np.array(x, dtype=float, copy=True)
        pts, ref = x.reshape(-1, 2), self.reference.reshape(-1, 2)
        seen = np.isfinite(pts[:, 0])
        dist = np.linalg.norm(pts - ref, axis=1)
        fresh = ~np.isfinite(ref[:, 0]) | (self.age > self.reacquire)
        bad = seen & ~fresh & (dist > self.gate)
        pts[bad] = np.nan
        self.rejected += int(bad.sum())
        ok = seen & ~bad
        ref[ok] = pts[ok]
        self.age[ok] = 0
        self.age[~ok] += 1
        return x
