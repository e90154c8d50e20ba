"""The pages' fast figures, re-measured: each figure README.md or docs/measurements.md states of a
run that takes seconds is computed again here and must appear on its page as the page writes it
(issue 34, C7). A figure that moves fails this test until its page says the new value. The slow
figures (`wbc bench`'s timings, the sweeps) are the benchmark's, dated on their page.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest

import wbc
from wbc.base.resources import shipped_dir
from wbc.core.kinematics import Kinematics
from wbc.lab.scenario import load_any_scenario, load_scenario
from wbc.lab.taskrun import run_tasks

README = (shipped_dir("tasks").parent / "README.md").read_text()
MEASUREMENTS = (shipped_dir("tasks").parent / "docs" / "measurements.md").read_text()


@functools.cache
def sway(scenario: str = "sway_horizontal", plant: str = "kinematic") -> dict:
    sc = load_scenario(scenario).with_plant(plant)
    return wbc.summarize(wbc.run(wbc.load_robot(sc.robot), sc))


@functools.cache
def task(name: str):
    sc = load_any_scenario(name)
    return run_tasks(wbc.load_robot(sc.robot), sc)


def humanoid_contacts() -> tuple[float, float]:
    """(the contact points' largest distance from their footholds, the CoM's largest horizontal
    distance from where it stood), m, over humanoid_reach's logged configurations (Pinocchio)."""
    run = task("humanoid_reach")
    kin, data = Kinematics(run.robot, 0), run.robot.model.createData()
    f0 = kin.feet_world(run.q[0])
    feet = max(np.linalg.norm(kin.feet_world(q) - f0, axis=1).max() for q in run.q)
    com = np.array([pin.centerOfMass(run.robot.model, data, q)[:2] for q in run.q])
    return feet, float(np.linalg.norm(com - com[0], axis=1).max())


FIGURES = [   # (what, its value now, the text the page writes, the page)
    ("the paper's sway: peak ratio", lambda: sway()["peak_ratio"], "**{:.4f}**", README),
    ("the paper's sway: the still robot's peak", lambda: sway()["still_error_peak_px"], "{:.2f} px", README),
    ("the paper's sway: the controlled peak", lambda: sway()["error_peak_px"], "{:.2f} px", README),
    ("the paper's sway: the controlled RMS", lambda: sway()["error_rms_px"], "{:.2f} px", README),
    ("feed-forward", lambda: sway("sway_feedforward")["peak_ratio"], "fed forward {:.4f}", README),
    ("titan8 on MuJoCo: peak ratio", lambda: sway(plant="mujoco")["peak_ratio"], "| titan8 | 0.0898 | {:.4f} |", README),
    ("titan8 on MuJoCo: slide / rise / roll",
     lambda: tuple(1e3 * sway(plant="mujoco")[k] for k in ("foot_slide_max_m", "foot_rise_max_m", "contact_roll_max_m")),
     "{:.3f} / {:.3f} / {:.2f} mm", README),
    ("RLS from the wrong model", lambda: sway("sway_miscalibrated_rls")["peak_ratio"], "**{:.4f}**", MEASUREMENTS),
    ("Broyden from the wrong model", lambda: sway("sway_miscalibrated_broyden")["peak_ratio"], "**{:.4f}**",
     MEASUREMENTS),
    ("the wrist sway", lambda: sway("wrist_sway")["peak_ratio"], "peak ratio {:.4f}", README),
    ("arm_obstacle's closest watched pair", lambda: 1e3 * task("arm_obstacle").summary()["distance_min_m"],
     "every watched pair at {:.3f} mm", README),
    ("crouch_rock's clearance", lambda: 1e3 * task("crouch_rock").summary()["distance_min_m"],
     "stops {:.3f} mm above a rock", README),
    # (a bound: the run's closest approach moves by 0.09 mm with a 1e-12 rad change of its start)
    ("quadruped_arm_reach's closest pair", lambda: 1e3 * task("quadruped_arm_reach").summary()["distance_min_m"],
     "passes a ball at 10.3 mm or more", README),
    ("the humanoid's hand", lambda: 1e3 * task("humanoid_reach").summary()["final_error"]["reach"],
     "to {:.2f} mm, its", README),
    ("the humanoid's contacts and CoM", lambda: (1e6 * humanoid_contacts()[0], 1e3 * humanoid_contacts()[1]),
     "within {:.1f} µm of their footholds, its CoM within {:.3f} mm", README),
]


@pytest.mark.slow
@pytest.mark.parametrize("what, value, text, page", FIGURES, ids=[f[0] for f in FIGURES])
def test_the_page_states_the_figure_as_measured_now(what, value, text, page):
    v = value()
    if "or more" in text:   # a bound the page states
        assert v >= float(text.split(" at ")[1].split()[0]) and text in page, (what, v)
        return
    shown = text.format(*v) if isinstance(v, tuple) else text.format(v)
    assert shown in page, f"{what}: the page should say {shown!r}"
