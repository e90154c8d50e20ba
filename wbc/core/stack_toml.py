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

from ..base.config import Table
from ..base.errors import InputError
from ..base.text import did_you_mean
from .task import Level, Stack, Task, toml_fields
from .tasks import TASK_TYPES


def _parameter(spec: Table, f, kind: str):
    """The value of task parameter `f` (a dataclass field made by wbc.core.task.param) in `spec`."""
    meta, key, where = f.metadata, f.name, spec.where
    how = meta["kind"]
    if how in ("number", "optional number"):
        lo, hi = meta["within"]
        return spec.number(key, positive=meta["open_low"], within=(lo, hi), unit=meta["unit"])
    if how == "bool":
        return spec.boolean(key)
    if how == "string":
        return spec.string(key)
    what = meta["what"]
    if how == "names":
        names = spec.strings(key)
        if not names:
            raise InputError(f"{where}.{key} = []: expected at least one {what} name (or no key: every {what})")
        return names
    if how == "indices":
        pts = spec.data[key]
        if not isinstance(pts, list) or not all(isinstance(p, int) and not isinstance(p, bool) and p >= 0
                                                for p in pts):
            raise InputError(f"{where}.{key} = {pts!r}: expected an array of {what} indices (>= 0)")
        if not pts:
            raise InputError(f"{where}.{key} = []: expected at least one {what} index (or no key: every {what})")
        return pts
    if how == "angles":
        return spec.vector(key, bound=meta["within"][1], unit=meta["unit"]).tolist()
    if how == "vector3":
        return spec.vector(key, length=3, bound=meta["within"][1], unit=meta["unit"]).tolist()
    raise AssertionError(f"task type '{kind}': parameter {key} of unknown kind {how!r}")


def task_from_table(name: str, data, where: str) -> Task:
    """Build one task from its [tasks.NAME] table: `type` names the task type, every other key
    one of its parameters (wbc.core.task.toml_fields), read and checked as the parameter says."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a table with a 'type', got {data!r}")
    t = Table(data, where, set(data))
    kind = t.string("type", required=True)
    if kind not in TASK_TYPES:
        raise InputError(f"{t.where}.type = '{kind}': unknown task type"
                         f"{did_you_mean(kind, sorted(TASK_TYPES), shown=len(TASK_TYPES))}")
    params = toml_fields(TASK_TYPES[kind])
    spec = Table(t.data, t.where, {f.name for f in params} | {"type"})
    kw = {f.name: _parameter(spec, f, kind) for f in params if f.name in spec}
    try:
        return TASK_TYPES[kind](name=name, **kw)
    except InputError as exc:
        raise InputError(f"{t.where}: {exc}") from None


def stack_from_toml(stack: Table, tasks: Table) -> Stack:
    """The stack of a scenario: [stack] levels/constraints naming [tasks.NAME] tables."""
    built: dict[str, Task] = {}
    for name, data in tasks.data.items():
        built[name] = task_from_table(name, data, f"{tasks.where}.{name}")

    def entry(item, where) -> Task:
        if isinstance(item, str):
            name, weight = item, 1.0
        elif isinstance(item, dict):
            spec = Table(item, where, {"task", "weight"})
            name, weight = spec.string("task", required=True), spec.number("weight", 1.0, positive=True)
        else:
            raise InputError(f"{where} = {item!r}: expected a task name or {{task = NAME, weight = W}}")
        if name not in built:
            raise InputError(f"{where}: no task named '{name}'{did_you_mean(name, sorted(built), shown=len(built))}")
        task = built[name]
        return task if weight == 1.0 else weight * task

    levels_raw = stack.data.get("levels")
    if not isinstance(levels_raw, list) or not levels_raw:
        raise InputError(f"{stack.where}.levels: expected a non-empty array of levels (arrays of task names)")
    levels = []
    for i, lvl in enumerate(levels_raw):
        items = lvl if isinstance(lvl, list) else [lvl]
        if not items:
            raise InputError(f"{stack.where}.levels[{i}] is empty: expected at least one task")
        levels.append(Level([entry(it, f"{stack.where}.levels[{i}]") for it in items]))
    result = Stack(levels)
    cons = stack.data.get("constraints", [])
    if not isinstance(cons, list):
        raise InputError(f"{stack.where}.constraints = {cons!r}: expected an array of task names")
    if cons:
        result = result << Level([entry(c, f"{stack.where}.constraints") for c in cons])
    return result
