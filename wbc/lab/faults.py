"""Model faults: what the law's model gets wrong, and what happens to the robot.

[faults] in a scenario (every key optional, all off by default)::

  focal_scale           the law's focal lengths are the true ones times this (e.g. 1.2: +20 %)
  camera_offset         m, added to every camera's position in the law's model (base frame)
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
from ..base.config import Table
from ..base.errors import InputError
from ..core.robot import Robot

FAULT_KEYS = {"focal_scale", "camera_offset", "camera_rotation_deg", "foot_slides"}
SLIDE_KEYS = {"time", "foot", "offset"}


@dataclass(frozen=True)
class FootSlide:
    time: float
    foot: int
    offset: np.ndarray


@dataclass(frozen=True)
class Faults:
    focal_scale: float = 1.0
    camera_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    foot_slides: tuple[FootSlide, ...] = ()

    @property
    def miscalibrated(self) -> bool:
        return self.focal_scale != 1.0 or any(self.camera_offset) or any(self.camera_rotation_deg)


def faults_from_table(t: Table) -> Faults:
    slides = tuple(FootSlide(s.number("time", required=True, nonnegative=True), s.integer("foot", required=True, minimum=0),
                             s.vector("offset", 3, required=True, bound=1.0, unit="m")) for s in t.tables("foot_slides", SLIDE_KEYS))
    return Faults(
        focal_scale=t.number("focal_scale", 1.0, positive=True, within=(0.0, 100.0)),
        camera_offset=tuple(t.vector("camera_offset", 3, default=[0.0, 0.0, 0.0], bound=10.0, unit="m")),
        camera_rotation_deg=tuple(t.vector("camera_rotation_deg", 3, default=[0.0, 0.0, 0.0], bound=360.0, unit="deg")),
        foot_slides=slides,
    )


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
