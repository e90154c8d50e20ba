"""Rank-revealing pseudo-inverses with explicit relative tolerances.

docs/method.md's traps: coplanar feet give J_lr rank 2n - 3 (not 3n - 6), and J_xr (I - J_lr^+ J_lr)
is rank-deficient by construction. A singular value counts only when s_i > rtol * s_max; the
pseudo-inverse inverts just those and the rest of the right singular vectors form an
orthonormal basis of the (numerical) null space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RankPinv:
    """A^+ and an orthonormal null-space basis N of A (A N = 0 up to the tolerance)."""

    pinv: np.ndarray      # (cols, rows)
    null: np.ndarray      # (cols, cols - rank)
    rank: int
    singular_values: np.ndarray


def rank_pinv(A: np.ndarray, rtol: float, scale: float | None = None, svd=None) -> RankPinv:
    """Pseudo-inverse of A keeping singular values s > rtol * scale, with the null basis.

    `scale` defaults to max(s). Pass the norm of the unprojected rows when A = A_k P is a
    projection: a level entirely covered by the levels above leaves A_k P at rounding level,
    and a tolerance relative to its own largest singular value would invert that noise.
    `svd`: A's SVD (U, s, Vt with a complete V) if the caller has it already.
    """
    # the complete V (for the null space) needs full matrices only when A is wide; for a tall A
    # the thin SVD has it already, and a full U would cost O(rows^2)
    U, s, Vt = np.linalg.svd(A, full_matrices=A.shape[0] < A.shape[1]) if svd is None else svd
    ref = (s[0] if s.size else 0.0) if scale is None else scale
    rank = int(np.count_nonzero(s > rtol * ref)) if s.size and ref > 0 else 0
    pinv = (Vt[:rank].T / s[:rank]) @ U[:, :rank].T
    return RankPinv(pinv, Vt[rank:].T, rank, s)


def damped_leg_inverses(B: np.ndarray, singular_rtol: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverses of n leg Jacobian blocks B (n, 3, k), k >= 3, damped near a singularity.

    Returns (B^# (n, k, 3), damped (n,) bool). Where s_min / s_max >= singular_rtol this is the
    pseudo-inverse B^+ (the inverse for a square leg); below, the damped least-squares inverse
    B^T (B B^T + lambda^2 I)^-1 with lambda = singular_rtol * s_max, which bounds the joint
    rates at |r-dot| / (2 lambda) instead of letting them blow up. One batched SVD for all legs.
    """
    U, s, Vt = np.linalg.svd(B, full_matrices=False)
    damped = s[:, -1] < singular_rtol * s[:, 0]
    lam2 = np.where(damped, (singular_rtol * s[:, 0]) ** 2, 0.0)
    gain = s / (s * s + lam2[:, None])
    return np.einsum("nji,nj,nkj->nik", Vt, gain, U), damped


def damped_leg_inverse(B: np.ndarray, singular_rtol: float) -> tuple[np.ndarray, bool]:
    """One leg's block (3 x k): see damped_leg_inverses."""
    inv, damped = damped_leg_inverses(B[None], singular_rtol)
    return inv[0], bool(damped[0])
