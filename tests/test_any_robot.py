"""Robots beyond the legged rigs: a fixed-base arm from example-robot-data, its URDF or a
pinocchio.Model as it is (no feet, no cameras, no rig), prismatic and continuous joints; the
frame tasks on them against Pinocchio's own Jacobians and central differences; the paper's
tasks refused by name where the robot lacks what they need."""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

import wbc
from wbc.core.solvers import ClosedForm
from conftest import robot as shipped
from wbc.base.errors import InputError, ModelError
from wbc.base.resources import shipped_dir
from wbc.core.robot import load_robot, robot_from_model, with_joint_positions
from wbc.core.task import Stack
from wbc.core.tasks import (FrameTask, ImagePoints, JointPositionLimits, Posture, Regularization, StanceDistances,
                            StaticBalance)

CI = os.environ.get("CI") == "true"
ARMS = {"ur5": ("tool0", 6), "panda": ("panda_hand", 9)}


def arm(name: str):
    return load_robot(f"example-robot-data:{name}")


def urdf_of(name: str) -> str:
    from example_robot_data.robots_loader import ROBOTS

    return ROBOTS[name]().df_path


@pytest.mark.parametrize("name", list(ARMS))
def test_an_arm_loads_as_it_is_from_example_robot_data_and_from_its_urdf(name):
    """No rig, no edited line: a fixed base, its joints, no feet, no cameras; the same model
    from the URDF file (the meshes found in its package) and from its pinocchio.Model."""
    rob = arm(name)
    assert not rob.floating and rob.n_joints == ARMS[name][1] and rob.n_feet == 0 and rob.cameras == ()
    assert repr(rob) == f"Robot({name}: {ARMS[name][1]} joints, fixed base)"
    assert np.all(rob.joint_lower <= rob.positions(rob.q_neutral)) and np.all(rob.positions(rob.q_neutral) <= rob.joint_upper)
    with warnings.catch_warnings():   # (a mesh the URDF's package does not ship only warns)
        warnings.simplefilter("ignore")
        from_file = load_robot(urdf_of(name))
    assert from_file.model.nq == rob.model.nq and from_file.joint_names == rob.joint_names
    from_model = robot_from_model(rob.model, name)
    np.testing.assert_array_equal(from_model.velocity_limit, rob.velocity_limit)
    assert wbc.load_robot(rob.model).joint_names == rob.joint_names   # a pinocchio.Model given as it is
    state = wbc.State.standing(rob)
    assert state.footholds.shape == (0, 3) and repr(state).endswith("fixed base)")


def _random_q(rob, rng):
    lo, hi = rob.joint_lower, rob.joint_upper
    angles = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
    return with_joint_positions(rob.model, rob.q_neutral, angles)


@settings(max_examples=25, deadline=None, derandomize=CI)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(list(ARMS)))
def test_a_fixed_base_frame_tasks_rows_are_pinocchios_jacobian_and_central_differences(seed, name):
    """At random configurations the frame task's rows (gain and weight 1) are Pinocchio's frame
    Jacobian (LOCAL_WORLD_ALIGNED: linear, then angular, per joint rate) to 1e-12 of its scale,
    and its position rows are central differences of the frame's position along each joint
    (Pinocchio's integrate) to 1e-7 relative."""
    rob, frame = arm(name), ARMS[name][0]
    rng = np.random.default_rng(seed)
    q = _random_q(rob, rng)
    task = FrameTask(name="f", frame=frame, position=np.zeros(3), rpy=np.zeros(3), gain=1.0)
    ctl = wbc.Controller(rob, Stack([task]), "hqp")
    ctl.sense(q, np.zeros((0, 3)))
    ctl.set_references(np.zeros(0), np.zeros(0), np.zeros((0, 3)), 0.01)
    A = ctl.level_rows(0, np.zeros(0))[0]
    model, data = rob.model, rob.model.createData()
    fid = model.getFrameId(frame)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    assert np.abs(A - J).max() <= 1e-12 * np.abs(J).max()
    h = 1e-6
    for j in range(rob.n_joints):
        dq = np.zeros(model.nv)
        dq[j] = h
        plus, minus = pin.integrate(model, q, dq), pin.integrate(model, q, -dq)
        pin.framesForwardKinematics(model, data, plus)
        p_plus = data.oMf[fid].translation.copy()
        pin.framesForwardKinematics(model, data, minus)
        fd = (p_plus - data.oMf[fid].translation) / (2 * h)
        assert np.linalg.norm(A[:3, j] - fd) <= 1e-7 * max(np.linalg.norm(A[:3]), 1e-9)


