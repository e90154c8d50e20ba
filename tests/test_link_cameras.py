"""Cameras on a link (an arm's wrist): their images move with the base, through the closed leg /
ground loop, and with the joints that carry them. b1z1_wrist (robots/b1z1_wrist.toml) carries its
stereo pair on link06, the last link of its arm.

The kernel's features and J_x are checked against the test oracle (Pinocchio's forward
kinematics and joint Jacobians, its own composition) and against central differences of the
projection with the base refitted onto the footholds (what the kinematic world does); both
forms of the law give the oracle's cascade; the wrist sway runs to its bars."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

import wbc
from conftest import random_state
from hqp_oracle import cascade
from oracles import Kinematics, TaskContext, kabsch, level_rows
from wbc import _kernel
from wbc.base.errors import InputError
from wbc.base.resources import shipped_dir
from wbc.core.kinematics import Kinematics as KernelKinematics, with_base_pose
from wbc.core.robot import joint_positions, with_joint_positions
from wbc.lab.log import summarize

SEEDS = range(20)
H = 1e-6


@pytest.fixture(scope="module")
def wrist():
    return wbc.load_robot("b1z1_wrist")


def test_the_rig_puts_its_cameras_on_the_wrist_joint(wrist):
    joint6 = wrist.model.getJointId("joint6")
    assert [c.joint for c in wrist.cameras] == [joint6, joint6] and all(c.on_link for c in wrist.cameras)
    assert not any(c.on_link for c in wbc.load_robot("b1z1").cameras)
    # the mount in joint6's frame is link06's placement there times the rig's pose in link06
    link06 = wrist.model.frames[wrist.model.getFrameId("link06")].placement
    assert np.allclose(wrist.cameras[0].position, link06.act(np.array([0.05, 0.03, 0.06])), atol=1e-15)


@pytest.mark.parametrize("seed", SEEDS)
def test_a_wrist_cameras_features_and_J_x_are_the_oracles(wrist, seed):
    q, pts = random_state(wrist, seed)
    ours = KernelKinematics(wrist, 3).snapshot(q, pts)
    theirs = Kinematics(wrist).snapshot(q, pts)
    assert np.allclose(ours["x"], theirs.x, rtol=0, atol=1e-10 * np.abs(theirs.x).max())
    assert np.linalg.norm(ours["J_x"] - theirs.J_x) <= 1e-10 * np.linalg.norm(theirs.J_x)
    # the arm's columns are the joints' own motion of the camera, the legs' go through the chain
    assert np.abs(ours["J_xq"][:, :12]).max() == 0 and np.abs(ours["J_xq"][:, 12:18]).max() > 1


@pytest.mark.parametrize("seed", SEEDS)
def test_J_x_of_a_wrist_camera_against_central_differences_through_the_closed_chain(wrist, seed):
    """x as a function of the joint angles: the feet in the base frame move with the legs, the
    base is the rigid fit of them onto the footholds, the cameras ride on the arm from there."""
    q, pts = random_state(wrist, seed)
    J = KernelKinematics(wrist, 3).snapshot(q, pts)["J_x"]
    oracle = Kinematics(wrist)
    feet = oracle.feet_world(q)
    theta = joint_positions(wrist.model, q)

    def x_of(th):
        qq = with_joint_positions(wrist.model, q, th)
        R, p = kabsch(oracle.foot_positions_base(qq), feet)
        return oracle.project_points(with_base_pose(qq, R, p), pts)

    cols = []
    for k in range(theta.size):
        e = np.zeros_like(theta)
        e[k] = H
        cols.append((x_of(theta + e) - x_of(theta - e)) / (2 * H))
    fd = np.column_stack(cols)
    assert np.linalg.norm(J - fd) <= 1e-7 * np.linalg.norm(J)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**16), noise=st.floats(0.5, 5.0))
def test_the_wrist_law_is_the_oracles_cascade_in_both_forms(wrist, seed, noise):
    """Eq. 14 moves the base alone: with a camera on a link the closed form is the recursive
    null-space form. On random states and image errors both forms give the independent cascade's
    command (tests/hqp_oracle.py over the oracle's rows: numpy SVDs) to 1e-8 of |u|, the arm
    servoing with the body. Its velocity and position limits widened: where the model's box
    binds the two forms differ by design (the HQP solves within it, the closed form scales)."""
    model = pin.Model(wrist.model)
    model.velocityLimit[6:] = 1e4
    model.lowerPositionLimit[7:], model.upperPositionLimit[7:] = -1e3, 1e3
    wrist = dataclasses.replace(wrist, model=model)
    sc = wbc.load_scenario("wrist_sway")
    q, pts = random_state(wrist, seed)
    snap = Kinematics(wrist).snapshot(q, pts)
    x = snap.x + np.random.default_rng(seed).normal(scale=noise, size=snap.x.size)
    ctx = TaskContext(wrist, snap, x, snap.x, snap.l, snap.feet_world.copy(), sc.dt)
    want = cascade([level_rows(lvl, ctx) for lvl in sc.stack.levels], wrist.n_joints, sc.rank_rtol)
    state, meas = wbc.State(wrist, q, snap.feet_world), wbc.Measurement(x, points=pts)
    for solver in ("analytic", "hqp"):
        ctl = wbc.Controller(wrist, sc.stack, solver=solver, n_points=3)
        ctl.x_d, ctl.l_d = snap.x, snap.l
        u = ctl.step(state, meas).u
        assert ctl.form == ("recursive null space" if solver == "analytic" else "hqp")
        assert np.linalg.norm(u - want) <= 1e-8 * np.linalg.norm(want), solver
    assert np.abs(want[12:18]).max() > 1e-3 * np.abs(want).max()   # the arm servoes too


def test_an_estimated_image_jacobian_is_refused_for_a_wrist_camera(wrist):
    ctl = wbc.Controller(wrist, wbc.load_scenario("wrist_sway").stack, solver="hqp", n_points=3)
    with pytest.raises(ValueError, match="camera 'left', which rides on a link"):
        ctl.kernel.set_image_jacobian(np.zeros((12, 6)))
    with pytest.raises(InputError, match="estimation with camera 'left' on a link"):
        wbc.run(wrist, wbc.load_scenario("sway_miscalibrated_broyden").with_duration(0.1))


def test_the_wrist_sway_holds_the_stance_and_follows_the_target(wrist):
    """The bars: stance error <= 1 mm, peak ratio <= 0.15 against the robot standing still (the
    arm too), with the body and the arm both moving."""
    res = wbc.run(wrist, wbc.load_scenario("wrist_sway"), "hqp")
    s = summarize(res)
    assert s["stop_reason"] == "completed" and s["all_finite"]
    assert s["stance_error_max_m"] <= 1e-3 and s["peak_ratio"] <= 0.15
    assert np.ptp(res.q[:, 1]) > 0.01                          # the body sways sideways (m)
    assert np.abs(res.u[:, 12:18]).max() > 1e-3                # and the arm turns the cameras
    assert np.abs(res.u).max() <= 0.1 * wrist.velocity_limit.min()


def test_the_view_draws_a_wrist_camera_where_pinocchio_puts_it(wrist):
    from wbc.app.scene import RunScene

    q = wrist.q_neutral.copy()
    q = with_joint_positions(wrist.model, q, joint_positions(wrist.model, q) + np.r_[np.zeros(12), 0.3, 0.2,
                                                                                       -0.1, 0.2, 0.1, 0.3, 0])
    scene = RunScene(wrist, n_points=3, footholds=Kinematics(wrist).feet_world(q))
    got = dict(scene.state_matrices(q, np.zeros((3, 3)) + [2.0, 0, 1.0]))
    data = wrist.model.createData()
    pin.forwardKinematics(wrist.model, data, q)
    want = data.oMi[wrist.model.getJointId("joint6")] * wrist.cameras[1].placement
    assert np.allclose(got["cameras/right"], want.homogeneous, atol=1e-12)


@pytest.mark.parametrize("frame, message", [
    ("link6", "cameras[0].frame = 'link6': no such frame in the model example-robot-data:b1_z1; did you mean 'link06'?"),
    ("universe", "cameras[0].frame = 'universe' is fixed in the ground frame: expected a frame of the robot"),
])
def test_a_camera_on_a_frame_the_model_has_not_is_refused_in_one_line(tmp_path, frame, message):
    rig = (shipped_dir("robots") / "b1z1_wrist.toml").read_text()
    path = tmp_path / "rig.toml"
    path.write_text(rig.replace('frame = "link06"', f'frame = "{frame}"', 1))
    with pytest.raises(InputError) as err:
        wbc.load_robot(path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_kernel_refuses_a_camera_on_a_joint_the_model_has_not(wrist):
    from wbc.core.kinematics import kernel_robot

    kr = kernel_robot(wrist)
    assert kr.n_joints == 19
    cam = _kernel.Camera(rotation=np.eye(3), position=np.zeros(3), fx=1.0, fy=1.0, cx=0.0, cy=0.0, width=2.0,
                         height=2.0, name="c", joint=99)
    with pytest.raises(ValueError, match="camera 'c': joint 99, expected 1 .. "):
        _kernel.make_robot(joints=[_kernel.Joint(parent=0, type=_kernel.JointType.FreeFlyer, axis=np.zeros(3),
                                                 rotation=np.eye(3), translation=np.zeros(3), mass=1.0,
                                                 lever=np.zeros(3), inertia=np.eye(3))],
                           feet=[_kernel.Foot(joint=1, translation=np.eye(3)[i]) for i in range(3)],
                           legs=[[], [], []], cameras=[cam], joint_names=[], lower=np.zeros(0),
                           upper=np.zeros(0), velocity=np.zeros(0), neutral=np.zeros(0))


def test_a_wrist_camera_is_rendered_on_its_link(wrist, osmesa):
    """MuJoCo renders the wrist pair from link06's body: the dots it detects are the true
    projection (within a third of a pixel, as the base cameras' are) while the arm moves."""
    res = wbc.run(wrist, wbc.load_scenario("wrist_sway").with_camera("rendered").with_duration(2.0), "hqp")
    assert summarize(res)["detection_error_rms_px"] <= 0.3 and np.isfinite(res.detection_error).all()
    assert np.abs(res.u[:, 12:18]).max() > 1e-3
