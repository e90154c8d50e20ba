"""A command is finite and within what the stack promised, or an exception naming its cause
(hardening, second round: items 2, 3, 4 and 8). Each test plants one source of a bad command
and checks that the step raises, naming it, instead of returning NaN."""

import dataclasses
import threading

import numpy as np
import pytest

import wbc
from conftest import PAPER, binding, measured_state, random_state, robot, task_context
from wbc.lab.aids import ImageAids
from wbc.core.controller import Controller, StepState, solve_at
from wbc.base.errors import InputError, SolverError
from wbc.lab.estimation import Estimation
from wbc.lab.feedforward import FeedForward
from wbc.core.solvers import ClosedForm, HierarchicalQP
from wbc.core.task import Rows
from wbc.core.tasks import ImagePoints, JointVelocityLimits, PythonTask, Regularization, StanceDistances


def stepped(solver="analytic", stack=PAPER, **kw):
    """A controller of titan8 and a random state with its measurement (the model's features)."""
    rob = robot("titan8")
    _, state, meas = measured_state(rob, 3, 0.0)
    solver = ClosedForm(ignore_inequalities=True) if solver == "analytic" else solver   # (bad rows as constraints too)
    return Controller(rob, stack, solver, **kw), state, wbc.Measurement(points=meas.points)


def test_a_good_step_is_finite():   # the baseline every planted fault below departs from
    ctl, state, meas = stepped()
    assert np.all(np.isfinite(ctl.step(state, meas).u))


def test_a_nan_joint_set_through_the_joints_view_is_refused_by_name():
    ctl, state, meas = stepped()
    state.joints[3] = np.nan
    with pytest.raises(InputError, match=r"q\[10\] = nan: expected a finite number"):
        ctl.step(state, meas)
    with pytest.raises(InputError, match=r"q\[10\]"):
        state.integrate(np.zeros(12), 0.033)


@pytest.mark.parametrize("key, bad", [("x_d", np.nan), ("x_d", np.inf), ("l_d", np.nan)])
def test_non_finite_references_are_refused_at_construction(key, bad):
    values = np.ones(12 if key == "x_d" else 6)
    values[2] = bad
    with pytest.raises(InputError, match=rf"{key}\[2\] = {bad!r}: expected finite values"):
        stepped(**{key: values})


def test_a_reference_set_to_nan_between_steps_is_refused():
    ctl, state, meas = stepped()
    ctl.step(state, meas)
    with pytest.raises(InputError, match=r"x_d\[0\] = nan"):
        ctl.set_target(np.full(12, np.nan))


def test_footholds_changed_in_place_to_nan_are_refused():
    ctl, state, meas = stepped()
    state.footholds[1, 2] = np.nan
    with pytest.raises(InputError, match=r"footholds\[5\] = nan"):
        ctl.step(state, meas)


def test_target_points_at_1e300_m_are_refused():
    ctl, state, meas = stepped()
    with pytest.raises(InputError, match=r"points\[0\] = .*expected a finite coordinate within \+-1e6 m"):
        ctl.step(state, wbc.Measurement(points=np.full((3, 3), 1e300)))


@pytest.mark.parametrize("what, rows, match", [
    ("NaN rows", lambda nj: Rows.make(nj, np.full((1, nj), np.nan), np.zeros(1)), r"task 'bad' gave A\[0\] = nan"),
    ("-inf bound", lambda nj: Rows.make(nj, C=np.ones((1, nj)), d=np.array([-np.inf])), r"task 'bad' gave d\[0\] = -inf"),
])
@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_a_python_task_with_bad_rows_is_named(what, rows, match, solver):
    constraint = "bound" in what
    task = PythonTask(name="bad", rows_fn=lambda ctx: rows(12), constraint=constraint)
    ctl, state, meas = stepped(solver, PAPER << task if constraint else PAPER.with_level(task))
    with pytest.raises(SolverError, match=match):
        ctl.step(state, meas)


def test_tasks_stacks_and_settings_cannot_change_after_construction():
    """Changed after compiling, a task would leave its compiled form stale: it is frozen."""
    stack = StanceDistances(name="stance") / ImagePoints(name="vision") / Regularization(name="reg")
    with pytest.raises(dataclasses.FrozenInstanceError):
        stack.levels[1].tasks[0].gain = 20.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        JointVelocityLimits(limit=1.0).limit = np.nan
    with pytest.raises(TypeError):
        del stack.levels[1]
    with pytest.raises(dataclasses.FrozenInstanceError):
        HierarchicalQP().rtol = 1.0
    with pytest.raises(InputError, match="limit = nan"):
        JointVelocityLimits(limit=np.nan)
    with pytest.raises(InputError, match="margin = -1"):
        wbc.core.tasks.FieldOfView(margin=-1.0)
    with pytest.raises(InputError, match="weight nan, expected a positive number"):
        float("nan") * ImagePoints(name="vision")


