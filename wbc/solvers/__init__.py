"""Solvers of the prioritised stance + vision law."""

from .closed_form import ClosedFormLaw, LawSolution

__all__ = ["ClosedFormLaw", "LawSolution"]
