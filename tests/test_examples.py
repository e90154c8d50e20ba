"""Every script of examples/ runs as a user would run it (a fresh process, a folder of its own)
and prints what its docstring says."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).parent.parent / "examples"
EXPECT = {
    "sway.py": [r"peak ratio controlled / not moving: 0\.0[0-9]{3}", r"wrote .*fig4\.png"],
    "custom_stack.py": [r"hqp     : max \|u\| 0\.200 rad/s \(bound 0\.2\)", r"analytic: max \|u\| 0\.3"],
    "python_task.py": [r"base height 0\.1505 -> 0\.140[0-9] m \(asked 0\.1405\)"],
    "plot_run.py": [r"SavedRun\(titan8, sway_horizontal, hqp: 62 steps, completed\)", r"wrote .*levels\.png"],
    "control_loop.py": [r"largest feature error [0-4]\.[0-9]{2} px \([1-9][0-9]\.[0-9]{2} px standing still\), largest \|u\| 0\.[0-4][0-9]{2} rad/s",
                         r"State\(titan8 at t = 6\.600 s", r"wrote .*loop\.npz"],
    "own_robot.py": [r"feet: lf_foot, lh_foot, rf_foot, rh_foot \| neutral pose: standing",
                     r"Robot\(hyq: 12 joints", r"verdict passed", r"wrote .*hyq\.toml"],
    "uncalibrated_loop.py": [r"J_xp error at the end: the model's 1[0-9]{2}\.[0-9]%, the estimate's [0-9]\.[0-9]% \([1-9][0-9] updates\)",
                             r"largest feature error after 2 s: 0\.[0-4][0-9] px estimated and fed forward, [2-9]\.[0-9]{2} px with the wrong model alone",
                             r"wrote .*uncalibrated\.npz"],
    "level_body.py": [r"the body's largest tilt 0\.000[0-9] deg \(0\.[3-9][0-9]{2} deg without the level\), its height "
                      r"within 0\.00[0-9] mm", r"level \(frame_task\) \+ height \(base_height\) 214/214"],
    "moving_target.py": [r"peak error 1\.[0-9]{2} px controlled, 9\.[0-9]{2} px with the robot still", r"wrote .*fig4\.png"],
    "arm_obstacle.py": [r"Robot\(panda_collision: 9 joints, fixed base\), 85 pairs watched",
                        r"closest: panda_hand_capsule_0 - ball [0-9]+\.[0-9]{2} mm",
                        r"closest pair over the run: 5\.[0-9]{3} mm \(kept at 5 mm\); hand \(frame_task\) met"],
    "humanoid.py": [r"Robot\(talos: 32 joints, feet left_sole_link_sole0, .*, no camera\)",
                    r"hand 0\.[0-9]{2} mm from its target; centre of mass within 0\.0[0-9]{2} mm of where it stood",
                    r"feet \(fixed_feet\) met, com \(com_position\) met"],
    "arm_reach.py": [r"Robot\(panda: 9 joints, fixed base\)", r"hand error after 3 s: 0\.0[0-9]{3} mm, 0\.0[0-9]{3} deg",
                     r"hand \(frame_task\) met, fingers \(posture\) met"],
}


def test_every_example_is_checked():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(EXPECT)


@pytest.mark.parametrize("name", sorted(EXPECT))
def test_the_example_runs(name, tmp_path):
    done = subprocess.run([sys.executable, str(EXAMPLES / name), str(tmp_path / "out")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    for pattern in EXPECT[name]:
        assert re.search(pattern, done.stdout), (pattern, done.stdout)


def test_the_readme_snippet_runs_verbatim():
    text = (Path(__file__).parent.parent / "README.md").read_text()
    section = text[text.index("## Examples (examples/)"):]
    code = section[section.index("```python\n") + len("```python\n"):section.index("```\n", section.index("```python"))]
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert 0.0 < float(done.stdout.strip()) < 0.15     # the sway's bar, under velocity limits too
