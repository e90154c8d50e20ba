"""The law's depths from its pixels (wbc.core.depth): triangulation, the depth policies, the fallbacks.

The oracle of the triangulation is a direct minimisation (scipy) of the summed squared distances
of a point to the measured rays, written here from the definition; the controller's answer from
features alone is checked against its answer given the true points."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares

import wbc
from conftest import random_state, robot, within
from oracles import Kinematics
from wbc.core.controller import Controller
from wbc.core.depth import MIN_PARALLAX_RAD, PointsFromPixels
from wbc.base.errors import InputError
from wbc.lab.sim import run


def rays(rob, q, x):
    """(origins (c, 3), unit directions (c, p, 3)) of the features x through rob's cameras at q."""
    snap = Kinematics(rob).snapshot(q, np.zeros((0, 3)))
    xs = np.asarray(x, float).reshape(len(rob.cameras), -1, 2)
    out_o, out_d = [], []
    for c, cam in enumerate(rob.cameras):
        K, M = cam.intrinsics, snap.camera_world[c]
        local = np.column_stack(((xs[c, :, 0] - K.cx) / K.fx, (xs[c, :, 1] - K.cy) / K.fy, np.ones(xs.shape[1])))
        d = local @ M.rotation.T
        out_o.append(M.translation)
        out_d.append(d / np.linalg.norm(d, axis=1, keepdims=True))
    return np.array(out_o), np.array(out_d)


def closest_point(origins, dirs):
    """argmin_X sum_c |(X - o_c) - ((X - o_c) . d_c) d_c|^2: each camera's residual is the part of
    X - o_c off its ray, minimised by Levenberg-Marquardt from a point a metre ahead."""
    def residuals(X):
        v = X - origins
        return (v - np.sum(v * dirs, axis=1, keepdims=True) * dirs).ravel()
    start = origins.mean(axis=0) + dirs.mean(axis=0)
    return least_squares(residuals, start, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15).x, residuals


@pytest.mark.parametrize("seed", range(6))
def test_triangulation_is_the_rays_least_squares_meeting_point(seed):
    """Noisy features: the kernel's point is the minimiser of the squared distances to the rays."""
    rob = robot("titan8")
    q, pts = random_state(rob, 100 + seed)
    x = Kinematics(rob).snapshot(q, pts).x + np.random.default_rng(seed).normal(scale=1.0, size=4 * pts.shape[0])
    got = PointsFromPixels(rob, pts.shape[0]).points(q, x)
    origins, dirs = rays(rob, q, x)
    for j in range(pts.shape[0]):
        want, r = closest_point(origins, dirs[:, j])
        # stationary: the gradient J^T r of the cost at the kernel's point vanishes (J by differences
        # of the linear residuals, exact up to rounding), to 1e-12 of the residuals' scale
        J = np.column_stack([(r(got[j] + 1e-3 * e) - r(got[j])) / 1e-3 for e in np.eye(3)])
        assert np.abs(J.T @ r(got[j])).max() <= 1e-12 * max(np.abs(r(got[j])).max(), 1.0)
        assert within(got[j], want, 1e-7, scale_floor=0.1), (got[j], want)   # the minimiser's own accuracy


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_features_alone_command_what_the_true_points_do_on_perfect_cameras(solver):
    """>= 100 random states: Controller.step(state, Measurement(features)) equals the step given
    the true points to 1e-8 of max |u|."""
    rob = robot("titan8")
    sc = wbc.load_scenario()
    worst = 0.0
    for seed in range(100):
        q, pts = random_state(rob, seed)
        snap = Kinematics(rob).snapshot(q, pts)
        state = wbc.State(rob, q, snap.feet_world)
        a = Controller(rob, sc.stack, solver, pts.shape[0], x_d=snap.x + 3.0).step(state, wbc.Measurement(snap.x))
        b = Controller(rob, sc.stack, solver, pts.shape[0], x_d=snap.x + 3.0).step(
            state, wbc.Measurement(snap.x, points=pts))
        scale = max(np.abs(b.u).max(), 1e-12)
        worst = max(worst, float(np.abs(a.u - b.u).max() / scale))
    assert worst <= 1e-8, worst


def seen_once(seed: int):
    """(robot, q, points, their features, a PointsFromPixels that has triangulated them once)."""
    rob = robot("titan8")
    q, pts = random_state(rob, seed)
    x = Kinematics(rob).snapshot(q, pts).x
    law = PointsFromPixels(rob, pts.shape[0])
    law.points(q, x)
    return rob, q, pts, x, law


