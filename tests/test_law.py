"""Properties of the closed-form law (eq. 14) on random states."""

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from conftest import random_state, robot
from oracles import ClosedFormLaw, Kinematics, damped_leg_inverse, rank_pinv

ROBOTS = st.sampled_from(["titan8", "solo12"])
SEEDS = st.integers(0, 2**32 - 1)


def state(name, seed):
    rob = robot(name)
    q, pts = random_state(rob, seed)
    kin = Kinematics(rob)
    snap = kin.snapshot(q, pts)
    rng = np.random.default_rng(seed)
    l_d = snap.l + rng.normal(scale=0.005, size=snap.l.size)        # stance errors of ~5 mm
    x = snap.x + rng.normal(scale=5.0, size=snap.x.size)             # features ~5 px off the model
    x_d = snap.x + rng.normal(scale=10.0, size=snap.x.size)
    return rob, snap, x, x_d, l_d


@settings(max_examples=200, deadline=None)
@given(name=ROBOTS, seed=SEEDS, K_l=st.floats(0.1, 50), K_x=st.floats(0.1, 50))
def test_vision_does_not_disturb_the_stance(name, seed, K_l, K_x):
    """Wherever J_lr has full row rank: J_lr r-dot = K_l (l_d - l) to 1e-9, whatever vision asks."""
    rob, snap, x, x_d, l_d = state(name, seed)
    s = np.linalg.svd(snap.J_lr, compute_uv=False)
    law = ClosedFormLaw(rob, K_l=K_l, K_x=K_x)
    assume(s[-1] > law.stance_rtol * s[0])  # the property is about full row rank (not coplanar feet)
    sol = law.solve(snap, x, x_d, l_d)
    np.testing.assert_allclose(snap.J_lr @ sol.rdot, K_l * (l_d - snap.l), rtol=0, atol=1e-9)
    assert sol.stance_rank == snap.l.size


@settings(max_examples=200, deadline=None)
@given(name=ROBOTS, seed=SEEDS)
def test_joint_rates_realise_the_foot_velocities(name, seed):
    """u = J_rtheta^-1 r-dot: away from singularities J_rtheta u = r-dot."""
    rob, snap, x, x_d, l_d = state(name, seed)
    sol = ClosedFormLaw(rob).solve(snap, x, x_d, l_d)
    assume(not sol.damped_legs)
    np.testing.assert_allclose(snap.J_rtheta @ sol.u, sol.rdot, rtol=0, atol=1e-10)


@settings(max_examples=200, deadline=None)
@given(name=ROBOTS, seed=SEEDS, twist=st.lists(st.floats(-0.05, 0.05), min_size=6, max_size=6))
def test_a_reachable_visual_error_is_corrected_at_rate_K_x(name, seed, twist):
    """With the stance met (l = l_d) and a visual error produced by a base motion, the law
    commands exactly J_xr r-dot = K_x (x_d - x) and moves the feet rigidly (J_lr r-dot = 0)."""
    rob = robot(name)
    q, pts = random_state(rob, seed)
    snap = Kinematics(rob).snapshot(q, pts)
    err = snap.J_xp @ np.asarray(twist)
    law = ClosedFormLaw(rob, K_l=5.0, K_x=7.0)
    sol = law.solve(snap, snap.x, snap.x + err, snap.l)
    np.testing.assert_allclose(snap.J_xr @ sol.rdot, 7.0 * err, rtol=0, atol=1e-8 * max(1, np.abs(err).max()))
    np.testing.assert_allclose(snap.J_lr @ sol.rdot, 0.0, atol=1e-10)


def literal_eq14(snap, x, x_d, l_d, K_l, K_x, rcond):
    """Eq. 14 transcribed as printed, with numpy pinv at a relative cut-off `rcond`."""
    Jl_p = np.linalg.pinv(snap.J_lr, rcond=rcond)
    P = np.eye(snap.J_lr.shape[1]) - Jl_p @ snap.J_lr
    el = K_l * (l_d - snap.l)
    rdot = Jl_p @ el + P @ np.linalg.pinv(snap.J_xr @ P, rcond=rcond) @ (K_x * (x_d - x) - snap.J_xr @ Jl_p @ el)
    return np.linalg.solve(snap.J_rtheta, rdot)


@pytest.mark.parametrize("name", ["titan8", "solo12"])
def test_null_space_basis_form_equals_eq14_as_printed(name):
    """N (J_xr N)^+ = P (J_xr P)^+: the basis form is eq. 14, on 40 well-conditioned random
    states (J_lr with s_min / s_max >= 1e-2, where the literal form is a sound reference)."""
    checked = 0
    for seed in range(400):
        rob, snap, x, x_d, l_d = state(name, seed)
        s = np.linalg.svd(snap.J_lr, compute_uv=False)
        if s[-1] < 1e-2 * s[0]:
            continue
        u = ClosedFormLaw(rob, K_l=3.0, K_x=4.0).solve(snap, x, x_d, l_d).u
        ref = literal_eq14(snap, x, x_d, l_d, 3.0, 4.0, rcond=1e-6)
        np.testing.assert_allclose(u, ref, rtol=0, atol=1e-8 * max(1.0, np.abs(ref).max()))
        checked += 1
        if checked == 40:
            return
    pytest.fail(f"only {checked} well-conditioned states among 400 seeds")


def test_rank_pinv_cuts_the_flex_of_coplanar_feet():
    """Flat ground, 4 feet: J_lr has rank 5 with the 6th singular value at rounding level; a
    perturbation of 1e-9 in the feet must not make J_lr^+ explode (docs/method.md's first trap)."""
    rob = robot("titan8")
    kin = Kinematics(rob)
    r = kin.foot_positions_base(rob.q_neutral)
    rng = np.random.default_rng(1)
    for _ in range(20):
        _, J = kin.distances(r + rng.normal(scale=1e-9, size=r.shape))
        res = rank_pinv(J, 1e-3)
        assert res.rank == 5
        assert np.abs(res.pinv).max() < 10.0
        assert np.abs(J @ res.null).max() < 1e-8
    # numpy's default cut-off keeps the noise singular value and blows up
    assert np.abs(np.linalg.pinv(J)).max() > 1e3


def test_damped_leg_inverse_bounds_the_rates_at_a_singularity():
    B = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1e-6]])
    inv, damped = damped_leg_inverse(B, 0.02)
    assert damped
    assert np.abs(inv).max() <= 1 / (2 * 0.02) + 1e-12
    inv, damped = damped_leg_inverse(np.eye(3), 0.02)
    assert not damped and np.allclose(inv, np.eye(3))
