"""Collision avoidance: the kernel's distances against Pinocchio's own (pinocchio.computeDistances
over coal's Python shapes, built here), the rows of collision_avoidance against central
differences of those distances, the velocity damper's bound, the watched pairs (the SRDF's
disabled pairs out), the reports' names and distances, and bad input refused by name."""

from __future__ import annotations

import functools
import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

import wbc
from conftest import random_state
from oracles import Kinematics
from wbc.base.errors import InputError
from wbc.core.controller import Controller
from wbc.core.solvers import HierarchicalQP
from wbc.core.task import Stack
from wbc.core.collision import Obstacle
from wbc.core.kinematics import collision_distances, collision_pairs
from wbc.core.robot import load_robot, robot_from_model, srdf_beside
from wbc.core.tasks import (CollisionAvoidance, FrameTask, JointPositionLimits, JointVelocityLimits,
                            Regularization)

CI = os.environ.get("CI") == "true"
PANDA = "example-robot-data:panda_collision"
OBSTACLES = [dict(name="ball", shape="sphere", radius=0.08, position=(0.45, 0.25, 0.55)),
             dict(name="crate", shape="box", size=(0.2, 0.1, 0.3), position=(0.3, -0.35, 0.3), rpy=(0.1, 0.2, 0.3)),
             dict(name="pole", shape="capsule", radius=0.04, length=0.5, position=(-0.3, 0.3, 0.4), rpy=(0.5, 0.0, 0.0)),
             dict(name="wall", shape="plane", position=(0.0, 0.0, 0.05), normal=(0.0, 0.1, 1.0))]


@functools.lru_cache(maxsize=None)
def bare_panda():
    """panda_collision loaded once (a robot with obstacles is a copy: with_obstacles)."""
    return load_robot(PANDA)


@pytest.fixture(scope="module")
def panda():
    return bare_panda().with_obstacles(OBSTACLES)


def random_q(robot, rng, spread: float = 0.6) -> np.ndarray:
    """A configuration near the neutral one, inside the joint limits."""
    lo, hi = robot.joint_lower, robot.joint_upper
    at = np.clip(robot.positions(robot.q_neutral) + spread * rng.uniform(-1, 1, robot.n_joints), lo + 1e-3, hi - 1e-3)
    return wbc.core.robot.with_joint_positions(robot.model, robot.q_neutral, at)


def oracle_geometry(robot) -> tuple[pin.GeometryModel, list[tuple[str, str]]]:
    """The robot's collision model with the obstacles added as coal's own Python shapes on the
    universe, every watched pair set by name: what pinocchio.computeDistances measures."""
    geom = robot.collision_model.copy()
    for ob in robot.obstacles:
        if ob.shape == "sphere":
            shape = coal.Sphere(ob.radius)
        elif ob.shape == "box":
            shape = coal.Box(*ob.size)
        elif ob.shape == "capsule":
            shape = coal.Capsule(ob.radius, ob.length)
        else:
            n = np.asarray(ob.normal, float) / np.linalg.norm(ob.normal)
            shape = coal.Halfspace(n, float(n @ np.asarray(ob.position, float)))
        if ob.shape == "plane":
            M = pin.SE3.Identity()
        else:
            M = pin.SE3(pin.rpy.rpyToMatrix(*ob.rpy), np.asarray(ob.position, float))
        geom.addGeometryObject(pin.GeometryObject(ob.name, 0, M, shape))
    geom.removeAllCollisionPairs()
    names = [tuple(p.split(" - ")) for p in collision_pairs(robot)]
    for a, b in names:
        geom.addCollisionPair(pin.CollisionPair(geom.getGeometryId(a), geom.getGeometryId(b)))
    return geom, names


def oracle_distances(robot, geom, q) -> np.ndarray:
    data, gdata = robot.model.createData(), pin.GeometryData(geom)
    pin.computeDistances(robot.model, data, geom, gdata, q)
    return np.array([r.min_distance for r in gdata.distanceResults])


def test_the_kernel_measures_what_pinocchio_measures_on_every_shape(panda):
    geom, _ = oracle_geometry(panda)
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(20):
        q = random_q(panda, rng)
        want, got = oracle_distances(panda, geom, q), collision_distances(panda, q)
        apart = want > 0   # overlapping shapes: the depth's sign is checked, its value is coal's EPA either way
        np.testing.assert_allclose(got[apart], want[apart], rtol=0, atol=1e-9 * np.max(np.abs(want)))
        assert np.all(got[~apart] <= 1e-12)
        checked += apart.sum()
    assert checked > 20 * 60


