"""The physics plant: the robot in MuJoCo, standing on a floor, driven by position servos.

The MuJoCo model is built from the robot's Pinocchio model (itself read from the URDF), joint by
joint in Pinocchio's order, so that MuJoCo's joints are the law's joints by construction (no
mapping by index: a URDF's order and Pinocchio's differ): a free base; each revolute joint with
its placement, axis and limits; each body with its mass, centre of mass and rotational inertia
from the URDF (Pinocchio merges fixed links into their joint's body); a sphere of
``foot_radius_m`` whose lowest point at the start is the foot frame (a rounded sole: rolling
moves that point by r theta^3 / 6 along the floor, where a sphere centred on the frame would
carry the frame r theta), the only geometry that touches the floor; a floor
plane with Coulomb friction ``friction`` under the feet; elliptic friction cones, the
implicit-fast integrator, gravity 9.81 m/s^2, a fixed step ``physics_dt``.

Each joint has a position servo with the URDF's effort limit:

    tau = clip(kp (q_ref - q) + kv (u - q_dot), -effort, effort),

with q_ref integrated from the law's command u (rad/s) at every physics step and held within
the joint limits. Why a position servo rather than a velocity servo with gravity compensation:
the stance holds the robot's weight through the servo's stiffness, so no model of the contact
forces (which the law does not know) is needed, and a velocity servo without it collapses
(measured: the README's physics table). The velocity term kv (u - q_dot) tracks the commanded
rate, so the servo lags the reference by a fraction of a period. Gains: kp (N m/rad) defaults to
KP_PER_WEIGHT times the robot's weight times its base height (m g h, N m: the torque scale of
holding the body up), kv to kp * KV_TIME.

Everything else the plant knows (its base pose, feet, contact forces) is the truth: the law
never reads it (wbc.lab.plant).
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

os.environ.setdefault("MUJOCO_GL", "osmesa")   # rendering on the CPU (wbc.lab.render): read at import
import mujoco  # noqa: E402

from ..base.errors import InputError
from ..core.kinematics import Kinematics
from .plant import PlantSettings
from ..core.robot import Robot
from ..core.state import State

KP_PER_WEIGHT = 30.0   # kp = 30 m g h: titan8 841 N m/rad
KV_TIME = 0.02         # s: kv = kp * 20 ms
GRAVITY = 9.81         # m/s^2
MIN_MASS = 1e-4        # kg, MuJoCo refuses a massless body that moves
MIN_INERTIA = 1e-8     # kg m^2

AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


def mj_quat(R: np.ndarray) -> list[float]:
    """MuJoCo's (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(np.asarray(R, float)).coeffs()
    return [float(w), float(x), float(y), float(z)]


def set_qpos(data, q: np.ndarray) -> None:
    """MuJoCo's qpos of a model built by build_spec from Pinocchio's q (the same joints in the
    same order; the free base's quaternion (x, y, z, w) -> MuJoCo's (w, x, y, z))."""
    data.qpos[:3], data.qpos[3:7], data.qpos[7:] = q[:3], np.roll(q[3:7], 1), q[7:]


def _inertial(body, inertia: pin.Inertia) -> None:
    """The body's mass, centre of mass and rotational inertia (about the centre of mass,
    diagonalised: principal moments and their axes)."""
    moments, axes = np.linalg.eigh(np.asarray(inertia.inertia, float))
    if np.linalg.det(axes) < 0:
        axes[:, 0] *= -1
    body.explicitinertial = True
    body.mass = max(float(inertia.mass), MIN_MASS)
    body.ipos = np.asarray(inertia.lever, float)
    body.iquat = mj_quat(axes)
    body.inertia = np.maximum(moments, MIN_INERTIA)


