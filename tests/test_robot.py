"""Robots and rig files: shipped ones, a user's URDF + rig, and clear errors on bad rigs."""

import re
import shutil

import numpy as np
import pytest

import wbc
from wbc.base.errors import InputError, ModelError
from oracles import Kinematics
from wbc.core.robot import shipped_robots
from wbc.base.resources import shipped_dir


@pytest.mark.parametrize("name", ["titan8", "solo12", "go1", "anymal"])
def test_shipped_robot_knows_model_feet_cameras_and_stance(name):
    rob = wbc.load_robot(name)
    assert rob.model.joints[1].shortname() == "JointModelFreeFlyer"
    assert rob.n_feet == 4 and rob.n_joints == 12
    assert sorted(np.concatenate(rob.leg_joints).tolist()) == list(range(12))
    assert [c.name for c in rob.cameras] == ["left", "right"]
    # the two cameras are 0.1 m apart and look forward (+x of the base)
    left, right = rob.cameras
    assert np.linalg.norm(left.position - right.position) == pytest.approx(0.1)
    np.testing.assert_allclose(left.rotation[:, 2], [1, 0, 0])
    np.testing.assert_allclose(left.rotation.T @ left.rotation, np.eye(3), atol=1e-12)
    assert np.linalg.det(left.rotation) == pytest.approx(1.0)
    feet = Kinematics(rob).feet_world(rob.q_neutral)
    assert abs(feet[:, 2].mean()) < 1e-12  # standing on the ground
    assert np.all(rob.q_neutral[7:] >= rob.joint_lower) and np.all(rob.q_neutral[7:] <= rob.joint_upper)


def test_titan8_is_the_default_and_shipped():
    assert wbc.load_robot().name == "titan8"
    assert {"titan8", "solo12", "go1", "anymal"} <= set(shipped_robots())


def _user_robot(tmp_path, rig_text):
    shutil.copy(shipped_dir("robots") / "titan8.urdf", tmp_path / "mybot.urdf")
    (tmp_path / "mybot.toml").write_text(rig_text.replace('"titan8.urdf"', '"mybot.urdf"'))
    return tmp_path / "mybot.urdf"


def test_user_urdf_with_rig_loads_like_a_shipped_robot(tmp_path):
    text = (shipped_dir("robots") / "titan8.toml").read_text().replace('name = "titan8"', 'name = "mybot"').replace(
        '"titan8.urdf"', '"mybot.urdf"')
    urdf = _user_robot(tmp_path, text)
    for rob in (wbc.load_robot(str(urdf)), wbc.load_robot(str(tmp_path / "mybot.toml")),
                wbc.load_robot(str(urdf), rig=tmp_path / "mybot.toml")):
        assert rob.name == "mybot"
        np.testing.assert_allclose(rob.q_neutral, wbc.load_robot("titan8").q_neutral)


@pytest.mark.parametrize("edit, error, message", [
    (lambda t: t.replace('"LF_foot"', '"LF_toe"'), ModelError, "foot frame 'LF_toe' is not in the model"),
    (lambda t: t.replace('feet = ["LF_foot", "RF_foot", "LH_foot", "RH_foot"]', 'feet = ["LF_foot", "RF_foot"]'),
     ModelError, "expected at least 3 foot frames"),
    (lambda t: t.replace("fx = 280.0", "fx = -280.0"), InputError, "fx = -280.0: expected a number in (0, 1e+06] px"),
    (lambda t: t.replace("optical_axis", "optical_axes", 1), InputError, "did you mean 'optical_axis'"),
    (lambda t: t.replace("[neutral]", "[neutral]\nreference = 'standing'"), InputError, "neutral.reference"),
    (lambda t: t.replace("-1.9, 0.0, 0.5, -1.9]", "-1.9]"), InputError, "neutral.joints has 9 values"),
    (lambda t: t.replace("[[cameras]]", "[[camera]]"), InputError, "did you mean 'cameras'"),
    (lambda t: t + "\nextra = [", InputError, "not valid TOML"),
])
def test_bad_rig_files_give_one_line_errors(tmp_path, edit, error, message):
    text = (shipped_dir("robots") / "titan8.toml").read_text()
    urdf = _user_robot(tmp_path, edit(text))
    with pytest.raises(error, match=re.escape(message)) as info:
        wbc.load_robot(str(urdf))
    assert "\n" not in str(info.value)


def test_unknown_robot_and_urdf_without_rig(tmp_path):
    with pytest.raises(InputError, match="unknown robot 'titan9'.*titan8"):
        wbc.load_robot("titan9")
    shutil.copy(shipped_dir("robots") / "titan8.urdf", tmp_path / "lonely.urdf")
    alone = wbc.load_robot(str(tmp_path / "lonely.urdf"))   # without a rig: the URDF as it is, its root fixed
    assert not alone.floating and alone.n_joints == 12 and alone.n_feet == 0 and alone.cameras == ()