def test_a_mesh_is_watched_as_its_convex_hull_never_farther_than_the_mesh():
    ur5 = load_robot("example-robot-data:ur5")
    geom, _ = oracle_geometry(ur5)   # the meshes as Pinocchio loads them
    rng = np.random.default_rng(2)
    closer = 0
    for _ in range(10):
        q = random_q(ur5, rng, 1.0)
        mesh, hull = oracle_distances(ur5, geom, q), collision_distances(ur5, q)
        # up to the precision of coal's GJK (DistanceRequest.gjk_tolerance: 1e-6 m on the distance)
        assert np.all(hull <= mesh + 1e-6)
        closer += np.sum(hull < mesh - 1e-6)
    assert closer > 0   # the hulls are not the meshes


def test_the_srdf_disabled_pairs_are_not_watched_and_the_adjacent_ones_without_one(tmp_path):
    panda = bare_panda()
    srdf = srdf_beside_erd("panda_collision")
    disabled = {frozenset((d.get("link1"), d.get("link2"))) for d in ET.parse(srdf).getroot().iter("disable_collisions")}
    model, geom = panda.model, panda.collision_model
    link = {o.name: model.frames[o.parentFrame].name for o in geom.geometryObjects}
    watched = [p.split(" - ") for p in collision_pairs(panda)]
    assert len(watched) >= 20
    assert not [w for w in watched if frozenset(link[n] for n in w) in disabled]
    # the same URDF without its SRDF: every pair but the adjacent ones (and those touching at q0)
    from example_robot_data.robots_loader import ROBOTS

    urdf = tmp_path / "panda_collision.urdf"
    urdf.write_text(open(ROBOTS["panda_collision"]().df_path).read())
    assert srdf_beside(urdf) is None
    with pytest.warns(wbc.base.errors.WbcWarning, match="mesh .* not found"):   # its visual meshes: not copied
        bare = load_robot(str(urdf))
    parent = bare.model.parents
    joint = {o.name: o.parentJoint for o in bare.collision_model.geometryObjects}
    pairs = [p.split(" - ") for p in collision_pairs(bare)]
    assert len(pairs) > len(watched)
    assert all(parent[joint[a]] != joint[b] and parent[joint[b]] != joint[a] for a, b in pairs)
    # the same URDF given its packages' folder (its meshes found: no warning) and its SRDF
    root = Path(ROBOTS["panda_collision"]().model_path).parent.parent
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        given = load_robot(str(urdf), package_dirs=[root], srdf=srdf)
    link = {o.name: given.model.frames[o.parentFrame].name for o in given.collision_model.geometryObjects}
    kept = [p.split(" - ") for p in collision_pairs(given)]
    assert kept and len(kept) < len(pairs)
    assert not [w for w in kept if frozenset(link[n] for n in w) in disabled]
    for kwargs, message in (({"package_dirs": [tmp_path / "nowhere"]}, "package_dirs entry .*: no such folder"),
                            ({"srdf": tmp_path / "none.srdf"}, "srdf .*none.srdf.*: no such file")):
        with pytest.raises(InputError, match=message):
            load_robot(str(urdf), **kwargs)
    with pytest.raises(InputError, match="package_dirs and srdf are a bare URDF's"):
        load_robot("titan8", srdf=srdf)


def srdf_beside_erd(name: str) -> str:
    from example_robot_data.robots_loader import ROBOTS

    loader = ROBOTS[name]()
    return os.path.join(loader.model_path, loader.path, loader.srdf_subpath, loader.srdf_filename)


def rows_at(robot, q, task):
    c = wbc.Controller(robot, Regularization(name="rest", space="joints") << task, "hqp", dt=0.01)
    c.step(wbc.State.standing(robot, np.array(q)))
    _, _, C, d, _ = c.level_rows(0, np.zeros(0))
    return C, d


def moved(robot, q, v, h):
    """q after joint rates v for h seconds: a fixed base integrates its joints."""
    return pin.integrate(robot.model, q, v * h)


