"""A strict hierarchical QP: lexicographic, level by level (Kanoun et al. 2011's cascade).

Level k minimises ||A_k u - b_k||^2 + ||w_k||^2 subject to C_k u - w_k <= d_k and to every
level above it kept at its optimum. Levels above are kept exactly by elimination: their
equality rows are held by writing u = u_{k-1} + Z_{k-1} y, with Z an orthonormal basis of the
null space of all equality rows so far (the task values A_j u stay at their optimum), and
their inequalities C_j u <= d_j + w_j* stay as constraints with their optimal slack w_j*. Each
level is therefore always feasible (y = 0), and a level that cannot be met (inconsistent rows,
e.g. a hexapod's 15 stance distances of rank 12; or inequalities that cannot all hold) is met
in the least-squares sense, with its residual in the report; the solver never raises for it.

Rank safety: a level's equality rows M = A_k Z are compressed by an SVD cut at the relative
rank tolerance `rtol` times the Frobenius norm of A_k, so a near-zero singular value is never
inverted, by the QP as by the closed form (tasks with a geometric rank drop, the stance
distances, compress their own rows first: wbc.tasks.StanceDistances).

Each level is a QP in (y, w), solved by default exactly by wbc's own active-set method, the
same compiled code as the kernel's cascade (wbc/kernel/src/active_set.hpp: a primal active-set
method in the null space of the working set, with an optimality certificate in the level's
units); for comparison, by proxsuite's dense ProxQP (backend="proxsuite") or any solver of
qpsolvers (backend="qpsolvers:daqp"), whose iterates are then polished on their active set.
Units: u in rad/s; rows in their tasks' units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import proxsuite
import scipy.optimize

from .. import _kernel
from ..errors import InputError
from ..stack import Stack
from ..tasks import TaskContext
from .report import StackSolution, report

INF = 1e20


@dataclass
class CompressedRows:
    """The rank-r part of M y ~ c: ||M y - c||^2 = ||S V^T y - U^T c||^2 + const."""

    SVt: np.ndarray     # (r, k)
    Utc: np.ndarray     # (r,)
    null: np.ndarray    # (k, k - r) orthonormal basis of the null space of M at the tolerance


def compress(M: np.ndarray, c: np.ndarray, rtol: float, scale: float) -> CompressedRows:
    """Keep the singular values of M = A Z above rtol * scale (scale: the norm of A itself)."""
    k = M.shape[1]
    if M.shape[0] == 0:
        return CompressedRows(np.zeros((0, k)), np.zeros(0), np.eye(k))
    U, s, Vt = np.linalg.svd(M, full_matrices=M.shape[0] < M.shape[1])   # complete V, thin U
    r = int(np.count_nonzero(s > rtol * scale)) if s.size and scale > 0 else 0
    return CompressedRows(s[:r, None] * Vt[:r], U[:, :r].T @ c, Vt[r:].T)


def independent_active_rows(C: np.ndarray, gap: np.ndarray, active_tol: float, dual=None) -> list[int]:
    """The rows of C active at the iterate, most active first, each kept only if linearly
    independent of those kept before (at a degenerate vertex the KKT system stays nonsingular).

    Active: within `active_tol` of the bound (gap = C z - upper >= -active_tol) and, where the
    solver gives its multipliers `dual`, with a positive one (> 1e-9): near a bound that passes
    through the iterate, proximity alone would call every such row active."""
    kept, basis = [], []
    for i in np.argsort(-gap, kind="stable"):
        if gap[i] < -active_tol:
            break
        if dual is not None and not dual[i] > 1e-9:
            continue
        row = C[i] - sum((b @ C[i]) * b for b in basis) if basis else C[i].copy()
        norm = np.linalg.norm(row)
        if norm > 1e-9 * max(np.linalg.norm(C[i]), 1e-300):
            kept.append(int(i))
            basis.append(row / norm)
    return kept


def kkt_point(H, g, A, b) -> tuple[np.ndarray, np.ndarray]:
    """(z, lam) of min 1/2 z^T H z + g^T z s.t. A z = b: [H A^T; A 0] [z; lam] = [-g; b], in least
    squares where H is singular on the null space of A."""
    n, a = H.shape[0], A.shape[0]
    K = np.block([[H, A.T], [A, np.zeros((a, a))]])
    sol = np.linalg.lstsq(K, np.concatenate((-g, b)), rcond=None)[0]
    return sol[:n], sol[n:]


def kkt_certified(H, g, C, upper, z, active_tol: float) -> bool:
    """Whether z is optimal: the gradient H z + g is minus a nonnegative combination of the rows
    active at z (nonnegative least squares, Lawson & Hanson), to 1e-9 of its norm."""
    grad = H @ z + g
    near = np.flatnonzero(C @ z - upper >= -active_tol)
    residual = np.linalg.norm(grad) if near.size == 0 else scipy.optimize.nnls(C[near].T, -grad)[1]
    return residual <= 1e-9 * max(1.0, np.linalg.norm(grad))


def polish(H, g, C, upper, z, dual=None, active_tol: float = 1e-7) -> np.ndarray:
    """Refine an iterative QP solution z (with its inequality multipliers `dual`, if known) to
    machine precision on its active set.

    With A the active rows (see independent_active_rows), the equality-constrained optimum on A
    (kkt_point) replaces z if it is feasible and certified optimal: by its own multipliers >= 0,
    or, at a degenerate vertex (more active rows than dimensions, where an independent subset's
    multipliers can be negative at the optimum), by kkt_certified. Otherwise the row with the
    most negative multiplier is not active at the optimum: it is dropped and the point solved
    again. If no certified point is found, z is returned as it was.
    """
    act = independent_active_rows(C, C @ z - upper, active_tol, dual)
    for _ in range(len(act) + 1):
        zp, lam = kkt_point(H, g, C[act], upper[act])
        if np.all(C @ zp <= upper + active_tol) and (np.all(lam >= -1e-9)
                                                     or kkt_certified(H, g, C, upper, zp, active_tol)):
            return zp
        if not lam.size or lam.min() >= -1e-9:
            return z
        del act[int(np.argmin(lam))]
    return z


class HierarchicalQP:
    """Solve a :class:`~wbc.stack.Stack` strictly by priority (see module doc).

    Args:
        rtol: default relative rank tolerance of a level's equality rows (ViSP's 1e-6).
        tol: a level is met when its residual and violation are below this.
        backend: "active-set" (wbc's exact solver, compiled: the default and the kernel's),
            "proxsuite" (its API directly) or "qpsolvers:NAME"; the last two are iterative and
            polished on their active set (see polish).
        eps_abs, max_iter: proxsuite's absolute accuracy and iteration cap (backend "proxsuite").
    """

    def __init__(self, rtol: float = 1e-6, tol: float = 1e-6, eps_abs: float = 1e-9,
                 max_iter: int = 1000, backend: str = "active-set"):
        if backend not in ("active-set", "proxsuite") and not backend.startswith("qpsolvers:"):
            raise InputError(f"HQP backend '{backend}': expected 'active-set', 'proxsuite' or 'qpsolvers:NAME'")
        self.rtol, self.tol, self.eps_abs, self.max_iter, self.backend = rtol, tol, eps_abs, max_iter, backend

    def solve(self, stack: Stack, ctx: TaskContext) -> StackSolution:
        nj = ctx.robot.n_joints
        u = np.zeros(nj)
        Z = np.eye(nj)
        kept_C, kept_d = [np.zeros((0, nj))], [np.zeros(0)]
        solved = []
        for level in stack.levels:
            rows = level.rows(ctx)
            k = Z.shape[1]
            status, cert = "solved", ()
            if k and (rows.b.size or rows.d.size):
                M, c, scale = rows.A @ Z, rows.b - rows.A @ u, np.linalg.norm(rows.A)
                comp = compress(M, c, self.rtol, scale)
                kept = self._kept(np.vstack(kept_C), np.concatenate(kept_d), u, Z)
                if self.backend == "active-set":
                    y, message, cert, _ = _kernel.level_qp(M, c, *kept, rows.C @ Z, rows.d - rows.C @ u,
                                                           self.rtol, scale, [])
                    status, cert = message or "solved", tuple(float(v) for v in cert) if cert[4] > 0 else ()
                else:
                    y, status = self._level_qp(comp, *kept, rows.C @ Z, rows.d - rows.C @ u)
                u = u + Z @ y
                Z = Z @ comp.null
            if rows.d.size:
                kept_C.append(rows.C)
                kept_d.append(np.maximum(rows.d, rows.C @ u))   # d + w*: the level's optimal slack
            solved.append((level, rows, status, cert))
        # every level is reported at the final u, which keeps each level's optimum
        return StackSolution(u, [report(i, lvl, rows, u, self.tol, st, ctx, cert)
                                 for i, (lvl, rows, st, cert) in enumerate(solved)])

    @staticmethod
    def _kept(C: np.ndarray, d: np.ndarray, u: np.ndarray, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inequalities of the levels above, in y (u = u_prev + Z y): C Z y <= d - C u.

        Rows this level cannot move (||C_i Z|| at rounding level against ||C_i||) are dropped:
        a bound met to rounding would otherwise ask for an enormous y along a direction the row
        barely sees. The right-hand side is floored at 0 (the levels above met these rows at
        u_prev to their solver's accuracy), so y = 0 is always feasible.
        """
        CZ = C @ Z
        keep = np.linalg.norm(CZ, axis=1) > 1e-9 * np.maximum(np.linalg.norm(C, axis=1), 1e-300)
        return CZ[keep], np.maximum(d[keep] - C[keep] @ u, 0.0)

    def _level_qp(self, comp: CompressedRows, Ca, da, Cl, dl) -> tuple[np.ndarray, str]:
        """min 1/2 ||SVt y - Utc||^2 + 1/2 ||w||^2  s.t.  Ca y <= da,  Cl y - w <= dl."""
        k, s = comp.SVt.shape[1], Cl.shape[0]
        if Ca.shape[0] == 0 and s == 0:   # no inequality: the least-squares optimum, min-norm
            return np.linalg.lstsq(comp.SVt, comp.Utc, rcond=None)[0], "solved"
        n = k + s
        H = np.zeros((n, n))
        H[:k, :k] = comp.SVt.T @ comp.SVt
        H[k:, k:] = np.eye(s)
        g = np.zeros(n)
        g[:k] = -comp.SVt.T @ comp.Utc
        C = np.zeros((Ca.shape[0] + s, n))
        C[:Ca.shape[0], :k] = Ca
        C[Ca.shape[0]:, :k] = Cl
        C[Ca.shape[0]:, k:] = -np.eye(s)
        upper = np.concatenate((da, dl))
        # scale the objective to unit curvature (the optimum does not change)
        alpha = max(1.0, float(np.abs(H).max()))
        H /= alpha
        g /= alpha
        z, dual, status = self._qp(H, g, C, upper)
        if status != "solved" and np.all(C @ z <= upper + self.tol):
            status = "solved"   # stopped short of the accuracy asked, but feasible: keep it
        if status != "solved":
            return np.zeros(k), status
        return polish(H, g, C, upper, z, dual)[:k], status

    def _qp(self, H, g, C, upper) -> tuple[np.ndarray, np.ndarray | None, str]:
        """(z, the inequalities' multipliers or None, status) of min 1/2 z^T H z + g^T z, C z <= upper."""
        n, m = H.shape[0], C.shape[0]
        if self.backend == "proxsuite":
            qp = proxsuite.proxqp.dense.QP(n, 0, m)
            qp.settings.eps_abs = self.eps_abs
            qp.settings.eps_rel = 0.0
            qp.settings.max_iter = self.max_iter
            qp.settings.verbose = False
            # every level's QP is feasible (y = 0, w = 0) and bounded below (a sum of squares):
            # proxsuite's infeasibility tests can only misfire, on the degenerate vertices where
            # many kept bounds pass through y = 0
            qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = 1e-14
            qp.init(H, g, None, None, C, np.full(m, -INF), upper)
            qp.solve()
            ok = qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
            return (np.array(qp.results.x, copy=True), np.array(qp.results.z, copy=True),
                    "solved" if ok else f"proxsuite: {qp.results.info.status.name}")
        import qpsolvers

        name = self.backend.split(":", 1)[1]
        options = {"eps_abs": self.eps_abs, "eps_rel": 0.0} if name == "proxqp" else {}
        x = qpsolvers.solve_qp(H, g, C, upper, solver=name, **options)
        return (np.zeros(n), None, f"{self.backend}: no solution") if x is None else (np.asarray(x), None, "solved")