def servo_gains(robot: Robot, settings: PlantSettings) -> tuple[float, float]:
    """(kp N m/rad, kv N m s/rad): the settings', else the module doc's defaults."""
    if settings.kp is not None:
        kp = settings.kp
    else:
        mass = pin.computeTotalMass(robot.model)
        height = float(robot.q_neutral[2] - Kinematics(robot, 0).feet_world(robot.q_neutral)[:, 2].mean())
        kp = KP_PER_WEIGHT * mass * GRAVITY * max(height, 0.05)
    kv = settings.kv if settings.kv is not None else kp * KV_TIME
    return float(kp), float(kv)


def build_spec(robot: Robot, settings: PlantSettings, q0: np.ndarray, floor_z: float) -> mujoco.MjSpec:
    """The MuJoCo model of `robot` standing at q0 on a floor at height floor_z (module doc)."""
    model = robot.model
    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.compiler.degree = False   # angles (joint ranges) in rad, as Pinocchio's
    opt = spec.option
    opt.timestep = settings.physics_dt
    opt.gravity = [0.0, 0.0, -GRAVITY]
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    solref = [settings.contact_time_constant, settings.contact_damping_ratio]
    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                                    pos=[0.0, 0.0, floor_z], rgba=[0.82, 0.82, 0.8, 1.0])
    floor.friction = [settings.friction, 0.005, 0.0001]
    floor.solref = solref
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7])
    kp, kv = servo_gains(robot, settings)
    bodies = {}
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        M = model.jointPlacements[i]
        if i == 1:
            if kind != "JointModelFreeFlyer":
                raise InputError(f"robot '{robot.name}': the physics plant needs a free-flyer base, got {kind}")
            body = spec.worldbody.add_body(name=model.names[i], pos=q0[:3], quat=mj_quat(pin.XYZQUATToSE3(q0[:7]).rotation))
            body.add_freejoint(name="base")
        else:
            if kind in AXES:
                axis = AXES[kind]
            elif kind == "JointModelRevoluteUnaligned":
                axis = tuple(np.asarray(model.joints[i].extract().axis, float))
            else:
                raise InputError(f"robot '{robot.name}': joint {model.names[i]} is a {kind}: the physics plant "
                                 "takes revolute joints")
            body = bodies[int(model.parents[i])].add_body(name=model.names[i], pos=M.translation,
                                                         quat=mj_quat(M.rotation))
            iv = model.joints[i].idx_v
            lo, hi = model.lowerPositionLimit[model.joints[i].idx_q], model.upperPositionLimit[model.joints[i].idx_q]
            joint = body.add_joint(name=model.names[i], type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                                   armature=settings.armature)
            if np.isfinite(lo) and np.isfinite(hi) and hi - lo < 4 * np.pi:
                joint.range, joint.limited = [float(lo), float(hi)], mujoco.mjtLimited.mjLIMITED_TRUE
            act = spec.add_actuator(name=model.names[i], target=model.names[i],
                                    trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.gaintype, act.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
            act.gainprm[0] = kp
            act.biasprm[:3] = [0.0, -kp, -kv]
            effort = float(model.effortLimit[iv])
            if np.isfinite(effort) and effort > 0:
                act.forcelimited, act.forcerange = mujoco.mjtLimited.mjLIMITED_TRUE, [-effort, effort]
        _inertial(body, model.inertias[i])
        bodies[i] = body
    data = model.createData()
    pin.forwardKinematics(model, data, q0)
    up = np.array([0.0, 0.0, settings.foot_radius_m])
    for k, f in enumerate(robot.foot_ids):
        frame = model.frames[f]
        joint = int(frame.parentJoint)
        centre = frame.placement.translation + data.oMi[joint].rotation.T @ up   # the sole at the foot frame
        geom = bodies[joint].add_geom(name=f"foot{k}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                                      size=[settings.foot_radius_m, 0, 0], pos=centre, rgba=[0.2, 0.2, 0.2, 1.0])
        geom.mass = 0.0
        geom.friction = [settings.friction, 0.005, 0.0001]
        geom.solref = solref
        geom.condim = 3
    return spec


class MujocoPlant:
    """The robot in MuJoCo (module doc), at its neutral stance with its feet on the floor.

    `apply(u, dt)` runs round(dt / physics_dt) physics steps with q_ref advancing by u per
    step; `q`, `feet` (the foot frames, computed once per apply) and `contact_force` are the
    truth after them.
    """

    name = "mujoco"

    def __init__(self, robot: Robot, settings: PlantSettings):
        self.robot, self.settings = robot, settings
        start = State.standing(robot).refit()
        self.footholds = start.footholds.copy()
        self.floor_z = float(self.footholds[:, 2].mean())
        self.model = build_spec(robot, settings, start.q, self.floor_z).compile()
        self.data = mujoco.MjData(self.model)
        set_qpos(self.data, start.q)
        self.q_ref = start.q[7:].copy()
        self.lower, self.upper = robot.joint_lower, robot.joint_upper
        self.kp, self.kv = servo_gains(robot, settings)
        self._kv_over_kp = self.kv / self.kp
        self.foot_geoms = [self.model.geom(f"foot{k}").id for k in range(robot.n_feet)]
        self.feet_kin = Kinematics(robot, 0)
        self.at_limit = np.zeros(robot.n_joints, bool)
        self.contact_force = np.zeros((robot.n_feet, 3))
        self.contact_point = np.full((robot.n_feet, 3), np.nan)
        self._wrench = np.zeros(6)
        self.feet = self.feet_kin.feet_world(self.q)   # the true foot frames (n, 3), m, after each apply
        self.settle()

    def settle(self, seconds: float = 0.5) -> None:
        """Let the robot settle onto its feet under gravity, the servos holding the neutral stance
        (their references stay there: each joint then sags by its load over kp)."""
        self.apply(np.zeros(self.robot.n_joints), seconds)

    @property
    def q(self) -> np.ndarray:
        """The true configuration (nq,), Pinocchio's convention."""
        qpos = self.data.qpos
        return np.concatenate((qpos[:3], np.roll(qpos[3:7], -1), qpos[7:]))

    @property
    def joints(self) -> np.ndarray:
        return self.data.qpos[7:].copy()

    def apply(self, u: np.ndarray, dt: float) -> None:
        """Servo the joints to q_ref advanced by u (rad/s) over dt (s), then read the contacts."""
        n = max(1, int(round(dt / self.settings.physics_dt)))
        h = dt / n
        m, d = self.model, self.data
        u = np.asarray(u, float)
        for _ in range(n):
            self.q_ref += u * h
            np.clip(self.q_ref, self.lower, self.upper, out=self.q_ref)
            d.ctrl[:] = self.q_ref + self._kv_over_kp * u   # kp (ref - q) + kv (u - q_dot)
            mujoco.mj_step(m, d)
        self.at_limit = (self.q_ref <= self.lower) | (self.q_ref >= self.upper)
        self.feet = self.feet_kin.feet_world(self.q)
        self._contacts()

    def _contacts(self) -> None:
        """Each foot's contact force (n, 3) on the foot, N, in the ground frame, and where it
        touches the floor (n, 3) m: the mean of its contacts' points (NaN: off the floor)."""
        m, d = self.model, self.data
        self.contact_force[:] = 0.0
        self.contact_point[:] = 0.0
        touching = np.zeros(len(self.foot_geoms))
        index = {g: k for k, g in enumerate(self.foot_geoms)}
        for c in range(d.ncon):
            con = d.contact[c]
            g1, g2 = int(con.geom1), int(con.geom2)
            foot = index.get(g1, index.get(g2))
            if foot is None:
                continue
            mujoco.mj_contactForce(m, d, c, self._wrench)
            f = con.frame.reshape(3, 3).T @ self._wrench[:3]   # contact frame -> world (on geom2 from geom1)
            self.contact_force[foot] += f if g2 == self.foot_geoms[foot] else -f
            self.contact_point[foot] += con.pos
            touching[foot] += 1
        with np.errstate(invalid="ignore"):
            self.contact_point /= touching[:, None]   # 0 / 0: NaN, a foot off the floor
