"""wbc: vision-guided whole-body control of legged robots (Hosoda, Kamado & Asada, 1999).

Task 1, the stance servo, holds all pairwise foot distances; task 2, image-based visual
servoing through the closed leg/ground loop (J_xr = J_xp J_rp^+), runs in its null space.
"""

from .errors import CameraError, InputError, ModelError, WbcError
from .robot import Robot, load_robot

__version__ = "0.1.0"

__all__ = ["CameraError", "InputError", "ModelError", "Robot", "WbcError", "load_robot", "__version__"]