@pytest.mark.parametrize("seed", range(25))
def test_each_row_is_its_pairs_distance_rate_by_central_differences(panda, seed):
    rng = np.random.default_rng(100 + seed)
    q = random_q(panda, rng)
    task = CollisionAvoidance(name="c", influence=10.0, safety=0.0, damping=1.0)   # every pair a row
    C, d = rows_at(panda, q, task)
    dist = collision_distances(panda, q)
    keep = dist > 1e-3   # overlapping pairs: EPA's depth is not smooth enough to difference
    assert C.shape[0] == len(dist)
    v = rng.standard_normal(panda.n_joints)
    h = 1e-6
    rate = (collision_distances(panda, moved(panda, q, v, h)) - collision_distances(panda, moved(panda, q, v, -h))) / (2 * h)
    scale = np.abs(C).max() * np.linalg.norm(v)
    np.testing.assert_allclose((-C @ v)[keep], rate[keep], rtol=0, atol=1e-7 * scale)
    # the damper's bound: xi (d - d_s) / (d_i - d_s) with the distances Pinocchio gives
    np.testing.assert_allclose(d, 1.0 * dist / 10.0, rtol=1e-12, atol=1e-15)


def test_a_floating_base_pair_moves_through_the_closed_chain():
    """titan8's legs near an obstacle: the rows' rates are the distances' rates along the
    closed-chain motion (the joints moved, the base refitted onto the footholds)."""
    # a sphere: its distance to titan8's boxes and cylinders in closed form, smooth enough to difference
    # (a GJK distance between two polytopes is precise to ~1e-6 m: coal's gjk_tolerance)
    robot = load_robot("titan8").with_obstacles([dict(name="rock", shape="sphere", radius=0.05,
                                                      position=(0.35, 0.45, 0.05))])
    ob = [i for i, p in enumerate(collision_pairs(robot)) if p.endswith(" - rock")]
    rng = np.random.default_rng(7)
    for seed in range(10):
        q, points = random_state(robot, seed)
        state = wbc.State.standing(robot, q)   # the footholds where the feet are: on the chain
        fitted = lambda theta: wbc.State(robot, np.concatenate((q[:7], theta)), state.footholds).refit().q
        task = CollisionAvoidance(name="c", influence=10.0, safety=0.0, damping=1.0, pairs="obstacles")
        snap = Kinematics(robot).snapshot(q, points)
        ctl = Controller(robot, Stack([task]), HierarchicalQP(), points.shape[0])
        ctl.set_references(snap.x, snap.l, state.footholds, 0.01)
        ctl.sense(q, points)
        _, _, C, _, _ = ctl.level_rows(0, snap.x)
        v, h = rng.standard_normal(robot.n_joints), 1e-6
        rate = (collision_distances(robot, fitted(q[7:] + h * v)) - collision_distances(robot, fitted(q[7:] - h * v))) / (2 * h)
        np.testing.assert_allclose(-C @ v, rate[ob], rtol=0, atol=1e-6 * np.abs(C).max() * np.linalg.norm(v))


@settings(max_examples=25 if CI else 60, deadline=None)
@given(x=st.floats(0.25, 0.6), y=st.floats(-0.3, 0.3), z=st.floats(0.3, 0.8), radius=st.floats(0.03, 0.12),
       seed=st.integers(0, 10_000))
def test_the_hqp_command_keeps_every_close_pair_within_its_damper(x, y, z, radius, seed):
    """Whatever the obstacle and the state, the command's rate of every pair's distance (central
    differences of Pinocchio's distances along u) is at least the damper's -xi (d - d_s) / (d_i - d_s)."""
    robot = bare_panda().with_obstacles([dict(name="ball", shape="sphere", radius=radius, position=(x, y, z))])
    rng = np.random.default_rng(seed)
    q = random_q(robot, rng, 0.4)
    geom, _ = oracle_geometry(robot)
    d0 = oracle_distances(robot, geom, q)
    if np.any(d0 < 0.011):   # a pair starting inside d_s: the damper pushes it out, checked below
        return
    target = rng.uniform([0.2, -0.4, 0.2], [0.7, 0.4, 0.9])
    stack = (FrameTask(name="hand", frame="panda_hand", position=target, gain=5.0)
             / Regularization(name="rest", space="joints")) << (
        JointPositionLimits(name="limits", margin=0.0) + CollisionAvoidance(name="c", influence=0.05, safety=0.01,
                                                                             damping=0.5))
    c = wbc.Controller(robot, stack, "hqp", dt=0.01)
    u = c.step(wbc.State.standing(robot, q)).u
    assert np.all(np.isfinite(u))
    h = 1e-7
    rate = (oracle_distances(robot, geom, moved(robot, q, u, h)) - oracle_distances(robot, geom, moved(robot, q, u, -h))) / (2 * h)
    close = d0 < 0.05
    floor = -0.5 * (d0 - 0.01) / 0.04
    assert np.all(rate[close] >= floor[close] - 1e-6 * (1 + np.linalg.norm(u)))


