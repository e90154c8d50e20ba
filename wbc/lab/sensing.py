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

from .. import _kernel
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
    """Turns true images into measurements (steps 1-5 of the module doc): the random and
    scheduled parts drawn here (`draw`), the image's bounds, the rounding and the latency's
    queue applied in the kernel (wbc/kernel/src/world.hpp, Sensing)."""

    def __init__(self, model: SensingModel, robot: Robot, n_points: int, latency: int = 0):
        self.model = model
        self.rng = np.random.default_rng(model.seed)
        self.n_points = n_points
        names = [c.name for c in robot.cameras]
        #: (m,) px: the width and height of each feature point's camera
        self.size = np.concatenate([np.tile([c.intrinsics.width, c.intrinsics.height], n_points)
                                    for c in robot.cameras]).astype(float)
        self.names, self.rows = names, self.size.size // 2
        for d in model.dropouts:
            for c in d.cameras or ():
                if c not in names:
                    raise InputError(f"sensing.dropouts: camera '{c}' is not in the rig{did_you_mean(c, names)}")
            for p in d.points or ():
                if p >= n_points:
                    raise InputError(f"sensing.dropouts: point {p} does not exist, expected 0 .. {n_points - 1}")
        self.kernel = _kernel.Sensing(self.size, model.round_pixels, latency)
        # whether an image's measurement draws anything (random or scheduled): else `draw` gives (None, None)
        self._draws = bool(model.dropout > 0 or model.outlier_rate > 0 or model.noise_px > 0 or model.target_lost
                          or model.dropouts)

    def draw(self, t: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The image at t's offset (m,) px (outliers and noise) and missing points (m / 2,)
        bool (the target lost, scheduled and random dropouts); None where nothing applies."""
        m, rows = self.model, self.rows
        missing = offset = None
        lost, scheduled = m.lost(t), [d for d in m.dropouts if d.start <= t < d.end]
        if lost or scheduled or m.dropout > 0:
            missing = np.full(rows, lost)
            for d in scheduled:
                cams = range(len(self.names)) if d.cameras is None else [self.names.index(c) for c in d.cameras]
                points = range(self.n_points) if d.points is None else d.points
                for c in cams:
                    for p in points:
                        missing[c * self.n_points + p] = True
            if m.dropout > 0:
                missing |= self.rng.random(rows) < m.dropout
        if m.outlier_rate > 0:
            jump = self.rng.random(rows) < m.outlier_rate
            angle = self.rng.uniform(0, 2 * np.pi, rows)
            offset = (jump[:, None] * m.outlier_px * np.column_stack((np.cos(angle), np.sin(angle)))).ravel()
        if m.noise_px > 0:
            noise = self.rng.normal(scale=m.noise_px, size=2 * rows)
            offset = noise if offset is None else offset + noise
        return offset, missing

    def draws_for(self, times: np.ndarray, due: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """`draw` for the images of steps at `times` (s) whose `due` is set, row by row (the
        other rows unused): (offsets (n, m) | None, missing (n, m / 2) | None)."""
        if not self._draws:
            return None, None
        offsets, missing = np.zeros((times.size, 2 * self.rows)), np.zeros((times.size, self.rows), bool)
        for i in np.flatnonzero(due):
            offset, miss = self.draw(float(times[i]))
            if offset is not None:
                offsets[i] = offset
            if miss is not None:
                missing[i] = miss
        return offsets, missing

    def measure(self, t: float, x_true: np.ndarray) -> np.ndarray:
        """The measurement (m,) px of the true image x_true at t (NaN: not measured)."""
        return self.kernel.measure(np.asarray(x_true, float), *self.draw(t))

    def take(self, t: float, x_true: np.ndarray) -> np.ndarray:
        """`measure`, queued: the measurement of the image `latency` images before this one."""
        return self.kernel.take(np.asarray(x_true, float), *self.draw(t))


class Gate:
    """The law's outlier gate (module doc; the kernel's, wbc/kernel/src/world.hpp). Without
    gate_px it accepts every measurement."""

    def __init__(self, model: SensingModel, m: int):
        self.kernel = _kernel.Gate(m, model.gate_px or 0.0, model.gate_reacquire)

    @property
    def rejected(self) -> int:
        return self.kernel.rejected

    def predict(self, dx: np.ndarray) -> None:
        """Move every reference by the image motion dx (px) predicted for the last step."""
        self.kernel.predict(np.asarray(dx, float))

    def accept(self, x: np.ndarray) -> np.ndarray:
        """The measurement x (m,) px with the points the gate rejects set to NaN (a copy)."""
        return self.kernel.accept(np.asarray(x, float))
