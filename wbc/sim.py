"""Closed-chain kinematic simulation of the swaying experiment.

Joints integrate the commanded rates, theta_{k+1} = theta_k + u_k dt. The base pose is not
integrated: the feet stand on their footholds f_i, so after every step the base pose is the
rigid fit of the feet (from the joint angles, r_i in the base frame) onto the footholds,

    (R_R, p_R) = argmin sum_i || p_R + R_R r_i - f_i ||^2      (Kabsch / Procrustes),

solved in closed form by an SVD of the 3 x 3 covariance. The residual p_R + R_R r_i - f_i is
the foot slip: what the legs' stance error forces the feet to do, free of integration drift
(integrating a least-squares base twist instead drifts by ~2.4 mm over the paper's run).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .kinematics import Kinematics, with_base_pose
from .robot import Robot
from .scenario import Scenario
from .solvers import StackSolution, make_solver
from .tasks import TaskContext


def kabsch(r: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) minimising sum_i ||R r_i + p - f_i||^2 over rotations R and translations p.

    r, f: (n, 3) with n >= 3 non-collinear points. Standard Kabsch: H = sum (r_i - r_bar)(f_i - f_bar)^T,
    H = U S V^T, R = V diag(1, 1, det(V U^T)) U^T, p = f_bar - R r_bar.
    """
    rc, fc = r.mean(axis=0), f.mean(axis=0)
    H = (r - rc).T @ (f - fc)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, fc - R @ rc


class ClosedChain:
    """Integrates joint rates with the base refitted onto the footholds after every step."""

    def __init__(self, kin: Kinematics, footholds: np.ndarray):
        self.kin = kin
        self.footholds = np.array(footholds, dtype=float)

    def fit_base(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q with the base refitted onto the footholds, and the foot slip (n, 3) in m."""
        r = self.kin.foot_positions_base(q)
        R, p = kabsch(r, self.footholds)
        slip = r @ R.T + p - self.footholds
        return with_base_pose(q, R, p), slip

    def step(self, q: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """theta += u dt, then the base fit; returns (q_next, slip)."""
        model = self.kin.robot.model
        v = np.zeros(model.nv)
        v[6:] = u
        return self.fit_base(pin.integrate(model, q, v * dt))


def target_plate(robot: Robot, q: np.ndarray, scenario: Scenario) -> np.ndarray:
    """World positions (p, 3) of the target points at rest.

    The plate centre is `distance` ahead of the cameras' mean optical centre along their mean
    optical axis, with the plate's 'right' and 'up' axes along the cameras' mean x and -y axes.
    """
    R = pin.XYZQUATToSE3(q[:7]).rotation
    p = q[:3]
    centre = np.mean([p + R @ c.position for c in robot.cameras], axis=0)
    axes = np.mean([R @ c.rotation for c in robot.cameras], axis=0)
    right, down, ahead = (axes[:, i] / np.linalg.norm(axes[:, i]) for i in range(3))
    plate = centre + scenario.target_distance * ahead
    pts = scenario.target_points
    return plate + pts[:, :1] * right - pts[:, 1:2] * down


@dataclass
class RunResult:
    """Everything logged over a run: arrays of steps + 1 samples at t = k dt."""

    robot: Robot
    scenario: Scenario
    solver: str
    t: np.ndarray            # (K,) s
    q: np.ndarray            # (K, nq)
    u: np.ndarray            # (K, nj) rad/s; u[k] is applied over [t_k, t_k+1)
    x_image: np.ndarray      # (K, m) px, the image taken at t_k
    x_used: np.ndarray       # (K, m) px, the features the law used at t_k (latency)
    x_still: np.ndarray      # (K, m) px, the image a robot that does not move would take
    x_d: np.ndarray          # (m,) px
    targets: np.ndarray      # (K, p, 3) m, target points in the ground frame
    l: np.ndarray            # (K, nC2) m
    l_d: np.ndarray          # (nC2,) m
    slip: np.ndarray         # (K, n, 3) m, feet's displacement from their footholds
    footholds: np.ndarray    # (n, 3) m
    level_names: list[str]   # (L,) the stack's levels
    level_residual: np.ndarray   # (K, L) residual of each level's equalities
    level_violation: np.ndarray  # (K, L) violation of each level's inequalities
    level_met: np.ndarray        # (K, L) bool
    damped: np.ndarray       # (K, n) bool: leg inverse damped near a singularity
    step_seconds: np.ndarray  # (K,) wall time of snapshot + tasks + solve, s


Observer = Callable[[int, TaskContext, StackSolution], None]


def run(robot: Robot, scenario: Scenario, solver: str = "analytic", observe: Observer | None = None) -> RunResult:
    """The scenario's experiment from the robot's neutral stance, driven by `solver`
    ('analytic': eq. 14 / recursive null space; 'hqp': the strict hierarchical QP).

    `observe(k, ctx, solution)`, if given, is called after every control step with the step's
    task context (the same snapshot the solver used), e.g. to evaluate another solver in lockstep.
    """
    kin = Kinematics(robot)
    stack = scenario.stack
    law = make_solver(solver, rtol=scenario.rank_rtol, **(
        {"leg_singular_rtol": scenario.leg_singular_rtol} if solver == "analytic" else {}))
    q = robot.q_neutral.copy()
    chain = ClosedChain(kin, kin.feet_world(q))
    q, slip = chain.fit_base(q)
    rest = target_plate(robot, q, scenario)
    K = scenario.steps + 1
    t = np.arange(K) * scenario.dt
    targets = np.array([rest + scenario.motion.offset(tk) for tk in t])

    first = kin.snapshot(q, targets[0])
    x_d, l_d = first.x.copy(), first.l.copy()
    n, nj, m, L = robot.n_feet, robot.n_joints, x_d.size, len(stack.levels)
    log = dict(q=np.empty((K, robot.model.nq)), u=np.empty((K, nj)), x_image=np.empty((K, m)),
               x_used=np.empty((K, m)), l=np.empty((K, l_d.size)), slip=np.empty((K, n, 3)),
               level_residual=np.empty((K, L)), level_violation=np.empty((K, L)),
               level_met=np.empty((K, L), bool), damped=np.zeros((K, n), bool), step_seconds=np.empty(K))
    q0 = q.copy()
    for k in range(K):
        tic = time.perf_counter()
        snap = kin.snapshot(q, targets[k], with_com=stack.needs_com)
        log["x_image"][k] = snap.x
        x_used = log["x_image"][max(k - scenario.latency_frames, 0)]
        ctx = TaskContext(robot, snap, x_used, x_d, l_d, chain.footholds, scenario.dt)
        sol = law.solve(stack, ctx)
        log["step_seconds"][k] = time.perf_counter() - tic
        log["x_used"][k] = x_used
        log["q"][k], log["u"][k], log["l"][k], log["slip"][k] = q, sol.u, snap.l, slip
        log["level_residual"][k] = [r.residual for r in sol.levels]
        log["level_violation"][k] = [r.violation for r in sol.levels]
        log["level_met"][k] = [r.met for r in sol.levels]
        log["damped"][k, list(sol.damped_legs)] = True
        if observe is not None:
            observe(k, ctx, sol)
        if k + 1 < K:
            q, slip = chain.step(q, sol.u, scenario.dt)
    x_still = np.array([kin.project_points(q0, tg) for tg in targets])
    return RunResult(robot, scenario, solver, t, x_still=x_still, x_d=x_d, targets=targets, l_d=l_d,
                     footholds=chain.footholds, level_names=[lvl.name() for lvl in stack.levels], **log)
