"""What a stack solver returns: the command and a report per priority level."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


_new = object.__new__


@dataclass(frozen=True)
class LevelReport:
    """How one level fared: residual ||A u - b|| of its equalities (task units/s, weighted; with
    the part no u can reach, see wbc.core.task.Rows),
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
    # the collision pairs its tasks watched within their influence distance, and their distances
    # (m), closest first (collision_avoidance)
    proximity: tuple[tuple[str, float], ...] = ()

    def line(self) -> str:
        state = "minimised" if self.status == "minimised" else ("met" if self.met else "NOT met (least squares)")
        extra = f", {self.active}/{self.inequalities} inequalities active" if self.inequalities else ""
        near = ", ".join(f"{p} {d * 1e3:.2f} mm" for p, d in self.proximity[:3])
        return (f"level {self.index} [{self.name}]: {state}, residual {self.residual:.3g}, "
                f"violation {self.violation:.3g}{extra}" + ("" if self.status == "solved" else f" ({self.status})")
                + (f"; violated: {', '.join(self.conflicts)}" if self.conflicts else "")
                + (f"; closest: {near}" + (f" (+{len(self.proximity) - 3} more)" if len(self.proximity) > 3 else "")
                   if self.proximity else ""))


class StackSolution:
    """One step's command and how each level fared.

    u: (nj,) rad/s, in the robot's joint order; levels: a LevelReport per level, highest
    priority first; damped_legs: the legs whose inverse was damped (closed form, eq. 14); xdot:
    (m,) px/s, the feature rates J_xr J_rtheta u the law predicts (None where not known).

    A compiled step's solution (`of_step`) holds that step's outputs, copied out of the kernel:
    its level reports are built the first time they are read, and stay that step's."""

    __slots__ = ("u", "_levels", "_damped", "_xdot", "_out", "_reports")

    def __init__(self, u: np.ndarray, levels, damped_legs=(), xdot: np.ndarray | None = None):
        self.u, self._levels, self._damped, self._xdot, self._out = u, list(levels), tuple(damped_legs), xdot, None

    @classmethod
    def of_step(cls, out, reports, u: np.ndarray | None = None) -> "StackSolution":
        """The solution of a compiled step: `out` its outputs (wbc._kernel.StepOutputs),
        `reports(out)` the list of its LevelReports, called when `levels` is first read (the
        other fields are left unset until read); `u`: a copy of its command made by the caller
        (a numpy copy costs less than a view of the outputs' own), else out.u."""
        self = _new(cls)
        self.u, self._out, self._reports = out.u if u is None else u, out, reports
        return self

    @property
    def levels(self) -> list[LevelReport]:
        try:
            return self._levels
        except AttributeError:   # a compiled step's, built now
            self._levels = self._reports(self._out)
            return self._levels

    @property
    def damped_legs(self) -> tuple[int, ...]:
        try:
            return self._damped
        except AttributeError:
            self._damped = tuple(np.flatnonzero(self._out.damped).tolist())
            return self._damped

    @property
    def xdot(self) -> np.ndarray | None:
        try:
            return self._xdot
        except AttributeError:
            self._xdot = self._out.xdot
            return self._xdot

    def with_command(self, u: np.ndarray, xdot: np.ndarray | None) -> "StackSolution":
        """The same levels with another command u (rad/s) and feature rates xdot (px/s): the
        command a loop sends after adding to the law's (wbc.lab.aids: the exploration). A
        compiled step's levels are still built only when read."""
        if self._out is None:
            return StackSolution(u, self.levels, self.damped_legs, xdot)
        other = StackSolution.of_step(self._out, self._reports, u)
        other._xdot = xdot
        return other

    @property
    def met(self) -> bool:
        """Every level that can be met (not a minimised objective, not ignored) was met."""
        return all(lv.met for lv in self.levels if lv.status not in ("minimised", "ignored"))

    def __repr__(self) -> str:
        levels = "; ".join(f"{lv.index} {lv.name}: {lv.status if lv.status != 'solved' else 'met' if lv.met else 'NOT met'}"
                           for lv in self.levels)
        return f"StackSolution(max |u| {np.abs(self.u).max(initial=0.0):.4g} rad/s; levels {levels})"