def test_a_changed_stack_is_a_new_stack_and_solves_as_one():
    """The stale-cache reproduction: a vision gain doubled through `replace` doubles the vision
    term, as a fresh solve of the changed stack says (not the cached old one)."""
    ctx = task_context("titan8", 5)
    state = StepState(ctx.robot, ctx.q, ctx.points, ctx.x + 5.0, ctx.x_d, ctx.snap.l, ctx.footholds, 0.033)
    solver = ClosedForm(ignore_inequalities=True)
    vision = PAPER.levels[1].tasks[0]
    u1 = solve_at(solver, PAPER, state).u
    doubled = PAPER.replace(vision, dataclasses.replace(vision, gain=2 * vision.gain))
    u2 = solve_at(solver, doubled, state).u
    fresh = solve_at(ClosedForm(ignore_inequalities=True), doubled, state).u
    np.testing.assert_allclose(u2, fresh, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u2, 2 * u1, rtol=1e-9, atol=1e-12)   # l = l_d: only vision moves


def test_a_level_qp_returning_nan_is_a_solver_error():
    ctx = task_context("titan8", 7, stance_error=0.01)
    stack = binding(ctx, 0.2)

    class NanBackend(HierarchicalQP):
        def kernel_settings(self):
            return {**super().kernel_settings(), "level_qp": lambda A, c, G, h, x0: np.full_like(x0, np.nan)}

    state = StepState(ctx.robot, ctx.q, ctx.points, ctx.x, ctx.x_d, ctx.l_d, ctx.footholds, 0.033)
    with pytest.raises(SolverError, match="level QP solver returned non-finite values"):
        solve_at(NanBackend(backend="proxsuite"), stack, state)


@pytest.mark.parametrize("solver", ["analytic", "hqp"])
def test_two_threads_stepping_one_controller_get_the_serial_answers(solver):
    rob = robot("titan8")
    cases = []
    for seed in range(40):
        _, state, meas = measured_state(rob, seed, 1.0)
        cases.append((state, meas))
    one, shared = (Controller(rob, PAPER, solver, x_d=cases[0][1].features) for _ in range(2))
    one.step(*cases[0])
    shared.step(*cases[0])   # both keep the first step's stance distances as l_d
    serial = [one.step(s, m).u for s, m in cases]
    ctl = shared
    got = {0: [], 1: []}

    def work(k):
        for i in range(3000):
            s, m = cases[(i + 17 * k) % len(cases)]
            got[k].append(((i + 17 * k) % len(cases), ctl.step(s, m).u))

    threads = [threading.Thread(target=work, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wrong = sum(not np.allclose(u, serial[i], rtol=1e-9, atol=1e-12) for k in got for i, u in got[k])
    assert len(got[0]) == len(got[1]) == 3000 and wrong == 0


def test_a_second_caller_inside_a_step_is_refused_not_served_half_a_step():
    rob = robot("titan8")
    q, pts = random_state(rob, 2)
    holder = {}

    def rows(ctx):
        holder["ctl"].sense(q, pts)   # re-entering the controller from inside its own solve
        return Rows.make(12)

    ctl = Controller(rob, PAPER.with_level(PythonTask(name="reenter", rows_fn=rows, objective=True)), "hqp", 3)
    holder["ctl"] = ctl
    try:
        with pytest.raises(InputError, match="in use by another call"):
            ctl.step(wbc.State.standing(rob, q), wbc.Measurement(points=pts))
    finally:
        holder.clear()   # the task's function holds the controller: a cycle through the kernel otherwise


def test_form_before_the_first_step_says_when_it_is_known():
    ctl, state, meas = stepped()
    with pytest.raises(InputError, match="compiled at its first step"):
        ctl.form
    ctl.step(state, meas)
    assert ctl.form == "eq14"


@pytest.mark.parametrize("kw, match", [
    (dict(n_points=10**12), r"10\*\*12|1000000000000 target points: expected 1 .. 300"),
    (dict(dt=-0.033), r"dt = -0.033"),
])
def test_controller_arguments_are_checked(kw, match):
    with pytest.raises(InputError, match=match):
        Controller(robot("titan8"), PAPER, "analytic", **kw)


@pytest.mark.parametrize("make, match", [
    (lambda c, x: ImageAids(c, x, 0.033, feedforward=FeedForward(enabled=True, acceleration_px_s2=np.nan)),
     "acceleration_px_s2 = nan"),
    (lambda c, x: ImageAids(c, x, 0.033, feedforward=FeedForward(enabled=True, measurement_px=np.nan)),
     "measurement_px = nan"),
    (lambda c, x: ImageAids(c, x, 0.033, noise_px=np.nan), "noise_px = nan"),
    (lambda c, x: ImageAids(c, x, -0.033), "dt = -0.033"),
    (lambda c, x: ImageAids(c, x, 0.033, estimation=Estimation(method="rls", exploration_amplitude=1e6)),
     "exploration_amplitude = 1000000.0"),
    (lambda c, x: ImageAids(c, x, 0.033, latency=10**9), "latency = 1000000000"),
    (lambda c, x: ImageAids(c, x, 0.033, latency=-1), "latency = -1"),
    (lambda c, x: ImageAids(c, x, 0.033, estimation=Estimation(method="rls", start="nowhere")), "start = 'nowhere'"),
    (lambda c, x: ImageAids(c, x, 0.033, estimation=Estimation(method="rls", forgetting=1e-300)), "forgetting = 1e-300"),
    (lambda c, x: ImageAids(c, x[:5], 0.033), "x_d of 5 values"),
])
def test_image_aids_arguments_are_checked_like_the_files(make, match):
    rob = robot("titan8")
    ctl = Controller(rob, PAPER, "analytic", n_points=3)
    with pytest.raises(InputError, match=match):
        make(ctl, np.full(12, 100.0))
