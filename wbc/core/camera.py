"""Pinhole cameras' intrinsics.

Conventions (README, "Conventions"): the camera frame has z along the optical axis, x to the
right and y down (ViSP, OpenCV, Corke). Pixel coordinates (u, v) run right and down, in px::

    u = fx X / Z + cx,        v = fy Y / Z + cy,

with (X, Y, Z) a point in the camera frame (m). The principal point defaults to the image
centre (width / 2, height / 2). The projection and the point interaction matrix are computed
by the kernel (wbc/kernel/src/kinematics.cpp; docs/method.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.errors import CameraError
from ..base.schema import integer, number, setting

MAX_IMAGE_SIDE = 100_000   # px
MAX_FOCAL = 1e6            # px


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels.

    The default, 256 x 256 px with fx = fy = 280 px, is our estimate for the paper's
    Sony EVI-330 at its wide end: a horizontal field of view of 2 atan(128 / 280) = 49.1 deg.
    The paper gives only the image size.
    """

    width: int = setting(256, integer(1, MAX_IMAGE_SIDE), "the image's width in px")
    height: int = setting(256, integer(1, MAX_IMAGE_SIDE), "the image's height in px")
    fx: float = setting(280.0, number(0.0, MAX_FOCAL, "px", open_low=True), "the horizontal focal length")
    fy: float = setting(280.0, number(0.0, MAX_FOCAL, "px", open_low=True), "the vertical focal length")
    cx: float | None = setting(None, number(unit="px"), "the principal point's column, in [0, width] "
                               "(default: the image's centre)")
    cy: float | None = setting(None, number(unit="px"), "the principal point's row, in [0, height] "
                               "(default: the image's centre)")

    def __post_init__(self) -> None:
        for name in ("width", "height", "fx", "fy"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise CameraError(f"camera intrinsics: {name} = {value!r}, expected a positive number")
        if self.cx is None:
            object.__setattr__(self, "cx", self.width / 2.0)
        if self.cy is None:
            object.__setattr__(self, "cy", self.height / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """The 3 x 3 calibration matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def horizontal_fov(self) -> float:
        """Horizontal field of view (rad) for a centred principal point."""
        return 2.0 * np.arctan2(self.width / 2.0, self.fx)
