"""The numpy references the compiled core is checked against (the tests' oracles).

wbc's control step is written once, in C++ (wbc/kernel/src). This module is its second writing,
for the tests only, in numpy and Pinocchio's Python API, straight from docs/method.md: the
kinematic snapshot (eq. 1-13), every task type's rows, eq. 14, the recursive null space, the
level reports, and the closed chain's Kabsch fit. tests/hqp_oracle.py is the HQP's oracle.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
import pinocchio as pin

from wbc.core.camera import Intrinsics
from wbc.base.errors import CameraError
from wbc.core.kinematics import base_pose, with_base_pose
from wbc.core.robot import Robot
from wbc.core.solvers import LevelReport, StackSolution
from wbc.core.task import Level, Rows, Stack
from wbc.core.tasks import (FieldOfView, FixedFeet, ImagePoints, JointPositionLimits, JointVelocityLimits, PythonTask,
                            Regularization, StanceDistances, StaticBalance)


def feature_indices(robot: Robot, n_points: int, cameras, points) -> np.ndarray:
    """Indices into x (camera, then point, then (u, v)) of the chosen cameras (names; None: all)
    and points (None: all), written here apart from the kernel's."""
    names = [c.name for c in robot.cameras]
    cams = range(len(names)) if cameras is None else [names.index(c) for c in cameras]
    pts = range(n_points) if points is None else points
    return np.array([2 * (c * n_points + p) + k for c in cams for p in pts for k in (0, 1)], dtype=int)


def velocity_bound(task: JointVelocityLimits, robot: Robot) -> np.ndarray:
    """The bound of each joint: `limit`, or `scale` x the model's velocity limits."""
    return np.full(robot.n_joints, float(task.limit)) if task.limit is not None else task.scale * robot.velocity_limit

# --- the pinhole camera (wbc.core.camera states the conventions) -------------------------------------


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


# --- the snapshot ---------------------------------------------------------------------------------


def skew(a: np.ndarray) -> np.ndarray:
    """[a x], the 3 x 3 matrix with [a x] b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def local_from_world(R: np.ndarray) -> np.ndarray:
    """The 6 x 6 map of the paper's base twist [p-dot_R; omega_R] (ground frame) to Pinocchio's
    free-flyer velocity [v; omega] (base frame): blockdiag(R^T, R^T)."""
    T = np.zeros((6, 6))
    T[:3, :3] = T[3:, 3:] = R.T
    return T


@dataclass
class Snapshot:
    """Everything the tasks and solvers need at one state (q, target points). See module doc."""

    q: np.ndarray
    R: np.ndarray            # base orientation in the ground frame
    p: np.ndarray            # base position in the ground frame, m
    r: np.ndarray            # (n, 3) feet in the base frame, m
    feet_world: np.ndarray   # (n, 3) feet in the ground frame, m
    J_rtheta: np.ndarray     # (3n, nj) m/rad
    l: np.ndarray            # (nC2,) m
    J_lr: np.ndarray         # (nC2, 3n)
    J_rp: np.ndarray         # (3n, 6)
    x: np.ndarray            # (m,) px, the features the model predicts at this state
    depth: np.ndarray        # (m/2,) m, depth Z of each feature point
    J_xp: np.ndarray         # (m, 6) px per (m | rad)
    J_xr: np.ndarray         # (m, 3n) px/m
    J_rp_pinv: np.ndarray    # (6, 3n): the base twist p-dot that best explains r-dot (eq. 12)
    camera_world: tuple[pin.SE3, ...]  # each camera's pose in the ground frame
    J_xq: np.ndarray         # (m, nj) px/rad: x-dot per joint rate with the base still (0: a base camera)
    points: np.ndarray | None = None       # (p, 3) the target points the features are of, m
    com: np.ndarray | None = None          # (3,) centre of mass in the ground frame, m
    J_com: np.ndarray | None = None        # (3, nj) c-dot = J_com u through the closed chain, m/rad
    _lr_svd: tuple | None = None

    @property
    def J_x(self) -> np.ndarray:
        """(m, nj) px/rad: x-dot per joint rate through the closed chain, J_xr J_rtheta + J_xq."""
        return self.J_xr @ self.J_rtheta + self.J_xq

    def lr_svd(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The SVD (U, s, Vt, complete V) of J_lr, computed once per snapshot and shared by the
        stance task and the closed form."""
        if self._lr_svd is None:
            self._lr_svd = np.linalg.svd(self.J_lr, full_matrices=True)
        return self._lr_svd


