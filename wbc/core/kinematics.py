"""The robot's kinematics as the simulated world needs it, computed by the kernel.

The control step's snapshot (docs/method.md: r, J_rtheta, l, J_lr, J_rp, x, J_xp, J_xr) is the
kernel's (wbc/kernel/src/kinematics.cpp); this module gives the same code to the rest of wbc:
the feet, the images of target points and snapshots of the simulated truth (wbc.lab.sim), and the
configuration's base pose. Notation: p-dot = [p-dot_R; omega_R] is the base twist in the
ground frame; q is Pinocchio's configuration (base position, XYZQUAT quaternion, joint angles).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .. import _kernel
from ..base.errors import InputError, ModelError
from .collision import CONTACT_AT_NEUTRAL, kernel_shapes
from .robot import Robot

JOINT_TYPES = {f"JointModel{name}": getattr(_kernel.JointType, name) for name in (
    "FreeFlyer", "RX", "RY", "RZ", "RevoluteUnaligned", "RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned",
    "PX", "PY", "PZ", "PrismaticUnaligned")}
UNALIGNED = ("JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned", "JointModelPrismaticUnaligned")


class Unsupported(InputError):
    """The kernel cannot model this robot (the message says why)."""


def base_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_R, p_R): the base orientation and position in the ground frame from q."""
    M = pin.XYZQUATToSE3(q[:7])
    return M.rotation.copy(), M.translation.copy()


