"""`wbc rig URDF`: your own robot from a bare URDF to a passing `wbc sway`, and the rig keys it uses."""

import difflib
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from example_robot_data.robots_loader import getModelPath

import wbc
from wbc.base.errors import InputError, ModelError
from wbc.base.resources import shipped_dir
from wbc.app.rig import propose

ENV = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
ERD = Path(getModelPath("a1_description/urdf/a1.urdf")).resolve()   # .../share/example-robot-data/robots
A1 = ERD / "a1_description" / "urdf" / "a1.urdf"
HYQ = ERD / "hyq_description" / "robots" / "hyq_no_sensors.urdf"
STANDING_A1 = "joints = [0.0, 0.8, -1.6, 0.0, 0.8, -1.6, 0.0, 0.8, -1.6, 0.0, 0.8, -1.6]"


def wbc_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "wbc.app.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env=ENV, timeout=600)


def edited_lines(before: str, after: str) -> int:
    """Lines changed, added or removed from `before` to `after` (a changed line counts once)."""
    changes = [op for op in difflib.SequenceMatcher(None, before.splitlines(), after.splitlines()).get_opcodes()
               if op[0] != "equal"]
    return sum(max(i2 - i1, j2 - j1) for _, i1, i2, j1, j2 in changes)


def sway_verdict(rig: Path, out: Path) -> dict:
    proc = wbc_cli("sway", "--robot", str(rig), "--check", "--out", str(out))
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == 0, (proc.stderr, [c for c in summary["verdict"]["checks"] if not c["passed"]])
    return summary


