"""The sizes wbc accepts, stated once and checked before any work, and the check of a ranged setting.

Every quantity that makes a step's work or a run's memory grow is bounded here, so a crafted or
mistaken file is refused in one line before anything is computed, and memory stays proportional
to what is used::

    | what                        | at most | why this number                                     |
    |-----------------------------|---------|-----------------------------------------------------|
    | joints (velocity DOF - 6)   | 64      | twice a humanoid's (talos: 32)                      |
    | feet                        | 8       | the bench's octopod; 28 stance distances            |
    | cameras                     | 8       | a rig's cameras; the features grow with each        |
    | target points per camera    | 300     | the bench's largest scaling point (600 features)    |
    | a name (joint, frame, rig)  | 256     | characters: any real URDF's names are far shorter   |
"""

from __future__ import annotations

import math
import numbers

from .errors import InputError, ModelError

MAX_JOINTS = 64
MAX_FEET = 8
MAX_CAMERAS = 8
MAX_POINTS = 300
MAX_NAME = 256
MAX_OBSTACLES = 1000          # a scenario's or a robot's obstacles
MAX_COLLISION_PAIRS = 100_000  # watched pairs: each a distance at every step where it is near
MAX_HULL_POINTS = 100_000     # a collision mesh's points, before its hull

# the timing and the camera's noise, in a scenario file and in the library alike
DT_RANGE = (1e-5, 1.0)   # s: 100 kHz .. 1 Hz control
MAX_LATENCY = 10         # frames between an image and the step that receives it (a sweep's study goes past 4)
MAX_NOISE_PX = 1e3       # px, the camera's noise


def check_joints(n: int, source: str) -> None:
    if n > MAX_JOINTS:
        raise ModelError(f"{source}: {n} joints: expected at most {MAX_JOINTS} (wbc.base.limits)")


def check_feet(n: int, source: str) -> None:
    if n > MAX_FEET:
        raise ModelError(f"{source}: {n} feet: expected at most {MAX_FEET} (wbc.base.limits)")


def check_cameras(n: int, source: str) -> None:
    if n > MAX_CAMERAS:
        raise ModelError(f"{source}: {n} cameras: expected at most {MAX_CAMERAS} (wbc.base.limits)")


def check_points(n, source: str) -> None:
    """n target points per camera: an integer in 1 .. MAX_POINTS."""
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 1 <= n <= MAX_POINTS:
        raise InputError(f"{source}: {n!r} target points: expected 1 .. {MAX_POINTS} per camera (wbc.base.limits)")


def check_names(names, source: str) -> None:
    """Every name at most MAX_NAME characters."""
    for name in names:
        if len(name) > MAX_NAME:
            raise ModelError(f"{source}: a name of {len(name)} characters ('{name[:40]}...'): expected at most "
                             f"{MAX_NAME} (wbc.base.limits)")


def check_number(owner: str, name: str, value, lo: float, hi: float, open_low: bool = True,
                 unit: str = "") -> float:
    """A setting that is a finite real number in (lo, hi] ([lo, hi] with open_low False), in
    `unit`; InputError naming `owner`, the setting, its value and the range otherwise."""
    real = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not (real and (value > lo if open_low else value >= lo) and value <= hi):
        unit = f" {unit}" if unit else ""
        raise InputError(f"{owner}: {name} = {value!r}: expected a number in {'(' if open_low else '['}{lo:g}, "
                         f"{hi:g}]{unit}")
    return float(value)