def with_base_pose(q: np.ndarray, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """A copy of q with the base pose set to (R, p) (ground frame)."""
    out = np.array(q, dtype=float, copy=True)
    out[:7] = pin.SE3ToXYZQUAT(pin.SE3(R, p))
    return out


def kernel_robot(robot: Robot) -> _kernel.Robot:
    """The kernel's copy of `robot` (built once per Robot object): the same Pinocchio model
    (joint by joint, in order, with each body's inertia), feet, legs, cameras (with their names),
    and the joints' names, limits and neutral posture, column by column.
    Unsupported for joints other than one-DOF revolute, continuous and prismatic ones on a
    free-flyer or a fixed base."""
    cached = robot.__dict__.get("_kernel_robot")
    if cached is not None:
        return cached
    model = robot.model
    joints = []
    for i in range(1, model.njoints):
        name = model.joints[i].shortname()
        if name not in JOINT_TYPES or (name == "JointModelFreeFlyer") != (i == 1 and robot.floating):
            raise Unsupported(f"robot '{robot.name}': joint {model.names[i]} is a {name}, expected one-DOF revolute, "
                              "continuous or prismatic joints (on a free-flyer base, or a fixed one)")
        axis = np.asarray(model.joints[i].extract().axis, float) if name in UNALIGNED else np.zeros(3)
        M, I = model.jointPlacements[i], model.inertias[i]
        joints.append(_kernel.Joint(parent=int(model.parents[i]), type=JOINT_TYPES[name], axis=axis,
                                    rotation=M.rotation, translation=M.translation, mass=float(I.mass),
                                    lever=I.lever, inertia=I.inertia))
    feet = [_kernel.Foot(joint=int(model.frames[f].parentJoint), translation=model.frames[f].placement.translation)
            for f in robot.foot_ids]
    cams = [_kernel.Camera(rotation=c.rotation, position=c.position, fx=c.intrinsics.fx, fy=c.intrinsics.fy,
                           cx=c.intrinsics.cx, cy=c.intrinsics.cy, width=float(c.intrinsics.width),
                           height=float(c.intrinsics.height), name=c.name, joint=c.joint) for c in robot.cameras]
    kr = _kernel.make_robot(joints=joints, feet=feet, legs=[list(map(int, cols)) for cols in robot.leg_joints],
                            cameras=cams, joint_names=list(robot.joint_names), lower=robot.joint_lower,
                            upper=robot.joint_upper, velocity=robot.velocity_limit,
                            neutral=robot.positions(robot.q_neutral))
    if robot.collision_model is not None or robot.obstacles:
        kr = _with_collision(robot, kr)
    robot.__dict__["_kernel_robot"] = kr
    return kr


def _with_collision(robot: Robot, kr: "_kernel.Robot") -> "_kernel.Robot":
    """kr with the robot's collision shapes and obstacles (wbc.core.collision), less the robot's
    own pairs within CONTACT_AT_NEUTRAL of each other at its neutral configuration."""
    shapes, pairs = kernel_shapes(robot.model, robot.collision_model, robot.obstacles)
    try:
        with_all = _kernel.with_collision(kr, shapes, pairs)
    except ValueError as exc:
        raise ModelError(f"robot '{robot.name}': {exc}") from None
    d = _kernel.Kinematics(with_all, 0).collision_distances(robot.q_neutral, CONTACT_AT_NEUTRAL)
    kept = [shapes[p[1]].obstacle or np.isnan(dist) for p, dist in zip(pairs, d)]
    robot.__dict__["_touching_pairs"] = tuple(name for name, k in zip(with_all.collision_pairs, kept) if not k)
    keep = [p for p, k in zip(pairs, kept) if k]
    return with_all if len(keep) == len(pairs) else _kernel.with_collision(kr, shapes, keep)


def touching_pairs(robot: Robot) -> tuple[str, ...]:
    """The robot's own pairs not watched because they are within CONTACT_AT_NEUTRAL (1 mm) of each
    other at its neutral configuration (as MoveIt's setup assistant disables the pairs in contact
    at its reference pose): a row for them would be infeasible from the first step. By name."""
    kernel_robot(robot)
    return robot.__dict__.get("_touching_pairs", ())


def collision_pairs(robot: Robot) -> tuple[str, ...]:
    """The robot's watched collision pairs by name ("a - b"): its own, then with each obstacle."""
    return tuple(kernel_robot(robot).collision_pairs)


def collision_distances(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Each watched collision pair's distance at q (m, negative: overlapping), in the order of
    collision_pairs(robot), as the kernel measures it (coal, meshes as their hulls)."""
    k = robot.__dict__.get("_collision_kinematics")
    if k is None:
        k = robot.__dict__["_collision_kinematics"] = _kernel.Kinematics(kernel_robot(robot), 0)
    return k.collision_distances(np.asarray(q, float))


class Kinematics:
    """The kernel's kinematics of one robot seeing n_points target points per camera; with `com`,
    its snapshots carry the centre of mass and J_com too (one more Pinocchio pass each)."""

    def __init__(self, robot: Robot, n_points: int, com: bool = False):
        self.robot, self.n_points = robot, n_points
        self._k = _kernel.Kinematics(kernel_robot(robot), n_points, com=com)

    def snapshot(self, q: np.ndarray, points: np.ndarray) -> dict[str, np.ndarray]:
        """The snapshot at q with the target points (n_points, 3) (copies, keyed as in
        wbc/kernel/src/snapshot.hpp: R, p, r, J_rtheta, l, J_lr, J_rp, J_rp_pinv, x, depth, J_xp,
        J_xr, J_xq (empty unless a camera rides on a link), J_x (x-dot per joint rate through the
        closed chain); com and J_com with `com`, else zero). A point behind a camera raises CameraError."""
        return self._k.snapshot(np.asarray(q, float), np.ascontiguousarray(points, float))

    def triangulate(self, q: np.ndarray, x: np.ndarray, min_parallax: float, min_depth: float):
        """(world (p, 3), base (p, 3), depth (cameras, p), status (p,)): the points triangulated
        from the features x (px, NaN: not measured) at q, in the ground and base frames (m),
        their depths in each camera (m), and each point's status (0 triangulated, 1 one camera,
        2 parallel rays, 3 behind a camera, 4 unseen: its other outputs unset). wbc.core.depth."""
        return self._k.triangulate(np.asarray(q, float), np.asarray(x, float), min_parallax, min_depth)

    def depths(self, q: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Each point's depth (cameras, p) in each camera at q, m: the optical-axis coordinate
        e_3^T R_c^T (X - o_c) of the points X (p, 3) in the ground frame."""
        return self._k.depths(np.asarray(q, float), np.ascontiguousarray(points, float).reshape(-1, 3))

    def feet_base(self, q: np.ndarray) -> np.ndarray:
        """r (n, 3): the feet in the base frame from the joint angles of q alone (eq. 1), m."""
        return self._k.feet_in_base(np.ascontiguousarray(q[self.robot.base_q:], float))

    def feet_world(self, q: np.ndarray) -> np.ndarray:
        """The feet (n, 3) in the ground frame at configuration q, m (none on a fixed base)."""
        if not self.robot.floating:
            return np.zeros((0, 3))
        R, p = base_pose(q)
        return self.feet_base(q) @ R.T + p

    def image(self, q: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Features x (m,) px of the points (p, 3) seen from q (any p); NaN for a point behind a
        camera (for records of what a camera would see: never raises)."""
        return self._k.project(np.asarray(q, float), np.ascontiguousarray(points, float).reshape(-1, 3))

    def images(self, q: np.ndarray, point_sets: np.ndarray) -> np.ndarray:
        """`image` for K sets of points (K, p, 3) from one configuration: (K, m), in one call."""
        sets = np.asarray(point_sets, float)
        K, p, c = sets.shape[0], sets.shape[1], len(self.robot.cameras)
        x = self.image(q, sets.reshape(-1, 3))   # camera by camera, every point of every set
        return x.reshape(c, K, p, 2).transpose(1, 0, 2, 3).reshape(K, 2 * c * p)
