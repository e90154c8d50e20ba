"""Nothing the law uses comes from the simulated world's truth (issue 34, B).

The true target points are moved by 0.3 m everywhere except where they pass through a camera
(the projection that makes the image is given the true points back, bitwise): the depths taught
at the start, the estimators' first image Jacobian, the depth fallbacks and the log's truth all
see the moved points, the images do not. The law's commands must not change by one bit. A
change of one encoder, which the law does read, must change them (the test can see).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import wbc

from wbc.core.kinematics import Kinematics
from wbc.lab import plant as plant_module
from wbc.lab.plant import Odometry, PlantSettings
from wbc.lab.scenario import load_scenario, shipped_scenarios
from wbc.lab.sim import Simulation, run, make_plant

DELTA = np.array([0.3, -0.2, 0.1])   # m, the true targets' offset wherever no camera looks at them

def commands(robot, scenario, monkeypatch=None, encoder=None):
    """Every step's u of the scenario's run stepped in Python (an observer forces it), with the true
    targets moved off their images (monkeypatch given) or one encoder offset (encoder given)."""
    if monkeypatch is not None:
        moved: dict[bytes, np.ndarray] = {}
        target, image = Simulation.target, Kinematics.image

        def moved_target(self, t):
            true = target(self, t)
            out = true + DELTA
            moved[out.tobytes()] = true
            return out

        def true_image(self, q, points):
            points = np.ascontiguousarray(points, float)
            return image(self, q, moved.get(points.tobytes(), points))

        monkeypatch.setattr(Simulation, "target", moved_target)
        monkeypatch.setattr(Kinematics, "image", true_image)
    if encoder is not None:
        read = plant_module.Encoders.read
        monkeypatch = pytest.MonkeyPatch()
        monkeypatch.setattr(plant_module.Encoders, "read", lambda self, joints: read(self, joints) + encoder)
    us = []
    try:
        run(robot, scenario, observe=lambda k, step: us.append(step.u.copy()), ignore_inequalities=True)
    finally:
        if encoder is not None:
            monkeypatch.undo()
    return np.array(us)

SERVO = [s for s in shipped_scenarios("servo")]

@pytest.mark.parametrize("name", SERVO)
def test_no_shipped_scenario_reads_the_true_targets(name, monkeypatch):
    """Every shipped sway scenario on the kinematic plant (1 s, 31 steps): u bitwise the same."""
    sc = load_scenario(name).with_duration(1.0)
    robot = wbc.load_robot(sc.robot)
    want = commands(robot, sc)
    got = commands(robot, sc, monkeypatch)
    assert got.shape == want.shape and np.array_equal(got, want), np.abs(got - want).max()

@pytest.mark.slow
@pytest.mark.parametrize("name", [s for s in SERVO if not load_scenario(s).faults.foot_slides])
def test_the_mujoco_plant_reads_no_true_target(name, monkeypatch):
    """The same on MuJoCo (0.3 s; a push that displaces a foot is the kinematic plant's only)."""
    sc = load_scenario(name).with_duration(0.3).with_plant("mujoco")
    robot = wbc.load_robot(sc.robot)
    want = commands(robot, sc)
    with monkeypatch.context() as m:
        assert np.array_equal(commands(robot, sc, m), want)


def test_rendered_cameras_read_no_true_target(osmesa, monkeypatch):
    """The paper's sway from MuJoCo's rendered pixels (0.1 s): u bitwise the same."""
    sc = load_scenario("sway_horizontal").with_duration(0.1).with_camera("rendered")
    robot = wbc.load_robot(sc.robot)
    want = commands(robot, sc)
    assert np.array_equal(commands(robot, sc, monkeypatch), want)

def test_the_test_sees_a_change_of_one_encoder():
    sc = load_scenario("sway_horizontal").with_duration(0.3)
    robot = wbc.load_robot(sc.robot)
    offset = np.zeros(robot.n_joints)
    offset[4] = 1e-3
    sc = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, encoder_resolution_rad=1e-9))  # read encoders
    assert not np.array_equal(commands(robot, sc), commands(robot, sc, encoder=offset))

def test_odometry_on_mujoco_reads_the_encoders_not_the_true_base():
    """Exact encoders on the MuJoCo plant: moving the true base (joints unchanged) leaves the law's
    configuration bitwise as it was (its base comes from its joints and footholds)."""
    robot = wbc.load_robot("titan8")
    settings = dataclasses.replace(PlantSettings(), type="mujoco")
    plant = make_plant(robot, settings)
    odometry = Odometry(robot, plant, settings)
    holds = plant.footholds.copy()
    before = odometry.measure(holds).q.copy()
    plant.data.qpos[:3] += [0.01, -0.02, 0.005]
    assert np.array_equal(odometry.measure(holds).q, before)
