"""The per-step kinematic snapshot: every quantity of the paper's law from one Pinocchio pass.

Notation (docs/method.md): n feet, r = [r_1 .. r_n] in R^3n the feet in the base frame Sigma_R
(function of the joint angles theta only), l in R^(nC2) the pairwise foot distances, x in R^m
the image features (camera, then point, then (u, v), in px). p-dot = [p-dot_R; omega_R] is
the base twist *in the ground frame* (linear m/s, angular rad/s); Pinocchio's free-flyer
velocity is in the base frame, and :func:`local_from_world` is the one conversion.

    r-dot = J_rtheta theta-dot      (eq. 2)   J_rtheta = dr/dtheta, 3n x nj, block diagonal per leg
    l-dot = J_lr r-dot              (eq. 4)   row (i, j): (r_i - r_j)^T / l_ij at r_i, its negative at r_j
    r-dot = J_rp p-dot              (eq. 8-9) feet fixed: r-dot_i = -R^T p-dot_R + R^T [(R r_i) x] omega_R
    x-dot = J_xp p-dot              (eq. 10-11) point interaction matrices times the camera twist map
    x-dot = J_xr r-dot              (eq. 13) J_xr = J_xp J_rp^+
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
import pinocchio as pin

from .camera import point_interaction_matrices, project
from .robot import Robot


def skew(a: np.ndarray) -> np.ndarray:
    """[a x], the 3 x 3 matrix with [a x] b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def base_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_R, p_R): the base orientation and position in the ground frame from q."""
    M = pin.XYZQUATToSE3(q[:7])
    return M.rotation.copy(), M.translation.copy()


def with_base_pose(q: np.ndarray, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """A copy of q with the base pose set to (R, p) (ground frame)."""
    out = np.array(q, dtype=float, copy=True)
    out[:7] = pin.SE3ToXYZQUAT(pin.SE3(R, p))
    return out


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
    points: np.ndarray | None = None       # (p, 3) the target points the features are of, m
    com: np.ndarray | None = None          # (3,) centre of mass in the ground frame, m
    J_com: np.ndarray | None = None        # (3, nj) c-dot = J_com u through the closed chain, m/rad
    _lr_svd: tuple | None = None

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

    def project_points(self, q: np.ndarray, points_world: np.ndarray) -> np.ndarray:
        """Features x (m,) of world points (p, 3) seen by every camera at configuration q."""
        R, p = base_pose(q)
        return np.concatenate([self._camera_points(R, p, cam, points_world)[1] for cam in self.robot.cameras])

    def project_points_many(self, q: np.ndarray, points_world: np.ndarray) -> np.ndarray:
        """Features (K, m) of K sets of world points (K, p, 3) seen from one configuration q:
        `project_points` for every set at once; a point behind a camera gives NaN (this is a
        record, e.g. of what a robot that does not move would see, and must not fail)."""
        R, p = base_pose(q)
        pts = np.asarray(points_world, dtype=float)      # (K, p, 3); K may be 0
        out = []
        for cam in self.robot.cameras:
            Rc, pc = R @ cam.rotation, p + R @ cam.position
            P = (pts - pc) @ Rc                          # (K, p, 3), camera frame
            out.append(project(P.reshape(-1, 3), cam.intrinsics, behind="nan").reshape(pts.shape[0], 2 * pts.shape[1]))
        return np.concatenate(out, axis=1)

    @staticmethod
    def _camera_points(R, p, cam, points_world):
        Rc = R @ cam.rotation
        pc = p + R @ cam.position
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

        xs, zs, jx, cams = [], [], [], []
        for cam in robot.cameras:
            P, uv, Rc, pc = self._camera_points(R, p, cam, points_world)
            L = point_interaction_matrices(uv.reshape(-1, 2), P[:, 2], cam.intrinsics)
            # camera twist in the camera frame from the base twist in the ground frame
            T = np.zeros((6, 6))
            T[:3, :3] = Rc.T
            T[:3, 3:] = -Rc.T @ skew(pc - p)
            T[3:, 3:] = Rc.T
            jx.append(L.reshape(-1, 6) @ T)
            xs.append(uv)
            zs.append(P[:, 2])
            cams.append(pin.SE3(Rc, pc))
        J_xp = np.vstack(jx)
        # J_rp has full column rank (n >= 3 feet, not on one line): its pseudo-inverse is
        # (J_rp^T J_rp)^-1 J_rp^T, one 6 x 6 solve instead of an SVD
        J_rp_pinv = np.linalg.solve(J_rp.T @ J_rp, J_rp.T)
        J_xr = J_xp @ J_rp_pinv
        com = J_com = None
        if with_com:
            Jc = pin.jacobianCenterOfMass(model, data, False)
            com = data.com[0].copy()
            base = Jc[:, :6] @ local_from_world(R) @ J_rp_pinv
            J_com = base @ J_rtheta + Jc[:, 6:]
        return Snapshot(q.copy(), R, p, r, feet_world, J_rtheta, l, J_lr, J_rp,
                        np.concatenate(xs), np.concatenate(zs), J_xp, J_xr, J_rp_pinv, tuple(cams),
                        points_world, com, J_com)
