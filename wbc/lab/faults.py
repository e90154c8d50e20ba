"""Model faults: what the law's model gets wrong, and what happens to the robot.

[faults] in a scenario (every key optional, all off by default)::

  focal_scale           the law's focal lengths are the true ones times this (e.g. 1.2: +20 %)
  camera_offset         m, added to every camera's position in the law's model (in the frame
                        it is fixed on: the base's, or a link's)
  camera_rotation_deg   deg, a rotation vector applied to every camera's axes in the law's model
  [[faults.foot_slides]] time (s), foot (index), offset (m, ground frame): at `time` a push
                        displaces the foot by `offset`: its leg gives way (its joints move by
                        J_leg^+ R^T offset, so the distances are off l_d by up to |offset|), its
                        foothold moves with it, and from then on that foot is free to slide (its
                        foothold follows it after every step: wbc.lab.sim.Simulation), so the stance
                        servo can bring the distances back to l_d. The other feet stay put.

The simulated truth keeps the rig file's cameras; only the law's model is off.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from ..core.camera import Intrinsics
from ..base.errors import InputError
from ..base.schema import REQUIRED, Tables, integer, number, setting, vector
from ..core.robot import Robot



@dataclass(frozen=True)
class FootSlide:
    """A foot moved on the ground at `time`, the law not told."""

    time: float = setting(REQUIRED, number(0.0, None, "s"), "when the foot slides")
    foot: int = setting(REQUIRED, integer(0, None), "the foot's index in the rig's feet")
    offset: np.ndarray = setting(REQUIRED, vector(3, 1.0, "m"), "how far it slides (ground frame)")

    def __post_init__(self):
        object.__setattr__(self, "offset", np.asarray(self.offset, dtype=float))


@dataclass(frozen=True)
class Faults:
    """[faults]: the law's model of the cameras wrong, feet sliding (module doc)."""

    focal_scale: float = setting(1.0, number(0.0, 100.0, open_low=True), "the law's focal lengths over the true")
    camera_offset: tuple[float, float, float] = setting((0.0, 0.0, 0.0), vector(3, 10.0, "m"),
                                                        "the law's cameras moved from the true (base frame)")
    camera_rotation_deg: tuple[float, float, float] = setting((0.0, 0.0, 0.0), vector(3, 360.0, "deg"),
                                                              "the law's cameras turned from the true (roll, pitch, yaw)")
    foot_slides: tuple[FootSlide, ...] = setting((), Tables(FootSlide), "feet sliding during the run")

    @property
    def miscalibrated(self) -> bool:
        return self.focal_scale != 1.0 or any(self.camera_offset) or any(self.camera_rotation_deg)


def check_faults(faults: Faults, robot: Robot) -> None:
    for s in faults.foot_slides:
        if s.foot >= robot.n_feet:
            raise InputError(f"faults.foot_slides: foot {s.foot} does not exist on {robot.name}, "
                             f"expected 0 .. {robot.n_feet - 1}")


def law_model(robot: Robot, faults: Faults) -> Robot:
    """The robot as the law believes it to be: cameras moved, turned and refocused by `faults`."""
    if not faults.miscalibrated:
        return robot
    turn = pin.exp3(np.radians(np.asarray(faults.camera_rotation_deg, dtype=float)))
    cams = []
    for c in robot.cameras:
        K = c.intrinsics
        k = Intrinsics(K.width, K.height, K.fx * faults.focal_scale, K.fy * faults.focal_scale, K.cx, K.cy)
        cams.append(replace(c, rotation=turn @ c.rotation, position=c.position + np.asarray(faults.camera_offset),
                            intrinsics=k))
    return replace(robot, cameras=tuple(cams))