class Kinematics:
    """Computes :class:`Snapshot` objects for one robot (owns its Pinocchio data)."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.data = robot.model.createData()
        self.pairs = np.array(list(combinations(range(robot.n_feet), 2)), dtype=int)

    def foot_positions_base(self, q: np.ndarray) -> np.ndarray:
        """r (n, 3): the feet in the base frame from the joint angles of q alone (eq. 1)."""
        model, data = self.robot.model, self.data
        q0 = np.array(q, dtype=float, copy=True)
        q0[:7] = [0, 0, 0, 0, 0, 0, 1]
        pin.framesForwardKinematics(model, data, q0)
        return np.array([data.oMf[f].translation for f in self.robot.foot_ids])

    def feet_world(self, q: np.ndarray) -> np.ndarray:
        """The feet (n, 3) in the ground frame at configuration q."""
        pin.framesForwardKinematics(self.robot.model, self.data, np.asarray(q, dtype=float))
        return np.array([self.data.oMf[f].translation for f in self.robot.foot_ids])

    def distances(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(l, J_lr) of eq. 3-4 for feet r (n, 3)."""
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        d = r[i] - r[j]
        l = np.linalg.norm(d, axis=1)
        n = d / l[:, None]
        J = np.zeros((len(l), 3 * len(r)))
        rows = np.arange(len(l))
        for c in range(3):
            J[rows, 3 * i + c] = n[:, c]
            J[rows, 3 * j + c] = -n[:, c]
        return l, J

    def camera_world(self, q: np.ndarray) -> list[pin.SE3]:
        """Each camera's pose in the ground frame at q: its joint's placement times its mount."""
        pin.forwardKinematics(self.robot.model, self.data, np.asarray(q, dtype=float))
        return [pin.SE3(*self._camera_pose(self.data.oMi[cam.joint], cam)) for cam in self.robot.cameras]

    @staticmethod
    def _camera_pose(oMj: pin.SE3, cam) -> tuple[np.ndarray, np.ndarray]:
        """(R_c, o_c) in the ground frame of a camera on the joint at oMj."""
        R, p = oMj.rotation.copy(), oMj.translation.copy()   # (C order: numpy's rounding as before)
        return R @ cam.rotation, p + R @ cam.position

    def project_points(self, q: np.ndarray, points_world: np.ndarray) -> np.ndarray:
        """Features x (m,) of world points (p, 3) seen by every camera at configuration q."""
        return np.concatenate([self._camera_points(M, cam, points_world)[1]
                               for M, cam in zip(self.camera_world(q), self.robot.cameras)])

    def project_points_many(self, q: np.ndarray, points_world: np.ndarray) -> np.ndarray:
        """Features (K, m) of K sets of world points (K, p, 3) seen from one configuration q:
        `project_points` for every set at once; a point behind a camera gives NaN (this is a
        record, e.g. of what a robot that does not move would see, and must not fail)."""
        pts = np.asarray(points_world, dtype=float)      # (K, p, 3); K may be 0
        out = []
        for M, cam in zip(self.camera_world(q), self.robot.cameras):
            P = (pts - M.translation) @ M.rotation       # (K, p, 3), camera frame
            out.append(project(P.reshape(-1, 3), cam.intrinsics, behind="nan").reshape(pts.shape[0], 2 * pts.shape[1]))
        return np.concatenate(out, axis=1)

    @staticmethod
    def _camera_points(M, cam, points_world):
        Rc, pc = M.rotation, M.translation
        P = (points_world - pc) @ Rc          # rows: Rc^T (P - pc)
        return P, project(P, cam.intrinsics).reshape(-1), Rc, pc

    def snapshot(self, q: np.ndarray, points_world: np.ndarray, with_com: bool = False) -> Snapshot:
        """One Pinocchio pass (FK + joint Jacobians) at q, and the features of `points_world`.

        With `with_com`, also the centre of mass c and its Jacobian through the closed chain:
        the feet stay put, so the base moves by p-dot = J_rp^+ J_rtheta u (eq. 12) and
        c-dot = J_c,base [R^T 0; 0 R^T] p-dot + J_c,joints u = J_com u.
        """
        robot, model, data = self.robot, self.robot.model, self.data
        q = np.asarray(q, dtype=float)
        points_world = np.asarray(points_world, dtype=float).reshape(-1, 3)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        R = data.oMi[1].rotation.copy()
        p = data.oMi[1].translation.copy()
        n = robot.n_feet

        feet_world = np.array([data.oMf[f].translation for f in robot.foot_ids])
        r = (feet_world - p) @ R              # rows: R^T (f_i - p)
        J_rtheta = np.empty((3 * n, robot.n_joints))
        for k, f in enumerate(robot.foot_ids):
            J = pin.getFrameJacobian(model, data, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            J_rtheta[3 * k:3 * k + 3] = R.T @ J[:3, 6:]

        l, J_lr = self.distances(r)

        J_rp = np.empty((3 * n, 6))
        for k in range(n):
            J_rp[3 * k:3 * k + 3, :3] = -R.T
            J_rp[3 * k:3 * k + 3, 3:] = R.T @ skew(R @ r[k])

        # J_rp has full column rank (n >= 3 feet, not on one line): its pseudo-inverse is
        # (J_rp^T J_rp)^-1 J_rp^T, one 6 x 6 solve instead of an SVD
        J_rp_pinv = np.linalg.solve(J_rp.T @ J_rp, J_rp.T)
        xs, zs, jx, jq, cams = [], [], [], [], []
        for cam in robot.cameras:
            P, uv, Rc, pc = self._camera_points(pin.SE3(*self._camera_pose(data.oMi[cam.joint], cam)), cam,
                                                points_world)
            L = point_interaction_matrices(uv.reshape(-1, 2), P[:, 2], cam.intrinsics).reshape(-1, 6)
            # camera twist in the camera frame from the base twist in the ground frame
            T = np.zeros((6, 6))
            T[:3, :3] = Rc.T
            T[:3, 3:] = -Rc.T @ skew(pc - p)
            T[3:, 3:] = Rc.T
            jx.append(L @ T)
            # and per joint rate with the base still: the joint columns of the camera's own
            # Jacobian (its joint's, moved to the optical centre; zero for a camera on the base)
            Jc = pin.getJointJacobian(model, data, cam.joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            Jc[:3] -= skew(pc - data.oMi[cam.joint].translation) @ Jc[3:]
            jq.append(L @ np.block([[Rc.T, np.zeros((3, 3))], [np.zeros((3, 3)), Rc.T]]) @ Jc[:, 6:])
            xs.append(uv)
            zs.append(P[:, 2])
            cams.append(pin.SE3(Rc, pc))
        nj = robot.n_joints   # (a robot without cameras: no features)
        J_xp, J_xq = (np.vstack(jx), np.vstack(jq)) if jx else (np.zeros((0, 6)), np.zeros((0, nj)))
        J_xr = J_xp @ J_rp_pinv
        com = J_com = None
        if with_com:
            Jc = pin.jacobianCenterOfMass(model, data, False)
            com = data.com[0].copy()
            base = Jc[:, :6] @ local_from_world(R) @ J_rp_pinv
            J_com = base @ J_rtheta + Jc[:, 6:]
        return Snapshot(q.copy(), R, p, r, feet_world, J_rtheta, l, J_lr, J_rp,
                        np.concatenate(xs or [np.zeros(0)]), np.concatenate(zs or [np.zeros(0)]), J_xp, J_xr,
                        J_rp_pinv, tuple(cams), J_xq, points_world, com, J_com)


# --- rank-revealing pseudo-inverses and damped leg inverses ---------------------------------

@dataclass(frozen=True)
class RankPinv:
    """A^+ and an orthonormal null-space basis N of A (A N = 0 up to the tolerance)."""

    pinv: np.ndarray      # (cols, rows)
    null: np.ndarray      # (cols, cols - rank)
    rank: int
    singular_values: np.ndarray


def rank_pinv(A: np.ndarray, rtol: float, scale: float | None = None, svd=None) -> RankPinv:
    """Pseudo-inverse of A keeping singular values s > rtol * scale, with the null basis.

    `scale` defaults to max(s). Pass the norm of the unprojected rows when A = A_k P is a
    projection: a level entirely covered by the levels above leaves A_k P at rounding level,
    and a tolerance relative to its own largest singular value would invert that noise.
    `svd`: A's SVD (U, s, Vt with a complete V) if the caller has it already.
    """
    # the complete V (for the null space) needs full matrices only when A is wide; for a tall A
    # the thin SVD has it already, and a full U would cost O(rows^2)
    U, s, Vt = np.linalg.svd(A, full_matrices=A.shape[0] < A.shape[1]) if svd is None else svd
    ref = (s[0] if s.size else 0.0) if scale is None else scale
    rank = int(np.count_nonzero(s > rtol * ref)) if s.size and ref > 0 else 0
    pinv = (Vt[:rank].T / s[:rank]) @ U[:, :rank].T
    return RankPinv(pinv, Vt[rank:].T, rank, s)


def damped_leg_inverses(B: np.ndarray, singular_rtol: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverses of n leg Jacobian blocks B (n, 3, k), k >= 3, damped near a singularity.

    Returns (B^# (n, k, 3), damped (n,) bool). Where s_min / s_max >= singular_rtol this is the
    pseudo-inverse B^+ (the inverse for a square leg); below, the damped least-squares inverse
    B^T (B B^T + lambda^2 I)^-1 with lambda = singular_rtol * s_max, which bounds the joint
    rates at |r-dot| / (2 lambda) instead of letting them blow up. One batched SVD for all legs.
    """
    U, s, Vt = np.linalg.svd(B, full_matrices=False)
    damped = s[:, -1] < singular_rtol * s[:, 0]
    lam2 = np.where(damped, (singular_rtol * s[:, 0]) ** 2, 0.0)
    gain = s / (s * s + lam2[:, None])
    return np.einsum("nji,nj,nkj->nik", Vt, gain, U), damped


def damped_leg_inverse(B: np.ndarray, singular_rtol: float) -> tuple[np.ndarray, bool]:
    """One leg's block (3 x k): see damped_leg_inverses."""
    inv, damped = damped_leg_inverses(B[None], singular_rtol)
    return inv[0], bool(damped[0])


# --- the tasks' rows (wbc.core.tasks documents each) -----------------------------------------------


@dataclass
class TaskContext:
    """What a task may read at one control step (the oracle's: a numpy Snapshot)."""

    robot: Robot
    snap: Snapshot
    x: np.ndarray            # (m,) measured features the law uses, px (NaN: not measured)
    x_d: np.ndarray          # (m,) desired features, px
    l_d: np.ndarray          # (nC2,) desired foot distances, m
    footholds: np.ndarray    # (n, 3) footholds in the ground frame, m
    dt: float                # control period, s

    @property
    def q(self) -> np.ndarray:
        return self.snap.q

    @property
    def points(self) -> np.ndarray:
        return self.snap.points

    @property
    def footholds_in_base(self) -> np.ndarray:
        """r_hold (n, 3): the footholds seen from the base, r_hold_i = R^T (f_i - p), m."""
        return (self.footholds - self.snap.p) @ self.snap.R


def make_rows(nj: int, A=None, b=None, C=None, d=None, unreachable: float = 0.0) -> Rows:
    e = np.zeros((0, nj)), np.zeros(0)
    return Rows(*(e if A is None else (A, b)), *(e if C is None else (C, d)), unreachable)


def stance_rows(task: StanceDistances, ctx: TaskContext) -> Rows:
    snap = ctx.snap
    A = snap.J_lr @ snap.J_rtheta
    b = task.gain * (ctx.l_d - snap.l)
    U, s, Vt = snap.lr_svd()
    r = int(np.count_nonzero(s > task.rank_rtol * s[0]))
    kept = U[:, :r].T @ b
    rows_A, rows_b = [U[:, :r].T @ A], [kept]
    if task.hold_flexes and Vt.shape[0] > r:
        cut = Vt[r:].T
        flex = cut - snap.J_rp @ (snap.J_rp_pinv @ cut)
        Uf, sf, _ = np.linalg.svd(flex, full_matrices=False)
        F = Uf[:, :int(np.count_nonzero(sf > 1e-3))]
        rows_A.append(F.T @ snap.J_rtheta)
        rows_b.append(task.gain * F.T @ (ctx.footholds_in_base - snap.r).reshape(-1))
    return make_rows(A.shape[1], np.vstack(rows_A), np.concatenate(rows_b),
                     unreachable=float(np.linalg.norm(b - U[:, :r] @ kept)))


def image_rows(task: ImagePoints, ctx: TaskContext) -> Rows:
    snap = ctx.snap
    idx = feature_indices(ctx.robot, snap.depth.size // len(ctx.robot.cameras), task.cameras, task.points)
    idx = idx[np.isfinite(ctx.x[idx])]
    return make_rows(snap.J_rtheta.shape[1], snap.J_xr[idx] @ snap.J_rtheta + snap.J_xq[idx], task.gain * (ctx.x_d[idx] - ctx.x[idx]))


def fixed_feet_rows(task: FixedFeet, ctx: TaskContext) -> Rows:
    snap = ctx.snap
    Q = np.linalg.qr(snap.J_rp, mode="complete")[0][:, 6:]
    return make_rows(snap.J_rtheta.shape[1], Q.T @ snap.J_rtheta,
                     task.gain * Q.T @ (ctx.footholds_in_base - snap.r).reshape(-1))


def position_limit_rows(task: JointPositionLimits, ctx: TaskContext) -> Rows:
    nj = ctx.robot.n_joints
    theta = ctx.snap.q[7:]
    lo, hi = ctx.robot.joint_lower + task.margin, ctx.robot.joint_upper - task.margin
    I = np.eye(nj)
    return make_rows(nj, C=np.vstack((I, -I)), d=np.concatenate((hi - theta, theta - lo)) / ctx.dt)


def velocity_limit_rows(task: JointVelocityLimits, ctx: TaskContext) -> Rows:
    nj = ctx.robot.n_joints
    v = velocity_bound(task, ctx.robot)
    I = np.eye(nj)
    return make_rows(nj, C=np.vstack((I, -I)), d=np.concatenate((v, v)))


def field_of_view_rows(task: FieldOfView, ctx: TaskContext) -> Rows:
    snap, robot = ctx.snap, ctx.robot
    n_points = snap.depth.size // len(robot.cameras)
    size = np.concatenate([np.tile([c.intrinsics.width, c.intrinsics.height], n_points) for c in robot.cameras])
    J = snap.J_xr @ snap.J_rtheta * ctx.dt
    return make_rows(robot.n_joints, C=np.vstack((J, -J)),
                     d=np.concatenate((size - task.margin - snap.x, snap.x - task.margin)))


def support_polygon(feet_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of the feet (ground-plane xy) as inward unit normals N (e, 2) and offsets h:
    c is inside iff N c >= h. Gift wrapping; of feet on one line only the two ends are vertices."""
    pts = np.asarray(feet_xy, dtype=float)
    eps = 1e-12 * max(float(np.ptp(pts, axis=0).max()), 1e-9) ** 2
    start = int(np.lexsort((pts[:, 1], pts[:, 0]))[0])
    hull, cur = [], start
    while True:
        hull.append(cur)
        cand = (cur + 1) % len(pts)
        for k in range(len(pts)):
            a, b = pts[cand] - pts[cur], pts[k] - pts[cur]
            cross = a[0] * b[1] - a[1] * b[0]
            if cross < -eps or (abs(cross) <= eps and b @ b > a @ a):
                cand = k
        cur = cand
        if cur == start or len(hull) > len(pts):
            break
    verts = pts[hull]
    edges = np.roll(verts, -1, axis=0) - verts
    normals = np.column_stack((-edges[:, 1], edges[:, 0]))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, np.einsum("ij,ij->i", normals, verts)


def balance_rows(task: StaticBalance, ctx: TaskContext) -> Rows:
    snap = ctx.snap
    N, h = support_polygon(ctx.footholds[:, :2])
    return make_rows(ctx.robot.n_joints, C=-(N @ snap.J_com[:2]) * ctx.dt, d=N @ snap.com[:2] - h - task.margin)


def regularization_space(task: Regularization, robot) -> str:
    """"feet" or "joints": "auto" is the feet's on a robot standing on its feet, else the joints'."""
    if task.space == "auto":
        return "feet" if robot.n_feet >= 3 else "joints"
    return task.space


def regularization_rows(task: Regularization, ctx: TaskContext) -> Rows:
    """min ||u||^2, or in the feet's space min ||J_rtheta u||^2 + the squared rates of the joints
    in no leg (an arm's)."""
    nj = ctx.robot.n_joints
    A = np.eye(nj)
    if regularization_space(task, ctx.robot) == "feet":
        in_legs = set(np.concatenate(ctx.robot.leg_joints).tolist())
        A = np.vstack([ctx.snap.J_rtheta, A[[j for j in range(nj) if j not in in_legs]]])
    return make_rows(nj, A, np.zeros(A.shape[0]))


ROWS = {StanceDistances: stance_rows, ImagePoints: image_rows, FixedFeet: fixed_feet_rows,
        JointPositionLimits: position_limit_rows, JointVelocityLimits: velocity_limit_rows,
        FieldOfView: field_of_view_rows, StaticBalance: balance_rows, Regularization: regularization_rows,
        PythonTask: lambda task, ctx: task.rows_fn(ctx)}


def task_rows(task, ctx: TaskContext) -> Rows:
    """The rows of `task` (any type of ROWS) at the context."""
    return ROWS[type(task)](task, ctx)


def level_rows(level: Level, ctx: TaskContext) -> Rows:
    """The level's rows, each task's scaled by sqrt(weight): cost sum_t w_t ||A_t u - b_t||^2."""
    parts = [(task_rows(t, ctx), np.sqrt(t.weight)) for t in level.tasks]
    if len(parts) == 1 and parts[0][1] == 1.0:
        return parts[0][0]
    stack = lambda key: np.concatenate([getattr(r, key) * s for r, s in parts])
    return Rows(stack("A"), stack("b"), stack("C"), stack("d"),
                float(np.sqrt(sum((r.unreachable * s) ** 2 for r, s in parts))))


# --- eq. 14 and the recursive null space --------------------------------------------------------


@dataclass
class LawSolution:
    """One step's command and what the law saw on the way."""

    u: np.ndarray              # (nj,) joint rates, rad/s
    rdot: np.ndarray           # (3n,) foot velocities in the base frame, m/s
    stance_rank: int           # numerical rank of J_lr
    vision_rank: int           # numerical rank of J_xr N
    damped_legs: tuple[int, ...]  # legs whose inverse was damped (near a singularity)


@dataclass
class ClosedFormLaw:
    """Eq. 14 for one robot, with gains and the rank tolerances (see module doc)."""

    robot: Robot
    K_l: float = 5.0
    K_x: float = 10.0
    stance_rtol: float = 1e-3
    vision_rtol: float = 1e-6
    leg_singular_rtol: float = 0.1

    def foot_velocities(self, kin: Snapshot, x: np.ndarray, x_d: np.ndarray, l_d: np.ndarray):
        """r-dot of eq. 14 (the bracket), with the ranks of J_lr and J_xr N."""
        stance = rank_pinv(kin.J_lr, self.stance_rtol, svd=kin.lr_svd())
        rdot_stance = stance.pinv @ (self.K_l * (l_d - kin.l))
        seen = np.isfinite(x)          # features not measured at this step (NaN) are left out
        if not seen.any():
            return rdot_stance, stance.rank, 0
        N = stance.null
        J_xr = kin.J_xr[seen]
        vision = rank_pinv(J_xr @ N, self.vision_rtol)
        rdot = rdot_stance + N @ (vision.pinv @ (self.K_x * (x_d[seen] - x[seen]) - J_xr @ rdot_stance))
        return rdot, stance.rank, vision.rank

    def joint_rates(self, kin: Snapshot, rdot: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        """u = J_rtheta^-1 r-dot, leg by leg; returns u and the legs that were damped."""
        u = np.zeros(self.robot.n_joints)
        legs = self.robot.leg_joints
        rdot = rdot.reshape(-1, 3)
        if len({cols.size for cols in legs}) == 1:      # legs of one size: one batched SVD
            blocks = np.stack([kin.J_rtheta[3 * i:3 * i + 3, cols] for i, cols in enumerate(legs)])
            inv, damped = damped_leg_inverses(blocks, self.leg_singular_rtol)
            u[np.concatenate(legs)] = np.einsum("nkj,nj->nk", inv, rdot).reshape(-1)
            return u, tuple(np.flatnonzero(damped).tolist())
        damped = []
        for i, cols in enumerate(legs):
            inv, was_damped = damped_leg_inverse(kin.J_rtheta[3 * i:3 * i + 3, cols], self.leg_singular_rtol)
            u[cols] = inv @ rdot[i]
            if was_damped:
                damped.append(i)
        return u, tuple(damped)

    def solve(self, kin: Snapshot, x: np.ndarray, x_d: np.ndarray, l_d: np.ndarray) -> LawSolution:
        """u for the measured features x (px), desired x_d (px) and desired distances l_d (m)."""
        rdot, rank_l, rank_x = self.foot_velocities(kin, x, x_d, l_d)
        u, damped = self.joint_rates(kin, rdot)
        return LawSolution(u, rdot, rank_l, rank_x, damped)


def recursive_null_space(levels_rows, rtol: float, nj: int) -> np.ndarray:
    """The classic recursive null-space solution for equality levels (Siciliano & Slotine 1991):

        u_k = u_{k-1} + (A_k P_{k-1})^+ (b_k - A_k u_{k-1}),   P_k = P_{k-1} - (A_k P_{k-1})^+ A_k P_{k-1},

    u_0 = 0, P_0 = I, each pseudo-inverse cut at the relative rank tolerance `rtol` times the
    Frobenius norm of A_k (not of A_k P_{k-1}: see wbc.linalg.rank_pinv).
    """
    u = np.zeros(nj)
    P = np.eye(nj)
    for rows in levels_rows:
        if not rows.b.size:
            continue
        AP = rows.A @ P
        AP_pinv = rank_pinv(AP, rtol, scale=np.linalg.norm(rows.A)).pinv
        u = u + AP_pinv @ (rows.b - rows.A @ u)
        P = P - AP_pinv @ AP
    return u


def paper_law(stack: Stack, robot: Robot, rtol: float = 1e-6, leg_singular_rtol: float = 0.1):
    """The eq. 14 law if `stack` is the paper's -- stance_distances / image_points (every camera
    and point) / optionally regularization of the feet, each alone at weight 1, plus levels of
    inequalities only -- else None."""
    eq_levels = [lvl for lvl in stack.levels if not all(t.is_constraint for t in lvl.tasks)]
    types = [[(type(t), t.weight) for t in lvl.tasks] for lvl in eq_levels]
    if len(types) not in (2, 3) or types[0] != [(StanceDistances, 1.0)] or types[1] != [(ImagePoints, 1.0)]:
        return None
    if len(types) == 3 and not (types[2] == [(Regularization, 1.0)]
                                and eq_levels[2].tasks[0].space in ("feet", "auto")):   # (a legged robot's)
        return None
    vision = eq_levels[1].tasks[0]
    if vision.cameras is not None or vision.points is not None:
        return None
    stance = eq_levels[0].tasks[0]
    return ClosedFormLaw(robot, stance.gain, vision.gain, stance.rank_rtol, rtol, leg_singular_rtol)


# --- the model's own limits, above every stack ----------------------------------------------------


def model_box(robot: Robot, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (nj,): the command's box from the model alone. A joint's rate stays within its
    velocity limit v, and its position after dt within its limits: (lower - theta) / dt <= u <=
    (upper - theta) / dt, each side clipped into [-v, v], so that a joint past a limit comes back
    at most at v (a continuous joint: its velocity limit alone)."""
    v = robot.velocity_limit
    theta = robot.positions(q)
    with np.errstate(invalid="ignore"):   # (inf - theta) / dt for a continuous joint
        lo = np.clip((robot.joint_lower - theta) / dt, -v, v)
        hi = np.clip((robot.joint_upper - theta) / dt, -v, v)
    return lo, hi


def confine(robot: Robot, box, u: np.ndarray) -> np.ndarray:
    """The closed form's u in the model's box: scaled by one factor into the velocity limits
    (its direction kept), then each joint clipped into [lo, hi]."""
    lo, hi = box
    s = min(1.0, float(np.min(robot.velocity_limit / np.maximum(np.abs(u), 1e-300))))
    return np.clip(s * u, lo, hi)


def closed_form(stack: Stack, ctx: TaskContext, rtol: float = 1e-6, tol: float = 1e-6,
                leg_singular_rtol: float = 0.1, use_eq14: bool = True) -> StackSolution:
    """The closed-form solver: eq. 14 where the stack is the paper's, else the recursive null
    space of the equality levels; inequalities are left out and reported ("ignored"); the command
    confined to the model's box."""
    rows = [level_rows(lvl, ctx) for lvl in stack.levels]
    law = paper_law(stack, ctx.robot, rtol, leg_singular_rtol) if use_eq14 else None
    damped: tuple[int, ...] = ()
    if law is not None:
        sol = law.solve(ctx.snap, ctx.x, ctx.x_d, ctx.l_d)
        u, damped = sol.u, sol.damped_legs
    else:
        u = recursive_null_space(rows, rtol, ctx.robot.n_joints)
    u = confine(ctx.robot, model_box(ctx.robot, ctx.q, ctx.dt), u)
    reports = [report(i, lvl, r, u, tol, "ignored" if r.d.size else "solved", ctx)
               for i, (lvl, r) in enumerate(zip(stack.levels, rows))]
    return StackSolution(u, reports, damped)


# --- the level reports -------------------------------------------------------------------------


MET_RTOL = 1e-8


def report(index: int, level, rows: Rows, u: np.ndarray, tol: float, status: str = "solved", ctx=None,
           certificate: tuple[float, ...] = ()) -> LevelReport:
    """The report of `level` (a wbc.core.task.Level) whose rows are `rows`, at the solution u.

    Met: the residual at most MET_RTOL of the level's own scale, ||b|| + ||A||_F ||u|| (what was
    asked and the size of what the rows carry, in their units: rounding is ~1e-16 of it), and the
    violation at most MET_RTOL of ||d|| + ||C||_F ||u||. `tol` (absolute) counts the active rows.
    With the task context `ctx`, the rows violated beyond that are named (`conflicts`)."""
    if level.is_objective and status == "solved":
        status = "minimised"
    res = float(np.hypot(np.linalg.norm(rows.A @ u - rows.b), rows.unreachable))
    gap = rows.C @ u - rows.d if rows.d.size else np.zeros(0)
    violation = float(np.linalg.norm(np.maximum(gap, 0.0)))
    active = int(np.count_nonzero(gap > -tol))
    un = np.linalg.norm(u)
    eq_scale = np.hypot(np.linalg.norm(rows.b), rows.unreachable) + np.linalg.norm(rows.A) * un
    in_scale = np.linalg.norm(rows.d) + np.linalg.norm(rows.C) * un
    met = status == "minimised" or (res <= MET_RTOL * eq_scale and violation <= MET_RTOL * in_scale
                                    and status == "solved")
    conflicts = ()
    if ctx is not None and violation > MET_RTOL * in_scale:
        conflicts = violated_rows(level, ctx, u, MET_RTOL * in_scale)
    return LevelReport(index, level.name(), rows.b.size, rows.d.size, res, violation, active, met, status, conflicts,
                       certificate)


def violated_rows(level, ctx, u: np.ndarray, threshold: float) -> tuple[str, ...]:
    """The names of the level's inequality rows with C_i u - d_i > threshold, most violated first."""
    n_features = ctx.snap.depth.size * 2
    found = []
    for task in level.tasks:
        r = task_rows(task, ctx)
        if r.d.size:
            gap = r.C @ u - r.d
            found += [(float(gap[i]), task.row_name(int(i), ctx.robot, n_features)) for i in np.flatnonzero(gap > threshold)]
    return tuple(name for _, name in sorted(found, key=lambda g: -g[0]))


# --- the closed chain --------------------------------------------------------------------------


def kabsch(r: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) minimising sum_i ||R r_i + p - f_i||^2 over rotations R and translations p.

    r, f: (n, 3) with n >= 3 non-collinear points. Standard Kabsch: H = sum (r_i - r_bar)(f_i - f_bar)^T,
    H = U S V^T, R = V diag(1, 1, det(V U^T)) U^T, p = f_bar - R r_bar.
    """
    rc, fc = r.mean(axis=0), f.mean(axis=0)
    H = (r - rc).T @ (f - fc)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, fc - R @ rc


def chain_step(kin: Kinematics, q: np.ndarray, u: np.ndarray, dt: float, footholds: np.ndarray):
    """theta += u dt stopped at the joint limits, then the base refitted onto the footholds:
    (q_next, the feet's displacement from the footholds (n, 3), the joints stopped)."""
    robot = kin.robot
    v = np.zeros(robot.model.nv)
    v[6:] = u
    q_next = pin.integrate(robot.model, q, v * dt)
    theta = q_next[7:]
    at_limit = (theta < robot.joint_lower) | (theta > robot.joint_upper)
    q_next[7:] = np.clip(theta, robot.joint_lower, robot.joint_upper)
    r = kin.foot_positions_base(q_next)
    R, p = kabsch(r, footholds)
    return with_base_pose(q_next, R, p), r @ R.T + p - footholds, at_limit


# --- the stack's solutions -----------------------------------------------------------------------


def reports_at(stack: Stack, ctx: TaskContext, u: np.ndarray, tol: float = 1e-6, statuses=None) -> list[LevelReport]:
    """Every level's report at u (statuses: each level's solver status, default "solved")."""
    statuses = statuses or ["solved"] * len(stack.levels)
    return [report(i, lvl, level_rows(lvl, ctx), u, tol, st, ctx)
            for i, (lvl, st) in enumerate(zip(stack.levels, statuses))]


def hqp(stack: Stack, ctx: TaskContext, rtol: float = 1e-6) -> np.ndarray:
    """u of the strict cascade (tests/hqp_oracle.py: numpy SVDs and DAQP) on the stack's rows."""
    from hqp_oracle import cascade

    return cascade([level_rows(lvl, ctx) for lvl in stack.levels], ctx.robot.n_joints, rtol,
                   model_box(ctx.robot, ctx.q, ctx.dt))


# --- the simulated world's per-step work (wbc/kernel/src/world.hpp, pixels.hpp), in numpy ---


def measure_oracle(x_true: np.ndarray, size: np.ndarray, offset, missing, round_pixels: bool) -> np.ndarray:
    """A camera's measurement (wbc.lab.sensing steps 1 and 5): x_true plus the offset, rounded;
    a point outside [0, width) x [0, height) of its camera (size (m,): width, height per point)
    or marked missing is NaN."""
    pts = np.array(x_true, float).reshape(-1, 2)
    out = pts + (0.0 if offset is None else np.asarray(offset).reshape(-1, 2))
    if round_pixels:
        out = np.round(out)
    gone = np.any((pts < 0) | (pts >= size.reshape(-1, 2)), axis=1)
    if missing is not None:
        gone |= missing
    out[gone] = np.nan
    return out.ravel()


class GateOracle:
    """The outlier gate (wbc.lab.sensing's module doc), in numpy."""

    def __init__(self, m: int, gate: float | None, reacquire: int):
        self.gate, self.reacquire = gate, reacquire
        self.reference, self.age, self.rejected = np.full(m, np.nan), np.zeros(m // 2, int), 0

    def predict(self, dx):
        self.reference += dx

    def accept(self, x):
        x = np.array(x, float)
        if self.gate is None:
            return x
        pts, ref = x.reshape(-1, 2), self.reference.reshape(-1, 2)
        seen = np.isfinite(pts[:, 0])
        fresh = ~np.isfinite(ref[:, 0]) | (self.age > self.reacquire)
        bad = seen & ~fresh & (np.linalg.norm(pts - ref, axis=1) > self.gate)
        pts[bad] = np.nan
        self.rejected += int(bad.sum())
        ok = seen & ~bad
        ref[ok] = pts[ok]
        self.age[ok] = 0
        self.age[~ok] += 1
        return x


class PointsOracle:
    """The law's points from its pixels (wbc.core.depth's module doc), in numpy: triangulation
    or a depth policy, and the fallback on each point's last good position."""

    def __init__(self, robot: Robot, n_points: int, policy, depth_d=None):
        self.robot, self.n, self.policy, self.depth_d = robot, n_points, policy, depth_d
        self.kept = np.full((n_points, 3), np.nan)
        self.fallbacks: dict[str, int] = {}

    def _poses(self, q):
        R, p = base_pose(q)
        return R, p, [(R @ c.rotation, p + R @ c.position) for c in self.robot.cameras]

    def points(self, q, x, min_parallax=0.01, min_depth=0.01):
        R, p, poses = self._poses(q)
        nc, n = len(poses), self.n
        xs = np.asarray(x, float).reshape(nc, n, 2)
        K = [c.intrinsics for c in self.robot.cameras]
        rays = np.array([[Rc @ np.array([(xs[c, j, 0] - K[c].cx) / K[c].fx, (xs[c, j, 1] - K[c].cy) / K[c].fy, 1.0])
                          for j in range(n)] for c, (Rc, _) in enumerate(poses)])
        seen = np.isfinite(xs).all(axis=2)
        out, good, cause = np.zeros((n, 3)), np.zeros(n, bool), [""] * n
        for j in range(n):
            cams = np.flatnonzero(seen[:, j])
            if self.policy == "triangulated":
                if cams.size < 2:
                    cause[j] = "one camera" if cams.size else "unseen"
                    continue
                d = [rays[c, j] / np.linalg.norm(rays[c, j]) for c in cams]
                if max(np.arccos(np.clip(a @ b, -1, 1)) for i, a in enumerate(d) for b in d[i + 1:]) < min_parallax:
                    cause[j] = "parallel"
                    continue
                P = [np.eye(3) - np.outer(v, v) for v in d]
                X = np.linalg.solve(sum(P), sum(Pc @ poses[c][1] for Pc, c in zip(P, cams)))
                if any((poses[c][0][:, 2] @ (X - poses[c][1])) < min_depth for c in cams):
                    cause[j] = "behind"
                    continue
                out[j], good[j] = X, True
            elif cams.size:
                Z = [self.depth_d[c, j] if self.policy == "desired" else self.policy for c in cams]
                out[j], good[j] = np.mean([poses[c][1] + z * rays[c, j] for c, z in zip(cams, Z)], axis=0), True
            else:
                cause[j] = "unseen"
        for j in np.flatnonzero(~good):
            if np.all(np.isfinite(self.kept[j])):
                X_last = p + R @ self.kept[j]
                Z = np.array([Rc[:, 2] @ (X_last - oc) for Rc, oc in poses])
            else:
                X_last, Z = None, self.depth_d[:, j]
            cams = np.flatnonzero(seen[:, j] & (Z > min_depth))
            out[j] = np.mean([poses[c][1] + Z[c] * rays[c, j] for c in cams], axis=0) if cams.size else X_last
            if cause[j] != "unseen":
                self.fallbacks[cause[j]] = self.fallbacks.get(cause[j], 0) + 1
        self.kept[good] = (out[good] - p) @ R
        self.depth = np.array([[Rc[:, 2] @ (X - oc) for X in out] for Rc, oc in poses])
        return out
