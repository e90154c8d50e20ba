"""The model's own limits bound every command of every stack and solver (issue 34, A).

The kernel's box (wbc/kernel/src/solvers.hpp, model_box) is restated on its own in
tests/oracles.py (model_box, confine): each joint's rate within its URDF velocity limit, its
position one period ahead within its limits, a joint past a limit brought back at a bounded rate.
The default solver follows the stack; the closed form refuses inequality tasks unless asked.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import oracles
import wbc
from wbc.core.controller import Controller
from wbc.core.kinematics import collision_distances, collision_pairs
from wbc.core.solvers import ClosedForm
from wbc.core.state import State
from wbc.core.task import Rows, Stack
from wbc.core.tasks import FrameTask, PythonTask, Regularization
from wbc.lab.taskrun import run_tasks, scenario_robot
from wbc.lab.taskscenario import load_task_scenario
from wbc.base.resources import shipped_dir


@functools.cache
def arm_obstacle():
    sc = load_task_scenario(shipped_dir("tasks") / "arm_obstacle.toml")
    return sc, scenario_robot(wbc.load_robot(sc.robot), sc)


def drive(robot, ctl, dt, steps):
    """(largest |u_j| / v_j, the closest watched pair (m)) of `steps` steps from the standing pose."""
    state, worst, closest = State.standing(robot), 0.0, np.inf
    for _ in range(steps):
        u = ctl.step(state).u
        worst = max(worst, float(np.max(np.abs(u) / robot.velocity_limit)))
        state.integrate(u, dt)
        closest = min(closest, float(np.nanmin(collision_distances(robot, state.q))))
    return worst, closest


def test_the_default_controller_honours_a_stack_with_inequalities():
    """wbc.Controller(robot, stack) on the panda reach among obstacles takes the HQP (the closed
    form would end 117 mm inside the ball): no watched pair below its safety distance."""
    sc, robot = arm_obstacle()
    ctl = Controller(robot, sc.stack, n_points=0, dt=sc.dt)
    assert ctl.form == "hqp"
    worst, closest = drive(robot, ctl, sc.dt, sc.steps)
    safety = sc.stack.find("collision_avoidance").safety
    assert closest >= safety - 1e-4 * safety and worst <= 1 + 1e-9


def test_the_closed_form_refuses_inequalities_unless_asked_by_name():
    sc, robot = arm_obstacle()
    with pytest.raises(wbc.InputError, match="the closed form cannot honour the inequality tasks limits, speed, "
                                             "collision: expected the HQP"):
        Controller(robot, sc.stack, "analytic", n_points=0, dt=sc.dt)
    ignoring = Controller(robot, sc.stack, ClosedForm(ignore_inequalities=True), n_points=0, dt=sc.dt)
    worst, closest = drive(robot, ignoring, sc.dt, 60)
    assert worst <= 1 + 1e-12   # asked to drop the stack's rows: the model's limits still hold
    assert Controller(robot, sc.stack.without("limits").without("speed").without("collision"), n_points=0,
                      dt=sc.dt).form == "recursive null space"   # no inequality: the closed form


def test_without_a_velocity_task_every_command_is_within_the_urdf_limits():
    """The reach with no JointVelocityLimits under the HQP (5.5 -> 34.8 -> 314 rad/s before):
    every command within the model's limits, every pair at its safety distance."""
    sc, robot = arm_obstacle()
    ctl = Controller(robot, sc.stack.without("speed"), "hqp", n_points=0, dt=sc.dt)
    worst, closest = drive(robot, ctl, sc.dt, sc.steps)
    safety = sc.stack.find("collision_avoidance").safety
    assert 0.99 <= worst <= 1 + 1e-9 and closest >= safety - 1e-4 * safety   # the limit binds, and holds


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
@pytest.mark.parametrize("past", [0.01, 0.5])
def test_a_joint_past_its_limit_comes_back_at_a_bounded_rate(solver, past):
    """An encoder `past` rad beyond joint1's upper limit, a reach pulling it further: the joint
    comes back, at most at its velocity limit (-6.09 rad/s against 2.17 before)."""
    _, robot = arm_obstacle()
    stack = FrameTask(name="reach", frame="panda_hand", position=(0.3, 0.5, 0.6), gain=50.0) / Regularization(
        name="rest", space="joints")
    state = State.standing(robot)
    j = 1
    state.q[j] = robot.joint_upper[j] + past
    dt = 0.001
    u = Controller(robot, stack, solver, n_points=0, dt=dt).step(state).u
    v = robot.velocity_limit
    assert np.all(np.abs(u) <= v * (1 + 1e-12))
    assert -v[j] * (1 + 1e-12) <= u[j] <= max(-past / dt, -v[j]) * (1 - 1e-12)   # back towards the limit


