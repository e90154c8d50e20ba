"""The relative_pose task (wbc/kernel/src/tasks/relative_pose.cpp): the pose of one frame seen
from another. Its rows against a numpy oracle (Pinocchio's frame Jacobians), its orientation
error against pinocchio.log3, its Jacobian against central differences through the closed
chain, its axis masks, the law under the HQP, its settable target, TOML and bad input."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, given, settings, strategies as st

from conftest import compiled_task, robot, task_context, under_the_stance, within
from oracles import TaskContext
from test_frame_task import frame_jacobian, frame_pose
from test_jacobians import central, rel_err
from wbc.base.errors import InputError
from wbc.core.stack_toml import task_from_table
from wbc.core.state import State
from wbc.core.task import Rows
from wbc.core.tasks import RelativePose

PAIRS = {"titan8": [("LF_foot", "base_link"), ("RH_shank", "LF_knee"), ("base_link", "RF_foot")],
         "solo12": [("FL_FOOT", "base_link"), ("HR_KFE", "FL_KFE")], "hexapod": [("base_link", "LM_foot"), ("RF_foot", "LH_foot")]}
AXES = st.sampled_from(["xyz", "x", "yz", "zx"])


def relative_pose(robot_, q, frame, reference):
    """(R_AB, p_AB): frame B's axes and origin in reference A's frame."""
    Ra, pa = frame_pose(robot_, q, reference)
    Rb, pb = frame_pose(robot_, q, frame)
    return Ra.T @ Rb, Ra.T @ (pb - pa)


def oracle_rows(task: RelativePose, ctx: TaskContext) -> Rows:
    """J_p u = K (p_d - p_AB), J_w u = K log3(R_d R_AB^T) in A's axes, the chosen rows, in numpy:
    d/dt R_A^T (p_B - p_A) = R_A^T (v_B - v_A + [p_B - p_A]x w_A), w_AB = R_A^T (w_B - w_A)."""
    Ra, pa = frame_pose(ctx.robot, ctx.q, task.reference)
    Rb, pb = frame_pose(ctx.robot, ctx.q, task.frame)
    Ja, Jb = frame_jacobian(ctx, task.reference), frame_jacobian(ctx, task.frame)
    A, b = [], []
    if task.position is not None:
        Jp = Ra.T @ (Jb[:3] - Ja[:3] + pin.skew(pb - pa) @ Ja[3:])
        e = np.asarray(task.position) - Ra.T @ (pb - pa)
        rows = ["xyz".index(a) for a in task.position_axes]
        A.append(Jp[rows])
        b.append(task.gain * e[rows])
    if task.rpy is not None:
        Jw = Ra.T @ (Jb[3:] - Ja[3:])
        e = pin.log3(pin.rpy.rpyToMatrix(*task.rpy) @ (Ra.T @ Rb).T)
        rows = ["xyz".index(a) for a in task.orientation_axes]
        A.append(Jw[rows])
        b.append(task.gain * e[rows])
    return Rows.make(ctx.robot.n_joints, np.vstack(A), np.concatenate(b))


@pytest.mark.parametrize("name", sorted(PAIRS))
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), parts=st.sampled_from(["position", "rpy", "both"]), p_axes=AXES, w_axes=AXES,
       target=st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6))
def test_the_rows_equal_the_oracle(name, seed, parts, p_axes, w_axes, target):
    ctx = task_context(name, seed)
    frame, reference = PAIRS[name][seed % len(PAIRS[name])]
    task = RelativePose(name="r", frame=frame, reference=reference, gain=4.0,
                        position=target[:3] if parts != "rpy" else None, rpy=target[3:] if parts != "position" else None,
                        position_axes=p_axes, orientation_axes=w_axes)
    if task.rpy is not None:   # near pi rad the rotation vector is ill-conditioned (a 1e-16 change in R moves it
        R_ab, _ = relative_pose(ctx.robot, ctx.q, frame, reference)   # by ~1e-16 / (pi - angle)): kept below 3 rad
        assume(np.linalg.norm(pin.log3(pin.rpy.rpyToMatrix(*task.rpy) @ R_ab.T)) < 3.0)
    A, b, C, d, _ = compiled_task(task, ctx).level_rows(0, ctx.x)
    want = oracle_rows(task, ctx)
    assert within(A, want.A, 1e-12) and within(b, want.b, 1e-12)
    assert C.shape[0] == 0 and task.counts(ctx.robot, ctx.x.size) == (A.shape[0], 0)


@pytest.mark.parametrize("name", sorted(PAIRS))
@pytest.mark.parametrize("seed", range(5))
def test_the_orientation_error_is_pinocchios_log3(name, seed):
    """b / K of the orientation rows equals pinocchio.log3(R_d R_AB^T) to 1e-12 of its size, for
    targets up to 2.8 rad away in any direction (nearer pi the rotation vector is ill-conditioned)."""
    ctx = task_context(name, seed)
    frame, reference = PAIRS[name][seed % len(PAIRS[name])]
    R_ab, _ = relative_pose(ctx.robot, ctx.q, frame, reference)
    rng = np.random.default_rng(seed)
    w = rng.normal(size=3)
    rpy = pin.rpy.matrixToRpy(pin.exp3(rng.uniform(0.1, 2.8) * w / np.linalg.norm(w)) @ R_ab)
    task = RelativePose(name="r", frame=frame, reference=reference, gain=3.0, rpy=list(rpy))
    b = compiled_task(task, ctx).level_rows(0, ctx.x)[1]
    want = pin.log3(pin.rpy.rpyToMatrix(*rpy) @ R_ab.T)
    assert np.abs(b / 3.0 - want).max() <= 1e-12 * max(np.linalg.norm(want), 1.0)


@pytest.mark.parametrize("name", sorted(PAIRS))
@pytest.mark.parametrize("seed", range(6))
def test_the_jacobian_is_the_closed_chain_derivative_of_the_relative_pose(name, seed):
    """A against central differences through the simulator's closed chain (a joint increment,
    then the rigid refit of the base), to 1e-7 of its norm: the position p_AB, and the rotation
    vector log3(R_AB(theta + h e) R_AB(theta - h e)^T) / 2h for the angular rows."""
    ctx = task_context(name, seed)
    rob, q = ctx.robot, ctx.q
    frame, reference = PAIRS[name][seed % len(PAIRS[name])]
    fitted = lambda theta: State(rob, np.concatenate((q[:7], theta)), ctx.footholds).refit().q
    task = RelativePose(name="r", frame=frame, reference=reference, position=[0.0, 0.0, 0.0], rpy=[0.0, 0.0, 0.0])
    A = compiled_task(task, ctx).level_rows(0, ctx.x)[0]
    h = 1e-5
    pos = central(lambda th: relative_pose(rob, fitted(th), frame, reference)[1], q[7:].copy(), h=h)
    ang = []
    for k in range(rob.n_joints):
        e = np.zeros(rob.n_joints)
        e[k] = h
        Rp = relative_pose(rob, fitted(q[7:] + e), frame, reference)[0]
        Rm = relative_pose(rob, fitted(q[7:] - e), frame, reference)[0]
        ang.append(pin.log3(Rp @ Rm.T) / (2 * h))
    assert rel_err(A[:3], pos) < 1e-7 and rel_err(A[3:], np.column_stack(ang)) < 1e-7


@pytest.mark.parametrize("seed", range(4))
def test_under_the_stance_the_hqp_moves_a_foot_as_asked_from_the_body(seed):
    """stance / a foot 5 mm forward in the base's frame / regularization: the stance as well
    served as without the task, and the relative position met (the body moves back over its
    feet, every leg following)."""
    ctx = task_context("titan8", seed, stance_error=1e-3)
    _, p = relative_pose(ctx.robot, ctx.q, "LF_foot", "base_link")
    task = RelativePose(name="foot", frame="LF_foot", reference="base_link", position=list(p + [0.005, 0.0, 0.0]))
    sol = under_the_stance(task, ctx)
    assert sol.levels[1].met, [r.line() for r in sol.levels]


def test_a_mask_keeps_only_the_rows_of_its_axes():
    ctx = task_context("titan8", 1)
    full = RelativePose(name="r", frame="LF_foot", reference="base_link", position=[0.2, 0.1, -0.3], rpy=[0.0, 0.0, 0.1])
    A, b = compiled_task(full, ctx).level_rows(0, ctx.x)[:2]
    masked = RelativePose(name="r", frame="LF_foot", reference="base_link", position=[0.2, 0.1, -0.3],
                          rpy=[0.0, 0.0, 0.1], position_axes="z", orientation_axes="xy")
    Am, bm = compiled_task(masked, ctx).level_rows(0, ctx.x)[:2]
    assert np.array_equal(Am, A[[2, 3, 4]]) and np.array_equal(bm, b[[2, 3, 4]])
    assert masked.counts(ctx.robot, ctx.x.size) == (3, 0)


def test_set_target_moves_every_compiled_copy():
    ctx = task_context("titan8", 2)
    task = RelativePose(name="r", frame="LF_foot", reference="base_link", position=[0.2, 0.1, -0.3])
    ctl = compiled_task(task, ctx)
    task.set_target(position=[0.25, 0.1, -0.3], rpy=[0.0, 0.1, 0.0])   # the orientation stays free: not built
    assert task.rpy == (0.0, 0.1, 0.0) and task.position == (0.25, 0.1, -0.3)
    b = ctl.level_rows(0, ctx.x)[1]
    _, p = relative_pose(ctx.robot, ctx.q, "LF_foot", "base_link")
    assert b.size == 3 and b == pytest.approx(5.0 * (np.array([0.25, 0.1, -0.3]) - p), rel=1e-12)


def test_toml_and_bad_input_are_clear_errors():
    task = task_from_table("r", {"type": "relative_pose", "frame": "LF_foot", "reference": "base_link",
                                 "position": [0.2, 0.1, -0.3], "position_axes": "xy"}, "tasks.r")
    assert isinstance(task, RelativePose) and task.position_axes == "xy" and task.rpy is None
    with pytest.raises(InputError, match="reference is missing"):
        task_from_table("r", {"type": "relative_pose", "frame": "LF_foot", "position": [0, 0, 0]}, "tasks.r")
    with pytest.raises(InputError, match="neither position nor rpy"):
        RelativePose(name="r", frame="LF_foot", reference="base_link")
    with pytest.raises(InputError, match="orientation_axes = 'xw', expected some of 'x', 'y', 'z' once each"):
        RelativePose(name="r", frame="LF_foot", reference="base_link", rpy=[0, 0, 0], orientation_axes="xw")
    with pytest.raises(InputError, match="has no frame 'base_lnk'; did you mean 'base_link'"):
        RelativePose(name="r", frame="LF_foot", reference="base_lnk", rpy=[0, 0, 0]).counts(robot("titan8"), 12)
    with pytest.raises(InputError, match=r"tasks.r.position = \[0, 0\]: expected 3 numbers"):
        task_from_table("r", {"type": "relative_pose", "frame": "LF_foot", "reference": "base_link",
                              "position": [0, 0]}, "tasks.r")


def test_a_relative_orientation_as_a_quaternion_gives_the_rows_of_its_rpy():
    ctx = task_context("titan8", 5)
    rpy = [0.3, -0.2, 1.1]
    quaternion = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy)).coeffs().tolist()
    a, b = (compiled_task(RelativePose(name="r", frame="LF_foot", reference="RH_foot", **target), ctx).level_rows(0, ctx.x)
            for target in ({"rpy": rpy}, {"quaternion": quaternion}))
    assert within(a[0], b[0], 1e-12) and within(a[1], b[1], 1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_the_relative_log6_error_is_pinocchios(seed):
    """error = "log6": b / K equals pinocchio.log6(M_d M_AB^-1) (in A) to 1e-12 of its size."""
    ctx = task_context("titan8", seed)
    R_ab, p_ab = relative_pose(ctx.robot, ctx.q, "LF_foot", "RH_foot")
    M_d = pin.exp6(pin.Motion(np.random.default_rng(seed).uniform(-0.3, 0.3, 6))) * pin.SE3(R_ab, p_ab)
    task = RelativePose(name="r", frame="LF_foot", reference="RH_foot", gain=2.0, position=M_d.translation.tolist(),
                        quaternion=pin.Quaternion(M_d.rotation).coeffs().tolist(), error="log6")
    b = compiled_task(task, ctx).level_rows(0, ctx.x)[1]
    want = pin.log6(M_d * pin.SE3(R_ab, p_ab).inverse()).vector
    assert np.abs(b / 2.0 - want).max() <= 1e-12 * np.linalg.norm(want)
