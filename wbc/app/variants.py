"""One scenario run in several variants of its law, for their error curves on one plot (`wbc variants`).

The variants are the scenario's law with the moving-target feed-forward off ("feedback") and
on ("feed-forward", wbc.lab.feedforward), whatever the scenario itself says; where the law's camera
model is off (its [faults] miscalibrate the rig) also with the image Jacobian estimated on line
(wbc.lab.estimation): "Broyden" and "RLS" from the wrong model, "RLS from exploration" from none.
Each is a full run (wbc.run) of the same robot, solver and target, its other settings the
scenario's (an [estimation] table's, where it has one) and the defaults otherwise.
"""

from __future__ import annotations

from dataclasses import replace

from ..lab.estimation import Estimation, relative_error
from ..lab.faults import law_model
from ..lab.feedforward import check_feedforward
from ..core.kinematics import Kinematics
from ..lab.log import RunResult
from ..core.robot import Robot
from ..lab.scenario import Scenario
from ..base.errors import WbcError
from ..lab.sim import RunStopped, run


def variant_scenarios(scenario: Scenario) -> dict[str, Scenario]:
    """The scenario's variants by label (module doc)."""
    check_feedforward(scenario.stack, scenario.feedforward)
    fixed = replace(scenario, estimation=Estimation())
    out = {"feedback": replace(fixed, feedforward=replace(scenario.feedforward, enabled=False)),
           "feed-forward": replace(fixed, feedforward=replace(scenario.feedforward, enabled=True))}
    if scenario.faults.miscalibrated:
        own = scenario.estimation
        for label, method, start in (("Broyden", "broyden", "model"), ("RLS", "rls", "model"),
                                     ("RLS from exploration", "rls", "exploration")):
            est = replace(own, method=method, start=start) if own.enabled else Estimation(method=method, start=start)
            out[label] = replace(out["feedback"], estimation=est)
    return out


def run_variants(robot: Robot, scenario: Scenario, solver: str = "auto", progress=None) -> dict[str, RunResult]:
    """Every variant run (see the module doc), by label; `progress(k)` after every step of each.
    A variant that fails at run time (a law that diverges on a wrong model until a check of
    the kernel's stops it) is kept with its completed steps and its `stop_reason`; a signal
    stops them all."""
    out = {}
    for label, sc in variant_scenarios(scenario).items():
        try:
            out[label] = run(robot, sc, solver, progress=progress)
        except RunStopped as stopped:
            if not isinstance(stopped.cause, WbcError):
                raise
            out[label] = stopped.result
    return out


def jacobian_error_end(robot: Robot, scenario: Scenario, res: RunResult) -> tuple[float, str]:
    """(||J - J_true||_F / ||J_true||_F at the run's last step, whose J): the estimate's where the
    run estimated it, else the law's own model's (0 on a calibrated rig, the miscalibration's
    size on a wrong one)."""
    if res.jacobian_error.size:
        return float(res.jacobian_error[-1, 0]), "estimate"
    n = res.targets.shape[1]
    q, points = res.q[-1], res.targets[-1]
    model = Kinematics(law_model(robot, scenario.faults), n).snapshot(q, points)["J_xp"]
    return relative_error(model, Kinematics(robot, n).snapshot(q, points)["J_xp"]), "model"