def test_an_infeasible_constraint_gives_bounded_rates_and_names_its_rows():
    """A constraint demanding joint0 > 10 rad/s (above its 2.17 rad/s limit): the HQP meets it in
    least squares inside the model's box, at the limit, and names the row it could not meet."""
    _, robot = arm_obstacle()
    nj = robot.n_joints
    C, d = -np.eye(nj)[:1], np.array([-10.0])
    push = PythonTask(name="push", rows_fn=lambda ctx: Rows.make(nj, C=C, d=d), constraint=True)
    sol = Controller(robot, Stack([push]) / Regularization(name="rest", space="joints"), n_points=0,
                     dt=0.01).step(State.standing(robot))
    assert sol.u[0] == pytest.approx(robot.velocity_limit[0], rel=1e-12)
    level = sol.levels[0]
    assert not level.met and level.violation == pytest.approx(10.0 - robot.velocity_limit[0], rel=1e-9)
    assert level.conflicts and "push" in level.conflicts[0]


def test_an_infeasible_start_fails_the_verdict_and_names_the_rows(tmp_path):
    """arm_obstacle with joint-limit margins of 0.3 rad (m for the fingers, 4 cm of travel): the
    fingers cannot be 0.3 m from both ends, and joints that start nearer a limit cannot leave the
    margin in one period; rates within the model's limits, the verdict fails on violation_max
    naming the rows, `wbc run --check` exits 1."""
    import subprocess
    import sys

    text = (shipped_dir("tasks") / "arm_obstacle.toml").read_text()
    assert "margin = 0.0 " in text
    path = tmp_path / "tight.toml"
    path.write_text(text.replace("margin = 0.0 ", "margin = 0.3 ").replace("duration = 3.0", "duration = 0.1"))
    sc = load_task_scenario(path)
    s = run_tasks(wbc.load_robot(sc.robot), sc).summary()
    assert s["u_over_limit_max"] <= 1 + 1e-9 and not s["verdict"]["checks"]["violation_max"]
    level = next(n for n in s["violation_max"] if n.startswith("limits"))
    assert s["violation_max"][level] > 1e-3 and any("finger" in row for row in s["conflicts"][level])
    done = subprocess.run([sys.executable, "-m", "wbc.app.cli", "run", str(path), "--check", "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 1, done.stderr
    assert "violation_max" in done.stdout and "violated by up to" in done.stdout


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), gain=st.floats(1.0, 1e4), solver=st.sampled_from(["analytic", "hqp"]),
       dt=st.sampled_from([0.001, 0.01, 0.033]))
def test_every_command_is_within_the_model_box(seed, gain, solver, dt):
    """Random configurations (some joints past their limits), a reach at any gain (singular
    arms included): u within the oracle's box of the model's limits (to 1e-9 of the limit), for
    the closed form and the HQP."""
    _, robot = arm_obstacle()
    rng = np.random.default_rng(seed)
    state = State.standing(robot)
    lo_q, hi_q = robot.joint_lower, robot.joint_upper
    state.q[:robot.n_joints] = rng.uniform(lo_q - 0.05, hi_q + 0.05)
    target = tuple(rng.uniform(-1.5, 1.5, 3))
    stack = FrameTask(name="reach", frame="panda_hand", position=target, gain=gain) / Regularization(
        name="rest", space="joints")
    u = Controller(robot, stack, solver, n_points=0, dt=dt).step(state).u
    lo, hi = oracles.model_box(robot, state.q, dt)
    v = robot.velocity_limit
    assert np.all(u >= lo - 1e-9 * v) and np.all(u <= hi + 1e-9 * v), (u, lo, hi)


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_an_estimators_test_motions_stay_within_the_model_limits(solver):
    """From no model the estimation adds test motions to the law's command while it explores; a
    law already at its velocity limits (its stance asked off by 5 cm, which the vision's zero
    estimate leaves for the stance alone) gets the sum back within them (it went 5 % past on MuJoCo)."""
    from conftest import PAPER, measured_state
    from wbc.lab.aids import ImageAids
    from wbc.lab.estimation import Estimation

    rob = wbc.load_robot("titan8")
    snap, state, meas = measured_state(rob, 4, noise_px=0.0)
    ctl = Controller(rob, PAPER, solver, x_d=snap.x, l_d=snap.l + 0.05, n_points=meas.points.shape[0])
    aids = ImageAids(ctl, snap.x, 0.033, estimation=Estimation(method="broyden", start="exploration",
                                                               exploration_amplitude=0.05))
    sol = aids.step(0.0, state, wbc.Measurement(snap.x, points=meas.points))
    assert aids.exploring
    v = rob.velocity_limit
    law = ctl.u.copy()
    assert np.max(np.abs(law) / v) == pytest.approx(1.0, rel=1e-9)     # the law alone at its limit
    assert np.all(np.abs(sol.u) <= v * (1 + 1e-12)) and not np.array_equal(sol.u, law)   # a test motion, within