@pytest.mark.parametrize("solver", ["hqp", "analytic"])
@pytest.mark.parametrize("name", list(ARMS))
def test_an_arm_reaches_a_point_under_its_joint_limits(name, solver):
    """The one-call loop (no measurement: the arm has no camera): the tool's position error falls
    below 1e-6 of the move in 3 s, every joint within its limits at every step."""
    rob, frame = arm(name), ARMS[name][0]
    state = wbc.State.standing(rob)
    model, data = rob.model, rob.model.createData()
    fid = model.getFrameId(frame)
    pin.framesForwardKinematics(model, data, state.q)
    start = data.oMf[fid].translation.copy()
    target = start + np.array([0.08, -0.05, 0.06])
    stack = (FrameTask(name="reach", frame=frame, position=target, gain=5.0)
             / Regularization(name="rest", space="joints")) << JointPositionLimits(name="limits")
    ctl = wbc.Controller(rob, stack, ClosedForm(ignore_inequalities=True) if solver == "analytic" else solver, dt=0.01)
    for _ in range(300):
        state.integrate(ctl.step(state).u, 0.01)
        at = rob.positions(state.q)
        assert np.all(rob.joint_lower - 1e-12 <= at) and np.all(at <= rob.joint_upper + 1e-12)
    pin.framesForwardKinematics(model, data, state.q)
    assert np.linalg.norm(data.oMf[fid].translation - target) <= 1e-6 * np.linalg.norm(target - start)