def test_the_reports_name_the_close_pairs_with_their_distances(panda):
    stack = Regularization(name="rest", space="joints") << CollisionAvoidance(name="collision", influence=0.05)
    c = wbc.Controller(panda, stack, "hqp", dt=0.01)
    state = wbc.State.standing(panda)
    level = c.step(state).levels[0]
    dist = dict(zip(collision_pairs(panda), collision_distances(panda, state.q)))
    close = sorted((d, p) for p, d in dist.items() if d < 0.05)
    assert [p for p, _ in level.proximity] == [p for _, p in close]
    np.testing.assert_allclose([d for _, d in level.proximity], [d for d, _ in close], rtol=1e-12)
    assert level.inequalities == len(close) and "closest: " + close[0][1] in level.line()
    text = stack.describe(panda, 0)
    assert all(p in text for p in dist) and f"up to {len(dist)} inequality rows" in text


def test_a_pair_that_cannot_be_parted_in_time_is_named_in_the_conflicts():
    """A ball deep in the arm's upper links and velocity limits at the same level: the damper asks
    more speed than the limits give; the report names the pairs left violated."""
    robot = bare_panda().with_obstacles([dict(name="ball", shape="sphere", radius=0.1, position=(0.0, 0.0, 0.6))])
    stack = Regularization(name="rest", space="joints") << (
        JointVelocityLimits(name="speed", scale=0.01) + CollisionAvoidance(name="collision", damping=5.0))
    c = wbc.Controller(robot, stack, "hqp", dt=0.01)
    level = c.step(wbc.State.standing(robot)).levels[0]
    assert not level.met
    assert level.conflicts and any(n.startswith("collision: ") and n.endswith(" - ball") for n in level.conflicts)
    # the names stay that step's when read after later steps
    first = c.solution()
    names = first.levels[0].conflicts
    c.step(wbc.State.standing(robot, random_q(robot, np.random.default_rng(3), 1.0)))
    assert c.solution().levels[0].conflicts != names and first.levels[0].conflicts == names


@pytest.mark.parametrize("table, message", [
    (dict(name="b", shape="cone", radius=0.1), ".shape = 'cone': expected one of sphere, box, capsule, plane"),
    (dict(name="b", shape="sphere"), ": obstacle 'b': a sphere needs 'radius'"),
    (dict(name="b", shape="sphere", radius=-1.0), ".radius = -1.0: expected a number in (0, 100] m"),
    (dict(name="b", shape="box", size=(1.0, 0.0, 1.0)), "size = [1.0, 0.0, 1.0] m, expected positive sides"),
    (dict(name="b", shape="sphere", radius=0.1, size=(1.0, 1.0, 1.0)), "a sphere takes no 'size'"),
    (dict(name="b", shape="plane", normal=(0.0, 0.0, 0.0)), "expected a non-zero vector"),
    (dict(name="b", shape="sphere", radius=0.1, position=(0.0, float("nan"), 0.0)), ".position = [0.0, nan, 0.0]: expected finite numbers"),
    (dict(name="b", shape="sphere", radius=0.1, colour="red"), ": unknown key 'colour'"),
    (dict(shape="sphere", radius=0.1), ": missing key 'name'"),
    ("ball", " = 'ball': expected a table"),
])
def test_a_bad_obstacle_is_refused_by_name(table, message):
    with pytest.raises(InputError) as err:
        bare_panda().with_obstacles([Obstacle(**OBSTACLES[0]), table])
    assert str(err.value).startswith("obstacles[1]") and message in str(err.value)


