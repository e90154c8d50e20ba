"""wbc: vision-guided whole-body control of legged robots (Hosoda, Kamado & Asada, 1999).

Task 1, the stance servo, holds all pairwise foot distances; task 2, image-based visual
servoing through the closed leg/ground loop (J_xr = J_xp J_rp^+), runs in its null space.
"""

from .base.version import __version__
from .base.errors import CameraError, InputError, ModelError, WbcError  # noqa: E402
from .core.robot import Robot, load_robot, robot_from_model  # noqa: E402
from .lab.scenario import Scenario, load_scenario  # noqa: E402
from .lab.sim import run  # noqa: E402
from .lab.log import load_run, summarize  # noqa: E402
from .core.controller import Controller  # noqa: E402
from .core.state import Measurement, State  # noqa: E402

__all__ = ["CameraError", "Controller", "InputError", "Measurement", "ModelError", "Robot", "Scenario", "State",
           "WbcError", "load_robot", "load_run", "load_scenario", "robot_from_model", "run", "summarize", "__version__"]
