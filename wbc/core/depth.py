"""The target points from the measured pixels: depth by stereo triangulation, or by a policy.

The law knows no world point: its interaction matrices need each point's depth, which it takes
from its measured features x (px) through its own model cameras (the rig as the law believes it,
wbc.lab.faults) at its own estimate q of the configuration. A feature (u, v) of camera c is the ray

    X = o_c + s d_c,    d_c = R_c [(u - c_x) / f_x, (v - c_y) / f_y, 1],   s > 0,

with (R_c, o_c) the camera's pose in the ground frame (the base pose of q times the camera's
mount). **Triangulated** (the default): each point is the least-squares meeting point of the
rays of every camera that sees it,

    X = argmin sum_c || (I - d^_c d^_c^T)(X - o_c) ||^2 = (sum_c P_c)^-1 sum_c P_c o_c,

P_c = I - d^_c d^_c^T, d^ = d / |d| (exact for perfect cameras: the rays meet at the point;
computed in the kernel, wbc/kernel/src/kinematics.cpp).
A **depth policy** instead takes each point's depth Z in each camera as given — "desired", the
depths at the desired pose (the classic IBVS choice, for one camera), or a number of metres —
and X = o_c + Z d_c, averaged over the cameras that see the point.

Where a point cannot be triangulated it falls back on its last good position, kept in the base
frame (the cameras are fixed on the base): X = o_c + Z_last d_c along its ray if one camera
sees it, or the kept point itself if none does. The causes, counted (`fallbacks`):

- "one camera": seen by fewer than two cameras;
- "parallel": its rays' largest parallax angle is below MIN_PARALLAX_RAD (depth undefined);
- "behind": the triangulated point lies less than MIN_DEPTH_M in front of a camera that sees it.

Before any good position exists the fallback is the desired depths if known, else InputError
naming the point. Depths are in m, angles in rad; the result never holds a NaN.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pinocchio as pin

from ..base.errors import InputError
from .kinematics import Kinematics
from .robot import Robot

MIN_PARALLAX_RAD = 0.01   # ~0.57 deg: with 1 px noise at f = 280 px a ray is uncertain by ~0.004 rad
MIN_DEPTH_M = 0.01        # a point closer than 1 cm to a camera's centre plane is behind it
DEPTH_POLICIES = ("triangulated", "desired")


def camera_depths(R_c: np.ndarray, o_c: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Each point's depth Z (cameras, p) in each camera, m: the optical-axis coordinate
    e_3^T R_c^T (X - o_c) of the points X (p, 3) for camera poses R_c (c, 3, 3), o_c (c, 3)."""
    return np.einsum("ci,cpi->cp", R_c[:, :, 2], X[None, :, :] - o_c[:, None, :])


def mounts(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The cameras' mounts on the base: rotations (c, 3, 3) and optical centres (c, 3), m."""
    return np.array([c.rotation for c in robot.cameras]), np.array([c.position for c in robot.cameras])


def camera_poses(R_mount: np.ndarray, o_mount: np.ndarray, q: np.ndarray):
    """(R_b, p_b, R_c (c, 3, 3), o_c (c, 3)): the base's pose and the cameras' poses in the
    ground frame at q, for cameras mounted at (R_mount, o_mount) on the base."""
    M = pin.XYZQUATToSE3(np.asarray(q[:7], float))
    R_b, p_b = M.rotation, M.translation
    return R_b, p_b, R_b @ R_mount, o_mount @ R_b.T + p_b


MAX_DEPTH = 1e3   # m, a fixed depth policy's largest


def check_depth_policy(value, where: str):
    """"triangulated", "desired" or a positive number of metres (returned as float)."""
    if isinstance(value, str) and value in DEPTH_POLICIES:
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value) and 0 < value <= MAX_DEPTH:
        return float(value)
    raise InputError(f"{where} = {value!r}: expected \"triangulated\", \"desired\" or a depth in m in (0, {MAX_DEPTH:g}]")


