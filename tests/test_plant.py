"""The plants (wbc.lab.plant, wbc.lab.mujoco_plant): the MuJoCo model against Pinocchio's, the statics
of standing, what the law may read, falls, and short physics runs of both solvers."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import wbc
from conftest import robot, within
from wbc.base.errors import InputError
from wbc.lab.faults import FootSlide
from wbc.lab.log import summarize
from wbc.lab.mujoco_plant import MujocoPlant, build_spec
from wbc.lab.plant import Encoders, Fall, PlantSettings
from wbc.lab.sim import RunStopped, Simulation, run
from wbc.core.state import State

SHORT = 2.0   # s of physics in the suite; the 14 s runs are in the README's table (docs/measurements.md)


@pytest.mark.parametrize("name", ["titan8", "solo12", "go1", "anymal"])
def test_the_mujoco_model_is_pinocchio_model_joint_by_joint(name):
    """Same joints in the same order, same total mass, and the feet's soles where Pinocchio's foot
    frames are at the start (MuJoCo's own forward kinematics)."""
    rob = robot(name)
    st = State.standing(rob).refit()
    m = build_spec(rob, PlantSettings(type="mujoco"), st.q, 0.0).compile()
    d = mujoco.MjData(m)
    d.qpos[:3], d.qpos[3:7], d.qpos[7:] = st.q[:3], np.roll(st.q[3:7], 1), st.q[7:]
    mujoco.mj_forward(m, d)
    assert [m.joint(i).name for i in range(1, m.njnt)] == list(rob.model.names[2:])
    assert m.body_mass.sum() == pytest.approx(pin.computeTotalMass(rob.model), rel=1e-9)
    r = PlantSettings().foot_radius_m
    soles = np.array([d.geom_xpos[m.geom(f"foot{k}").id] - [0, 0, r] for k in range(rob.n_feet)])
    np.testing.assert_allclose(soles, st.feet, atol=1e-9)
    # and the moving parts: pinocchio's and MuJoCo's foot frames agree at another configuration
    q = st.q.copy()
    q[7:] += np.random.default_rng(0).uniform(-0.2, 0.2, rob.n_joints)
    d.qpos[7:] = q[7:]
    mujoco.mj_forward(m, d)
    data = rob.model.createData()
    pin.framesForwardKinematics(rob.model, data, q)
    for k, f in enumerate(rob.foot_ids):
        body = m.geom_bodyid[m.geom(f"foot{k}").id]
        frame = rob.model.frames[f]
        want = data.oMi[frame.parentJoint].act(frame.placement.translation)
        R, p = d.xmat[body].reshape(3, 3), d.xpos[body]
        local = rob.model.frames[f].placement.translation
        np.testing.assert_allclose(R @ local + p, want, atol=1e-9)


@pytest.mark.parametrize("name", ["titan8", "anymal"])
def test_standing_the_floor_carries_the_weight(name):
    rob = robot(name)
    plant = MujocoPlant(rob, PlantSettings(type="mujoco"))
    total = plant.contact_force.sum(axis=0)
    weight = pin.computeTotalMass(rob.model) * 9.81
    assert total[2] == pytest.approx(weight, rel=1e-3)
    assert abs(total[0]) + abs(total[1]) <= 1e-3 * weight
    assert (plant.contact_force[:, 2] > 0).all()   # every foot carries load


def test_encoders_add_noise_then_quantise():
    enc = Encoders(PlantSettings(encoder_noise_rad=0.0, encoder_resolution_rad=0.01))
    np.testing.assert_allclose(enc.read(np.array([0.014, -0.016, 0.5])), [0.01, -0.02, 0.5], atol=1e-15)
    noisy = Encoders(PlantSettings(encoder_noise_rad=1e-3, seed=3)).read(np.zeros(20000))
    assert noisy.std() == pytest.approx(1e-3, rel=0.03)


def test_the_law_reads_its_encoders_and_odometry_not_the_truth():
    """With noisy encoders on MuJoCo, the configuration the law solved at is its encoders' angles
    with the base fitted onto the footholds it believes in — not the true one."""
    sc = wbc.load_scenario().with_plant("mujoco")
    sc = replace(sc, plant=replace(sc.plant, encoder_noise_rad=2e-4, seed=5))
    sim = Simulation(robot("titan8"), sc)
    for k in range(3):
        st = sim.step(k)
        fit = State(sim.robot, st.q_estimate, sim.believed.copy()).refit()
        np.testing.assert_allclose(fit.q, st.q_estimate, atol=1e-12)                   # an odometry fit
        assert np.abs(st.q_estimate[7:] - st.q[7:]).max() > 1e-5                  # of noisy angles
        assert np.all(st.targets == sim.target(k * sc.dt))                      # the log's truth ...
        assert not np.allclose(st.law_points, st.targets, atol=1e-9)            # ... is not the law's
        sim.advance(st)


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_a_short_physics_sway_follows_the_target_on_the_ground(solver):
    sc = wbc.load_scenario().with_plant("mujoco").with_duration(SHORT)
    res = run(robot("titan8"), sc, solver)
    s = summarize(res)
    still = np.linalg.norm(res.x_still[:, :2] - res.x_d[:2], axis=1).max()
    assert s["error_peak_px"] <= 0.15 * still
    assert s["stance_error_max_m"] <= 1e-3 and s["foot_slip_max_m"] <= 2e-3
    assert s["foot_lift_steps"] == 0 and s["friction_cone_max"] <= 0.5
    assert s["all_finite"] and s["verdict"]["passed"]
    weight = pin.computeTotalMass(robot("titan8").model) * 9.81
    assert within(res.contact_force[:, :, 2].sum(axis=1), np.full(res.t.size, weight), 0.02)


def test_a_robot_that_cannot_hold_itself_up_stops_the_run_naming_the_fall():
    sc = wbc.load_scenario().with_plant("mujoco").with_duration(SHORT)
    sc = replace(sc, plant=replace(sc.plant, kp=2.0, kv=0.1))
    with pytest.raises(RunStopped) as info:
        run(robot("titan8"), sc)
    assert isinstance(info.value.cause, Fall)
    assert info.value.result.t.size >= 1 and "fall" in info.value.result.stop_reason


def test_a_foot_slide_fault_is_refused_on_the_physics_plant():
    sc = wbc.load_scenario().with_plant("mujoco")
    sc = replace(sc, faults=replace(sc.faults, foot_slides=(FootSlide(1.0, 0, np.array([0.01, 0.0, 0.0])),)))
    with pytest.raises(InputError, match="kinematic plant only"):
        Simulation(robot("titan8"), sc)


def test_a_control_loop_faster_than_its_camera_keeps_the_last_image_between_frames():
    """11 ms control, 33 ms frames: the law's features change only every third step, and the
    sway is as good as at one image a step; feed-forward, which needs an image per step, refuses."""
    sc = wbc.load_scenario()
    sc = replace(sc, dt=0.011, sensing=replace(sc.sensing, frame_period=0.033)).with_duration(2.0)
    res = run(robot("titan8"), sc)
    changed = np.flatnonzero(np.any(np.diff(res.x, axis=0) != 0, axis=1)) + 1
    assert np.all(changed % 3 == 0) and changed.size >= 50
    assert summarize(res)["peak_ratio"] <= 0.1
    with pytest.raises(InputError, match="frame_period = 0.033 s is longer than dt = 0.011 s"):
        Simulation(robot("titan8"), replace(sc, feedforward=replace(sc.feedforward, enabled=True)))


def test_the_commands_run_on_the_physics_plant_and_plot_it(tmp_path, capsys):
    import json

    from wbc.app.cli import main

    out = tmp_path / "o"
    assert main(["sway", "--plant", "mujoco", "--duration", "1", "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["plant"] == "mujoco" and s["friction_cone_max"] is not None and s["verdict"]["passed"]
    with np.load(out / "run.npz", allow_pickle=False) as log:
        assert str(log["plant"]) == "mujoco" and log["contact_force"].shape == (s["steps"], 4, 3)
        assert log["contact_force"][:, :, 2].min() > 0
    assert main(["plot", str(out)]) == 0
    assert (out / "physics.png").read_bytes()[:4] == b"\x89PNG" and not (out / "detection.png").exists()
    capsys.readouterr()
    assert main(["plants", "--duration", "1", "--out", str(tmp_path / "p"), "--json"]) == 0
    both = json.loads(capsys.readouterr().out)["plants"]
    assert set(both) == {"kinematic", "mujoco"} and both["kinematic"]["friction_cone_max"] is None
    assert (tmp_path / "p" / "plants.png").read_bytes()[:4] == b"\x89PNG"


def test_the_estimation_from_no_model_gets_excited_on_the_physics_plant_too():
    """The servos turn part of each test motion into other directions: the excitation test at
    half the guard (wbc.lab.estimation.EXCITED_SHARE) is still met, so vision starts and follows."""
    sc = wbc.load_scenario("sway_miscalibrated_exploration").with_plant("mujoco").with_duration(2.5)
    sim = Simulation(robot("titan8"), sc)
    started = None
    for k in range(sc.steps):
        st = sim.step(k)
        if started is None and sim.aids.estimation.estimator.excited:
            started = k
        sim.advance(st)
    assert started is not None and started <= 20
    assert np.abs(sim.aids.J_law).max() > 0 and np.abs(st.u).max() > 1e-3   # the law follows the target
