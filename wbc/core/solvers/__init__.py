"""Solvers of a task stack: the closed form (eq. 14 / recursive null space) and the strict HQP.

"auto" (the default everywhere) follows the stack: the HQP where the stack has inequality tasks
(limits, collisions, field of view, balance), which the closed form cannot honour, else the
closed form. The closed form is never handed a stack with inequality tasks unless asked by name
(`ClosedForm(ignore_inequalities=True)`, `--ignore-inequalities`): it would drop them. Either way
the model's own joint position and velocity limits bound every command (wbc.core.controller).
"""

from .closed_form import ClosedForm
from .hqp import HierarchicalQP
from .report import LevelReport, StackSolution

SOLVERS = ("auto", "analytic", "hqp")


def inequality_tasks(stack) -> list[str]:
    """The names of the stack's inequality tasks (its constraints), in stack order."""
    return [t.name for t in stack.tasks if t.is_constraint]


def resolve_solver(name: str, stack) -> str:
    """'auto' -> 'hqp' where `stack` has inequality tasks, else 'analytic'; 'analytic' and 'hqp'
    as they are; InputError for any other name."""
    from ...base.errors import InputError

    if name not in SOLVERS:
        raise InputError(f"solver '{name}': expected one of {list(SOLVERS)}")
    if name == "auto":
        return "hqp" if inequality_tasks(stack) else "analytic"
    return name


def check_closed_form(solver, stack) -> None:
    """InputError where the closed form `solver` would drop `stack`'s inequality tasks without
    having been asked to (ClosedForm.ignore_inequalities)."""
    from ...base.errors import InputError

    ignored = inequality_tasks(stack)
    if isinstance(solver, ClosedForm) and ignored and not solver.ignore_inequalities:
        raise InputError(f"the closed form cannot honour the inequality tasks {', '.join(ignored)}: expected the "
                         "HQP (solver 'hqp', or 'auto', which picks it for this stack), or ClosedForm("
                         "ignore_inequalities=True) / --ignore-inequalities to solve without them")


def make_solver(name: str, **kw):
    """'analytic' -> ClosedForm, 'hqp' -> HierarchicalQP (their settings from kw)."""
    from ...base.errors import InputError

    if name == "analytic":
        return ClosedForm(**kw)
    if name == "hqp":
        kw.pop("ignore_inequalities", None)   # the HQP honours them: nothing to ignore
        return HierarchicalQP(**kw)
    raise InputError(f"solver '{name}': expected 'analytic' or 'hqp' (or 'auto', resolved by resolve_solver)")


__all__ = ["ClosedForm", "HierarchicalQP", "LevelReport", "StackSolution", "SOLVERS", "check_closed_form",
           "inequality_tasks", "make_solver", "resolve_solver"]
