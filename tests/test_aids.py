"""wbc.lab.aids.ImageAids in a loop of one's own: the simulation's step, step for step; nothing
without settings; bad input refused."""

from dataclasses import replace

import numpy as np
import pytest

import wbc
from conftest import PAPER, measured_state, robot
from wbc.lab.aids import ImageAids
from wbc.base.errors import InputError
from wbc.lab.estimation import Estimation
from wbc.lab.faults import law_model
from wbc.lab.feedforward import FeedForward
from wbc.lab.scenario import load_scenario
from wbc.lab.sim import Simulation, taught_points
from wbc.core.solvers import make_solver
from wbc.core.tasks import Regularization, StanceDistances


@pytest.mark.parametrize("name", ["sway_miscalibrated_rls", "sway_miscalibrated_exploration"])
def test_a_loop_of_ones_own_with_image_aids_is_the_simulation_step_for_step(name):
    """The miscalibrated rig, RLS estimation and feed-forward, no latency, 2.5 s (the
    exploration, then both aids): a user's loop of Controller, ImageAids.step and
    State.integrate commands what wbc.run does, to 1e-9 of max |u|."""
    sc = load_scenario(name)
    sc = replace(sc.with_duration(2.5), latency_frames=0,
                 feedforward=replace(sc.feedforward, enabled=True))
    rob = wbc.load_robot("titan8")
    logged = wbc.run(rob, sc, "hqp")
    assert not logged.saturated.any()   # the simulation clips rates at the limits; a plain loop does not

    world = Simulation(rob, sc, "hqp")   # for its target motion and start, nothing else
    believed = law_model(rob, sc.faults)
    controller = wbc.Controller(believed, sc.stack, make_solver("hqp", rtol=sc.rank_rtol), n_points=3,
                                dt=sc.dt, x_d=world.x_d, l_d=world.l_d)
    truth = wbc.core.kinematics.Kinematics(rob, 3)
    state = wbc.State.standing(rob).refit()
    # the law's first image Jacobian at the points its first image gives (never the true targets)
    taught = taught_points(believed, 3, state.q, world.x_d, sc.target_distance)
    J_model = wbc.core.kinematics.Kinematics(believed, 3).snapshot(state.q, taught)["J_xp"]
    aids = ImageAids(controller, world.x_d, sc.dt, 0, sc.feedforward, sc.estimation, J_model,
                     sc.sensing.noise_px, sc.sensing.round_pixels)
    for k in range(logged.t.size):
        t = k * sc.dt
        points = world.target(t)
        x = truth.snapshot(state.q, points)["x"]
        u = aids.step(t, state, wbc.Measurement(x, points=points)).u
        scale = np.abs(logged.u).max()
        assert np.abs(u - logged.u[k]).max() <= 1e-9 * scale, (k, t)
        state.integrate(u, sc.dt)
    assert aids.velocity is not None and not aids.exploring   # both aids at work by the end
    np.testing.assert_allclose(aids.estimation.J, logged.jacobian[-1], rtol=0, atol=1e-9 * np.abs(logged.jacobian[-1]).max())


def test_image_aids_without_settings_leave_the_controller_as_it_is():
    rob = robot("titan8")
    snap, state, meas = measured_state(rob, 2, noise_px=2.0)
    plain = wbc.Controller(rob, PAPER, "hqp", x_d=snap.x, l_d=snap.l * 1.001)
    aided = wbc.Controller(rob, PAPER, "hqp", x_d=snap.x, l_d=snap.l * 1.001, n_points=meas.points.shape[0])
    aids = ImageAids(aided, snap.x, 0.033)
    solution = aids.step(0.0, state, meas)
    np.testing.assert_array_equal(solution.u, plain.step(state, meas).u)
    assert aids.J_law is None and aids.velocity is None and not aids.exploring


def test_image_aids_give_the_controller_their_reference_again_after_another_was_set():
    """The aids' reference is the controller's at every aided step: one set on the controller
    between two steps is replaced by the aids' (and the step answers as at the aids' reference)."""
    rob = robot("titan8")
    snap, state, meas = measured_state(rob, 3, noise_px=1.0)
    ctl = wbc.Controller(rob, PAPER, "hqp", l_d=snap.l, n_points=meas.points.shape[0])
    aids = ImageAids(ctl, snap.x, 0.033)
    first = aids.step(0.0, state, meas).u.copy()
    ctl.x_d = snap.x + 5.0
    again = aids.step(0.033, state, meas).u
    np.testing.assert_array_equal(ctl.x_d, snap.x)
    np.testing.assert_allclose(again, first, rtol=0, atol=1e-12 * np.abs(first).max())


def test_image_aids_refuse_what_they_cannot_use():
    rob = robot("titan8")
    snap, state, meas = measured_state(rob, 4, noise_px=0.0)
    ctl = wbc.Controller(rob, PAPER, "hqp", x_d=snap.x, n_points=meas.points.shape[0])
    with pytest.raises(InputError, match=r"an estimation from the model needs J_model.*shape \(12, 6\)"):
        ImageAids(ctl, snap.x, 0.033, estimation=Estimation(method="rls"))
    with pytest.raises(InputError, match=r"J_model has shape \(12, 3\): expected \(12, 6\)"):
        ImageAids(ctl, snap.x, 0.033, estimation=Estimation(method="rls"), J_model=np.zeros((12, 3)))
    blind = ImageAids(ctl, snap.x, 0.033, estimation=Estimation(method="broyden", start="exploration"))
    assert blind.J_law is not None and not blind.J_law.any()   # from no model: zero until excited
    no_image = wbc.Controller(rob, StanceDistances(name="stance") / Regularization(name="reg"), "hqp")
    with pytest.raises(InputError, match=r"\[feedforward\] enabled: the stack has 0 image_points gain"):
        ImageAids(no_image, snap.x, 0.033, feedforward=FeedForward(enabled=True))
    with pytest.raises(InputError, match="the measurement has no features"):
        ImageAids(ctl, snap.x, 0.033).step(0.0, state, wbc.Measurement(points=meas.points))
