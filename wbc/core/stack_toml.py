"""Stacks read from TOML: a scenario's [stack] table and its [tasks.NAME] tables (the algebra
itself is wbc.core.task's; each task type's keys are its fields, wbc.core.task.param). ::

    [stack]
    levels = [["stance"], ["vision"], ["regularization"]]   # names of [tasks.NAME] tables
    constraints = ["velocity"]                              # optional: level 0

    [tasks.stance]
    type = "stance_distances"
    gain = 5.0

A level entry may also be a table {task = "name", weight = 0.1}.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..base import schema
from ..base.errors import InputError
from ..base.schema import REQUIRED, Named, Tagged, number, setting
from ..base.text import did_you_mean, one_line
from .task import Level, Stack, Task
from .tasks import TASK_TYPES

TASK = Tagged(TASK_TYPES, what="task type")   # a [tasks.NAME] table: its type and the type's parameters
TASKS = Named(TASK)                            # the [tasks] table

_ENTRY = {"anyOf": [{"type": "string"}, {"$ref": "#/$defs/LevelEntry"}]}


@dataclass(frozen=True)
class LevelEntry:
    """A task of a level with its weight in the level's cost."""

    task: str = setting(REQUIRED, str, "the name of a [tasks.NAME] table")
    weight: float = setting(1.0, number(0.0, None, open_low=True), "its share of the level's cost")


@dataclass(frozen=True)
class StackTable:
    """[stack]: the priority levels, highest first, and the constraints above them all."""

    levels: Any = setting(REQUIRED, Any, "levels, highest priority first: each an array of task names "
                          "or {task, weight}", json={"type": "array", "minItems": 1,
                                                    "items": {"anyOf": [_ENTRY, {"type": "array", "minItems": 1,
                                                                                 "items": _ENTRY}]}})
    constraints: Any = setting((), Any, "tasks whose inequalities bound every level (level 0)",
                               json={"type": "array", "items": _ENTRY})


def task_from_table(name: str, data, where: str) -> Task:
    """Build one task from its [tasks.NAME] table: `type` names the task type, every other key
    one of its parameters (wbc.core.task.param), read and checked as the parameter says."""
    return schema.tagged(TASK, data, where, name=name)


def stack_from_toml(stack: StackTable, tasks: dict[str, Task], where: str) -> Stack:
    """The stack of a scenario: [stack] levels/constraints (`where`) naming its built tasks."""
    def entry(item, at) -> Task:
        if isinstance(item, str):
            name, weight = item, 1.0
        elif isinstance(item, dict):
            e = schema.read(LevelEntry, item, at)
            name, weight = e.task, e.weight
        else:
            raise InputError(f"{at} = {item!r}: expected a task name or {{task = NAME, weight = W}}")
        if name not in tasks:
            raise InputError(f"{at}: no task named '{one_line(name)}'{did_you_mean(name, sorted(tasks), shown=len(tasks))}")
        task = tasks[name]
        return task if weight == 1.0 else weight * task

    levels_raw = stack.levels
    if not isinstance(levels_raw, list) or not levels_raw:
        raise InputError(f"{where}.levels: expected a non-empty array of levels (arrays of task names)")
    levels = []
    for i, lvl in enumerate(levels_raw):
        items = lvl if isinstance(lvl, list) else [lvl]
        if not items:
            raise InputError(f"{where}.levels[{i}] is empty: expected at least one task")
        levels.append(Level([entry(it, f"{where}.levels[{i}]") for it in items]))
    result = Stack(levels)
    cons = stack.constraints
    if not isinstance(cons, (list, tuple)):
        raise InputError(f"{where}.constraints = {cons!r}: expected an array of task names")
    if cons:
        result = result << Level([entry(c, f"{where}.constraints") for c in cons])
    return result
