"""Scenarios that extend others: merged table by table, never inheriting a name; bad chains refused."""

import numpy as np
import pytest

from wbc.base.errors import InputError
from wbc.lab.motion import RotationMotion
from wbc.lab.scenario import load_scenario


def test_an_extending_scenario_changes_only_what_it_says(tmp_path):
    (tmp_path / "mine.toml").write_text('extends = "sway_horizontal"\nname = "mine"\n'
                                        "[tasks.vision]\ngain = 4.0\n[motion]\namplitude = 0.02\n")
    base, mine = load_scenario(), load_scenario(tmp_path / "mine.toml")
    assert mine.name == "mine" and mine.description == ""          # a base's name is its own
    assert mine.gain("image_points") == 4.0 and mine.gain("stance_distances") == base.gain("stance_distances")
    assert mine.motion.amplitude == 0.02 and mine.motion.segment == base.motion.segment
    assert mine.stack.find("image_points").kind == "image_points"   # the task keeps its type
    np.testing.assert_array_equal(mine.target_points, base.target_points)
    assert mine.dt == base.dt and mine.latency_frames == base.latency_frames


def test_a_motion_of_another_type_replaces_the_bases(tmp_path):
    (tmp_path / "turn.toml").write_text('extends = "sway_horizontal"\n[motion]\ntype = "rotation"\n'
                                        "angle = 0.1\nperiod = 2.0\n")
    turn = load_scenario(tmp_path / "turn.toml")
    # one rule, as with_motion's: a file that sets a motion runs for the motion's duration ...
    assert isinstance(turn.motion, RotationMotion) and turn.duration == 2.0
    assert load_scenario().with_motion(turn.motion).duration == 2.0
    (tmp_path / "long.toml").write_text('extends = "turn.toml"\n[timing]\nduration = 5.0\n')
    assert load_scenario(tmp_path / "long.toml").duration == 5.0   # ... unless its own [timing] says otherwise


def test_chains_and_files_relative_to_the_extending_one(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "sway_noisy"\nname = "a"\n[feedforward]\nenabled = true\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\nname = "b"\n[timing]\nduration = 2.0\n')
    b = load_scenario(tmp_path / "b.toml")
    assert b.name == "b" and b.feedforward.enabled and b.sensing.noise_px == 1.0 and b.duration == 2.0


@pytest.mark.parametrize("files, message", [
    ({"a.toml": 'extends = "b.toml"\n', "b.toml": 'extends = "a.toml"\n'}, "extends = 'a.toml': a cycle through"),
    ({"a.toml": 'extends = "sway_horizntal"\n'}, "unknown scenario 'sway_horizntal'; did you mean 'sway_horizontal'?"),
    ({"a.toml": "extends = 3\n"}, "extends = 3: expected a scenario name or file"),
    ({"a.toml": 'extends = "sway_horizontal"\n[feedforward]\nenabeld = true\n'}, "unknown key 'enabeld'; did you mean 'enabled'?"),
])
def test_bad_extends_are_one_line_errors(tmp_path, files, message):
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=message.replace("?", r"\?").replace("(", r"\(")) as info:
        load_scenario(tmp_path / "a.toml")
    assert "\n" not in str(info.value)


def test_every_shipped_feedforward_scenario_is_its_base_with_feedforward():
    for name in ("sway_feedforward", "sway_noisy_feedforward", "sway_vertical_feedforward",
                 "yaw_rotation_feedforward", "approach_feedforward"):
        ff = load_scenario(name)
        base = load_scenario(name.replace("_feedforward", "") if name != "sway_feedforward" else "sway_horizontal")
        assert ff.feedforward.enabled and not base.feedforward.enabled
        assert repr(ff.motion) == repr(base.motion)
        assert ff.sensing == base.sensing and ff.duration == base.duration
