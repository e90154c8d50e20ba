"""One scenario on both plants (`wbc plants`): the kinematic closed chain and MuJoCo's physics.

The same law, stack, cameras and sensing run once on each plant (wbc.lab.plant); the figures of
each run's summary side by side say what the physical world changes: the image error, the
stance error and the true foot slip (plants.png draws them over time), and on the MuJoCo plant
the contact figures (friction-cone use, feet off the floor) and the odometry's error.
"""

from __future__ import annotations

from collections.abc import Callable

from ..lab.log import RunResult, summarize
from ..lab.plant import PLANTS
from ..core.robot import Robot
from ..lab.scenario import Scenario
from ..lab.sim import run

KEYS = ("peak_ratio", "error_peak_px", "stance_error_max_m", "foot_slip_max_m", "foot_slide_max_m", "foot_rise_max_m",
        "contact_roll_max_m", "foot_lift_steps",
        "friction_cone_max", "base_estimate_error_max_m", "u_max_rad_s")


def run_plants(robot: Robot, scenario: Scenario, solver: str = "auto",
               progress: Callable[[int], None] | None = None) -> dict[str, RunResult]:
    """The scenario on each plant of wbc.lab.plant.PLANTS, by name (`progress(k)` over both runs)."""
    runs, done = {}, 0
    for kind in PLANTS:
        offset = done
        runs[kind] = run(robot, scenario.with_plant(kind), solver,
                         progress=None if progress is None else (lambda k, o=offset: progress(o + k)))
        done += runs[kind].t.size
    return runs


def plants_summary(robot: Robot, scenario: Scenario, solver: str, runs: dict[str, RunResult]) -> dict:
    """plants.json: each plant's figures (KEYS) and verdict."""
    out = {"robot": robot.name, "scenario": scenario.name, "solver": solver, "plants": {}}
    for kind, r in runs.items():
        s = summarize(r)
        out["plants"][kind] = {**{k: s[k] for k in KEYS}, "verdict_passed": s["verdict"]["passed"]}
    return out
