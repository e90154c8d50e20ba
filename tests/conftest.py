"""Shared fixtures: robots are loaded once per session; random states are seeded.

Hypothesis runs under one of two profiles: "ci" (chosen when CI is set) is derandomized, so
a CI run draws the same examples every time and random exploration never decides whether a
submission lands; "explore" (otherwise) draws new examples each run, as exploration should.
Every failure exploration has found stays in the tests as an explicit @example.
"""

from __future__ import annotations

import dataclasses
import functools
import os

os.environ.setdefault("MUJOCO_GL", "osmesa")   # as wbc.lab.mujoco_plant sets it, before any test imports mujoco

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import settings

import wbc
from oracles import Kinematics, TaskContext, closed_form
from wbc.core.controller import Controller
from wbc.core.kinematics import with_base_pose
from wbc.core.solvers import HierarchicalQP
from wbc.core.task import Stack
from wbc.core.tasks import FieldOfView, ImagePoints, JointVelocityLimits, Regularization, StanceDistances

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "explore")


def within(a, b, rtol: float, scale_floor: float = 1.0) -> bool:
    """max |a - b| <= rtol * max(max |a|, max |b|, scale_floor): a tolerance relative to the
    scale of what is compared (scale_floor, in the quantity's unit, for values near zero)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(float(np.abs(a).max(initial=0.0)), float(np.abs(b).max(initial=0.0)), scale_floor)
    return float(np.abs(a - b).max(initial=0.0)) <= rtol * scale


@functools.cache
def robot(name: str) -> wbc.Robot:
    return wbc.load_robot(name)


@functools.cache
def wide(name: str, velocity: float = 1e4, position: float | None = None) -> wbc.Robot:
    """Robot `name` with velocity limits of `velocity` rad/s (and, if given, position limits of
    -position .. position rad): the model's box (which bounds every command) does not bind at the
    random states' rates, so the tests of the cascade and of eq. 14 against their oracles compare
    the stacks themselves (the box's own tests: test_model_limits.py)."""
    rob = robot(name)
    model = pin.Model(rob.model)
    first = 6 if rob.floating else 0
    model.velocityLimit[first:] = velocity
    if position is not None:
        model.lowerPositionLimit[first + 1 if rob.floating else 0:] = -position
        model.upperPositionLimit[first + 1 if rob.floating else 0:] = position
    return dataclasses.replace(rob, model=model)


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


def measured_state(rob: wbc.Robot, seed: int, noise_px: float):
    """A random state of `rob` (random_state) and its target points measured with features off
    the model's by Gaussian noise of noise_px: (the oracle's snapshot, wbc.State,
    wbc.Measurement)."""
    q, pts = random_state(rob, seed)
    snap = Kinematics(rob).snapshot(q, pts)
    x = snap.x + np.random.default_rng(seed).normal(scale=noise_px, size=snap.x.size)
    return snap, wbc.State(rob, q, snap.feet_world), wbc.Measurement(x, points=pts)


def task_context(name: str, seed: int, stance_error: float = 0.0) -> TaskContext:
    """The oracle's context at a random state of robot `name` (centre of mass included), the
    features measured as the model predicts them, the distances asked off by `stance_error` (m).
    The robot's velocity limits widened (`wide`): the tasks' own rows are what these tests judge."""
    rob = wide(name)
    q, pts = random_state(rob, seed)
    snap = Kinematics(rob).snapshot(q, pts, with_com=True)
    l_d = snap.l + np.random.default_rng(seed).normal(scale=stance_error, size=snap.l.size)
    return TaskContext(rob, snap, snap.x, snap.x, l_d, snap.feet_world.copy(), 0.033)


def compiled_task(task, ctx) -> Controller:
    """A compiled controller of the one-task stack [task], sensed at ctx (its rows:
    `.level_rows(0, ctx.x)`)."""
    ctl = Controller(ctx.robot, Stack([task]), HierarchicalQP(), ctx.points.shape[0])
    ctl.set_references(ctx.x_d, ctx.l_d, ctx.footholds, ctx.dt)
    ctl.sense(ctx.q, ctx.points)
    return ctl


def under_the_stance(task, ctx):
    """stance / task / regularization solved by the HQP at ctx, checked to serve the stance as
    well as without the task (strict priority); the solution."""
    from wbc.core.controller import solve_at

    sol = solve_at(HierarchicalQP(), StanceDistances(name="stance") / task / Regularization(name="reg"), ctx)
    alone = solve_at(HierarchicalQP(), StanceDistances(name="stance") / Regularization(name="reg"), ctx)
    assert sol.levels[0].residual <= alone.levels[0].residual * (1 + 1e-9) + 1e-12
    return sol


PAPER = StanceDistances(name="stance", gain=5.0) / ImagePoints(name="vision", gain=10.0) / Regularization(name="reg")


def binding(ctx, fraction: float):
    """The paper's stack under velocity bounds at `fraction` of eq. 14's largest |u| and a field
    of view whose margin leaves the nearest feature 0.5 px to move: both bind."""
    ua = closed_form(PAPER, ctx).u   # the oracle's eq. 14: the stack does not depend on the code under test
    sizes = np.concatenate([np.tile([c.intrinsics.width, c.intrinsics.height], ctx.snap.depth.size // 2)
                            for c in ctx.robot.cameras])
    room = float(np.minimum(ctx.snap.x, sizes - ctx.snap.x).min())
    bounds = JointVelocityLimits(name="vmax", limit=fraction * float(np.abs(ua).max()))
    return PAPER << (bounds + FieldOfView(name="fov", margin=max(room - 0.5, 0.0)))


def usable(ctx) -> bool:
    """States away from leg singularities (s_min / s_max >= 0.1, as the other HQP properties)."""
    for i, cols in enumerate(ctx.robot.leg_joints):
        s = np.linalg.svd(ctx.snap.J_rtheta[3 * i:3 * i + 3, cols], compute_uv=False)
        if s[-1] < 0.1 * s[0]:
            return False
    return True


@pytest.fixture
def osmesa():
    """MuJoCo's CPU renderer needs libOSMesa: skip without it, saying why, but fail under CI."""
    import ctypes.util
    import os

    if ctypes.util.find_library("OSMesa") is None:
        if os.environ.get("CI"):
            pytest.fail("CI must run the rendered cameras' tests, but libOSMesa is missing (.ci/run installs "
                        "libosmesa6)")
        pytest.skip("no libOSMesa on this machine (apt-get install libosmesa6); rendering test skipped")