def test_a_collision_task_is_refused_where_there_is_nothing_to_watch():
    bare = robot_from_model(bare_panda().model, "bare")   # no collision geometry
    task = CollisionAvoidance(name="collision")
    with pytest.raises(InputError, match="task 'collision' \\(collision_avoidance\\) needs the robot's collision geometry"):
        wbc.Controller(bare, Regularization(name="r", space="joints") << task, "hqp", dt=0.01)
    with pytest.raises(InputError, match="no obstacles collision pair on this robot"):
        wbc.Controller(bare_panda(), Regularization(name="r", space="joints")
                       << CollisionAvoidance(name="c", pairs="obstacles"), "hqp", dt=0.01)
    with pytest.raises(InputError, match="safety 0.05.* expected less than the influence distance 0.05"):
        wbc.Controller(bare_panda(), Regularization(name="r", space="joints")
                       << CollisionAvoidance(name="c", safety=0.05, influence=0.05), "hqp", dt=0.01)
    with pytest.raises(InputError, match="share the names \\['panda_hand_1'\\]"):
        wbc.Controller(bare_panda().with_obstacles([dict(name="panda_hand_1", shape="sphere", radius=0.1)]),
                       Regularization(name="r", space="joints") << CollisionAvoidance(name="c"), "hqp", dt=0.01)


def test_the_bounds_on_obstacles_pairs_and_names(monkeypatch):
    from wbc.base import limits
    from wbc.base.errors import ModelError
    from wbc.core import collision

    many = [dict(name=f"b{i}", shape="sphere", radius=0.01, position=(5.0 + 0.1 * i, 0.0, 0.0)) for i in range(1001)]
    with pytest.raises(InputError, match="1001 obstacles: expected at most 1000"):
        collision_pairs(bare_panda().with_obstacles(many))
    with pytest.raises(ModelError, match="a name of 300 characters"):
        collision_pairs(bare_panda().with_obstacles([dict(name="x" * 300, shape="sphere", radius=0.1)]))
    assert limits.MAX_OBSTACLES == 1000
    monkeypatch.setattr(collision, "MAX_COLLISION_PAIRS", 50)
    with pytest.raises(ModelError, match=r"\d+ collision pairs to watch: expected at most 50"):
        collision_pairs(bare_panda().with_obstacles(OBSTACLES[:1]))


def test_an_obstacle_object_and_its_table_are_one(panda):
    assert panda.obstacles[0] == Obstacle(**OBSTACLES[0])
    assert bare_panda().with_obstacles([Obstacle(**OBSTACLES[0])]).obstacles == panda.obstacles[:1]


@pytest.mark.parametrize("seed", range(8))
def test_the_hqp_with_collision_rows_at_their_bounds_is_the_independent_cascade(seed):
    """Limits and collision rows above a reach, with rows exactly on their bounds (the fingers at
    their lower limit, pairs at d_s): the kernel's u against tests/hqp_oracle.py's cascade (numpy's
    SVDs and DAQP) over the same rows, to 1e-8 of |u|."""
    from hqp_oracle import cascade

    from wbc.core.task import Rows

    rng = np.random.default_rng(300 + seed)
    while True:   # a ball near the arm, apart from it
        robot = bare_panda().with_obstacles([dict(name="ball", shape="sphere", radius=0.08,
                                                  position=rng.uniform([0.3, -0.2, 0.4], [0.5, 0.2, 0.7]))])
        q = random_q(robot, rng, 0.5)
        q[7:9] = 0.0   # the fingers on their lower limit: those rows' bounds are 0
        d = collision_distances(robot, q)
        if d.min() > 1e-3:
            break
    safety = float(np.sort(d)[2])   # the third closest pair at exactly d_s
    stack = (FrameTask(name="hand", frame="panda_hand", position=rng.uniform([0.2, -0.4, 0.2], [0.7, 0.4, 0.9]),
                       gain=5.0) / Regularization(name="rest", space="joints")) << (
        JointPositionLimits(name="limits") + JointVelocityLimits(name="speed", scale=0.3)
        + CollisionAvoidance(name="c", influence=safety + 0.05, safety=safety, damping=0.5))
    c = wbc.Controller(robot, stack, "hqp", dt=0.01)
    u = c.step(wbc.State.standing(robot, q)).u
    rows = [Rows.make(robot.n_joints, *c.level_rows(i, np.zeros(0))[:4]) for i in range(len(stack.levels))]
    assert np.sum(rows[0].d == 0.0) >= 3
    want = cascade(rows, robot.n_joints, 1e-6)
    assert np.linalg.norm(u - want) <= 1e-8 * max(np.linalg.norm(want), 1e-12)
