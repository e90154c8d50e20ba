"""Flat feet (a rig's `sole`): a humanoid stands on the contact points of its two soles. TALOS
(robots/talos.toml, example-robot-data's) stands on 8 points; its Jacobians through the closed
chain against central differences, its contact rows, the reach that keeps its feet and centre of
mass, and `wbc rig` proposing the soles of a bare humanoid URDF (0 edited lines)."""

import json
import subprocess
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

import wbc
from oracles import Kinematics, TaskContext, task_rows
from test_cli import WBC, ENV
from test_jacobians import central, rel_err
from wbc.base.errors import InputError
from wbc.base.resources import shipped_dir
from wbc.core.kinematics import Kinematics as KernelKinematics, with_base_pose
from wbc.core.robot import joint_positions, with_joint_positions
from wbc.core.state import State
from wbc.core.task import Stack
from wbc.core.tasks import FixedFeet
from wbc.lab.taskrun import run_tasks
from wbc.lab.scenario import load_any_scenario

SOLE = np.array([[0.10, 0.065, 0.0], [0.10, -0.065, 0.0], [-0.11, 0.065, 0.0], [-0.11, -0.065, 0.0]])
H = 1e-6


@pytest.fixture(scope="module")
def talos():
    return wbc.load_robot("talos")


def state_of(rob, seed):
    """Joints within 0.2 rad of the neutral pose (inside their limits), any base pose."""
    rng = np.random.default_rng(seed)
    theta = joint_positions(rob.model, rob.q_neutral) + rng.uniform(-0.2, 0.2, rob.n_joints)
    q = with_joint_positions(rob.model, rob.q_neutral, np.clip(theta, rob.joint_lower + 1e-3, rob.joint_upper - 1e-3))
    return with_base_pose(q, pin.exp3(rng.normal(scale=0.3, size=3)), rng.normal(scale=0.5, size=3))


def test_each_sole_is_four_contact_points_moved_by_its_leg(talos):
    assert talos.n_feet == 8 and talos.foot_frames[0] == "left_sole_link_sole0"
    data = talos.model.createData()
    pin.framesForwardKinematics(talos.model, data, talos.q_neutral)
    for side, first in (("left", 0), ("right", 4)):
        sole = data.oMf[talos.model.getFrameId(f"{side}_sole_link")]
        for k in range(4):
            got = data.oMf[talos.foot_ids[first + k]].translation
            assert np.allclose(got, sole.act(SOLE[k]), atol=1e-12)
            assert np.array_equal(talos.leg_joints[first + k], talos.leg_joints[first])
    assert not set(talos.leg_joints[0]) & set(talos.leg_joints[4])   # the two legs share no joint
    # standing: the soles on the ground (their points' mean height 0, each within the soles' tilt)
    feet = Kinematics(talos).feet_world(talos.q_neutral)
    assert abs(feet[:, 2].mean()) < 1e-12 and np.abs(feet[:, 2]).max() < 2e-4


@pytest.mark.parametrize("seed", range(10))
def test_J_rtheta_and_J_com_of_flat_feet_against_central_differences(talos, seed):
    q = state_of(talos, seed)
    oracle = Kinematics(talos)
    snap = oracle.snapshot(q, np.zeros((0, 3)), with_com=True)
    ours = KernelKinematics(talos, 0, com=True).snapshot(q, np.zeros((0, 3)))
    theta = joint_positions(talos.model, q)

    def r_of(th):
        return oracle.foot_positions_base(with_joint_positions(talos.model, q, th)).reshape(-1)

    data = talos.model.createData()

    def com_of(th):
        moved = State(talos, with_joint_positions(talos.model, q, th), snap.feet_world).refit().q
        return pin.centerOfMass(talos.model, data, moved)

    assert rel_err(ours["J_rtheta"], central(r_of, theta)) < 1e-7
    assert rel_err(ours["J_com"], central(com_of, theta)) < 1e-7
    assert np.linalg.norm(ours["J_com"] - snap.J_com) <= 1e-10 * np.linalg.norm(snap.J_com)


