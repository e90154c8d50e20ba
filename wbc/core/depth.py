"""The target points from the measured pixels: depth by stereo triangulation, or by a policy.

The law knows no world point: its interaction matrices need each point's depth, which it takes
from its measured features x (px) through its own model cameras (the rig as the law believes it,
wbc.lab.faults) at its own estimate q of the configuration. A feature (u, v) of camera c is the ray

    X = o_c + s d_c,    d_c = R_c [(u - c_x) / f_x, (v - c_y) / f_y, 1],   s > 0,

with (R_c, o_c) the camera's pose in the ground frame (the pose at q of the frame it is fixed
on, the base's or a link's, times the camera's mount). **Triangulated** (the default): each
point is the least-squares meeting point of the rays of every camera that sees it,

    X = argmin sum_c || (I - d^_c d^_c^T)(X - o_c) ||^2 = (sum_c P_c)^-1 sum_c P_c o_c,

P_c = I - d^_c d^_c^T, d^ = d / |d| (exact for perfect cameras: the rays meet at the point;
computed in the kernel, wbc/kernel/src/pixels.cpp, as is all of what follows).
A **depth policy** instead takes each point's depth Z in each camera as given — "desired", the
depths at the desired pose (the classic IBVS choice, for one camera), or a number of metres —
and X = o_c + Z d_c, averaged over the cameras that see the point.

Where a point cannot be triangulated it falls back on its last good position, kept in the base
frame (the cameras ride on the base or its links): X = o_c + Z_last d_c along its ray if one
camera sees it, or the kept point itself if none does. The causes, counted (`fallbacks`):

- "one camera": seen by fewer than two cameras;
- "parallel": its rays' largest parallax angle is below MIN_PARALLAX_RAD (depth undefined);
- "behind": the triangulated point lies less than MIN_DEPTH_M in front of a camera that sees it.

Before any good position exists the fallback is the desired depths if known, else InputError
naming the point. Depths are in m, angles in rad; the result never holds a NaN.
"""

from __future__ import annotations

import numpy as np

from .. import _kernel
from ..base.errors import InputError
from .kinematics import kernel_robot
from .robot import Robot

# rad: ~0.57 deg (with 1 px noise at f = 280 px a ray is uncertain by ~0.004 rad); m: a point closer
# than 1 cm to a camera's centre plane is behind it (the kernel's, wbc/kernel/src/pixels.hpp)
MIN_PARALLAX_RAD, MIN_DEPTH_M = _kernel.MIN_PARALLAX_RAD, _kernel.MIN_DEPTH_M
DEPTH_POLICIES = ("triangulated", "desired")
FALLBACKS = ("one camera", "parallel", "behind")   # the kernel's Fallback causes, in its order
MAX_DEPTH = 1e3   # m, a fixed depth policy's largest


def check_depth_policy(value, where: str):
    """"triangulated", "desired" or a positive number of metres (returned as float)."""
    if isinstance(value, str) and value in DEPTH_POLICIES:
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and 0 < value <= MAX_DEPTH:
        return float(value)
    raise InputError(f"{where} = {value!r}: expected \"triangulated\", \"desired\" or a depth in m in (0, {MAX_DEPTH:g}]")


class PointsFromPixels:
    """The law's target points (p, 3) from its features, see the module doc (computed in the
    kernel: wbc/kernel/src/pixels.hpp).

    Args:
        robot: the law's model (its cameras' mounts and intrinsics).
        n_points: target points per camera.
        policy: "triangulated", "desired" or a depth in m.
        depth_d: (cameras, p) the depths at the desired pose, m ("desired" needs them; the
            fallback before the first good triangulation uses them if given).
    """

    def __init__(self, robot: Robot, n_points: int, policy="triangulated", depth_d: np.ndarray | None = None):
        self.n_cams, self.n_points = len(robot.cameras), int(n_points)
        self.policy = check_depth_policy(policy, "depth")
        if self.policy == "triangulated" and self.n_cams < 2:
            raise InputError(f"depth = \"triangulated\" on robot '{robot.name}' with {self.n_cams} camera: "
                             "expected two or more cameras, or depth = \"desired\" or a depth in m")
        self.depth_d = None
        if depth_d is not None:
            self.depth_d = np.array(depth_d, dtype=float).reshape(self.n_cams, self.n_points)
            if not np.all(np.isfinite(self.depth_d) & (self.depth_d > 0)):
                raise InputError("depth_d: expected positive finite depths in m, cameras x points")
        if self.policy == "desired" and self.depth_d is None:
            raise InputError("depth = \"desired\" needs the desired pose's depths: expected depth_d (cameras x "
                             "points, m)")
        kind = {"triangulated": _kernel.DepthPolicy.Triangulated, "desired": _kernel.DepthPolicy.Desired}
        self.kernel = _kernel.PixelPoints(kernel_robot(robot), self.n_points, kind.get(self.policy, _kernel.DepthPolicy.Fixed),
                                          self.policy if isinstance(self.policy, float) else 0.0, self.depth_d)

    def points(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The points (p, 3) m in the ground frame from the features x (2 x cameras x p,) px
        (NaN: not measured) at the law's configuration q; the depths into `depth`."""
        return self.kernel.compute(np.asarray(q, float), np.asarray(x, float))

    @property
    def depth(self) -> np.ndarray:
        """The last call's depths (cameras, p), m (NaN before any)."""
        return self.kernel.depth

    @property
    def fallbacks(self) -> dict[str, int]:
        """Point-steps whose depth fell back on the last good one, by cause (module doc)."""
        return {cause: n for cause, n in zip(FALLBACKS, self.kernel.fallbacks) if n}
