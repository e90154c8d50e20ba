"""The closed-form hybrid law of eq. 14 (Hosoda, Kamado & Asada 1999), rank-robust.

    u = J_rtheta^-1 [ J_lr^+ K_l (l_d - l)
          + P { J_xr P }^+ { K_x (x_d - x) - J_xr J_lr^+ K_l (l_d - l) } ],  P = I - J_lr^+ J_lr

Task 1 (stance) fixes r-dot along the row space of J_lr; task 2 (vision) takes what it can of
the rest. Written with an orthonormal null-space basis N of J_lr (P = N N^T, and
P (J_xr P)^+ = N (J_xr N)^+ exactly), both pseudo-inverses with explicit relative rank
tolerances (see wbc.linalg), so that neither the coplanar-feet rank drop of J_lr nor the rank
deficiency of J_xr P can make a near-zero singular value explode. J_rtheta^-1 is applied leg
by leg (it is block diagonal), damped near a leg singularity (wbc.linalg.damped_leg_inverse).

Units: K_l, K_x in 1/s; l in m; x in px; r-dot in m/s; u in rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import Snapshot
from ..linalg import damped_leg_inverse, damped_leg_inverses, rank_pinv
from ..robot import Robot


@dataclass
class LawSolution:
    """One step's command and what the law saw on the way."""

    u: np.ndarray              # (nj,) joint rates, rad/s
    rdot: np.ndarray           # (3n,) foot velocities in the base frame, m/s
    stance_rank: int           # numerical rank of J_lr
    vision_rank: int           # numerical rank of J_xr N
    damped_legs: tuple[int, ...]  # legs whose inverse was damped (near a singularity)


