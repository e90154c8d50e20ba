"""The frame_task (wbc/kernel/src/tasks/frame_task.cpp): its rows against a numpy oracle and
central differences through the closed chain, its settable target, the law under the HQP, TOML."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

from conftest import compiled_task, robot, task_context, under_the_stance, within
from oracles import TaskContext, local_from_world
from test_jacobians import central, rel_err
from wbc.core.controller import Controller
from wbc.base.errors import InputError
from wbc.core.state import State
from wbc.core.solvers import HierarchicalQP
from wbc.core.stack_toml import task_from_table
from wbc.core.task import Rows, Stack
from wbc.core.tasks import FrameTask

FRAMES = {"titan8": ["base_link", "LF_knee", "RH_shank"], "solo12": ["base_link", "FL_KFE"],
          "hexapod": ["base_link"]}


def frame_jacobian(ctx: TaskContext, frame: str) -> np.ndarray:
    """J (6, nj) of the frame's [linear; angular] velocity in the ground frame through the closed
    chain, from Pinocchio's Python API: J_base [R^T 0; 0 R^T] J_rp^+ J_rtheta + J_joints."""
    model = ctx.robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, ctx.q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, model.getFrameId(frame), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    snap = ctx.snap
    return J[:, :6] @ local_from_world(snap.R) @ snap.J_rp_pinv @ snap.J_rtheta + J[:, 6:]


def frame_pose(robot_, q, frame):
    model = robot_.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[model.getFrameId(frame)]
    return M.rotation.copy(), M.translation.copy()


def oracle_rows(task: FrameTask, ctx: TaskContext) -> Rows:
    """J_p u = K (p_d - p), J_w u = K log3(R_d R^T), in numpy."""
    R, p = frame_pose(ctx.robot, ctx.q, task.frame)
    J = frame_jacobian(ctx, task.frame)
    A, b = [], []
    if task.position is not None:
        A.append(J[:3])
        b.append(task.gain * (np.asarray(task.position) - p))
    if task.rpy is not None:
        A.append(J[3:])
        b.append(task.gain * pin.log3(pin.rpy.rpyToMatrix(*task.rpy) @ R.T))
    return Rows.make(ctx.robot.n_joints, np.vstack(A), np.concatenate(b))


@pytest.mark.parametrize("name", sorted(FRAMES))
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), parts=st.sampled_from(["position", "rpy", "both"]),
       target=st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6))
def test_the_rows_equal_the_oracle(name, seed, parts, target):
    ctx = task_context(name, seed)
    frame = FRAMES[name][seed % len(FRAMES[name])]
    task = FrameTask(name="f", frame=frame, gain=4.0, position=target[:3] if parts != "rpy" else None,
                     rpy=target[3:] if parts != "position" else None)
    A, b, C, d, _ = compiled_task(task, ctx).level_rows(0, ctx.x)
    want = oracle_rows(task, ctx)
    assert within(A, want.A, 1e-12) and within(b, want.b, 1e-12)
    assert C.shape[0] == 0 and task.counts(ctx.robot, ctx.x.size) == (A.shape[0], 0)


@pytest.mark.parametrize("name", ["titan8", "solo12"])
@pytest.mark.parametrize("seed", range(8))
def test_the_jacobian_is_the_closed_chain_derivative_of_the_frame_pose(name, seed):
    """The rows' A: the frame's velocity after a joint increment and the rigid refit of the base
    (the simulator's closed chain), by central differences: position, and the rotation vector
    log3(R(theta + h e) R(theta - h e)^T) / 2h for the angular rows."""
    ctx = task_context(name, seed)
    rob, q = ctx.robot, ctx.q
    frame = FRAMES[name][seed % len(FRAMES[name])]
    fitted = lambda theta: State(rob, np.concatenate((q[:7], theta)), ctx.footholds).refit().q
    task = FrameTask(name="f", frame=frame, position=[0.0, 0.0, 0.0], rpy=[0.0, 0.0, 0.0])
    A = compiled_task(task, ctx).level_rows(0, ctx.x)[0]
    pos = central(lambda th: frame_pose(rob, fitted(th), frame)[1], q[7:].copy())
    h, ang = 1e-6, []
    for k in range(rob.n_joints):
        e = np.zeros(rob.n_joints)
        e[k] = h
        Rp, Rm = frame_pose(rob, fitted(q[7:] + e), frame)[0], frame_pose(rob, fitted(q[7:] - e), frame)[0]
        ang.append(pin.log3(Rp @ Rm.T) / (2 * h))
    assert rel_err(A[:3], pos) < 1e-6 and rel_err(A[3:], np.column_stack(ang)) < 1e-6