class PointsFromPixels:
    """The law's target points (p, 3) from its features, see the module doc.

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
        self.mounts = mounts(robot)
        self.kin = Kinematics(robot, n_points)
        K = [c.intrinsics for c in robot.cameras]
        self.f = np.array([[k.fx, k.fy] for k in K])[:, None, :]                # (c, 1, 2)
        self.c = np.array([[k.cx, k.cy] for k in K])[:, None, :]
        self.kept: np.ndarray | None = None       # (p, 3) last good points in the base frame
        self.depth = np.full((self.n_cams, self.n_points), np.nan)   # the last call's depths, m
        self.fallbacks: Counter = Counter()        # cause -> point-steps

    def points(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The points (p, 3) m in the ground frame from the features x (2 x cameras x p,) px
        (NaN: not measured) at the law's configuration q; the depths into `depth`."""
        x = np.asarray(x, float)
        if self.policy == "triangulated":   # the kernel's (wbc.core.kinematics.Kinematics.triangulate)
            out, base, depth, status = self.kin.triangulate(q, x, MIN_PARALLAX_RAD, MIN_DEPTH_M)
            if not status.any():
                self.kept, self.depth = base, depth
                return out
            good = status == 0
            cause = np.array(["", "one camera", "parallel", "behind", "unseen"], dtype=object)[status]
        else:
            good = np.zeros(self.n_points, bool)
            out = np.empty((self.n_points, 3))
        R_b, p_b, R_c, o_c = camera_poses(*self.mounts, q)
        xs = x.reshape(self.n_cams, self.n_points, 2)
        rays = np.einsum("cij,cpj->cpi", R_c, np.concatenate(
            [(xs - self.c) / self.f, np.ones((self.n_cams, self.n_points, 1))], axis=2))   # (c, p, 3)
        seen = np.isfinite(xs).all(axis=2)                                      # (c, p)
        if self.policy != "triangulated":
            Z = self.depth_d if self.policy == "desired" else np.full((self.n_cams, self.n_points), self.policy)
            for j in range(self.n_points):
                cams = np.flatnonzero(seen[:, j])
                if cams.size:
                    out[j] = np.mean(o_c[cams] + Z[cams, j, None] * rays[cams, j], axis=0)
                    good[j] = True
            cause = np.where(good, "", "unseen")
        for j in np.flatnonzero(~good):
            out[j] = self._fallback(j, rays[:, j], o_c, R_c, seen[:, j], R_b, p_b)
            if cause[j] != "unseen":
                self.fallbacks[str(cause[j])] += 1
        kept = np.full((self.n_points, 3), np.nan) if self.kept is None else self.kept.copy()
        kept[good] = (out[good] - p_b) @ R_b            # base frame: (R_b^T (X - p_b))^T
        self.kept, self.depth = kept, camera_depths(R_c, o_c, out)
        return out

    def _fallback(self, j: int, rays, o_c, R_c, seen, R_b, p_b) -> np.ndarray:
        """Point j where it cannot be triangulated: its last good position (module doc)."""
        if self.kept is not None and np.all(np.isfinite(self.kept[j])):
            X_last = p_b + R_b @ self.kept[j]
            Z_last = camera_depths(R_c, o_c, X_last[None])[:, 0]
        elif self.depth_d is not None:
            Z_last, X_last = self.depth_d[:, j], None
        else:
            raise InputError(f"target point {j}: no depth from the pixels at the first step (seen by "
                             f"{int(seen.sum())} camera(s)) and none to fall back on: expected it seen by two "
                             "cameras, or the desired depths (depth_d)")
        cams = np.flatnonzero(seen & (Z_last > MIN_DEPTH_M))
        if cams.size:
            return np.mean(o_c[cams] + Z_last[cams, None] * rays[cams], axis=0)
        if X_last is None:
            raise InputError(f"target point {j}: seen by no camera at the first step: expected a complete "
                             "first measurement")
        return X_last
