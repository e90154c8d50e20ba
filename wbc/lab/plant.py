"""The plant: the world the law's commands act on, and what it lets the law measure.

Two plants, chosen by a scenario's ``[plant] type`` (or ``--plant``):

- **kinematic** (the default, the paper's idealisation): the joints integrate the applied rates
  exactly, theta += u dt, and the base is refitted onto the footholds (wbc.State): no gravity,
  contact, friction or actuator;
- **mujoco** (wbc.lab.mujoco_plant): MuJoCo's rigid-body dynamics with gravity, a floor with
  friction, feet in contact and a position servo per joint.

What the law receives from either is what a robot has (`measure`): its joint encoders (with
``encoder_noise_rad`` Gaussian noise, then quantised to ``encoder_resolution_rad``) and its own
estimate of the base by leg odometry: the encoder angles' feet fitted onto the footholds it
believes in (wbc.State's refit). The truth — the base pose, the feet, the contact forces —
reaches only the logs, the verdict and the view.

A run on the MuJoCo plant stops (``Fall``: exit 1, the steps so far written) when the base's
true height above the floor drops below ``base_height_min_m`` (default: half its starting
height), or a foot lifts more than ``foot_lift_max_m`` above its foothold or slides more than
``foot_slide_max_m`` from it; the reason names the bound. (The kinematic plant's feet stand on
their footholds by construction: its slip is the fit's residual, which the verdict bounds.)

[plant] keys (m, s, N, rad): type, velocity_saturation, physics_dt, friction, foot_radius_m,
contact_time_constant, contact_damping_ratio, kp, kv, armature, encoder_noise_rad,
encoder_resolution_rad, seed, base_height_min_m, foot_lift_max_m, foot_slide_max_m.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..base.config import Table
from ..base.errors import InputError, WbcError
from ..core.kinematics import base_pose
from ..core.robot import Robot
from ..core.state import State

PLANTS = ("kinematic", "mujoco")


class Fall(WbcError):
    """The robot left what the run allows (a base too low, a foot lifted or slid past its bound)."""


@dataclass(frozen=True)
class PlantSettings:
    """A scenario's [plant] (module doc). kp None: `servo_gains` picks it for the robot."""

    type: str = "kinematic"
    velocity_saturation: bool = True
    physics_dt: float = 0.001              # s, MuJoCo's internal step
    friction: float = 0.8                  # Coulomb coefficient mu of foot and floor
    foot_radius_m: float = 0.02            # the feet's contact spheres, their soles at the foot frames
    contact_time_constant: float = 0.005   # s, MuJoCo's contact softness (solref)
    contact_damping_ratio: float = 1.0
    kp: float | None = None                # N m / rad, the joints' position servo
    kv: float | None = None                # N m s / rad, its damping
    armature: float = 0.01                 # kg m^2, each joint's reflected rotor inertia
    encoder_noise_rad: float = 0.0
    encoder_resolution_rad: float = 0.0
    seed: int = 0
    base_height_min_m: float | None = None   # None: half the base's starting height above the floor
    foot_lift_max_m: float = 0.02
    foot_slide_max_m: float = 0.05


PLANT_KEYS = {f.name for f in fields(PlantSettings)}   # a [plant] table's keys: the settings' fields


def plant_from_table(t: Table) -> PlantSettings:
    """Read a scenario's [plant] table (every key optional)."""
    kind = t.string("type", default="kinematic")
    if kind not in PLANTS:
        raise InputError(f"{t.where}.type = '{kind}': expected one of {', '.join(PLANTS)}")
    return PlantSettings(
        type=kind,
        velocity_saturation=t.boolean("velocity_saturation", True),
        physics_dt=t.number("physics_dt", 0.001, within=(1e-5, 0.01), unit="s"),
        friction=t.number("friction", 0.8, within=(0.01, 10.0)),
        foot_radius_m=t.number("foot_radius_m", 0.02, within=(0.001, 0.2), unit="m"),
        contact_time_constant=t.number("contact_time_constant", 0.005, within=(1e-4, 1.0), unit="s"),
        contact_damping_ratio=t.number("contact_damping_ratio", 1.0, within=(0.05, 10.0)),
        kp=t.number("kp", None, within=(1e-3, 1e6), unit="N m/rad"),
        kv=t.number("kv", None, within=(0.0, 1e5), unit="N m s/rad"),
        armature=t.number("armature", 0.01, within=(0.0, 10.0), unit="kg m^2"),
        encoder_noise_rad=t.number("encoder_noise_rad", 0.0, within=(0.0, 0.1), unit="rad"),
        encoder_resolution_rad=t.number("encoder_resolution_rad", 0.0, within=(0.0, 0.1), unit="rad"),
        seed=t.integer("seed", 0, minimum=0, maximum=2**63 - 1),
        base_height_min_m=t.number("base_height_min_m", None, within=(0.0, 10.0), unit="m"),
        foot_lift_max_m=t.number("foot_lift_max_m", 0.02, within=(1e-4, 1.0), unit="m"),
        foot_slide_max_m=t.number("foot_slide_max_m", 0.05, within=(1e-4, 10.0), unit="m"),
    )