def test_a_foot_does_not_move_under_joint_rates_that_keep_the_feet_fixed():
    """The joint rates whose foot motion a rigid base motion explains (r-dot in range(J_rp): the
    fixed_feet rows' null space) leave every foot where it stands: a foot frame's position rows
    vanish on them, and not on the others."""
    ctx = task_context("titan8", 4)
    snap = ctx.snap
    Q = np.linalg.qr(snap.J_rp, mode="complete")[0][:, 6:]
    _, s, Vt = np.linalg.svd(Q.T @ snap.J_rtheta)
    keep = Vt[np.count_nonzero(s > 1e-9 * s[0]):].T          # u with r-dot = J_rp p-dot
    A = compiled_task(FrameTask(name="f", frame="LF_foot", position=[0.0, 0.0, 0.0]), ctx).level_rows(0, ctx.x)[0]
    assert keep.shape[1] >= 6 and np.abs(A @ keep).max() <= 1e-12 * np.abs(A).max()
    assert np.abs(A).max() > 0.01


def test_set_target_moves_the_target_of_every_compiled_copy():
    ctx = task_context("titan8", 2)
    task = FrameTask(name="f", frame="base_link", position=[0.0, 0.0, 0.3])
    ctl = compiled_task(task, ctx)
    task.set_target(position=[0.1, 0.0, 0.3])
    b = ctl.level_rows(0, ctx.x)[1]
    assert within(b, oracle_rows(task, ctx).b, 1e-12)
    _, p = frame_pose(ctx.robot, ctx.q, "base_link")
    assert b[0] == pytest.approx(5.0 * (0.1 - p[0]), rel=1e-12)


@pytest.mark.parametrize("name", sorted(FRAMES))
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_under_the_stance_the_hqp_moves_the_base_as_asked(name, seed):
    """stance / base position 1 cm up / regularization: the stance as well served as without the
    frame task, and the frame's rows met (the base's 6 motions are what the stance leaves)."""
    ctx = task_context(name, seed, stance_error=1e-3)
    _, p = frame_pose(ctx.robot, ctx.q, "base_link")
    task = FrameTask(name="up", frame="base_link", position=list(p + [0.0, 0.0, 0.01]))
    sol = under_the_stance(task, ctx)
    assert sol.levels[1].met, [r.line() for r in sol.levels]


def test_toml_and_bad_frames_are_clear_errors():
    task = task_from_table("f", {"type": "frame_task", "frame": "base_link", "position": [0, 0, 0.3]}, "tasks.f")
    assert isinstance(task, FrameTask) and task.position == (0.0, 0.0, 0.3) and task.rpy is None
    with pytest.raises(InputError, match="neither position nor rpy"):
        task_from_table("f", {"type": "frame_task", "frame": "base_link"}, "tasks.f")
    with pytest.raises(InputError, match="frame is missing"):
        task_from_table("f", {"type": "frame_task", "position": [0, 0, 0]}, "tasks.f")
    with pytest.raises(InputError, match=r"position = \[0, 0\]: expected 3 numbers"):
        task_from_table("f", {"type": "frame_task", "frame": "base_link", "position": [0, 0]}, "tasks.f")
    with pytest.raises(InputError, match="has no frame 'base_lnk'; did you mean 'base_link'"):
        Controller(robot("titan8"), Stack([FrameTask(name="f", frame="base_lnk", position=[0, 0, 0])]),
                   HierarchicalQP(), 3)


@pytest.mark.parametrize("name", ["titan8", "solo12"])
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), rpy=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
def test_an_orientation_as_rpy_quaternion_or_rotation_gives_the_same_rows(name, seed, rpy):
    """R_d given three ways (pinocchio's conversions) gives the same rows, to 1e-12 of their scale."""
    ctx = task_context(name, seed)
    R = pin.rpy.rpyToMatrix(*rpy)
    quaternion = pin.Quaternion(R).coeffs().tolist()   # x, y, z, w
    rows = [compiled_task(FrameTask(name="f", frame="base_link", **target), ctx).level_rows(0, ctx.x)[:2]
            for target in ({"rpy": rpy}, {"quaternion": quaternion}, {"rotation": R.tolist()})]
    for A, b in rows[1:]:
        assert within(A, rows[0][0], 1e-12) and within(b, rows[0][1], 1e-12)


def test_a_mask_keeps_only_the_rows_of_its_axes():
    ctx = task_context("titan8", 3)
    target = {"position": [0.1, 0.0, 0.3], "rpy": [0.1, 0.0, 0.2]}
    A, b = compiled_task(FrameTask(name="f", frame="LF_knee", **target), ctx).level_rows(0, ctx.x)[:2]
    masked = FrameTask(name="f", frame="LF_knee", position_axes="xz", orientation_axes="z", **target)
    Am, bm = compiled_task(masked, ctx).level_rows(0, ctx.x)[:2]
    assert np.array_equal(Am, A[[0, 2, 5]]) and np.array_equal(bm, b[[0, 2, 5]])
    assert masked.counts(ctx.robot, ctx.x.size) == (3, 0)


