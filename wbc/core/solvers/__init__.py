"""Solvers of a task stack: the closed form (eq. 14 / recursive null space) and the strict HQP."""

from .closed_form import ClosedForm
from .hqp import HierarchicalQP
from .report import LevelReport, StackSolution

SOLVERS = ("analytic", "hqp")


def make_solver(name: str, **kw):
    """'analytic' -> ClosedForm, 'hqp' -> HierarchicalQP."""
    from ...base.errors import InputError

    if name == "analytic":
        return ClosedForm(**kw)
    if name == "hqp":
        return HierarchicalQP(**kw)
    raise InputError(f"solver '{name}': expected one of {list(SOLVERS)}")


__all__ = ["ClosedForm", "HierarchicalQP", "LevelReport", "StackSolution", "SOLVERS", "make_solver"]