class Encoders:
    """The joint angles as the robot's encoders give them: noise, then quantisation."""

    def __init__(self, settings: PlantSettings):
        self.noise, self.step = settings.encoder_noise_rad, settings.encoder_resolution_rad
        self.rng = np.random.default_rng(settings.seed)

    def read(self, joints: np.ndarray) -> np.ndarray:
        out = np.array(joints, dtype=float, copy=True)
        if self.noise > 0:
            out += self.rng.normal(scale=self.noise, size=out.shape)
        if self.step > 0:
            out = np.round(out / self.step) * self.step
        return out


class KinematicPlant:
    """The closed-chain kinematic world (module doc): a wbc.State integrated and refitted.

    The feet stand where the legs' stance error puts them: their contact forces are not
    modelled (zeros); the floor is z = the footholds' mean height.
    """

    name = "kinematic"

    def __init__(self, robot: Robot, settings: PlantSettings):
        self.robot, self.settings = robot, settings
        self.world = State.standing(robot).refit()
        self.contact_force = np.zeros((robot.n_feet, 3))

    @property
    def q(self) -> np.ndarray:
        """The true configuration (nq,)."""
        return self.world.q

    @property
    def feet(self) -> np.ndarray:
        """The true feet (n, 3) in the ground frame, m."""
        return self.world.feet

    @property
    def footholds(self) -> np.ndarray:
        return self.world.footholds

    @property
    def at_limit(self) -> np.ndarray:
        return self.world.at_limit

    @property
    def joints(self) -> np.ndarray:
        return self.world.joints

    def apply(self, u: np.ndarray, dt: float) -> None:
        """The applied joint rates u (rad/s) over one control period dt (s)."""
        self.world.integrate(u, dt)


class Odometry:
    """The law's state: its encoders' joint angles with the base fitted onto the footholds it
    believes in (wbc.State.refit), from what the plant lets it measure."""

    def __init__(self, robot: Robot, plant, settings: PlantSettings):
        self.robot, self.plant = robot, plant
        self.encoders = Encoders(settings)
        self.state = State(robot, plant.q, plant.footholds.copy()).refit()
        self.exact = settings.encoder_noise_rad == 0 and settings.encoder_resolution_rad == 0

    def measure(self, footholds: np.ndarray) -> State:
        """The law's State now, on `footholds` (the ones it believes in)."""
        st = self.state
        st.footholds[:] = footholds
        if self.exact and isinstance(self.plant, KinematicPlant):
            st.q[:] = self.plant.q   # the world is the chain the law fits: the same fit
            return st
        st.q[7:] = self.encoders.read(self.plant.joints)
        return st.refit()


def check_fall(plant, settings: PlantSettings, original: np.ndarray, floor_z: float, height0: float,
               sliding: set[int]) -> str | None:
    """The bound the plant's truth has passed (module doc), or None."""
    feet = plant.feet
    base_h = base_pose(plant.q)[1][2] - floor_z
    low = settings.base_height_min_m if settings.base_height_min_m is not None else 0.5 * height0
    if base_h < low:
        return f"fall: the base is {base_h * 1e3:.1f} mm above the floor, below the bound {low * 1e3:.1f} mm"
    lift = feet[:, 2] - original[:, 2]
    i = int(np.argmax(lift))
    if lift[i] > settings.foot_lift_max_m:
        return (f"foot lift: foot {i} ({plant.robot.foot_frames[i]}) {lift[i] * 1e3:.1f} mm above its foothold, "
                f"past the bound {settings.foot_lift_max_m * 1e3:.1f} mm")
    slide = np.linalg.norm((feet - original)[:, :2], axis=1)
    slide[list(sliding)] = 0.0
    i = int(np.argmax(slide))
    if slide[i] > settings.foot_slide_max_m:
        return (f"foot slide: foot {i} ({plant.robot.foot_frames[i]}) {slide[i] * 1e3:.1f} mm from its foothold, "
                f"past the bound {settings.foot_slide_max_m * 1e3:.1f} mm")
    return None