def test_a_point_seen_by_one_camera_keeps_its_last_depth_along_its_ray():
    rob, q, pts, x, law = seen_once(7)
    depth_before = law.depth.copy()
    x1 = x.copy()
    x1[2 * 3 + 2:2 * 3 + 4] = np.nan          # point 1 in camera 2 not measured
    got = law.points(q, x1)
    assert np.all(np.isfinite(got)) and law.fallbacks == {"one camera": 1}
    origins, dirs = rays(rob, q, x1)
    X = got[1]
    assert np.linalg.norm(np.cross(X - origins[0], dirs[0, 1])) < 1e-9        # on camera 1's ray
    assert law.depth[0, 1] == pytest.approx(depth_before[0, 1], rel=1e-12)    # at the last depth
    np.testing.assert_allclose(got[[0, 2]], pts[[0, 2]], rtol=0, atol=1e-9)   # the others triangulated


def test_parallel_rays_and_a_point_behind_fall_back_and_are_counted():
    rob, q, pts, x, law = seen_once(8)
    # camera 2 sees point 0 where camera 1 does, shifted by the baseline's disparity at infinity:
    # parallel rays (the cameras share their orientation)
    par = x.copy()
    par[6:8] = par[0:2]
    law.points(q, par)
    assert law.fallbacks["parallel"] == 1
    # crossed rays: the right camera's point far to the right of the left's meets behind them
    behind = x.copy()
    behind[6] = x[0] + 200.0
    out = law.points(q, behind)
    assert law.fallbacks.get("behind", 0) + law.fallbacks["parallel"] >= 2 and np.all(np.isfinite(out))
    assert MIN_PARALLAX_RAD > 0


def test_no_depth_at_the_first_step_is_an_error_naming_the_point():
    rob = robot("titan8")
    q, pts = random_state(rob, 9)
    x = Kinematics(rob).snapshot(q, pts).x
    x[0:2] = np.nan
    with pytest.raises(InputError, match="target point 0: no depth from the pixels at the first step"):
        PointsFromPixels(rob, pts.shape[0]).points(q, x)
    # with the desired depths, the point seen by camera 2 alone goes to its desired depth there
    law = PointsFromPixels(rob, pts.shape[0], depth_d=np.full((2, 3), 1.25))
    law.points(q, x)
    assert law.depth[1, 0] == pytest.approx(1.25, rel=1e-12) and law.fallbacks == {"one camera": 1}


def test_the_desired_policy_puts_each_point_at_its_desired_depth_on_the_one_camera():
    rob = robot("titan8")
    mono = replace(rob, cameras=rob.cameras[:1])
    q, pts = random_state(rob, 10)
    snap = Kinematics(mono).snapshot(q, pts)
    Z_d = np.array([[0.9, 1.1, 1.3]])
    law = PointsFromPixels(mono, 3, "desired", Z_d)
    law.points(q, snap.x)
    np.testing.assert_allclose(law.depth, Z_d, rtol=1e-12)
    with pytest.raises(InputError, match="expected two or more cameras"):
        PointsFromPixels(mono, 3)
    fixed = PointsFromPixels(mono, 3, 0.8)
    fixed.points(q, snap.x)
    np.testing.assert_allclose(fixed.depth, 0.8, rtol=1e-12)


@pytest.mark.parametrize("latency", [1, 3])
def test_with_latency_the_law_depth_is_the_true_depth_of_its_image(latency):
    """Approach scenario (the depth changes), kinematic plant, perfect cameras: depth[k] equals
    depth_true[k - L] to 1e-6 relative."""
    sc = replace(wbc.load_scenario("approach"), latency_frames=latency).with_duration(3.0)
    res = run(robot("titan8"), sc)
    L = latency
    law, true = res.depth[L:], res.depth_true[:-L]
    assert np.ptp(res.depth_true[:, 0, 0]) > 0.02                  # the approach changes depth
    assert np.max(np.abs(law - true) / true) <= 1e-6


def test_the_paper_sway_from_pixels_keeps_its_ratio():
    res = run(robot("titan8"), wbc.load_scenario())
    s = wbc.summarize(res)
    assert s["peak_ratio"] <= 0.10 and s["depth_fallbacks"] == {}
    assert s["depth"] == "triangulated"
