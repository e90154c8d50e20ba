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
    (within `tol` of their bound), and whether it was met (both below `tol`)."""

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

    def line(self) -> str:
        state = "minimised" if self.status == "minimised" else ("met" if self.met else "NOT met (least squares)")
        extra = f", {self.active}/{self.inequalities} inequalities active" if self.inequalities else ""
        return (f"level {self.index} [{self.name}]: {state}, residual {self.residual:.3g}, "
                f"violation {self.violation:.3g}{extra}" + ("" if self.status == "solved" else f" ({self.status})"))


@dataclass
class StackSolution:
    u: np.ndarray                       # (nj,) rad/s
    levels: list[LevelReport]
    damped_legs: tuple[int, ...] = ()   # legs whose inverse was damped (closed form, eq. 14)


def report(index: int, level, rows: Rows, u: np.ndarray, tol: float, status: str = "solved") -> LevelReport:
    """The report of `level` (a wbc.stack.Level) whose rows are `rows`, at the solution u."""
    if level.is_objective and status == "solved":
        status = "minimised"
    res = float(np.hypot(np.linalg.norm(rows.A @ u - rows.b), rows.unreachable))
    gap = rows.C @ u - rows.d if rows.d.size else np.zeros(0)
    violation = float(np.linalg.norm(np.maximum(gap, 0.0)))
    active = int(np.count_nonzero(gap > -tol))
    met = status == "minimised" or (res <= tol and violation <= tol and status == "solved")
    return LevelReport(index, level.name(), rows.b.size, rows.d.size, res, violation, active, met, status)
