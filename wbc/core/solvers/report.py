"""What a stack solver returns: the command and a report per priority level."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LevelReport:
    """How one level fared: residual ||A u - b|| of its equalities (task units/s, weighted; with
    the part no u can reach, see wbc.core.tasks.Rows),
    violation ||max(0, C u - d)|| of its inequalities, the number of active inequalities
    (within `tol` of their bound), and whether it was met: the residual at most 1e-8 of the
    level's scale ||b|| + ||A||_F ||u|| and the violation at most 1e-8 of ||d|| + ||C||_F ||u||
    (wbc/kernel/src/solvers.cpp, report); an infeasible level names the rows left violated
    (`conflicts`)."""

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
    """One step's command and how each level fared."""

    u: np.ndarray                       # (nj,) rad/s, in the robot's joint order
    levels: list[LevelReport]
    damped_legs: tuple[int, ...] = ()   # legs whose inverse was damped (closed form, eq. 14)
    xdot: np.ndarray | None = None      # (m,) px/s, the feature rates J_xr J_rtheta u the law predicts

    @property
    def met(self) -> bool:
        """Every level that can be met (not a minimised objective, not ignored) was met."""
        return all(lv.met for lv in self.levels if lv.status not in ("minimised", "ignored"))

    def __repr__(self) -> str:
        levels = "; ".join(f"{lv.index} {lv.name}: {lv.status if lv.status != 'solved' else 'met' if lv.met else 'NOT met'}"
                           for lv in self.levels)
        return f"StackSolution(max |u| {np.abs(self.u).max(initial=0.0):.4g} rad/s; levels {levels})"
