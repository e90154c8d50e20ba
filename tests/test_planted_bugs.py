"""Direct tests for one-line bugs the suite once let through (hardening, second round, item 12):
each pins one behaviour with its own check, not through a comparison that a bug could move on
both sides."""


import numpy as np
import pytest

import wbc
from conftest import PAPER, measured_state, random_state, robot, wide
from oracles import Kinematics as OracleKinematics
from wbc.lab.aids import ImageAids
from wbc.core.controller import Controller
from wbc.lab.estimation import Estimation, exploration_twist
from wbc.lab.feedforward import FeedForward
from wbc.core.kinematics import Kinematics
from wbc.lab.motion import RotationMotion
from wbc.core.task import Rows, Stack
from wbc.core.tasks import FieldOfView, PythonTask
from wbc.lab.verdict import FIGURES, Expect, verdict

REST = np.array([[1.0, 0.1, 0.0], [1.0, -0.1, 0.05], [1.0, 0.0, -0.1]])


def summary_with(figure: str | None, value: float) -> dict:
    """A passing summary, with `figure` (a summary key; None: the levels' violation) set."""
    s = {"stop_reason": "completed", "all_finite": True, "stance_error_max_m": 0.0, "foot_slip_max_m": 0.0,
         "u_over_limit_max": 0.0, "peak_ratio": 0.0, "error_peak_px": 0.0, "foot_lift_steps": 0,
         "friction_cone_max": 0.0, "base_estimate_error_max_m": 0.0, "detection_error_rms_px": 0.0,
         "levels": [{"violation_max": 0.0}]}
    if figure is None:
        s["levels"][0]["violation_max"] = value
    else:
        s[figure] = value
    return s


@pytest.mark.parametrize("bound_name", list(FIGURES))
def test_a_figure_exactly_at_its_bound_passes_and_one_ulp_above_fails(bound_name):
    bound = 0.125
    expect = Expect(**{name: (bound if name == bound_name else None) for name in FIGURES})
    at = verdict(summary_with(FIGURES[bound_name], bound), expect)
    above = verdict(summary_with(FIGURES[bound_name], float(np.nextafter(bound, np.inf))), expect)
    assert at["passed"] and not above["passed"]


@pytest.mark.parametrize("angle", [0.3, -0.7, 1.2])
def test_a_rotation_about_a_pivot_moves_the_centroid_on_its_arc(angle):
    """Axis z through centroid + pivot, pivot 1 m away: the centroid moves by
    pivot - R pivot, and every point keeps its distance to the pivot."""
    pivot = np.array([1.0, 0.0, 0.0])
    m = RotationMotion(angle, 2.0, axis=np.array([0.0, 0.0, 1.0]), pivot=pivot)
    pts = m.points(REST, 1.0)                                   # half a period: the full angle
    c = REST.mean(axis=0)
    expected_shift = np.array([1 - np.cos(angle), -np.sin(angle), 0.0])   # pivot - Rz(angle) pivot
    np.testing.assert_allclose(pts.mean(axis=0) - c, expected_shift, atol=1e-12)
    P = c + pivot
    np.testing.assert_allclose(np.linalg.norm(pts - P, axis=1), np.linalg.norm(REST - P, axis=1), atol=1e-12)


def _level(name: str, target: float) -> PythonTask:
    """One row: u_0 = target (rad/s)."""
    def rows(ctx):
        A = np.zeros((1, ctx.snap.J_rtheta.shape[1]))
        A[0, 0] = 1.0
        return Rows.make(A.shape[1], A, np.array([target]))
    return PythonTask(name=name, rows_fn=rows)


@pytest.mark.parametrize("eps", [1e-10, 1.0, 1e6])
@pytest.mark.parametrize("solver", ["hqp", "analytic"])
def test_met_is_relative_to_the_level_scale_at_every_scale(eps, solver):
    """Two levels ask u_0 = +eps and u_0 = -eps: the upper one is met, the lower one is not,
    whatever eps is (an absolute 'met' would call the lower one met at eps = 1e-10). The robot's
    limits widened past 1e6 rad/s: the model's box would hold u_0 at 2 rad/s."""
    rob = wide("titan8", velocity=1e12, position=1e9)
    q, pts = random_state(rob, 1)
    ctl = Controller(rob, Stack([_level("up", eps), _level("down", -eps)]), solver, n_points=3)
    solution = ctl.step(wbc.State.standing(rob, q), wbc.Measurement(points=pts))
    assert solution.u[0] == pytest.approx(eps, rel=1e-9)
    assert [lv.met for lv in solution.levels] == [True, False]