def test_an_orientation_target_set_as_a_quaternion_moves_every_compiled_copy():
    ctx = task_context("titan8", 2)
    task = FrameTask(name="f", frame="base_link", rpy=[0.0, 0.0, 0.0])
    ctl = compiled_task(task, ctx)
    R = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
    task.set_target(quaternion=pin.Quaternion(R).coeffs().tolist())
    b = ctl.level_rows(0, ctx.x)[1]
    R_now, _ = frame_pose(ctx.robot, ctx.q, "base_link")
    assert np.abs(b / 5.0 - pin.log3(R @ R_now.T)).max() <= 1e-12
    with pytest.raises(InputError, match=r"expected a unit quaternion x, y, z, w \(norm 0.848528\)"):
        task.set_target(quaternion=[0.0, 0.0, 0.6, 0.6])


def test_orientation_targets_from_toml_and_their_bad_forms():
    turn = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]   # 90 degrees about z
    task = task_from_table("f", {"type": "frame_task", "frame": "base_link", "rotation": turn,
                                 "orientation_axes": "z"}, "tasks.f")
    assert task.rotation == tuple(tuple(r) for r in turn) and task.orientation_axes == "z"
    with pytest.raises(InputError, match="rpy and quaternion both given, expected at most one of rpy, quaternion, rotation"):
        FrameTask(name="f", frame="base_link", rpy=[0, 0, 0], quaternion=[0, 0, 0, 1])
    with pytest.raises(InputError, match=r"expected a rotation matrix \(3 orthonormal rows, det \+1\)"):
        FrameTask(name="f", frame="base_link", rotation=[[1, 0, 0], [0, 1, 0], [0, 0, -1]])
    with pytest.raises(InputError, match=r"tasks.f.quaternion = \[0, 0, 1\]: expected 4 numbers"):
        task_from_table("f", {"type": "frame_task", "frame": "base_link", "quaternion": [0, 0, 1]}, "tasks.f")


def _pose(robot_, q, frame) -> pin.SE3:
    R, p = frame_pose(robot_, q, frame)
    return pin.SE3(R, p)


@pytest.mark.parametrize("name", ["titan8", "solo12"])
@pytest.mark.parametrize("seed", range(5))
def test_the_log6_error_is_pinocchios_and_its_rows_the_spatial_twist(name, seed):
    """error = "log6": b / K equals pinocchio.log6(M_d M^-1) to 1e-12 of its size, and A is the
    frame's spatial twist per joint rate: central differences of log6(M(theta + h e) M(theta - h
    e)^-1) / 2h through the closed chain, to 1e-7 of its norm."""
    ctx = task_context(name, seed)
    rob, q = ctx.robot, ctx.q
    frame = FRAMES[name][seed % len(FRAMES[name])]
    rng = np.random.default_rng(seed)
    M_d = pin.exp6(pin.Motion(rng.uniform(-0.3, 0.3, 6))) * _pose(rob, q, frame)
    task = FrameTask(name="f", frame=frame, gain=2.0, position=M_d.translation.tolist(),
                     rotation=M_d.rotation.tolist(), error="log6")
    A, b = compiled_task(task, ctx).level_rows(0, ctx.x)[:2]
    want = pin.log6(M_d * _pose(rob, q, frame).inverse()).vector
    assert np.abs(b / 2.0 - want).max() <= 1e-12 * np.linalg.norm(want)
    fitted = lambda theta: State(rob, np.concatenate((q[:7], theta)), ctx.footholds).refit().q
    h, cols = 1e-5, []
    for k in range(rob.n_joints):
        e = np.zeros(rob.n_joints)
        e[k] = h
        cols.append(pin.log6(_pose(rob, fitted(q[7:] + e), frame) * _pose(rob, fitted(q[7:] - e), frame).inverse()).vector
                    / (2 * h))
    assert rel_err(A, np.column_stack(cols)) < 1e-7


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 2e-4, 9e-4, 1.1e-3, 0.01, 1.0, 3.0])
def test_the_log6_error_near_and_far_from_the_target(angle):
    """On both sides of the small-angle series of V^-1 (below 1e-3 rad) and far from it, to 1e-12."""
    ctx = task_context("titan8", 0)
    M = _pose(ctx.robot, ctx.q, "base_link")
    M_d = pin.exp6(pin.Motion(np.array([0.02, -0.01, 0.03]), angle * np.array([0.6, 0.0, 0.8]))) * M
    task = FrameTask(name="f", frame="base_link", position=M_d.translation.tolist(), rotation=M_d.rotation.tolist(),
                     error="log6")
    b = compiled_task(task, ctx).level_rows(0, ctx.x)[1]
    want = pin.log6(M_d * M.inverse()).vector
    assert np.abs(b / 5.0 - want).max() <= 1e-12 * np.linalg.norm(want)
    with pytest.raises(InputError, match='error = "log6" needs a position and an orientation target'):
        FrameTask(name="f", frame="base_link", position=[0, 0, 0], error="log6").counts(ctx.robot, ctx.x.size)
