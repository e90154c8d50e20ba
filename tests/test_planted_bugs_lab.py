"""Direct tests for one-line bugs planted in the newest code that the suite let through (issue 34,
D10): each pins one behaviour with its own check."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import wbc
from wbc.lab.log import cone_use
from wbc.lab.plant import Encoders, PlantSettings, check_fall
from wbc.lab.verdict import PLANT_DEFAULTS, Expect, verdict


def _plant(feet: np.ndarray, base_z: float = 0.3):
    """What check_fall reads of a plant: its feet, its q (the base's pose) and the foot names."""
    q = np.zeros(7)
    q[2], q[6] = base_z, 1.0
    return SimpleNamespace(feet=feet, q=q, robot=SimpleNamespace(foot_frames=["a", "b", "c", "d"]))


def test_a_foot_lift_is_judged_against_the_lift_bound_not_the_slide_bound():
    settings = PlantSettings()
    assert settings.foot_lift_max_m == 0.02 and settings.foot_slide_max_m > 0.03
    original = np.array([[0.2, 0.1, 0.0], [0.2, -0.1, 0.0], [-0.2, 0.1, 0.0], [-0.2, -0.1, 0.0]])
    lifted = original.copy()
    lifted[2, 2] = 0.03                                     # 30 mm: past 20 mm, within the slide's bound
    reason = check_fall(_plant(lifted), settings, original, 0.0, 0.3, set())
    assert reason is not None and reason.startswith("foot lift: foot 2 (c) 30.0 mm") and "20.0 mm" in reason
    lifted[2, 2] = 0.019
    assert check_fall(_plant(lifted), settings, original, 0.0, 0.3, set()) is None


def test_encoders_round_to_their_resolution():
    enc = Encoders(replace(PlantSettings(), encoder_resolution_rad=0.01))
    got = enc.read(np.array([0.0151, 0.0149, -0.0049, -0.0051]))
    np.testing.assert_allclose(got, [0.02, 0.01, 0.0, -0.01], rtol=0, atol=1e-15)   # floor: 0.01, 0.01, -0.01, -0.01


def test_the_mujoco_plant_gets_its_own_default_bounds_and_a_scenarios_own_stay():
    mujoco = Expect().on_plant("mujoco")
    assert mujoco.foot_slip_max_m == PLANT_DEFAULTS["mujoco"]["foot_slip_max_m"] == 2e-3
    assert mujoco.friction_cone_max == 0.5
    kinematic = Expect().on_plant("kinematic")
    assert kinematic.foot_slip_max_m == 1e-3 and kinematic.friction_cone_max is None
    own = replace(Expect(), foot_slip_max_m=5e-3, given=frozenset({"foot_slip_max_m"})).on_plant("mujoco")
    assert own.foot_slip_max_m == 5e-3 and own.friction_cone_max == 0.5


def test_a_lifted_foot_fails_the_default_verdict():
    assert Expect().foot_lift_steps_max == 0
    summary = {"stop_reason": "completed", "all_finite": True, "stance_error_max_m": 0.0, "foot_slip_max_m": 0.0,
               "u_over_limit_max": 0.0, "foot_lift_steps": 1, "peak_ratio": 0.1, "levels": []}
    checks = {c["figure"]: c["passed"] for c in verdict(summary, Expect())["checks"]}
    assert checks["foot_lift_steps_max"] is False
    summary["foot_lift_steps"] = 0
    assert verdict(summary, Expect())["passed"]


def test_cone_use_is_the_tangential_over_mu_times_the_normal_force():
    forces = np.array([[[3.0, 4.0, 10.0], [0.0, 0.0, 0.0], [1.0, 0.0, -2.0]]])   # N: loaded, unloaded, pulling
    use = cone_use(forces, 0.8)
    assert use[0, 0] == pytest.approx(5.0 / (0.8 * 10.0), rel=1e-15)
    assert np.isnan(use[0, 1]) and np.isnan(use[0, 2])


def test_the_detector_refuses_a_dot_with_a_hole():
    """A dot of the first colour, full: measured at its centre; the same dot with a hole (a ring,
    as a dot half hidden behind a thin bar would be): refused (the fill test)."""
    from wbc.lab.render import PALETTE, detect

    h = w = 64
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.hypot(xx + 0.5 - 30.0, yy + 0.5 - 34.0)
    colour = (PALETTE[0] * 255).astype(np.uint8)
    image = np.full((h, w, 3), 255, np.uint8)
    image[r <= 8.0] = colour
    np.testing.assert_allclose(detect(image, 1)[0], [30.0, 34.0], atol=0.05)
    image[r <= 5.0] = 255                                    # the hole
    assert np.all(np.isnan(detect(image, 1)[0]))


def test_a_sole_stands_in_its_foot_frame_even_a_turned_one():
    """Flat feet on foot frames turned 90 deg about z from their joints' axes: each sole point is
    placed in the foot frame (Pinocchio's oMf of the foot acting on it), not in the joint's axes."""
    talos = wbc.load_robot("talos")
    model = pin.Model(talos.model)
    turn = pin.SE3(pin.utils.rotate("z", np.pi / 2), np.zeros(3))
    for side in ("left", "right"):
        fid = model.getFrameId(f"{side}_sole_link")
        frame = model.frames[fid]
        model.addFrame(pin.Frame(f"{side}_turned", frame.parentJoint, fid, frame.placement * turn,
                                 pin.FrameType.OP_FRAME))
    sole = [[0.10, 0.05, 0.0], [0.10, -0.05, 0.0], [-0.10, 0.0, 0.0]]
    rob = wbc.robot_from_model(model, "turned", q=talos.q_neutral, feet=["left_turned", "right_turned"], sole=sole)
    data = rob.model.createData()
    pin.framesForwardKinematics(rob.model, data, rob.q_neutral)
    for side in ("left", "right"):
        foot = data.oMf[rob.model.getFrameId(f"{side}_turned")]
        for k, point in enumerate(sole):
            got = data.oMf[rob.model.getFrameId(f"{side}_turned_sole{k}")].translation
            np.testing.assert_allclose(got, foot.act(np.array(point)), rtol=0, atol=1e-12)


def _with_cameras(rob, cameras):
    return replace(rob, cameras=tuple(cameras))


def test_a_point_is_triangulated_on_the_widest_camera_pair():
    """Three cameras: left, right (0.1 m apart) and a third 1 mm from the left. The narrowest
    pair's parallax at 1 m (~1 mrad) is below the bound, the widest's (~0.1 rad) far above:
    every point triangulates, exactly (the narrowest pair would call them parallel)."""
    from wbc.core.depth import MIN_PARALLAX_RAD, PointsFromPixels
    from wbc.core.kinematics import Kinematics

    titan8 = wbc.load_robot("titan8")
    left = titan8.cameras[0]
    third = replace(left, name="beside", position=np.asarray(left.position) + np.array([0.0, 0.001, 0.0]))
    rob = _with_cameras(titan8, [*titan8.cameras, third])
    q = rob.q_neutral
    kin = Kinematics(rob, 3)
    pose = rob.camera_poses(q)[0]
    points = pose.translation + np.array([[0.05, 0.02, 1.0], [-0.05, 0.0, 1.1], [0.0, -0.04, 0.9]]) @ pose.rotation.T
    x = kin.image(q, points)
    assert np.all(np.isfinite(x)) and 0.001 / 1.0 < MIN_PARALLAX_RAD < 0.1 / 1.1
    law = PointsFromPixels(rob, 3, "triangulated")
    np.testing.assert_allclose(law.points(q, x), points, rtol=0, atol=1e-9)
    assert law.fallbacks == {}


def test_the_image_bottom_edge_is_the_cameras_height():
    """A 320 x 240 camera: a feature at v = 250 px (inside the width, past the height) is out of
    the image, one at u = 250 px, v = 100 px in."""
    from wbc.lab.sensing import Camera, SensingModel

    titan8 = wbc.load_robot("titan8")
    wide_image = replace(titan8.cameras[0].intrinsics, width=320, height=240, cx=160.0, cy=120.0)
    rob = _with_cameras(titan8, [replace(c, intrinsics=wide_image) for c in titan8.cameras])
    cam = Camera(SensingModel(), rob, 1)
    got = cam.take(0.0, np.array([160.0, 250.0, 250.0, 100.0]))   # left: past the bottom; right: inside
    assert np.all(np.isnan(got[:2])) and np.array_equal(got[2:], [250.0, 100.0])