def test_the_compiled_field_of_view_rows_bound_features_inside_the_margin():
    """The kernel's own rows (not the oracle's), u = 0: a feature 3 px from the far border
    violates a 5 px margin by 2 px; 8 px from the near border it has 3 px to spare."""
    rob = robot("titan8")
    q, pts = random_state(rob, 4)
    ctl = Controller(rob, Stack([FieldOfView(name="fov", margin=5.0)]), "hqp", n_points=3)
    ctl.set_references(np.zeros(12), np.zeros(6), Kinematics(rob, 0).feet_world(q), 0.033)
    ctl.sense(q, pts)
    w = rob.cameras[0].intrinsics.width
    x = np.full(12, 100.0)
    x[0], x[2] = w - 3.0, 8.0
    x_model = ctl.x_model.copy()
    _, _, C, d, _ = ctl.level_rows(0, x)
    gap = C @ np.zeros(12) - d                                     # > 0: violated
    m = 12
    # the rows bound the model's features at the sensed state: shift them to the planted ones
    far, near = gap[:m] - (x_model - x), gap[m:] + (x_model - x)
    assert far[0] == pytest.approx(2.0) and near[2] == pytest.approx(-3.0)
    assert np.sum(far > 1e-9) + np.sum(near > 1e-9) == 1


@pytest.mark.parametrize("name", ["titan8", "solo12"])
def test_the_kernel_foot_jacobian_is_the_derivative_of_its_own_feet_in_the_base_frame(name):
    """J_rtheta of the compiled snapshot against central differences of the compiled feet_in_base."""
    rob = robot(name)
    kin = Kinematics(rob, 3)
    for seed in range(3):
        q, pts = random_state(rob, seed)
        J = kin.snapshot(q, pts)["J_rtheta"]
        h, cols = 1e-6, []
        for j in range(rob.n_joints):
            dq = np.zeros_like(q)
            dq[7 + j] = h
            cols.append((kin.feet_base(q + dq) - kin.feet_base(q - dq)).reshape(-1) / (2 * h))
        fd = np.column_stack(cols)
        assert np.abs(J - fd).max() <= 1e-6 * np.abs(fd).max()


def test_finish_adds_the_exploration_and_hands_the_estimate_on():
    """ImageAids.finish on its own: while exploring, the command is the law's plus the test
    motion (least squares of J_rtheta u = J_rp twist, computed here from the oracle's
    kinematics), the filter is told the image rate of the whole command, and the controller
    senses with the estimate from then on."""
    rob = robot("titan8")
    snap, state, meas = measured_state(rob, 6, noise_px=0.5)
    ctl = Controller(rob, PAPER, "hqp", n_points=3, x_d=snap.x)
    est = Estimation(method="rls", start="model", exploration_s=1.0, exploration_amplitude=0.002)
    aids = ImageAids(ctl, snap.x, 0.033, feedforward=FeedForward(enabled=True), estimation=est, J_model=snap.J_xp)
    t = 0.033 * 4
    x_used, ctl.x_d = aids.prepare(t, meas.features, state.q)
    assert aids.exploring
    ctl.step(state, wbc.Measurement(x_used, points=meas.points))
    law_u, law_xdot = ctl.u.copy(), ctl.xdot.copy()
    u, xdot = aids.finish(t)
    oracle = OracleKinematics(rob).snapshot(state.q, meas.points)
    twist = exploration_twist(t, 0.033, 1.0, 0.002)
    assert np.abs(twist).max() == pytest.approx(0.002 / 0.033)
    u_e = np.linalg.lstsq(oracle.J_rtheta, oracle.J_rp @ twist, rcond=None)[0]
    np.testing.assert_allclose(u - law_u, u_e, rtol=1e-9, atol=1e-12 * np.abs(u_e).max())
    np.testing.assert_allclose(xdot - law_xdot, oracle.J_xr @ oracle.J_rtheta @ u_e, rtol=1e-8,
                               atol=1e-9 * np.abs(xdot).max())
    np.testing.assert_array_equal(aids.filter.history[-1], xdot)
    ctl.sense(state.q, meas.points)
    np.testing.assert_array_equal(ctl.snapshot()["J_xp"], aids.estimation.J_law)


@pytest.mark.parametrize("eps", [1e-10, 1.0, 1e3])
@pytest.mark.parametrize("solver", ["hqp", "analytic"])
def test_the_paper_tasks_met_is_relative_at_every_scale(eps, solver):
    """The stance and image levels report through their own rates (no rows built, task.hpp's
    report_at): a hexapod's 15 distance rates of rank 12 asked off by eps * d, and 12 features on
    6 DOF asked off by eps * d, are not met at any eps (an absolute test would call both met at
    1e-10), while the distances held as they are stay met."""
    for name, level, off in (("hexapod", 0, "l_d"), ("titan8", 1, "x_d")):
        rob = robot(name)
        q, pts = random_state(rob, 2)
        snap = OracleKinematics(rob).snapshot(q, pts)
        d = np.random.default_rng(2).normal(size=(snap.l if off == "l_d" else snap.x).size)
        refs = {"x_d": snap.x, "l_d": snap.l}
        refs[off] = refs[off] + eps * d
        ctl = Controller(rob, PAPER, solver, n_points=pts.shape[0], **refs)
        solution = ctl.step(wbc.State(rob, q, snap.feet_world), wbc.Measurement(snap.x, points=pts))
        assert not solution.levels[level].met and solution.levels[level].residual > 0, (name, eps)
        if off == "x_d":
            assert solution.levels[0].met
