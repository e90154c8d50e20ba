"""A strict hierarchical QP: lexicographic, level by level (Kanoun et al. 2011's cascade).

Level k minimises ||A_k u - b_k||^2 + ||w_k||^2 subject to C_k u - w_k <= d_k and to every
level above it kept at its optimum. Levels above are kept exactly by elimination: their
equality rows are held by writing u = u_{k-1} + Z_{k-1} y, with Z an orthonormal basis of the
null space of all equality rows so far (the task values A_j u stay at their optimum), and
their inequalities C_j u <= d_j + w_j* stay as constraints with their optimal slack w_j*. Each
level is therefore always feasible (y = 0), and a level that cannot be met (inconsistent rows,
e.g. a hexapod's 15 stance distances of rank 12; or inequalities that cannot all hold) is met
in the least-squares sense, with its residual in the report; the solver never raises for it.

Rank safety: a level's equality rows M = A_k Z are compressed at the relative rank tolerance
`rtol` times the Frobenius norm of A_k, so a near-zero singular value is never inverted, by the
QP as by the closed form (tasks with a geometric rank drop, the stance distances, compress their
own rows first).

The cascade runs in the kernel (wbc/kernel/src/solvers.cpp). Each level is a QP in x = (y, w),
in least-squares form min 1/2 ||A x - c||^2 s.t. G x <= h, solved by default exactly by wbc's
own active-set method (wbc/kernel/src/active_set.hpp: a primal active-set method in the null
space of the working set, with an optimality certificate in the level's units); for comparison,
by proxsuite's dense ProxQP (backend="proxsuite") or any solver of qpsolvers
(backend="qpsolvers:daqp"), called back from the kernel, whose iterates are then polished on
their active set (`polish`).
Units: u in rad/s; rows in their tasks' units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import proxsuite
import scipy.optimize

from ... import _kernel
from ...base.errors import InputError
from ...base.limits import check_number as check_setting

INF = 1e20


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


@dataclass(frozen=True)
class HierarchicalQP:
    """The strict hierarchical QP's settings (see module doc; frozen: a controller compiled with
    them never goes stale; `dataclasses.replace` gives changed ones).

    Args:
        rtol: default relative rank tolerance of a level's equality rows (ViSP's 1e-6).
        tol: an inequality within tol of its bound counts as active (the reports).
        backend: "active-set" (wbc's exact solver, compiled: the default), "proxsuite" (its API
            directly) or "qpsolvers:NAME"; the last two are iterative and polished on their
            active set (see polish).
        eps_abs, max_iter: proxsuite's absolute accuracy and iteration cap (backend "proxsuite").
    """

    rtol: float = 1e-6
    tol: float = 1e-6
    eps_abs: float = 1e-9
    max_iter: int = 1000
    backend: str = "active-set"

    def __post_init__(self):
        backend = self.backend
        if not isinstance(backend, str) or (backend not in ("active-set", "proxsuite")
                                            and not backend.startswith("qpsolvers:")):
            raise InputError(f"HQP backend '{backend}': expected 'active-set', 'proxsuite' or 'qpsolvers:NAME'")
        check_setting("HierarchicalQP", "rtol", self.rtol, 0.0, 0.5)
        check_setting("HierarchicalQP", "tol", self.tol, 0.0, 1.0, open_low=False)
        check_setting("HierarchicalQP", "eps_abs", self.eps_abs, 0.0, 1.0)
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or not 1 <= self.max_iter <= 10**6:
            raise InputError(f"HierarchicalQP: max_iter = {self.max_iter!r}: expected an integer in 1 .. 1000000")

    def kernel_settings(self) -> dict:
        """The kernel controller's solver arguments (wbc.core.controller)."""
        return dict(solver=_kernel.SolverKind.Hqp, use_eq14=False, rtol=self.rtol, tol=self.tol, leg_singular_rtol=0.1,
                    level_qp=None if self.backend == "active-set" else self.level_qp)


    def level_qp(self, A: np.ndarray, c: np.ndarray, G: np.ndarray, h: np.ndarray, x0: np.ndarray):
        """One level's QP for the kernel's cascade with this backend: min 1/2 ||A x - c||^2 s.t.
        G x <= h, from the feasible x0; the solution polished on its active set, or a str: why
        there is none."""
        H, g = A.T @ A, -A.T @ c
        # scale the objective to unit curvature (the optimum does not change)
        alpha = max(1.0, float(np.abs(H).max()))
        H /= alpha
        g /= alpha
        z, dual, status = self._qp(H, g, G, h)
        if status != "solved" and np.all(G @ z <= h + self.tol):
            status = "solved"   # stopped short of the accuracy asked, but feasible: keep it
        if status != "solved":
            return status
        return polish(H, g, G, h, z, dual)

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
