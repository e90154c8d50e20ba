"""Target motions (wbc.lab.motion): each starts at rest and moves as stated, from Python and TOML;
a run follows a motion written in Python."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import robot
from wbc.base.errors import InputError
from wbc.lab.motion import CallableMotion, CircleMotion, RotationMotion, SplineMotion, SwayMotion, motion_from_table
from wbc.lab.scenario import load_scenario
from wbc.lab.sim import run

REST = np.array([[0.0, 0.08, 1.0], [-0.07, -0.05, 1.0], [0.07, -0.05, 1.0]])
AXES = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def velocity(motion, t, h=1e-6):
    return (motion.points(REST, t + h) - motion.points(REST, t - h)) / (2 * h)


@settings(max_examples=50, deadline=None)
@given(axis=AXES, radius=st.floats(0.01, 0.5), period=st.floats(0.5, 10.0), s=st.floats(0.0, 1.0))
def test_a_circle_keeps_its_radius_about_its_centre_in_its_plane(axis, radius, period, s):
    from wbc.lab.motion import _plane

    m = CircleMotion(radius, period, axis=unit(axis), turns=2)
    off = m.points(REST, s * m.duration) - REST
    assert np.allclose(off, off[0], atol=1e-15)                       # a translation of the plate
    assert abs(off[0] @ unit(axis)) <= 1e-12                          # in the plane normal to the axis
    centre = -radius * _plane(unit(axis))[0]                          # the circle through the rest point
    assert np.linalg.norm(off[0] - centre) == pytest.approx(radius, rel=1e-9)


@settings(max_examples=50, deadline=None)
@given(axis=AXES, angle=st.floats(-1.0, 1.0), s=st.floats(0.0, 1.0))
def test_a_rotation_is_rigid_about_the_plate_centre(axis, angle, s):
    m = RotationMotion(angle, 3.0, axis=unit(axis), cycles=2)
    pts = m.points(REST, s * m.duration)
    d = lambda P: np.linalg.norm(P[:, None] - P[None], axis=2)
    assert np.allclose(d(pts), d(REST), atol=1e-12)
    assert np.allclose(pts.mean(axis=0), REST.mean(axis=0), atol=1e-12)
    peak = m.points(REST, 1.5)                                        # half a period: the full angle
    u = REST[0] - REST.mean(axis=0)
    v = peak[0] - REST.mean(axis=0)
    cos = (u - (u @ unit(axis)) * unit(axis)) @ (v - (v @ unit(axis)) * unit(axis))
    norm = np.linalg.norm(u - (u @ unit(axis)) * unit(axis)) ** 2
    assert cos == pytest.approx(norm * np.cos(angle), rel=1e-9, abs=1e-12)


def test_every_motion_starts_at_rest_without_a_jump_and_ends_as_stated():
    motions = [SwayMotion(0.07, 3.5, direction=np.array([0.0, 1.0, 0.0]), pattern=(1.0, -1.0)),
               CircleMotion(0.05, 4.0, axis=np.array([1.0, 0.0, 0.0])),
               RotationMotion(0.3, 4.0, axis=np.array([0.0, 0.0, 1.0])),
               SplineMotion(np.array([1.0, 2.5, 4.0]), np.array([[0.0, 0.05, 0.0], [0.0, 0.05, 0.05], [0.0, 0.0, 0.0]]))]
    for m in motions:
        assert np.array_equal(m.points(REST, 0.0), REST)
        assert np.abs(velocity(m, 1e-5)).max() < 1e-3                 # starts with (almost) zero velocity
        assert np.allclose(m.points(REST, m.duration + 1.0), m.points(REST, m.duration), atol=1e-12)
    spline = motions[3]
    for t, w in zip(spline.times, spline.waypoints):
        assert np.allclose(spline.points(REST, t) - REST, w, atol=1e-12)   # through every waypoint


def test_toml_motions_and_their_bad_input():
    assert isinstance(motion_from_table({"amplitude": 0.07, "segment": 3.5}, "m"), SwayMotion)
    circle = motion_from_table({"type": "circle", "radius": 0.05, "period": 4.0, "turns": 2}, "m")
    assert isinstance(circle, CircleMotion) and circle.duration == 8.0
    rot = motion_from_table({"type": "rotation", "angle": 0.2, "period": 3.0, "axis": [0, 0, 2]}, "m")
    assert isinstance(rot, RotationMotion) and np.allclose(rot.axis, [0, 0, 1])
    spline = motion_from_table({"type": "spline", "times": [1.0, 2.0], "waypoints": [[0, 0.1, 0], [0, 0, 0]]}, "m")
    assert isinstance(spline, SplineMotion) and spline.duration == 2.0
    with pytest.raises(InputError, match="m.type = 'circel': unknown motion; did you mean 'circle'?"):
        motion_from_table({"type": "circel"}, "m")
    with pytest.raises(InputError, match=r"m: unknown key 'amplitude'; expected one of \['angle', 'axis'"):
        motion_from_table({"type": "rotation", "amplitude": 0.2, "period": 3.0}, "m")
    with pytest.raises(InputError, match=r"m.times = \[2.0, 1.0\]: expected one increasing time > 0 s per waypoint"):
        motion_from_table({"type": "spline", "times": [2.0, 1.0], "waypoints": [[0, 0, 0], [0, 0, 0]]}, "m")
    with pytest.raises(InputError, match=r"m.angle = 4.0: expected a number in \[-3.14159, 3.14159\] rad"):
        motion_from_table({"type": "rotation", "angle": 4.0, "period": 3.0}, "m")


def test_a_run_follows_a_motion_written_in_python():
    def bob(t, rest):   # the plate bobs 2 cm up and down, twice a second
        return rest + [0.0, 0.0, 0.02 * np.sin(2 * np.pi * t) ** 2]
    sc = load_scenario().with_motion(CallableMotion(bob, duration=1.0))
    res = run(robot("titan8"), sc)
    assert sc.duration == 1.0 and res.stop_reason == "completed"
    rest = res.targets[0]
    for k in range(0, res.t.size, 5):
        assert np.allclose(res.targets[k], bob(res.t[k], rest))
    assert np.nanmax(np.abs(res.x_still - res.x_d)) > 1.0               # the still robot sees it move
    with pytest.raises(InputError, match="gave \\(2,\\) points at t = 0 s, expected finite points of shape"):
        run(robot("titan8"), load_scenario().with_motion(CallableMotion(lambda t, rest: np.zeros(2), 1.0)))


def test_a_shipped_scenario_with_a_rotation_runs(tmp_path):
    text = (load_scenario().source and open(load_scenario().source).read())
    text = text[:text.index("[motion]")] + '[motion]\ntype = "rotation"\nangle = 0.1\nperiod = 3.5\n' + \
        text[text.index("[stack]"):]
    path = tmp_path / "rot.toml"
    path.write_text(text)
    sc = load_scenario(path)
    res = run(robot("titan8"), sc.with_duration(3.5))
    e = np.abs(res.x_image - res.x_d).max()                           # every feature (point 1 is on the axis)
    e_still = np.nanmax(np.abs(res.x_still - res.x_d))
    assert res.stop_reason == "completed" and e < e_still            # the sway takes out some of it
