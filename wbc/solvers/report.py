"""What a stack solver returns: the command and a report per priority level."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..tasks import Rows


@dataclass(frozen=True)
class LevelReport:
    """How one level fared: residual ||A u - b|| of its equalities (task units/s, weighted; with
    the part no u can reach, see wbc.tasks.Rows),
    violation ||max(0, C u - d)|| of its inequalities, the number of active inequalities
    (within `tol` of their bound), and whether it was met (both within MET_RTOL of the level's
    scale, see `report`); an infeasible level names the rows left violated (`conflicts`)."""

    index: int
    name: str
    equalities: int
    inequalities: int
    residual: float
    violation: float
    active: int
    met: bool
    status: str = "solved"   # "solved", "minimised" (regularization), "ignored" (closed form:
                             # inequalities), or the QP's failure
    conflicts: tuple[str, ...] = ()   # the inequality rows left violated (an infeasible level)
    # the level QP's certificate where one ran (wbc/kernel/src/active_set.hpp): stationarity,
    # violation, smallest multiplier, complementarity, and the gradient's scale; () otherwise
    certificate: tuple[float, ...] = ()

    def line(self) -> str:
        state = "minimised" if self.status == "minimised" else ("met" if self.met else "NOT met (least squares)")
        extra = f", {self.active}/{self.inequalities} inequalities active" if self.inequalities else ""
        return (f"level {self.index} [{self.name}]: {state}, residual {self.residual:.3g}, "
                f"violation {self.violation:.3g}{extra}" + ("" if self.status == "solved" else f" ({self.status})")
                + (f"; violated: {', '.join(self.conflicts)}" if self.conflicts else ""))


@dataclass
class StackSolution:
    u: np.ndarray                       # (nj,) rad/s
    levels: list[LevelReport]
    damped_legs: tuple[int, ...] = ()   # legs whose inverse was damped (closed form, eq. 14)


MET_RTOL = 1e-8


def report(index: int, level, rows: Rows, u: np.ndarray, tol: float, status: str = "solved", ctx=None,
           certificate: tuple[float, ...] = ()) -> LevelReport:
    """The report of `level` (a wbc.stack.Level) whose rows are `rows`, at the solution u.

    Met: the residual at most MET_RTOL of the level's own scale, ||b|| + ||A||_F ||u|| (what was
    asked and the size of what the rows carry, in their units: rounding is ~1e-16 of it), and the
    violation at most MET_RTOL of ||d|| + ||C||_F ||u||. `tol` (absolute) counts the active rows.
    With the task context `ctx`, the rows violated beyond that are named (`conflicts`)."""
    if level.is_objective and status == "solved":
        status = "minimised"
    res = float(np.hypot(np.linalg.norm(rows.A @ u - rows.b), rows.unreachable))
    gap = rows.C @ u - rows.d if rows.d.size else np.zeros(0)
    violation = float(np.linalg.norm(np.maximum(gap, 0.0)))
    active = int(np.count_nonzero(gap > -tol))
    un = np.linalg.norm(u)
    eq_scale = np.hypot(np.linalg.norm(rows.b), rows.unreachable) + np.linalg.norm(rows.A) * un
    in_scale = np.linalg.norm(rows.d) + np.linalg.norm(rows.C) * un
    met = status == "minimised" or (res <= MET_RTOL * eq_scale and violation <= MET_RTOL * in_scale
                                    and status == "solved")
    conflicts = ()
    if ctx is not None and violation > MET_RTOL * in_scale:
        conflicts = violated_rows(level, ctx, u, MET_RTOL * in_scale)
    return LevelReport(index, level.name(), rows.b.size, rows.d.size, res, violation, active, met, status, conflicts,
                       certificate)


def violated_rows(level, ctx, u: np.ndarray, threshold: float) -> tuple[str, ...]:
    """The names of the level's inequality rows with C_i u - d_i > threshold, most violated first."""
    n_features = ctx.snap.depth.size * 2
    found = []
    for task in level.tasks:
        r = task.rows(ctx)
        if r.d.size:
            gap = r.C @ u - r.d
            found += [(float(gap[i]), task.row_name(int(i), ctx.robot, n_features)) for i in np.flatnonzero(gap > threshold)]
    return tuple(name for _, name in sorted(found, key=lambda g: -g[0]))
