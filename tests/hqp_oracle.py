"""An independent lexicographic cascade: the oracle the HQP is checked against.

Written for the tests only, with nothing of wbc's solvers: the null spaces and rank cuts come
from numpy's SVD, each level's QP is solved by DAQP (a dual active-set method, with proximal
iterations for the semidefinite Hessians of the levels), then made exact on its active set
(checked against brute-force enumeration in tests/test_hqp_exact.py). Level k, in y (u = u_{k-1} + Z y, Z a basis of the
null space of every equality row above, cut at rtol * ||A_j||):

    min 1/2 ||M y - c||^2 (M = A_k Z within its rank) + 1/2 ||w||^2
    s.t. C_j Z y <= d_j* - C_j u_{k-1}   (every inequality above, at its optimal slack)
         C_k Z y - w <= d_k - C_k u_{k-1}
"""

from __future__ import annotations

from ctypes import c_int

import daqp
import numpy as np

INF = 1e30


def _svd_cut(M: np.ndarray, rtol: float, scale: float):
    """(S_r V_r^T, U_r, V null basis) of M at the cut s > rtol * scale."""
    U, s, Vt = np.linalg.svd(M, full_matrices=True)
    r = int(np.count_nonzero(s > rtol * scale)) if s.size and scale > 0 else 0
    return s[:r, None] * Vt[:r], U[:, :r], Vt[r:].T


def level_qp(SVt, Utc, Ca, da, Cl, dl) -> np.ndarray:
    """y of min 1/2 ||SVt y - Utc||^2 + 1/2 ||w||^2 s.t. Ca y <= da, Cl y - w <= dl (DAQP)."""
    k, s = SVt.shape[1], Cl.shape[0]
    n = k + s
    H = np.zeros((n, n))
    H[:k, :k] = SVt.T @ SVt
    H[k:, k:] = np.eye(s)
    g = np.zeros(n)
    g[:k] = -SVt.T @ Utc
    C = np.zeros((Ca.shape[0] + s, n))
    C[:Ca.shape[0], :k] = Ca
    C[Ca.shape[0]:, :k] = Cl
    C[Ca.shape[0]:, k:] = -np.eye(s)
    upper = np.concatenate((da, dl))
    y = np.linalg.lstsq(SVt, Utc, rcond=None)[0]   # the least-squares optimum of least norm:
    if C.shape[0] == 0 or (np.all(Ca @ y <= da) and np.all(Cl @ y <= dl)):   # the optimum where feasible (w = 0)
        return y
    norms = np.maximum(np.linalg.norm(C, axis=1), 1e-300)
    for eta in (1e-14, 1e-10):   # the proximal iterations' stop; the looser one if the tight one cannot
        x, _, flag, _ = daqp.solve(H, g, C / norms[:, None], upper / norms, np.full(C.shape[0], -INF),
                                   np.zeros(C.shape[0], dtype=c_int), eps_prox=1e-3, eta_prox=eta,
                                   primal_tol=1e-10, dual_tol=1e-12, iter_limit=100000)
        if flag == 1:
            break
    assert flag == 1, f"DAQP exit flag {flag}"
    L = np.zeros((SVt.shape[0] + s, n))
    L[:SVt.shape[0], :k] = SVt
    L[SVt.shape[0]:, k:] = np.eye(s)
    return refine(L, np.concatenate((Utc, np.zeros(s))), C, upper, np.asarray(x))[:k]


def refine(L, r, C, upper, x):
    """DAQP's x made exact on its active set: the minimiser of ||L x - r|| with the rows active at
    x (within 1e-9 of their bound, normalised) held at equality -- by the null-space method,
    x = x_p + N q, q the least-squares solution of (L N) q = r - L x_p -- if it is feasible and
    no worse. (A level's optimum feeds the constraints of every level below: an error of 1e-11
    here moves a lower level's optimum by its gradient, ~1e5 in px^2/s^2, times 1e-11.)"""
    norms = np.maximum(np.linalg.norm(C, axis=1), 1e-300)
    act = np.flatnonzero((C @ x - upper) / norms >= -1e-9)
    U, sv, Vt = np.linalg.svd(C[act], full_matrices=True)
    rank = int(np.count_nonzero(sv > 1e-12 * (sv[0] if sv.size else 1.0)))
    xp = Vt[:rank].T @ ((U[:, :rank].T @ upper[act]) / sv[:rank])
    N = Vt[rank:].T
    z = xp + N @ np.linalg.lstsq(L @ N, r - L @ xp, rcond=None)[0]
    cost = lambda v: np.sum((L @ v - r) ** 2)
    if np.all((C @ z - upper) / norms <= 1e-13) and cost(z) <= cost(x):
        return z
    return x


