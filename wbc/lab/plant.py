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

from dataclasses import dataclass

import numpy as np

from ..base.errors import WbcError
from ..base.schema import choice, integer, number, setting
from ..core.kinematics import base_pose
from ..core.robot import Robot
from ..core.state import State

PLANTS = ("kinematic", "mujoco")


class Fall(WbcError):
    """The robot left what the run allows (a base too low, a foot lifted or slid past its bound)."""


@dataclass(frozen=True)
class PlantSettings:
    """A scenario's [plant] (module doc). kp None: `servo_gains` picks it for the robot."""

    type: str = setting("kinematic", choice(*PLANTS), "the joints integrated, or MuJoCo's physics")
    velocity_saturation: bool = setting(True, bool, "a joint runs at most at its model's velocity limit")
    physics_dt: float = setting(0.001, number(1e-5, 0.01, "s"), "MuJoCo's internal step")
    friction: float = setting(0.8, number(0.01, 10.0), "Coulomb coefficient mu of foot and floor")
    foot_radius_m: float = setting(0.02, number(0.001, 0.2, "m"),
                                   "the feet's contact spheres, their soles at the foot frames")
    contact_time_constant: float = setting(0.005, number(1e-4, 1.0, "s"), "MuJoCo's contact softness (solref)")
    contact_damping_ratio: float = setting(1.0, number(0.05, 10.0), "MuJoCo's contact damping (solref)")
    kp: float | None = setting(None, number(1e-3, 1e6, "N m/rad"),
                               "the joints' position servo (default: picked for the robot)")
    kv: float | None = setting(None, number(0.0, 1e5, "N m s/rad"), "its damping (default: picked with kp)")
    armature: float = setting(0.01, number(0.0, 10.0, "kg m^2"), "each joint's reflected rotor inertia")
    encoder_noise_rad: float = setting(0.0, number(0.0, 0.1, "rad"), "the encoders' noise, standard deviation")
    encoder_resolution_rad: float = setting(0.0, number(0.0, 0.1, "rad"), "the encoders' step (0: exact)")
    seed: int = setting(0, integer(0, 2**63 - 1), "the encoders' random seed")
    base_height_min_m: float | None = setting(None, number(0.0, 10.0, "m"),
                                              "a fall below this (default: half the base's starting height)")
    foot_lift_max_m: float = setting(0.02, number(1e-4, 1.0, "m"), "a fall: a foot lifted more")
    foot_slide_max_m: float = setting(0.05, number(1e-4, 10.0, "m"), "a fall: a foot slid farther")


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
        self.contact_point = np.full((robot.n_feet, 3), np.nan)   # (point feet: the foot itself, not tracked)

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