def _two_link(continuous: bool) -> pin.Model:
    """A fixed-base two-link arm: a continuous (or revolute) joint, then a prismatic one."""
    model = pin.Model()
    first = pin.JointModelRUBZ() if continuous else pin.JointModelRZ()
    bound = np.full(2 if continuous else 1, 1.01 if continuous else 3.0)   # (a continuous joint's: its cos, sin)
    j1 = model.addJoint(0, first, pin.SE3.Identity(), "spin", np.array([5.0]), np.array([1.0]), -bound, bound)
    model.appendBodyToJoint(j1, pin.Inertia.FromSphere(1.0, 0.05), pin.SE3(np.eye(3), np.array([0.3, 0, 0])))
    j2 = model.addJoint(j1, pin.JointModelPX(), pin.SE3(np.eye(3), np.array([0.3, 0, 0])), "slide",
                        np.array([5.0]), np.array([0.5]), np.array([0.0]), np.array([0.2]))
    model.appendBodyToJoint(j2, pin.Inertia.FromSphere(0.5, 0.03), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", j2, 0, pin.SE3(np.eye(3), np.array([0.1, 0, 0])), pin.FrameType.OP_FRAME))
    return model


def test_a_continuous_joint_integrates_as_pinocchio_does_and_a_prismatic_one_stops_at_its_limit():
    """A continuous joint (nq = 2, nv = 1) turns without bound, its (cos, sin) as
    pinocchio.integrate gives it, to 1e-15; the prismatic joint stops at its limit, flagged."""
    model = _two_link(continuous=True)
    rob = robot_from_model(model, "spinner")
    assert rob.n_joints == 2 and model.nq == 3
    assert rob.joint_lower[0] == -np.inf and rob.joint_upper[0] == np.inf and rob.joint_upper[1] == 0.2
    state = wbc.State.standing(rob)
    q = state.q.copy()
    for _ in range(40):   # 40 x 0.2 rad: more than a turn
        state.integrate(np.array([4.0, 0.0]), 0.05)
        q = pin.integrate(model, q, np.array([0.2, 0.0]))
        assert np.abs(state.q - q).max() <= 1e-15
    assert rob.positions(state.q)[0] == pytest.approx(np.remainder(8.0 + np.pi, 2 * np.pi) - np.pi, abs=1e-12)
    state.integrate(np.array([0.0, 0.5]), 1.0)   # 0.5 m asked of a 0.2 m slide
    assert state.q[2] == 0.2 and state.at_limit.tolist() == [False, True]


def test_a_posture_on_a_continuous_joint_takes_the_short_way_round():
    """The posture's error on a continuous joint is wrapped into (-pi, pi]: from 3.0 rad to
    -3.0 rad it turns forward through pi (0.28 rad), not back through 0 (6 rad)."""
    rob = robot_from_model(_two_link(continuous=True), "spinner")
    state = wbc.State.standing(rob)
    state.q[:2] = np.cos(3.0), np.sin(3.0)
    ctl = wbc.Controller(rob, Posture(name="pose", target=np.array([-3.0, 0.1])) / Regularization(name="r", space="joints"),
                         "hqp")
    u = ctl.step(state).u
    assert u[0] == pytest.approx(2.0 * (2 * np.pi - 6.0), rel=1e-12)   # gain 2 x the short way


def test_a_task_a_robot_cannot_serve_is_refused_by_name():
    rob = arm("ur5")
    for task, want in ((StanceDistances(name="stance"), "task 'stance' (stance_distances) needs a robot standing on its "
                        "feet (at least 3); this one has 0"),
                       (ImagePoints(name="vision"), "task 'vision' (image_points) needs a robot with cameras"),
                       (StaticBalance(name="balance"), "task 'balance' (static_balance) needs a robot standing"),
                       (Regularization(name="reg", space="feet"), "with space = \"feet\" needs a robot standing on its "
                        "feet; this one has none: expected space = \"joints\"")):
        with pytest.raises(InputError, match=re.escape(want)):
            wbc.Controller(rob, Stack([task]), "hqp")
    legged = shipped("titan8")
    with pytest.raises(InputError, match="no measurement: expected wbc.Measurement"):
        wbc.Controller(legged, StanceDistances(name="s") / ImagePoints(name="v")).step(wbc.State.standing(legged))
    with pytest.raises(InputError, match="the simulated experiment is a legged robot's"):
        wbc.run(rob, wbc.load_scenario())


def test_a_floating_model_without_a_rig_is_refused_in_one_line(tmp_path):
    """A model on a free flyer stands on feet: without a rig naming them it is refused (the
    message says how to get one); a URDF path that does not exist is named."""
    with pytest.raises(ModelError, match=r"a floating base stands on its feet: expected a rig naming them"):
        robot_from_model(shipped("titan8").model, "titan8")
    with pytest.raises(InputError, match="robot 'nowhere.urdf': no such URDF file"):
        load_robot("nowhere.urdf")
    with pytest.raises(InputError, match="not a robot that example-robot-data knows; did you mean 'panda'"):
        load_robot("example-robot-data:pandaa")


def test_a_legged_rig_with_a_continuous_hip_loads_and_sways(tmp_path):
    """A continuous joint on a legged robot: its rig's neutral.joints gives one angle per joint,
    and the paper's sway runs on it as on the revolute one (the same ratio to 1e-9)."""
    urdf = (shipped_dir("robots") / "titan8.urdf").read_text().replace('type="revolute"', 'type="continuous"', 1)
    (tmp_path / "bot.urdf").write_text(urdf)
    rig = (shipped_dir("robots") / "titan8.toml").read_text().replace('"titan8.urdf"', '"bot.urdf"')
    (tmp_path / "bot.toml").write_text(rig)
    bot, titan8 = load_robot(str(tmp_path / "bot.toml")), shipped("titan8")
    assert bot.model.nq == titan8.model.nq + 1 and bot.n_joints == titan8.n_joints
    np.testing.assert_allclose(bot.positions(bot.q_neutral), titan8.positions(titan8.q_neutral), atol=1e-15)
    scenario = replace(wbc.load_scenario(), duration=2.0)
    a, b = wbc.run(bot, scenario), wbc.run(titan8, scenario)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9 * np.abs(b.u).max())


def test_the_regularization_follows_the_robot_by_default():
    """space = "auto" (the default): an arm's joint rates, a legged robot's foot rates."""
    rob = arm("ur5")
    nj = rob.n_joints
    assert Regularization(name="reg").counts(rob, 0) == (nj, 0)
    assert Regularization(name="reg").counts(shipped("titan8"), 12) == (12, 0)   # 3 x 4 feet
    target = np.array([0.3, 0.2, 0.4])
    stack = FrameTask(name="tip", frame="tool0", position=target) / Regularization(name="reg")
    u = wbc.Controller(rob, stack, "hqp", dt=0.01).step(wbc.State.standing(rob)).u
    joints = wbc.Controller(rob, FrameTask(name="tip", frame="tool0", position=target)
                            / Regularization(name="reg", space="joints"), "hqp", dt=0.01).step(wbc.State.standing(rob)).u
    np.testing.assert_array_equal(u, joints)
