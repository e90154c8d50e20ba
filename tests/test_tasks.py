"""Task rows: the CoM Jacobian through the closed chain, the support polygon, contact rows."""

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_state, robot
from oracles import Kinematics, TaskContext, support_polygon, task_rows
from wbc.core.state import State
from wbc.core.tasks import FixedFeet, ImagePoints, StanceDistances

from test_jacobians import central, rel_err


@pytest.mark.parametrize("name", ["titan8", "solo12"])
@pytest.mark.parametrize("seed", range(50))
def test_com_jacobian_through_the_closed_chain(name, seed):
    """c-dot = J_com u with the feet on their footholds: c after a joint increment h u and the
    rigid refit of the base (what the simulator does), by central differences."""
    rob = robot(name)
    q, pts = random_state(rob, seed)
    kin = Kinematics(rob)
    snap = kin.snapshot(q, pts, with_com=True)
    data = rob.model.createData()

    def com_of(theta):
        qq = q.copy()
        qq[7:] = theta
        return pin.centerOfMass(rob.model, data, State(rob, qq, snap.feet_world).refit().q)

    np.testing.assert_allclose(snap.com, pin.centerOfMass(rob.model, data, q), atol=1e-12)
    assert rel_err(snap.J_com, central(com_of, q[7:].copy())) < 1e-6


def test_support_polygon_of_a_rectangle_and_of_random_points():
    N, h = support_polygon(np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]))
    assert len(h) == 4
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0)
    assert np.all(N @ np.zeros(2) - h > 0.99)                 # the centre is 1 m inside every edge
    assert np.any(N @ np.array([1.2, 0.0]) - h < 0)           # a point outside violates an edge
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.normal(size=(6, 2))
        N, h = support_polygon(pts)
        assert np.all(pts @ N.T - h >= -1e-12)                # every foot inside or on the hull
        assert np.all(np.min(np.abs(pts @ N.T - h), axis=0) < 1e-12)  # every edge passes through a foot


def _ctx(name, seed, **kw):
    rob = robot(name)
    q, pts = random_state(rob, seed, **kw)
    snap = Kinematics(rob).snapshot(q, pts)
    return TaskContext(rob, snap, snap.x, snap.x, snap.l, snap.feet_world.copy(), 0.033)


@pytest.mark.parametrize("name", ["titan8", "hexapod"])
def test_fixed_feet_rows_vanish_exactly_for_rigid_foot_motions(name):
    for seed in range(10):
        ctx = _ctx(name, seed)
        rows = task_rows(FixedFeet(), ctx)
        rng = np.random.default_rng(seed)
        rigid = np.linalg.solve(ctx.snap.J_rtheta, ctx.snap.J_rp @ rng.normal(size=6))
        assert np.abs(rows.A @ rigid).max() < 1e-10
        other = np.linalg.solve(ctx.snap.J_rtheta, rng.normal(size=ctx.snap.J_rp.shape[0]))
        assert np.abs(rows.A @ other).max() > 1e-3
        assert rows.A.shape[0] == 3 * ctx.robot.n_feet - 6


@pytest.mark.parametrize("name, flexes", [("titan8", 1), ("hexapod", 3)])
def test_stance_rows_on_flat_ground_hold_exactly_the_flexes(name, flexes):
    """Coplanar feet: rank 2n - 3 distance rows, plus n - 3 rows for the out-of-plane flexes,
    which together forbid exactly the non-rigid foot motions (the fixed-feet constraint)."""
    ctx = _ctx(name, 0, neutral=True)
    n = ctx.robot.n_feet
    bare = task_rows(StanceDistances(hold_flexes=False), ctx)
    held = task_rows(StanceDistances(), ctx)
    assert bare.A.shape[0] == 2 * n - 3 and held.A.shape[0] == 2 * n - 3 + flexes
    # the held rows span the same space as the fixed-feet rows
    fixed = task_rows(FixedFeet(), ctx).A
    assert np.linalg.matrix_rank(np.vstack((held.A, fixed)), tol=1e-8) == np.linalg.matrix_rank(fixed, tol=1e-8)
    assert np.linalg.matrix_rank(held.A, tol=1e-8) == 3 * n - 6
    # off flat ground (random joints) J_lr has full rank and no flex row is added
    ctx = _ctx(name, 0)
    assert task_rows(StanceDistances(), ctx).A.shape[0] == min(n * (n - 1) // 2, 3 * n - 6)


def test_feature_indices_follow_camera_point_uv_order():
    rob = robot("titan8")
    assert ImagePoints().counts(rob, 12) == (12, 0)
    assert ImagePoints(cameras=["right"], points=[0, 2]).counts(rob, 12) == (4, 0)
    ctx = _ctx("titan8", 1)
    rows = task_rows(ImagePoints(cameras=["right"], points=[0, 2]), ctx)
    np.testing.assert_allclose(rows.A, ctx.snap.J_xr[[6, 7, 10, 11]] @ ctx.snap.J_rtheta)
    rows = task_rows(ImagePoints(cameras=["left"], points=[1]), ctx)
    np.testing.assert_allclose(rows.A, ctx.snap.J_xr[[2, 3]] @ ctx.snap.J_rtheta)
