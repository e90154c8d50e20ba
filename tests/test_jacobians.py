"""Every Jacobian of the snapshot against central finite differences on random configurations.

Relative error ||J - J_fd|| / ||J|| <= 1e-6 on 50 random configurations of each robot.
Base perturbations are ground-frame twists [dp; dw]: p' = p + dp, R' = exp(dw) R (the paper's
p-dot convention).
"""

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_state
from oracles import Kinematics, kabsch, local_from_world
from wbc.core.kinematics import base_pose, with_base_pose

SEEDS = range(50)
H = 1e-6


def rel_err(J, fd):
    return np.linalg.norm(J - fd) / np.linalg.norm(J)


def central(f, x0, h=H):
    """Columns (f(x0 + h e_k) - f(x0 - h e_k)) / 2h."""
    cols = []
    for k in range(x0.size):
        e = np.zeros_like(x0)
        e[k] = h
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * h))
    return np.column_stack(cols)


def moved(q, twist):
    R, p = base_pose(q)
    return with_base_pose(q, pin.exp3(twist[3:]) @ R, p + twist[:3])


@pytest.mark.parametrize("seed", SEEDS)
def test_J_rtheta(two_robots, seed):
    q, pts = random_state(two_robots, seed)
    kin = Kinematics(two_robots)
    snap = kin.snapshot(q, pts)

    def r_of(theta):
        qq = q.copy()
        qq[7:] = theta
        return kin.foot_positions_base(qq).reshape(-1)

    assert rel_err(snap.J_rtheta, central(r_of, q[7:].copy())) < 1e-6


@pytest.mark.parametrize("seed", SEEDS)
def test_J_lr(two_robots, seed):
    q, pts = random_state(two_robots, seed)
    kin = Kinematics(two_robots)
    snap = kin.snapshot(q, pts)
    fd = central(lambda r: kin.distances(r.reshape(-1, 3))[0], snap.r.reshape(-1))
    assert rel_err(snap.J_lr, fd) < 1e-6


@pytest.mark.parametrize("seed", SEEDS)
def test_J_rp_feet_fixed_in_the_ground(two_robots, seed):
    q, pts = random_state(two_robots, seed)
    kin = Kinematics(two_robots)
    snap = kin.snapshot(q, pts)
    feet = snap.feet_world

    def r_of(twist):
        R, p = base_pose(moved(q, twist))
        return ((feet - p) @ R).reshape(-1)

    assert rel_err(snap.J_rp, central(r_of, np.zeros(6))) < 1e-6


@pytest.mark.parametrize("seed", SEEDS)
def test_J_xp(two_robots, seed):
    q, pts = random_state(two_robots, seed)
    kin = Kinematics(two_robots)
    snap = kin.snapshot(q, pts)
    fd = central(lambda tw: kin.project_points(moved(q, tw), pts), np.zeros(6))
    assert rel_err(snap.J_xp, fd) < 1e-6


@pytest.mark.parametrize("seed", SEEDS)
def test_J_xr_through_the_rigid_fit(two_robots, seed):
    """x as a function of the feet r: the base pose is the rigid least-squares fit of r onto the
    footholds (what the simulator does), then the cameras see the points from there."""
    q, pts = random_state(two_robots, seed)
    kin = Kinematics(two_robots)
    snap = kin.snapshot(q, pts)
    feet = snap.feet_world

    def x_of(r):
        R, p = kabsch(r.reshape(-1, 3), feet)
        return kin.project_points(with_base_pose(q, R, p), pts)

    assert rel_err(snap.J_xr, central(x_of, snap.r.reshape(-1))) < 1e-6


def test_J_rp_spans_the_null_space_of_J_lr(two_robots):
    """Rigid motions keep every distance: J_lr J_rp = 0 exactly (to rounding)."""
    for seed in range(10):
        q, pts = random_state(two_robots, seed)
        snap = Kinematics(two_robots).snapshot(q, pts)
        assert np.abs(snap.J_lr @ snap.J_rp).max() < 1e-12


@pytest.mark.parametrize("seed", range(10))
def test_ground_frame_twist_to_pinocchio_velocity(two_robots, seed):
    """The one conversion: integrating Pinocchio's v = local_from_world(R) [p-dot; omega] moves
    the base as the ground-frame twist does (p' = p + h p-dot, R' = exp(h omega) R)."""
    q, _ = random_state(two_robots, seed)
    twist = np.random.default_rng(seed).normal(size=6)
    R, _ = base_pose(q)
    v = np.zeros(two_robots.model.nv)
    v[:6] = local_from_world(R) @ twist
    h = 1e-6
    got = (pin.integrate(two_robots.model, q, v * h), pin.integrate(two_robots.model, q, -v * h))
    want = (moved(q, h * twist), moved(q, -h * twist))
    d_got = pin.difference(two_robots.model, got[1], got[0]) / (2 * h)
    d_want = pin.difference(two_robots.model, want[1], want[0]) / (2 * h)
    np.testing.assert_allclose(d_got, d_want, atol=1e-6)
