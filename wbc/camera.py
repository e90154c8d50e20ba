"""Pinhole cameras: intrinsics, projection to pixels and the point interaction matrix.

Conventions (README, "Conventions"): the camera frame has z along the optical axis, x to the
right and y down (ViSP, OpenCV, Corke). Pixel coordinates (u, v) run right and down, in px:

    u = fx X / Z + cx,        v = fy Y / Z + cy,

with (X, Y, Z) a point in the camera frame (m). The principal point defaults to the image
centre (width / 2, height / 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import CameraError


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels.

    The default, 256 x 256 px with fx = fy = 280 px, is our estimate for the paper's
    Sony EVI-330 at its wide end: a horizontal field of view of 2 atan(128 / 280) = 49.1 deg.
    The paper gives only the image size.
    """

    width: int = 256
    height: int = 256
    fx: float = 280.0
    fy: float = 280.0
    cx: float | None = None
    cy: float | None = None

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


def _check_depth(Z: np.ndarray) -> None:
    bad = np.flatnonzero(~(Z > 0))
    if bad.size:
        raise CameraError(
            f"point {int(bad[0])} has depth Z = {float(Z[bad[0]]):.6g} m in the camera frame, "
            "expected Z > 0 (the point is behind the camera)"
        )


def project(points_cam: np.ndarray, K: Intrinsics, behind: str = "raise") -> np.ndarray:
    """Project points given in the camera frame, shape (p, 3) in m, to pixels, shape (p, 2).

    A point with Z <= 0 raises :class:`CameraError`, or with behind="nan" projects to NaN
    (no image: for a record of what a camera would have seen, where no law depends on it).
    """
    P = np.asarray(points_cam, dtype=float).reshape(-1, 3)
    if behind == "nan":
        Z = np.where(P[:, 2] > 0, P[:, 2], np.nan)
        return np.column_stack((K.fx * P[:, 0] / Z + K.cx, K.fy * P[:, 1] / Z + K.cy))
    _check_depth(P[:, 2])
    return np.column_stack((K.fx * P[:, 0] / P[:, 2] + K.cx, K.fy * P[:, 1] / P[:, 2] + K.cy))


def point_interaction_matrix(u, v, Z, fx, fy, cx, cy) -> np.ndarray:
    """The 2 x 6 interaction matrix of an image point, in pixels.

    For a static point seen at pixel (u, v) with depth Z (m), and the camera twist
    [v_c; w_c] (m/s, rad/s) expressed in the camera frame, d(u, v)/dt = L [v_c; w_c] with

        L = diag(fx, fy) [ -1/Z    0   x/Z    x y   -(1 + x^2)   y ]
                         [   0   -1/Z  y/Z  1 + y^2    -x y     -x ]

    and x = (u - cx) / fx, y = (v - cy) / fy the normalised coordinates. This is ViSP's
    vpFeaturePoint::interaction and Corke's CentralCamera.visjac_p, scaled to pixels.
    Raises :class:`CameraError` for Z <= 0.
    """
    _check_depth(np.atleast_1d(np.asarray(Z, dtype=float)))
    return point_interaction_matrices(np.array([[u, v]], dtype=float), np.array([Z], dtype=float),
                                      Intrinsics(1, 1, fx, fy, cx, cy))[0]


def point_interaction_matrices(uv: np.ndarray, Z: np.ndarray, K: Intrinsics) -> np.ndarray:
    """Interaction matrices of p points at once: uv (p, 2) px, Z (p,) m -> (p, 2, 6)."""
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    Z = np.asarray(Z, dtype=float).reshape(-1)
    _check_depth(Z)
    x = (uv[:, 0] - K.cx) / K.fx
    y = (uv[:, 1] - K.cy) / K.fy
    iz = 1.0 / Z
    L = np.zeros((uv.shape[0], 2, 6))
    L[:, 0, 0] = -iz
    L[:, 0, 2] = x * iz
    L[:, 0, 3] = x * y
    L[:, 0, 4] = -(1.0 + x * x)
    L[:, 0, 5] = y
    L[:, 1, 1] = -iz
    L[:, 1, 2] = y * iz
    L[:, 1, 3] = 1.0 + y * y
    L[:, 1, 4] = -x * y
    L[:, 1, 5] = -x
    L[:, 0, :] *= K.fx
    L[:, 1, :] *= K.fy
    return L