def _level(rows, u, Z, kept_C, kept_d, rtol):
    """Level k's problem in y (module doc) at u: (SVt, U_r^T c, Ca, da, Cl, dl) and the null basis."""
    M, c = rows.A @ Z, rows.b - rows.A @ u
    SVt, Ur, null = _svd_cut(M, rtol, np.linalg.norm(rows.A))
    CZ = kept_C @ Z
    keep = np.linalg.norm(CZ, axis=1) > 1e-9 * np.maximum(np.linalg.norm(kept_C, axis=1), 1e-300)
    problem = (SVt, Ur.T @ c, CZ[keep], np.maximum(kept_d[keep] - kept_C[keep] @ u, 0.0),
               rows.C @ Z, rows.d - rows.C @ u)
    return problem, null


def _levels(levels_rows, nj: int, rtol: float, u0: np.ndarray | None = None, box=None):
    """Walk the cascade: yield each level's (problem or None, rows) and take the next u from the
    caller (sent back: the solution y, or None to keep u: level_optima's anchored walk). `box`:
    (lo, hi), the model's bounds above every level: u starts at the box's least-norm point
    clip(0, lo, hi) and the box's finite rows are kept from the start."""
    kept_C, kept_d = np.zeros((0, nj)), np.zeros(0)
    start = np.zeros(nj)
    if box is not None:
        lo, hi = box
        I = np.eye(nj)
        up, down = np.isfinite(hi), np.isfinite(lo)
        kept_C = np.vstack((I[up], -I[down]))
        kept_d = np.concatenate((hi[up], -lo[down]))
        start = np.clip(start, lo, hi)
    u, Z = (start if u0 is None else u0), np.eye(nj)
    for rows in levels_rows:
        if Z.shape[1] and (rows.b.size or rows.d.size):
            problem, null = _level(rows, u, Z, kept_C, kept_d, rtol)
            y = yield problem
            if y is not None:
                u = u + Z @ y
            Z = Z @ null
        else:
            yield None
        if rows.d.size:
            kept_C = np.vstack((kept_C, rows.C))
            kept_d = np.concatenate((kept_d, np.maximum(rows.d, rows.C @ u)))
    yield u


def cascade(levels_rows, nj: int, rtol: float, box=None) -> np.ndarray:
    """u of the strict lexicographic cascade of the levels' rows (wbc.core.task.Rows, in order),
    below the model's box (lo, hi) if given."""
    walk = _levels(levels_rows, nj, rtol, box=box)
    problem = next(walk)
    for _ in levels_rows:
        problem = walk.send(None if problem is None else level_qp(*problem))
    return problem


def level_optima(levels_rows, u: np.ndarray, rtol: float, box=None) -> list[tuple[float, float]]:
    """Lexicographic optimality of a solution u, level by level, without error propagation:
    for each level k, (its residual norm at u, the oracle's optimum of level k over every u'
    that keeps each level above where u has it) -- the task values A_j u' = A_j u within the
    rank, the inequalities C_j u' <= max(d_j, C_j u). Residual norms: sqrt(||M y - c||^2 +
    ||w||^2), the rows' units. u is lexicographically optimal iff the two agree on every level."""
    out = []
    walk = _levels(levels_rows, u.size, rtol, u0=u, box=box)
    problem = next(walk)
    for _ in levels_rows:
        if problem is None:
            out.append((0.0, 0.0))
        else:
            SVt, Utc, _, _, Cl, dl = problem
            y = level_qp(*problem)
            at = lambda v: float(np.sqrt(np.sum((SVt @ v - Utc) ** 2) + np.sum(np.maximum(Cl @ v - dl, 0.0) ** 2)))
            out.append((at(np.zeros_like(y)), at(y)))
        problem = walk.send(None)   # anchored: u stays, each level is measured where u has it
    return out