def test_the_contact_rows_of_two_soles_hold_one_foot_against_the_other(talos):
    """fixed_feet on 8 points of two rigid soles: 18 rows of rank 6 (the one foot's pose relative to
    the other's); moving one ankle breaks them, the kernel's rows are the oracle's."""
    q = state_of(talos, 1)
    snap = Kinematics(talos).snapshot(q, np.zeros((0, 3)))
    ctx = TaskContext(talos, snap, np.zeros(0), np.zeros(0), snap.l, snap.feet_world.copy(), 0.01)
    rows = task_rows(FixedFeet(), ctx)
    assert rows.A.shape == (18, 32) and np.linalg.matrix_rank(rows.A, tol=1e-8 * np.linalg.norm(rows.A)) == 6
    ankle = np.zeros(32)
    ankle[list(talos.joint_names).index("leg_left_6_joint")] = 1.0
    assert np.linalg.norm(rows.A @ ankle) > 1e-2
    ctl = wbc.Controller(talos, wbc.core.task.Stack([FixedFeet()]), solver="hqp", n_points=0)
    ctl.set_references(np.zeros(0), snap.l, snap.feet_world, 0.01)
    ctl.sense(q, np.zeros((0, 3)))
    A, b = ctl.level_rows(0, np.zeros(0))[:2]
    assert np.linalg.norm(A.T @ A - rows.A.T @ rows.A) <= 1e-10 * np.linalg.norm(rows.A) ** 2



@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16))
def test_the_humanoid_law_keeps_its_feet_then_its_centre_of_mass_in_both_forms(talos, seed):
    """humanoid_reach's levels (its bounds left out: equalities only) on random states, the CoM
    target 2 cm off: both forms give one command (to 1e-8 of |u|), which meets the oracle's
    contact rows exactly and moves the centre of mass as the oracle's J_com says it asks. Its
    velocity and position limits widened: the forms differ by design where the model's box binds (the HQP
    solves within it, the closed form scales into it)."""
    model = pin.Model(talos.model)
    model.velocityLimit[6:] = 1e4
    model.lowerPositionLimit[7:], model.upperPositionLimit[7:] = -1e3, 1e3   # (nor its position limits)
    talos = replace(talos, model=model)
    sc = load_any_scenario("humanoid_reach")
    q = state_of(talos, seed)
    snap = Kinematics(talos).snapshot(q, np.zeros((0, 3)), with_com=True)
    ctx = TaskContext(talos, snap, np.zeros(0), np.zeros(0), snap.l, snap.feet_world.copy(), sc.dt)
    feet = task_rows(FixedFeet(gain=5.0), ctx)
    com = next(t for t in sc.stack.tasks if t.name == "com")
    levels = sc.stack.levels[1:]   # feet, com, reach, rest (level 0: the bounds)
    moved = Stack([replace(com, position=tuple(snap.com + [0.02, -0.02, 0.0]))]).levels
    stack = Stack([levels[0], *moved, *levels[2:]])
    us = []
    for solver in ("analytic", "hqp"):
        ctl = wbc.Controller(talos, stack, solver=solver, n_points=0, dt=sc.dt)
        us.append(ctl.step(wbc.State(talos, q, snap.feet_world)).u)
    u = us[1]
    assert np.linalg.norm(us[0] - u) <= 1e-8 * np.linalg.norm(u)
    scale = np.linalg.norm(feet.b) + np.linalg.norm(feet.A) * np.linalg.norm(u)
    assert np.linalg.norm(feet.A @ u - feet.b) <= 1e-9 * scale
    assert np.allclose(snap.J_com[:2] @ u, 5.0 * np.array([0.02, -0.02]), rtol=0, atol=1e-8 * np.linalg.norm(u))

def _com_xy(rob, qs):
    data = rob.model.createData()
    return np.array([pin.centerOfMass(rob.model, data, q)[:2] for q in qs])


def test_the_humanoid_reaches_with_its_feet_fixed_and_its_centre_of_mass_held(talos):
    """humanoid_reach: the hand within 1 cm of its target, the 8 contact points within 0.01 mm of
    their footholds (Pinocchio, from the logged q; the first-order steps' drift, which the contact
    rows servo back) and the centre of mass within 0.1 mm of where it stood at every step; the
    same reach without the CoM level moves the CoM by more than 5 cm."""
    sc = load_any_scenario("humanoid_reach")
    run = run_tasks(talos, sc)
    assert run.summary()["verdict"]["passed"]
    oracle = Kinematics(talos)
    holds = oracle.feet_world(run.q[0])
    assert max(np.abs(oracle.feet_world(q) - holds).max() for q in run.q) < 1e-5   # measured: 4.4 um
    com = _com_xy(talos, run.q)
    assert np.abs(com - com[0]).max() < 1e-4
    data = talos.model.createData()
    pin.framesForwardKinematics(talos.model, data, run.q[-1])
    hand = data.oMf[talos.model.getFrameId("gripper_right_base_link")].translation
    assert np.linalg.norm(hand - next(t for t in sc.stack.tasks if t.name == "reach").position) < 0.01
    free = run_tasks(talos, sc.with_stack(sc.stack.without("com")))
    moved = _com_xy(talos, free.q)
    assert np.abs(moved - moved[0]).max() > 0.05