G1_REACH = """kind = "tasks"
name = "g1_reach"
description = "g1 reaches ahead with its right hand, self-collision kept at 10 mm"
robot = "{rig}"
solver = "hqp"

[timing]
dt = 0.01
duration = 1.0

[stack]
constraints = ["limits", "speed", "collision"]
levels = [["feet"], ["reach"], ["rest"]]

[tasks.limits]
type = "joint_position_limits"
margin = 0.0

[tasks.speed]
type = "joint_velocity_limits"

[tasks.collision]
type = "collision_avoidance"
influence = 0.05
safety = 0.010
damping = 0.5
pairs = "all"

[tasks.feet]
type = "fixed_feet"
gain = 5.0

[tasks.reach]
type = "frame_task"
frame = "right_rubber_hand"
position = [0.3, -0.2, 0.1]
gain = 2.0

[tasks.rest]
type = "posture"
gain = 1.0

[expect]
error_max_m = 10.0
error_max_rad = 10.0
"""


@pytest.mark.slow
def test_g1s_infeasible_start_gives_bounded_rates_names_the_pairs_and_fails(tmp_path):
    """g1 from example-robot-data as a new user rigs it (`wbc rig`, its proposal unedited), then
    reaching with self-collision at d_s = 10 mm: at q = 0 several watched pairs already sit inside
    d_s (the torso and a shoulder at 7.8 mm, each elbow and its wrist), so the constraint level
    cannot be met. Every command within the URDF's velocity limits, the level's conflict named
    as pairs that start inside d_s, the hand still closing on its target, `wbc run --check` exits 1
    on violation_max alone (the error bounds here are loose)."""
    import json
    import subprocess
    import sys

    from example_robot_data.robots_loader import getModelPath

    urdf = "g1_description/urdf/g1_29dof_rev_1_0.urdf"
    urdf = Path(getModelPath(urdf)) / urdf
    rig = tmp_path / "g1.toml"
    done = subprocess.run([sys.executable, "-m", "wbc.app.cli", "rig", str(urdf), "--out", str(rig)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    scenario = tmp_path / "g1_reach.toml"
    scenario.write_text(G1_REACH.format(rig=rig))
    done = subprocess.run([sys.executable, "-m", "wbc.app.cli", "run", str(scenario), "--check", "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 1, done.stdout + done.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["u_over_limit_max"] <= 1 + 1e-9
    failed = [k for k, ok in s["verdict"]["checks"].items() if not ok]
    assert failed == ["violation_max"], s["verdict"]
    assert "violation_max" in done.stdout and "violated by up to" in done.stdout
    level = next(n for n in s["violation_max"] if n.startswith("limits"))
    assert s["violation_max"][level] > 1e-3
    assert s["final_error"]["reach"] < 0.5 * s["initial_error"]["reach"]

    robot = wbc.load_robot(str(rig))
    names = collision_pairs(robot)
    start = collision_distances(robot, State.standing(robot).q)
    assert s["distance_min_t_s"] == 0.0 and s["distance_min_m"] == pytest.approx(start.min(), abs=1e-9)
    assert start.min() < 0.010
    conflicts = s["conflicts"][level]
    assert conflicts and all(row.startswith("collision: ") for row in conflicts), conflicts
    for row in conflicts:
        assert start[names.index(row.removeprefix("collision: "))] < 0.010, row
