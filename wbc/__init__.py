"""wbc: vision-guided whole-body control of legged robots (Hosoda, Kamado & Asada, 1999).

Task 1, the stance servo, holds all pairwise foot distances; task 2, image-based visual
servoing through the closed leg/ground loop (J_xr = J_xp J_rp^+), runs in its null space.

The names below are imported on first use (PEP 562): `import wbc` itself loads nothing heavy,
so that the command line's own start is light and a Ctrl-C at any moment lands under its signal
handlers (wbc.app.cli).
"""

from importlib import import_module

from .base.version import __version__

_NAMES = {"CameraError": "base.errors", "InputError": "base.errors", "ModelError": "base.errors",
          "WbcError": "base.errors", "Robot": "core.robot", "load_robot": "core.robot",
          "robot_from_model": "core.robot", "Scenario": "lab.scenario", "load_scenario": "lab.scenario",
          "run": "lab.sim", "load_run": "lab.log", "summarize": "lab.log", "Controller": "core.controller",
          "Measurement": "core.state", "State": "core.state"}
_PACKAGES = ("app", "base", "core", "lab")

__all__ = sorted(_NAMES) + ["__version__"]


def __getattr__(name: str):
    if name in _NAMES:
        value = getattr(import_module(f".{_NAMES[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _PACKAGES or name == "_kernel":
        return import_module(f".{name}", __name__)
    raise AttributeError(f"module 'wbc' has no attribute '{name}'")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(_PACKAGES))