@dataclass
class ClosedFormLaw:
    """Eq. 14 for one robot, with gains and the rank tolerances (see module doc)."""

    robot: Robot
    K_l: float = 5.0
    K_x: float = 10.0
    stance_rtol: float = 1e-3
    vision_rtol: float = 1e-6
    leg_singular_rtol: float = 0.1

    def foot_velocities(self, kin: Snapshot, x: np.ndarray, x_d: np.ndarray, l_d: np.ndarray):
        """r-dot of eq. 14 (the bracket), with the ranks of J_lr and J_xr N."""
        stance = rank_pinv(kin.J_lr, self.stance_rtol, svd=kin.lr_svd())
        rdot_stance = stance.pinv @ (self.K_l * (l_d - kin.l))
        seen = np.isfinite(x)          # features not measured at this step (NaN) are left out
        if not seen.any():
            return rdot_stance, stance.rank, 0
        N = stance.null
        J_xr = kin.J_xr[seen]
        vision = rank_pinv(J_xr @ N, self.vision_rtol)
        rdot = rdot_stance + N @ (vision.pinv @ (self.K_x * (x_d[seen] - x[seen]) - J_xr @ rdot_stance))
        return rdot, stance.rank, vision.rank

    def joint_rates(self, kin: Snapshot, rdot: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        """u = J_rtheta^-1 r-dot, leg by leg; returns u and the legs that were damped."""
        u = np.zeros(self.robot.n_joints)
        legs = self.robot.leg_joints
        rdot = rdot.reshape(-1, 3)
        if len({cols.size for cols in legs}) == 1:      # legs of one size: one batched SVD
            blocks = np.stack([kin.J_rtheta[3 * i:3 * i + 3, cols] for i, cols in enumerate(legs)])
            inv, damped = damped_leg_inverses(blocks, self.leg_singular_rtol)
            u[np.concatenate(legs)] = np.einsum("nkj,nj->nk", inv, rdot).reshape(-1)
            return u, tuple(np.flatnonzero(damped).tolist())
        damped = []
        for i, cols in enumerate(legs):
            inv, was_damped = damped_leg_inverse(kin.J_rtheta[3 * i:3 * i + 3, cols], self.leg_singular_rtol)
            u[cols] = inv @ rdot[i]
            if was_damped:
                damped.append(i)
        return u, tuple(damped)

    def solve(self, kin: Snapshot, x: np.ndarray, x_d: np.ndarray, l_d: np.ndarray) -> LawSolution:
        """u for the measured features x (px), desired x_d (px) and desired distances l_d (m)."""
        rdot, rank_l, rank_x = self.foot_velocities(kin, x, x_d, l_d)
        u, damped = self.joint_rates(kin, rdot)
        return LawSolution(u, rdot, rank_l, rank_x, damped)


def recursive_null_space(levels_rows, rtol: float, nj: int) -> np.ndarray:
    """The classic recursive null-space solution for equality levels (Siciliano & Slotine 1991):

        u_k = u_{k-1} + (A_k P_{k-1})^+ (b_k - A_k u_{k-1}),   P_k = P_{k-1} - (A_k P_{k-1})^+ A_k P_{k-1},

    u_0 = 0, P_0 = I, each pseudo-inverse cut at the relative rank tolerance `rtol` times the
    Frobenius norm of A_k (not of A_k P_{k-1}: see wbc.linalg.rank_pinv).
    """
    u = np.zeros(nj)
    P = np.eye(nj)
    for rows in levels_rows:
        if not rows.b.size:
            continue
        AP = rows.A @ P
        AP_pinv = rank_pinv(AP, rtol, scale=np.linalg.norm(rows.A)).pinv
        u = u + AP_pinv @ (rows.b - rows.A @ u)
        P = P - AP_pinv @ AP
    return u


class ClosedForm:
    """The closed-form solver of a stack: eq. 14 where the stack is the paper's, the recursive
    null-space form for any other stack of equality levels. Inequalities cannot be honoured in
    closed form: they are left out of the solve, and their levels report what they would be.

    The paper's stack is stance_distances / image_points (every camera and point) with, optionally,
    a lowest regularization of the feet (eq. 14's pseudo-inverses already pick min ||r-dot||),
    and any number of inequality-only levels.
    """

    def __init__(self, rtol: float = 1e-6, tol: float = 1e-6, leg_singular_rtol: float = 0.1,
                 use_eq14: bool = True):
        self.rtol, self.tol, self.leg_singular_rtol, self.use_eq14 = rtol, tol, leg_singular_rtol, use_eq14

    def paper_law(self, stack, robot: Robot) -> ClosedFormLaw | None:
        """The eq. 14 law if `stack` is the paper's (see class doc), else None."""
        eq_levels = [lvl for lvl in stack.levels if not all(t.is_constraint for t in lvl.tasks)]
        kinds = [[(t.kind, t.weight) for t in lvl.tasks] for lvl in eq_levels]
        if len(kinds) not in (2, 3) or kinds[0] != [("stance_distances", 1.0)] or kinds[1] != [("image_points", 1.0)]:
            return None
        if len(kinds) == 3 and not (kinds[2] == [("regularization", 1.0)] and eq_levels[2].tasks[0].space == "feet"):
            return None
        vision = eq_levels[1].tasks[0]
        if vision.cameras is not None or vision.points is not None:
            return None
        stance = eq_levels[0].tasks[0]
        return ClosedFormLaw(robot, stance.gain, vision.gain, stance.rank_rtol, self.rtol, self.leg_singular_rtol)

    def solve(self, stack, ctx) -> "StackSolution":
        from .report import StackSolution, report

        rows = [lvl.rows(ctx) for lvl in stack.levels]
        law = self.paper_law(stack, ctx.robot) if self.use_eq14 else None
        damped: tuple[int, ...] = ()
        if law is not None:
            sol = law.solve(ctx.snap, ctx.x, ctx.x_d, ctx.l_d)
            u, damped = sol.u, sol.damped_legs
        else:
            u = recursive_null_space(rows, self.rtol, ctx.robot.n_joints)
        reports = [report(i, lvl, r, u, self.tol, "ignored" if r.d.size else "solved", ctx)
                   for i, (lvl, r) in enumerate(zip(stack.levels, rows))]
        return StackSolution(u, reports, damped)