def test_wbc_rig_gives_a_bare_humanoid_urdf_its_soles_and_it_reaches_with_no_edit(tmp_path):
    """TALOS's URDF as example-robot-data ships it: `wbc rig` finds its two soles and their
    corners in the foot's collision mesh; the rig as written runs the humanoid reach to its verdict."""
    from example_robot_data.robots_loader import ROBOTS
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        loader = ROBOTS["talos"]()
    urdf = f"{loader.model_path}/{loader.path}/{loader.urdf_subpath}/{loader.urdf_filename}"
    rig = tmp_path / "talos.toml"
    done = subprocess.run([*WBC, "rig", urdf, "--out", str(rig)], capture_output=True, text=True, env=ENV, timeout=300)
    assert done.returncode == 0, done.stderr
    robot = wbc.load_robot(rig)
    assert robot.n_feet == 8 and robot.foot_frames[4].startswith("right_sole_link")
    sole = np.array(json.loads(next(line for line in rig.read_text().splitlines()
                                    if line.startswith("sole = ")).split("=", 1)[1].split("#")[0]))
    assert np.allclose(sole[:, :2], [[0.1002, 0.0621], [0.1002, -0.0621], [-0.1109, 0.0621], [-0.1109, -0.0621]],
                       atol=2e-3)   # the mesh's lowest face: 0.21 x 0.124 m
    done = subprocess.run([*WBC, "run", "humanoid_reach", "--robot", str(rig), "--check", "--json",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, env=ENV, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["final_error"]["reach"] < 0.01


@pytest.mark.parametrize("sole, message", [
    ("[[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]]", "expected at least 3 contact points not on one line"),
    ("[[0.1, 0.0, 0.0], [0.0, 0.0, 0.0], [-0.1, 0.0, 0.0]]", "expected at least 3 contact points not on one line"),
    ("[[0.1, 0.0], [0.0, 0.1], [-0.1, 0.0]]", "sole"),
])
def test_a_sole_that_cannot_stand_is_refused_in_one_line(tmp_path, sole, message):
    text = (shipped_dir("robots") / "talos.toml").read_text()
    start = text.index("sole = ")
    path = tmp_path / "talos.toml"
    path.write_text(text[:start] + f"sole = {sole}\n" + text[text.index("\n", start) + 1:])
    with pytest.raises(InputError) as err:
        wbc.load_robot(path)
    assert message in str(err.value) and "\n" not in str(err.value)



def test_a_humanoid_from_its_pinocchio_model_needs_no_rig_file(talos):
    """robot_from_model with the rig's keys as arguments: the same contact points, standing pose and
    reach as robots/talos.toml; the caller's model is left as it was."""
    from example_robot_data.robots_loader import ROBOTS
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        wrapper = ROBOTS["talos"]().robot
    model = wrapper.model
    frames = model.nframes
    half_sitting = next(np.array(e.data()) for e in model.referenceConfigurations if e.key() == "half_sitting")
    robot = wbc.robot_from_model(model, "talos", wrapper.visual_model, q=half_sitting,
                                 feet=["left_sole_link", "right_sole_link"], sole=SOLE)
    assert model.nframes == frames and robot.model.nframes == frames + 8
    assert robot.foot_frames == talos.foot_frames
    assert np.allclose(robot.q_neutral, talos.q_neutral, atol=1e-12)
    assert np.allclose(Kinematics(robot).feet_world(robot.q_neutral), Kinematics(talos).feet_world(talos.q_neutral),
                       atol=1e-12)
    sc = load_any_scenario("humanoid_reach").with_duration(0.5)
    ours, rigs = run_tasks(robot, sc), run_tasks(talos, sc)
    assert np.allclose(ours.u, rigs.u, rtol=0, atol=1e-12 * np.abs(rigs.u).max())
    with pytest.raises(wbc.ModelError, match="a floating base stands on its feet: expected a rig naming them"):
        wbc.robot_from_model(model)
    with pytest.raises(InputError, match="has a fixed base"):
        wbc.robot_from_model(wbc.load_robot("example-robot-data:ur5").model, feet=["tool0"])