@pytest.mark.slow
@pytest.mark.parametrize("urdf, feet", [
    (A1, ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]),
    (HYQ, ["lf_foot", "lh_foot", "rf_foot", "rh_foot"]),
])
def test_a_bare_example_robot_data_urdf_sways_with_the_rig_as_written(tmp_path, urdf, feet):
    proc = wbc_cli("rig", str(urdf), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rig = tmp_path / f"{urdf.stem}.toml"
    text = rig.read_text()
    cfg = tomllib.loads(text)
    assert cfg["feet"] == feet and cfg["neutral"] == {"reference": "standing"}
    assert Path(cfg["srdf"]).name.endswith(".srdf") and len(cfg["package_dirs"]) == 1
    # what `wbc rig` writes is a rig the one schema accepts, by an independent validator too
    from jsonschema import Draft202012Validator
    from wbc.core.robot import rig_json_schema
    assert [e.message for e in Draft202012Validator(rig_json_schema()).iter_errors(cfg)] == []
    for label in ("joint order of", "feet: " + ", ".join(feet), "wrote ", "next: wbc sway --robot"):
        assert label in proc.stdout
    summary = sway_verdict(rig, tmp_path / "out")    # 0 edited lines
    assert summary["verdict"]["passed"] and edited_lines(text, rig.read_text()) == 0


@pytest.mark.slow
def test_an_a1_urdf_alone_loads_without_its_meshes_and_needs_one_edited_line(tmp_path):
    shutil.copy(A1, tmp_path / "a1.urdf")   # no SRDF, no meshes beside it
    proc = wbc_cli("rig", "a1.urdf", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    notes = proc.stderr.strip().splitlines()     # the missing meshes: one note, not an error
    assert len(notes) == 1 and "mesh 'package://example-robot-data/robots/a1_description/meshes/trunk.dae' not " \
        "found: the kinematics are loaded and the view draws the robot as primitives" in notes[0], notes
    assert "note: no SRDF" in proc.stdout and "outside its limits" in proc.stdout
    rig = tmp_path / "a1.toml"
    written = rig.read_text()
    cfg = tomllib.loads(written)
    assert cfg["urdf"] == "a1.urdf" and "package_dirs" not in cfg    # inside the rig's folder: relative
    edited = re.sub(r"^joints = \[.*$", STANDING_A1, written, flags=re.M)
    assert edited_lines(written, edited) == 1
    rig.write_text(edited)
    sway_verdict(rig, tmp_path / "out")
    assert wbc.load_robot(str(rig)).visual_model.ngeoms > 12       # the primitives the view draws


def test_a_leg_the_law_would_damp_is_bent_in_the_proposed_pose(tmp_path):
    """anymal_c's URDF alone (no SRDF): at q = 0 its legs are straight to the law (s_min / s_max
    0.046 < leg_singular_rtol 0.1); the proposal bends every knee until none is, and says so."""
    urdf = ERD / "anymal_c_simple_description" / "urdf" / "anymal.urdf"
    shutil.copy(urdf, tmp_path / "anymal.urdf")
    proposal = propose(tmp_path / "anymal.urdf")
    bent = [n for n in proposal.notes if "near-singular at q = 0" in n and "knee is bent" in n]
    assert len(bent) == 4, proposal.notes
    rig = tmp_path / "anymal.toml"
    rig.write_text(proposal.toml(rig))
    rob = wbc.load_robot(str(rig))
    snap = wbc.core.kinematics.Kinematics(rob, 0).snapshot(rob.q_neutral, np.zeros((0, 3)))
    for cols, k in zip(rob.leg_joints, range(rob.n_feet)):
        s = np.linalg.svd(snap["J_rtheta"][3 * k:3 * k + 3, cols], compute_uv=False)
        assert s[-1] / s[0] >= 0.1


def test_one_camera_device_is_one_camera_and_the_frame_taken_is_named():
    """anymal_c's front depth camera has five frames: one camera, its colour optical frame."""
    proposal = propose(ERD / "anymal_c_simple_description" / "urdf" / "anymal.urdf")
    assert [c.name for c in proposal.cameras] == ["depth_camera_front", "wide_angle_camera_front"]
    assert proposal.cameras[0].frame == "depth_camera_front_color_optical_frame"
    assert any("camera 'depth_camera_front': took frame depth_camera_front_color_optical_frame of its 5 frames" in n
               for n in proposal.notes)


def test_the_shipped_urdfs_feet_are_found_in_their_rigs_order():
    for name in ("titan8", "hexapod"):
        shipped = tomllib.loads((shipped_dir("robots") / f"{name}.toml").read_text())
        proposal = propose(shipped_dir("robots") / f"{name}.urdf")
        assert sorted(proposal.feet) == sorted(shipped["feet"])
        assert [j.name for j in proposal.joints] == list(wbc.load_robot(name).model.names[2:])
        assert [j.index for j in proposal.joints] == list(range(len(proposal.joints)))
        assert proposal.reference is None and proposal.srdf is None


def test_only_the_lowest_leaf_of_each_leg_is_a_foot(tmp_path):
    """A toe frame 2 cm below each foot is the foot; a sensor on a thigh is never one."""
    text = (shipped_dir("robots") / "titan8.urdf").read_text()
    extra = "".join(
        f'<link name="{leg}_toe"/><joint name="{leg}_toe_fixed" type="fixed"><parent link="{leg}_foot"/>'
        f'<child link="{leg}_toe"/><origin xyz="0 0 -0.02"/></joint>'
        f'<link name="{leg}_sensor"/><joint name="{leg}_sensor_fixed" type="fixed"><parent link="{leg}_thigh"/>'
        f'<child link="{leg}_sensor"/><origin xyz="0 0 0"/></joint>' for leg in ("LF", "RF", "LH", "RH"))
    (tmp_path / "toes.urdf").write_text(text.replace("</robot>", extra + "</robot>"))
    proposal = propose(tmp_path / "toes.urdf")
    assert sorted(proposal.feet) == ["LF_toe", "LH_toe", "RF_toe", "RH_toe"]
    heights = dict(proposal.leaves)   # at the proposed pose (titan8's knees bent: straight at q = 0)
    assert heights["LF_toe"] < heights["LF_sensor"] - 0.1
    assert "LF_foot" not in heights   # a toe hangs below it: not a leaf


def test_a_forward_looking_optical_frame_becomes_the_camera(tmp_path):
    """ROS optical frame (z forward, y down) at (0.3, 0, 0.06) on the base; a downward one is left out."""
    text = (shipped_dir("robots") / "titan8.urdf").read_text()
    extra = ('<link name="front_camera_optical"/><joint name="front_cam" type="fixed"><parent link="base_link"/>'
             '<child link="front_camera_optical"/><origin xyz="0.3 0 0.06" rpy="-1.5707963267948966 0 '
             '-1.5707963267948966"/></joint>'
             '<link name="down_camera_optical"/><joint name="down_cam" type="fixed"><parent link="base_link"/>'
             '<child link="down_camera_optical"/><origin xyz="0 0 -0.05" rpy="3.141592653589793 0 0"/></joint>')
    urdf = tmp_path / "cam.urdf"
    urdf.write_text(text.replace("</robot>", extra + "</robot>"))
    proposal = propose(urdf)
    [cam] = proposal.cameras
    assert cam.frame == "front_camera_optical"
    np.testing.assert_allclose(cam.position, [0.3, 0, 0.06], atol=1e-12)
    np.testing.assert_allclose(cam.optical_axis, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(cam.image_down, [0, 0, -1], atol=1e-12)
    assert any("down_camera_optical" in n for n in proposal.notes)
    rig = tmp_path / "cam.toml"
    rig.write_text(proposal.toml(rig))
    rob = wbc.load_robot(str(rig))
    np.testing.assert_allclose(rob.cameras[0].rotation, np.column_stack(([0, -1, 0], [0, 0, -1], [1, 0, 0])),
                               atol=1e-12)


def test_rig_refuses_to_overwrite_and_names_bad_feet(tmp_path):
    urdf = shipped_dir("robots") / "titan8.urdf"
    (tmp_path / "titan8.toml").write_text("# mine\n")
    proc = wbc_cli("rig", str(urdf), cwd=tmp_path)
    assert proc.returncode == 2 and "titan8.toml exists" in proc.stderr
    assert (tmp_path / "titan8.toml").read_text() == "# mine\n"
    proc = wbc_cli("rig", str(urdf), "--feet", "LF_foot,RF_foot,LH_fot", "--out", "x.toml", cwd=tmp_path)
    assert proc.returncode == 2 and "'LH_fot' is not a frame" in proc.stderr and "did you mean 'LH_foot'?" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.toml").exists()
    proc = wbc_cli("rig", str(urdf), "--force", "--feet", "LF_foot,RF_foot,LH_foot", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert tomllib.loads((tmp_path / "titan8.toml").read_text())["feet"] == ["LF_foot", "RF_foot", "LH_foot"]


def _titan8_rig(tmp_path, edit) -> Path:
    shutil.copy(shipped_dir("robots") / "titan8.urdf", tmp_path / "titan8.urdf")
    (tmp_path / "rig.toml").write_text(edit((shipped_dir("robots") / "titan8.toml").read_text()))
    return tmp_path / "rig.toml"


def test_srdf_reference_poses_in_a_rig(tmp_path):
    srdf = ('<robot name="titan8"><group_state name="crouch" group="all">'
            + "".join(f'<joint name="{leg}_{j}" value="{v}"/>' for leg in ("LF", "RF", "LH", "RH")
                      for j, v in (("hip_yaw", 0.1), ("hip_pitch", 0.6), ("knee", -1.8)))
            + "</group_state></robot>")
    (tmp_path / "titan8.srdf").write_text(srdf)
    rig = _titan8_rig(tmp_path, lambda t: t.replace('urdf = "titan8.urdf"', 'urdf = "titan8.urdf"\nsrdf = "titan8.srdf"')
                      .replace("joints = [", 'reference = "crouch"\n# joints = ['))
    rob = wbc.load_robot(str(rig))
    np.testing.assert_allclose(rob.q_neutral[7:10], [0.1, 0.6, -1.8])
    rig.write_text(rig.read_text().replace('reference = "crouch"', 'reference = "crouhc"'))
    with pytest.raises(InputError, match="neutral.reference = 'crouhc': no such reference pose; did you mean 'crouch'"):
        wbc.load_robot(str(rig))


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("joints = [", 'reference = "standing"\n# joints = ['),
     "the model has no reference poses (expected srdf = FILE in the rig, or neutral.joints)"),
    (lambda t: t.replace('urdf = "titan8.urdf"', 'urdf = "titan8.urdf"\npackage_dirs = ["nowhere"]'),
     "package_dirs entry 'nowhere': no such folder"),
    (lambda t: t.replace('urdf = "titan8.urdf"', 'urdf = "titan8.urdf"\nsrdf = "none.srdf"'),
     "srdf = 'none.srdf': no such file"),
    (lambda t: t.replace('"LF_foot"', '"LF_fot"'), "foot frame 'LF_fot' is not in the model"),
    (lambda t: t.replace('urdf = "titan8.urdf"', 'example_robot_data = "solo21"'),
     "example_robot_data = 'solo21' is not a robot that example-robot-data knows; did you mean 'solo12'?"),
])
def test_bad_rig_names_get_a_one_line_error(tmp_path, edit, message):
    rig = _titan8_rig(tmp_path, edit)
    with pytest.raises((InputError, ModelError), match=re.escape(message)) as info:
        wbc.load_robot(str(rig))
    assert "\n" not in str(info.value)
    if "LF_fot" in message:
        assert "did you mean 'LF_foot'?" in str(info.value)


def test_a_rig_naming_another_urdf_than_the_one_given_is_refused(tmp_path):
    rig = _titan8_rig(tmp_path, lambda t: t)
    shutil.copy(shipped_dir("robots") / "titan8.urdf", tmp_path / "other.urdf")
    with pytest.raises(InputError, match="urdf = 'titan8.urdf' names another model than"):
        wbc.load_robot(str(tmp_path / "other.urdf"), rig=rig)
    assert wbc.load_robot(str(tmp_path / "titan8.urdf"), rig=rig).name == "titan8"


def test_unknown_robot_name_gets_a_suggestion():
    with pytest.raises(InputError, match=r"unknown robot 'titan9'; did you mean 'titan8'\?"):
        wbc.load_robot("titan9")


@pytest.mark.slow
@pytest.mark.parametrize("urdf, passes", [
    ("anymal_c_simple_description/urdf/anymal.urdf", True), ("go2_description/urdf/go2.urdf", True),
    ("b1_description/urdf/b1.urdf", True), ("b1_description/urdf/b1-z1.urdf", True),
    ("solo_description/robots/solo.urdf", False)])
def test_example_robot_data_quadrupeds_get_a_rig_that_sways_or_none_and_one_line(tmp_path, urdf, passes):
    """As written by `wbc rig`, 0 edited lines: the rig passes `wbc sway --check` (b1-z1 carries its
    7-joint arm: joints of no leg, held still by the law's minimum norm); solo8's two-joint legs get
    no rig and one line saying why."""
    proc = wbc_cli("rig", str(ERD / urdf), "--out", "rig.toml", cwd=tmp_path)
    if not passes:
        assert proc.returncode == 2 and not (tmp_path / "rig.toml").exists() and list(tmp_path.iterdir()) == []
        assert "rig.toml: not written, the rig would not load: foot 'FL_FOOT' is moved by 2 joint velocities" \
            in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        return
    assert proc.returncode == 0, proc.stderr
    summary = sway_verdict(tmp_path / "rig.toml", tmp_path / "out")
    assert summary["verdict"]["passed"] and summary["damped_steps"] == 0
