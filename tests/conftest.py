"""Shared fixtures: robots are loaded once per session; random states are seeded."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest

import wbc
from wbc.kinematics import Kinematics, with_base_pose


@functools.cache
def robot(name: str) -> wbc.Robot:
    return wbc.load_robot(name)


@pytest.fixture(params=["titan8", "solo12"])
def two_robots(request) -> wbc.Robot:
    return robot(request.param)


def random_state(rob: wbc.Robot, seed: int, joint_spread: float = 0.3, n_points: int = 3, neutral: bool = False):
    """A random configuration (joints around neutral, any base pose) and points ahead of every
    camera; with neutral=True, the neutral flat-ground stance and random points."""
    rng = np.random.default_rng(seed)
    q = rob.q_neutral.copy()
    q[7:] += rng.uniform(-joint_spread, joint_spread, rob.n_joints)
    q[7:] = np.clip(q[7:], rob.joint_lower + 1e-3, rob.joint_upper - 1e-3)
    R = pin.exp3(rng.normal(scale=0.3, size=3))
    q = with_base_pose(q, R, rng.normal(scale=0.5, size=3))
    if neutral:
        q = rob.q_neutral.copy()
    kin = Kinematics(rob)
    snap = kin.snapshot(q, np.zeros((0, 3)))
    # points 0.6 .. 1.5 m ahead of the first camera, spread so that every camera sees them in front
    cam = snap.camera_world[0]
    local = np.column_stack((rng.uniform(-0.2, 0.2, n_points), rng.uniform(-0.2, 0.2, n_points),
                             rng.uniform(0.6, 1.5, n_points)))
    points = local @ cam.rotation.T + cam.translation
    return q, points
