"""Bad input anywhere a user gives it: one line naming the culprit, exit status 2, no traceback;
and a fuzz test of scenario files: a run or a clean error, never a traceback."""

import copy
import io
import os
import subprocess
import sys
import tomllib
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, example, given, settings, strategies as st

from wbc.app.cli import main
from wbc.base.resources import shipped_dir

ROOT = Path(__file__).parents[1]
SCENARIO = tomllib.loads((shipped_dir("tasks") / "sway_horizontal.toml").read_text())
RIG = (shipped_dir("robots") / "titan8.toml").read_text()


def scenario_with(edit) -> dict:
    data = copy.deepcopy(SCENARIO)
    edit(data)
    return data


def setter(path, value):
    def edit(data):
        node = data
        for key in path[:-1]:
            node = node.setdefault(key, {})
        node[path[-1]] = value
    return edit


def deleter(path):
    def edit(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return edit


# (name, how to make the input, extra CLI args, what the message must contain)
SCENARIO_CASES = [
    ("unknown top-level key", setter(["timeing"], {"dt": 0.03}), "unknown key 'timeing'; did you mean 'timing'?"),
    ("unknown timing key", setter(["timing", "dtt"], 0.03), "unknown key 'dtt'; did you mean 'dt'?"),
    ("dt zero", setter(["timing", "dt"], 0.0), "timing.dt = 0.0: expected a number in [1e-05, 1] s"),
    ("dt negative", setter(["timing", "dt"], -0.033), "timing.dt = -0.033: expected a number in [1e-05, 1] s"),
    ("dt a string", setter(["timing", "dt"], "fast"), "timing.dt = 'fast': expected a finite number"),
    ("duration nan", setter(["timing", "duration"], float("nan")), "timing.duration = nan: expected a finite number"),
    ("latency too long", setter(["timing", "latency_frames"], 50), "latency_frames = 50: expected 0 .. 10 frames"),
    ("latency not whole", setter(["timing", "latency_frames"], 1.5), "latency_frames = 1.5: expected an integer"),
    ("negative gain", setter(["tasks", "vision", "gain"], -10.0), "tasks.vision.gain = -10.0: expected a number in (0, 10000] 1/s"),
    ("zero gain", setter(["tasks", "stance", "gain"], 0), "tasks.stance.gain = 0: expected a number in (0, 10000] 1/s"),
    ("empty stack", setter(["stack", "levels"], []), "expected a non-empty array of levels"),
    ("no stack", deleter(["stack"]), "missing key 'stack'"),
    ("level names no task", setter(["stack", "levels"], [["stance"], ["vison"]]), "no task named 'vison'; did you mean 'vision'?"),
    ("unknown task type", setter(["tasks", "vision", "type"], "image_point"), "did you mean 'image_points'?"),
    ("target at distance 0", setter(["target", "distance"], 0.0), "target.distance = 0.0: expected a number in (0, 100] m"),
    ("target points wrong shape", setter(["target", "points"], [[0.0, 0.1, 0.2]]), "target.points"),
    ("segment zero", setter(["motion", "segment"], 0.0), "motion.segment = 0.0: expected a number in (0, 1e+06] s"),
    ("direction zero", setter(["motion", "direction"], [0.0, 0.0, 0.0]), "motion.direction = [0.0, 0.0, 0.0]: expected a non-zero vector"),
    ("dropout above 1", setter(["sensing", "dropout"], 1.5), "sensing.dropout = 1.5: expected a probability in [0, 1]"),
    ("negative noise", setter(["sensing", "noise_px"], -1.0), "sensing.noise_px = -1.0: expected a number in [0, 1000] px"),
    ("loss interval reversed", setter(["sensing", "target_lost"], [[5.0, 4.0]]), "expected [start, end] in s with start < end"),
    ("focal scale zero", setter(["faults", "focal_scale"], 0.0), "faults.focal_scale = 0.0: expected a number in (0, 100]"),
    ("sliding foot that does not exist", setter(["faults", "foot_slides"], [{"time": 1.0, "foot": 9, "offset": [0.003, 0, 0]}]),
     "foot 9 does not exist on titan8"),
    # (a law camera turned 180 deg is no bad input any more: the law sets up from its first image
    # alone, which its turned cameras explain by a target behind the robot; that is its belief)
    ("inf in the motion", setter(["motion", "amplitude"], float("inf")), "motion.amplitude = inf: expected a finite number"),
    ("camera not in the rig", setter(["tasks", "vision", "cameras"], ["middle"]), "camera 'middle' is not in the rig"),
    # issue 10: sizes and numbers past any physical range
    ("dt 1e-300", setter(["timing", "dt"], 1e-300), "timing.dt = 1e-300: expected a number in [1e-05, 1] s"),
    ("dt from the fuzzer", setter(["timing", "dt"], 5.6e-142), "timing.dt = 5.6e-142: expected a number in [1e-05, 1] s"),
    ("duration 1e300", setter(["timing", "duration"], 1e300), "timing.duration = 1e+300: expected a number in (0, 1e+06] s"),
    ("latency one too many", setter(["timing", "latency_frames"], 11), "latency_frames = 11: expected 0 .. 10 frames"),
    ("amplitude 1e300", setter(["motion", "amplitude"], 1e300), "motion.amplitude = 1e+300: expected a number in [0, 10] m"),
    ("pattern 1e300", setter(["motion", "pattern"], [1.0, 1e300]), "motion.pattern = [1.0, 1e+300]: expected numbers in [-100, 100]"),
    ("gain 1e300", setter(["tasks", "vision", "gain"], 1e300), "tasks.vision.gain = 1e+300: expected a number in (0, 10000] 1/s"),
    ("noise 1e300", setter(["sensing", "noise_px"], 1e300), "sensing.noise_px = 1e+300: expected a number in [0, 1000] px"),
    ("image task without cameras", setter(["tasks", "vision", "cameras"], []), "tasks.vision.cameras = []: expected at least one camera"),
    ("image task without points", setter(["tasks", "vision", "points"], []), "tasks.vision.points = []: expected at least one point"),
    ("rank_rtol 2", setter(["numerics", "rank_rtol"], 2.0), "numerics.rank_rtol = 2.0: expected a number in (0, 0.5]"),
    ("unknown expect key", setter(["expect", "stance"], 1.0), "expect: unknown key 'stance'"),
    ("plant switch not a bool", setter(["plant", "velocity_saturation"], 1), "plant.velocity_saturation = 1: expected true or false"),
    # the physics plant and the pixels
    ("unknown plant", setter(["plant", "type"], "bullet"), "plant.type = 'bullet': expected one of kinematic, mujoco"),
    ("physics step 1 s", setter(["plant", "physics_dt"], 1.0), "plant.physics_dt = 1.0: expected a number in [1e-05, 0.01] s"),
    ("friction 0", setter(["plant", "friction"], 0.0), "plant.friction = 0.0: expected a number in [0.01, 10]"),
    ("servo gain nan", setter(["plant", "kp"], float("nan")), "plant.kp = nan: expected a finite number"),
    ("unknown depth policy", setter(["vision", "depth"], "stereo"),
     'vision.depth = \'stereo\': expected "triangulated", "desired" or a depth in m in (0, 1000]'),
    ("depth -1 m", setter(["vision", "depth"], -1.0), "vision.depth = -1.0: expected"),
    ("unknown camera kind", setter(["sensing", "camera"], "raytraced"),
     "sensing.camera = 'raytraced': expected one of projected, rendered"),
    ("frame period 0", setter(["sensing", "frame_period"], 0.0), "sensing.frame_period = 0.0: expected a number in (0, 10] s"),
    # hardening, second round: input errors that were internal errors, unbounded sizes
    ("motion a number", setter(["motion"], 3), "motion = 3: expected a table"),
    ("motion a string", setter(["motion"], "sway"), "motion = 'sway': expected a table"),
    ("forgetting 1e-300", setter(["estimation"], {"method": "rls", "forgetting": 1e-300}),
     "estimation.forgetting = 1e-300: expected a number in [0.5, 1]"),
    ("1000 target points", setter(["target", "points"], [[0.0001 * i, 0.0] for i in range(1000)]),
     "1000 target points: expected 1 .. 300 per camera"),
    ("spline waypoints 1e-12 s apart", setter(["motion"], {"type": "spline", "times": [1.0, 1.0 + 1e-12],
                                                         "waypoints": [[0.0, 0.05, 0.0], [0.0, -0.05, 0.0]]}),
     "in steps of at least 0.01 s"),
]


def cli(*args):
    """main() in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def check_clean(code, err, want_code, message):
    assert code == want_code, err
    assert message in err, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("name, edit, message", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_bad_scenario(tmp_path, name, edit, message):
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(scenario_with(edit)))
    code, out, err = cli("sway", "--scenario", str(path), "--out", str(tmp_path / "out"), "--duration", "0.2")
    check_clean(code, err, 2, message)
    assert not (tmp_path / "out" / "run.npz").exists()


TITAN8_URDF = (shipped_dir("robots") / "titan8.urdf").read_text()
URDF_EDITS = {   # named edits of titan8's URDF (its first joint)
    "velocity0": TITAN8_URDF.replace('velocity="2.0"', 'velocity="0"', 1),
}


def write_rig(tmp_path, text, urdf_text=None):
    urdf = tmp_path / "bot.urdf"
    urdf_text = URDF_EDITS.get(urdf_text, urdf_text)
    urdf.write_text(urdf_text if urdf_text is not None else TITAN8_URDF)
    (tmp_path / "bot.toml").write_text(text.replace('"titan8.urdf"', '"bot.urdf"'))
    return tmp_path / "bot.toml"


RIG_CASES = [
    ("foot frame missing", lambda t: t.replace('"LF_foot"', '"LF_paw"'), None, "foot frame 'LF_paw' is not in the model"),
    ("no cameras", lambda t: t[:t.index("[[cameras]]")], None, "has no camera: the simulated experiment servoes what "
     "its cameras see: expected a rig with [[cameras]]"),
    ("urdf missing", lambda t: t.replace('urdf = "titan8.urdf"', 'urdf = "nowhere.urdf"'), None, "nowhere.urdf': no such file"),
    ("urdf garbage", lambda t: t, "<robot name='x'><link", "not a URDF Pinocchio can read"),
    ("neutral out of range", lambda t: t.replace("joints = [0.0, 0.5, -1.9,", "joints = [3.0, 0.5, -1.9,"), None,
     "neutral joint 0 = 3 rad is outside the model's limits"),
    ("nan focal length", lambda t: t.replace("fx = 280.0", "fx = nan"), None, "intrinsics.fx = nan: expected a finite number"),
    ("camera axis zero", lambda t: t.replace("optical_axis = [1.0, 0.0, 0.0]", "optical_axis = [0.0, 0.0, 0.0]", 1), None,
     "optical_axis = [0.0, 0.0, 0.0]: expected a non-zero vector"),
    ("rig syntax error", lambda t: t.replace("[neutral]", "[neutral"), None, "not valid TOML"),
    ("focal length 1e300", lambda t: t.replace("fx = 280.0", "fx = 1e300"), None, "intrinsics.fx = 1e+300: expected a number in (0, 1e+06] px"),
    ("principal point outside", lambda t: t.replace("fx = 280.0", "fx = 280.0\ncx = -5000.0"), None,
     "intrinsics.cx = -5000.0: expected a number in [0, 256] px"),
    ("cameras facing away", lambda t: t.replace("optical_axis = [1.0, 0.0, 0.0]", "optical_axis = [-1.0, 0.0, 0.0]", 1), None,
     "its cameras look in directions too far apart"),
    ("zero velocity limit", lambda t: t, "velocity0", "joint 'LF_hip_yaw' has velocity limit 0 rad/s: expected a positive number"),
]


@pytest.mark.parametrize("name, edit, urdf, message", RIG_CASES, ids=[c[0] for c in RIG_CASES])
def test_bad_rig(tmp_path, name, edit, urdf, message):
    rig = write_rig(tmp_path, edit(RIG), urdf)
    code, out, err = cli("sway", "--robot", str(rig), "--out", str(tmp_path / "out"), "--duration", "0.2")
    check_clean(code, err, 2, message)


CLI_CASES = [
    (["sway", "--robot", "titan9"], "unknown robot 'titan9'"),
    (["sway", "--robot", "lonely.urdf"], "robot 'lonely': the simulated experiment is a legged robot's"),
    (["sway", "--robot", "absent.urdf"], "robot 'absent.urdf': no such URDF file"),
    (["stack", "--robot", "example-robot-data:ur5"],
     "task 'stance' (stance_distances) needs a robot standing on its feet (at least 3); this one has 0"),
    (["sway", "--robot", "example-robot-data:talos"], "a floating base stands on its feet: expected a rig naming them"),
    (["sway", "--scenario", "nope"], "unknown scenario 'nope'"),
    (["sway", "--scenario", "missing.toml"], "missing.toml: no such file"),
    (["sway", "--duration", "-1"], "--duration -1.0: expected a positive number"),
    (["sway", "--duration", "nan"], "--duration nan: expected a positive number"),
    (["soak", "--steps", "0"], "--steps 0: expected a positive number of control steps"),
    (["sway", "--scenario", "."], ".: not a regular file: expected a TOML file"),
    (["serve", "--speed", "0"], "--speed 0.0: expected a positive number"),
    (["serve", "--port", "-5"], "--port -5: expected a port number in 1 .. 65535"),
    (["sway", "--view", "--host", "192.0.2.1", "--wait", "0"], "--host '192.0.2.1': not an address of this machine"),
    # issue 10: counts and times with a stated bound, checked before the run
    (["sway", "--duration", "1e9"], "--duration 1000000000.0: expected a positive number of seconds, at most 1e+06"),
    (["sway", "--duration", "1e300"], "--duration 1e+300: expected a positive number of seconds, at most 1e+06"),
    (["sway", "--duration", "1e6"], "is 30303032 steps, whose log would take 43.3 GiB: expected at most"),
    (["compare", "--duration", "1e6"], "is 30303032 steps, whose log would take"),
    (["serve", "--speed", "1e-300"], "--speed 1e-300: expected a positive number in 0.001 .. 1000"),
    (["sway", "--view", "--wait", "-5"], "--wait -5.0: expected a number of seconds in 0 .. 3600"),
    (["sway", "--view", "--wait", "nan"], "--wait nan: expected a number of seconds in 0 .. 3600"),
    (["sway", "--view", "--host", ""], "--host '': expected an address"),
    (["soak", "--steps", "100000000000000000000"], "--steps 100000000000000000000: expected a positive number of control steps, at most 1000000000"),
    (["bench", "--calls", "10000000000"], "expected 1 .. 1000000 calls"),
    (["sway", "--scenario", "/dev/zero"], "/dev/zero: not a regular file: expected a TOML file"),
    (["sway", "--scenario", "deep.toml"], "deep.toml: nested too deep: expected at most 16 levels"),
    (["sway", "--scenario", "huge.toml"], "huge.toml: 2000000 bytes: expected a TOML file of at most 1048576 bytes"),
    (["sway", "--scenario", "fifo.toml"], "fifo.toml: not a regular file: expected a TOML file"),
]


@pytest.mark.parametrize("args, message", CLI_CASES, ids=[" ".join(c[0]) for c in CLI_CASES])
def test_bad_command_line(tmp_path, args, message):
    (tmp_path / "lonely.urdf").write_text((shipped_dir("robots") / "titan8.urdf").read_text())
    (tmp_path / "deep.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    (tmp_path / "huge.toml").write_text("#" * 1_999_999 + "\n")
    os.mkfifo(tmp_path / "fifo.toml")     # opened for reading, a FIFO would block: it is refused unopened
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        code, out, err = cli(*args, *(["--out", str(tmp_path / "out")] if args[0] == "sway" else []))
    finally:
        os.chdir(cwd)
    check_clean(code, err, 2, message)


@pytest.mark.parametrize("args, message", [
    (["sway", "--solver", "magic"], "invalid choice: 'magic'"),
    (["fly"], "invalid choice: 'fly'"),
    (["sway", "--duration", "soon"], "invalid float value: 'soon'"),
])
def test_usage_errors_exit_2_through_the_console_script(args, message):
    proc = subprocess.run([sys.executable, "-m", "wbc.app.cli", *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("urdf", ["<robot name='x'><link", ""], ids=["truncated", "empty"])
def test_a_broken_urdf_is_one_line_even_from_the_native_parser(tmp_path, urdf):
    """urdfdom writes its own 'Error:' lines to file descriptor 2: they join our one line."""
    rig = write_rig(tmp_path, RIG, urdf)
    proc = subprocess.run([sys.executable, "-m", "wbc.app.cli", "sway", "--robot", str(rig), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.startswith("wbc: error: ") and "not a URDF Pinocchio can read" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_there_are_at_least_thirty_distinct_bad_inputs():
    assert len(SCENARIO_CASES) + len(RIG_CASES) + len(CLI_CASES) + 3 >= 30


def test_configuration_is_parsed_never_evaluated(tmp_path):
    """A value that looks like code stays a string and is refused as one."""
    path = tmp_path / "evil.toml"
    path.write_text(tomli_w.dumps(scenario_with(setter(["timing", "dt"], "__import__('os').system('touch pwned')"))))
    code, out, err = cli("sway", "--scenario", str(path), "--out", str(tmp_path))
    assert code == 2 and "expected a finite number" in err
    assert not (tmp_path / "pwned").exists() and not Path("pwned").exists()


# -- fuzz --------------------------------------------------------------------------------
def _leaves(data, prefix=()):
    for key, value in data.items():
        if isinstance(value, dict):
            yield from _leaves(value, prefix + (key,))
        else:
            yield prefix + (key,)


LEAVES = list(_leaves(SCENARIO))
VALUES = st.one_of(
    st.integers(-5, 5), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8), st.booleans(),
    st.lists(st.floats(-2, 2), max_size=4), st.lists(st.lists(st.floats(-1, 1), min_size=2, max_size=2), max_size=3),
    st.lists(st.text(max_size=6), max_size=3), st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(st.tuples(st.sampled_from(LEAVES), VALUES), min_size=1, max_size=3),
       extra=st.one_of(st.none(), st.tuples(st.text(min_size=1, max_size=6), VALUES)))
@example(edits=[(("timing", "dt"), 5.6e-142)], extra=None)   # found by the fuzzer: "Maximum allowed size exceeded"
def test_fuzzed_scenarios_run_or_fail_cleanly(tmp_path, edits, extra):
    data = copy.deepcopy(SCENARIO)
    for path, value in edits:
        setter(list(path), value)(data)
    if extra is not None:
        data[extra[0]] = extra[1]
    data.setdefault("timing", {})
    if isinstance(data["timing"], dict):
        data["timing"]["duration"] = 0.1   # a few steps: the point is the input, not the run
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):
        return   # not representable in TOML (e.g. a NUL in a key): no such file can exist
    path = tmp_path / "fuzz.toml"
    path.write_text(text)
    code, out, err = cli("sway", "--scenario", str(path), "--out", str(tmp_path / "out"))
    assert code in (0, 1, 2), err
    assert "Traceback" not in err and "internal error" not in err, err
    if code:
        assert len(err.strip().splitlines()) == 1, err
