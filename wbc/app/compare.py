"""Closed form against the hierarchical QP on the same scenario.

1. Lockstep: the analytic solver drives the run; at every step the HQP solves the very same
   state (same configuration, target and measured features), and so does the HQP on the stack
   with the stance distances
   replaced by fixed feet. Reported: the largest |u_analytic - u_hqp| and |u_distances - u_fixed|
   (rad/s), and each level's largest residual under both solvers.
2. Free runs: each solver drives its own run, no observer; reported: the largest joint-angle
   difference (rad), base-position difference (m), feature difference (px), and both runs'
   summaries (their step times too: the lockstep run's steps share the cache with the HQPs
   solved between them, so they are not what a step costs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..lab.log import RunResult, summarize
from ..core.robot import Robot
from ..lab.scenario import Scenario
from ..lab.sim import run
from ..core.controller import solve_at
from ..core.solvers import HierarchicalQP
from ..core.tasks import FixedFeet


@dataclass
class Comparison:
    """The comparison's figures (`summary`, compare.json), the two free runs and the lockstep
    difference |u_analytic - u_hqp| (rad/s) at every step (compare.png)."""

    summary: dict
    analytic: RunResult
    hqp: RunResult
    lockstep_du: np.ndarray


def compare(robot: Robot, scenario: Scenario, observe=None, progress=None,
            ignore_inequalities: bool = False) -> Comparison:
    """The comparison (module doc); `observe` also sees every lockstep step (e.g. a live view);
    `progress(done)` is told the steps done over the three runs (3 (steps + 1) in all). A stack
    with inequality tasks needs `ignore_inequalities` (the closed form solves it without them)."""
    stack = scenario.stack
    hqp = HierarchicalQP(rtol=scenario.rank_rtol)
    stance = stack.find("stance_distances")
    fixed_stack = stack.replace(stance, FixedFeet(name="fixed_feet", gain=stance.gain)) if stance else None
    du, du_fixed, res_hqp = [], [], []

    def lockstep(k, step):
        other = solve_at(hqp, stack, step.state)
        du.append(np.abs(step.solution.u - other.u).max())   # the laws' (an exploration adds to both)
        res_hqp.append([r.residual for r in other.levels])
        if fixed_stack is not None:
            du_fixed.append(np.abs(other.u - solve_at(hqp, fixed_stack, step.state).u).max())
        if observe is not None:
            observe(k, step)

    tell = (lambda base: (lambda k: progress(base + k + 1))) if progress else (lambda base: None)
    lock = run(robot, scenario, "analytic", observe=lockstep, progress=tell(0), ignore_inequalities=ignore_inequalities)
    free_analytic = run(robot, scenario, "analytic", progress=tell(scenario.steps + 1),
                        ignore_inequalities=ignore_inequalities)
    free_hqp = run(robot, scenario, "hqp", progress=tell(2 * (scenario.steps + 1)))
    res_hqp = np.array(res_hqp)
    summary = {
        "robot": robot.name,
        "scenario": scenario.name,
        "steps": int(lock.t.size),   # control steps, as in the summary
        "lockstep_u_diff_max_rad_s": float(max(du)),
        "fixed_vs_distance_u_diff_max_rad_s": float(max(du_fixed)) if du_fixed else None,
        "levels": [{"level": name,
                    "analytic_residual_max": float(lock.level_residual[:, i].max()),
                    "hqp_residual_max": float(res_hqp[:, i].max())} for i, name in enumerate(lock.level_names)],
        "trajectory_joint_diff_max_rad": float(np.abs(free_analytic.q[:, 7:] - free_hqp.q[:, 7:]).max()),
        "trajectory_base_diff_max_m": float(np.linalg.norm(free_analytic.q[:, :3] - free_hqp.q[:, :3],
                                                           axis=1).max()),
        "trajectory_feature_diff_max_px": float(np.abs(free_analytic.x_image - free_hqp.x_image).max()),
        "analytic": summarize(free_analytic),
        "hqp": summarize(free_hqp),
    }
    return Comparison(summary, free_analytic, free_hqp, np.array(du))
