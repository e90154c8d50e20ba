"""Prioritised task stacks, written as math (after OpenSoT's AutoStack) or in TOML. ::

    stance / vision / reg            three levels, stance first (highest priority)
    stance / (vision + 0.1 * other)  tasks sharing a level; 0.1 is other's weight
    (stance / vision) << limits      limits constrain every level: they become level 0

Every level is solved as well as possible (least squares, with slack for inequalities)
without degrading any level above it. In TOML (a scenario's [stack] table)::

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

from .config import Table
from .errors import InputError
from .text import did_you_mean
from .tasks import TASK_TYPES, Task, toml_fields


@dataclass(frozen=True)
class Level:
    """Tasks sharing one priority level; their weighted rows are stacked. Frozen (a tuple of
    frozen tasks): a controller compiled from it never goes stale."""

    tasks: tuple[Task, ...]

    def __post_init__(self):
        object.__setattr__(self, "tasks", tuple(self.tasks))

    def __add__(self, other) -> "Level":
        if isinstance(other, Task):
            return Level([*self.tasks, other])
        if isinstance(other, Level):
            return Level([*self.tasks, *other.tasks])
        return NotImplemented

    def __radd__(self, other):
        if isinstance(other, Task):
            return Level([other, *self.tasks])
        return NotImplemented

    def __truediv__(self, other) -> "Stack":
        return Stack([self]) / other

    def __rtruediv__(self, other) -> "Stack":
        return Stack([other]) / self

    def __lshift__(self, constraints) -> "Stack":
        return Stack([self]) << constraints

    @property
    def needs_com(self) -> bool:
        return any(t.needs_com for t in self.tasks)

    @property
    def is_objective(self) -> bool:
        """Only regularization tasks: a cost to minimise, never 'met'."""
        return all(t.is_objective for t in self.tasks)

    def name(self) -> str:
        return " + ".join(t.describe() for t in self.tasks)



def _as_level(item) -> Level:
    if isinstance(item, Level):
        return item
    if isinstance(item, Task):
        return Level([item])
    raise TypeError(f"cannot make a priority level of {item!r}")


@dataclass(frozen=True)
class Stack:
    """Levels in priority order (index 0 first). Frozen: `with_level`, `with_task`,
    `with_constraints`, `without` and `replace` give changed copies."""

    levels: tuple[Level, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "levels", tuple(_as_level(item) for item in self.levels))

    def __truediv__(self, other) -> "Stack":
        if isinstance(other, Stack):
            return Stack([*self.levels, *other.levels])
        return Stack([*self.levels, _as_level(other)])

    def __rtruediv__(self, other) -> "Stack":
        return Stack([_as_level(other), *self.levels])

    def __lshift__(self, constraints) -> "Stack":
        return Stack([_as_level(constraints), *self.levels])

    def __len__(self) -> int:
        return len(self.levels)

    @property
    def tasks(self) -> list[Task]:
        return [t for lvl in self.levels for t in lvl.tasks]

    @property
    def needs_com(self) -> bool:
        return any(lvl.needs_com for lvl in self.levels)

    def find(self, kind: str) -> Task | None:
        """The first task of this type, or None."""
        return next((t for t in self.tasks if t.kind == kind), None)

    def replace(self, old: Task, new: Task) -> "Stack":
        """A copy with task `old` (by identity) replaced by `new`."""
        return Stack([Level([new if t is old else t for t in lvl.tasks]) for lvl in self.levels])

    def with_level(self, *tasks: Task, at: int | None = None) -> "Stack":
        """A copy with a new level of `tasks` inserted at priority `at` (0: first; None: last)."""
        levels = list(self.levels)
        levels.insert(len(levels) if at is None else self._index(at, len(levels) + 1), Level(list(tasks)))
        return Stack(levels)

    def with_constraints(self, *tasks: Task) -> "Stack":
        """A copy with `tasks` as a new first level (`self << (a + b)`): they bound every level."""
        return self.with_level(*tasks, at=0)

    def with_task(self, task: Task, level: int) -> "Stack":
        """A copy with `task` added to the existing level `level` (its rows stacked there)."""
        i = self._index(level, len(self.levels))
        return Stack([Level([*lvl.tasks, task]) if k == i else lvl for k, lvl in enumerate(self.levels)])

    def without(self, name: str) -> "Stack":
        """A copy without the task named `name` (a level left empty goes too)."""
        names = [t.name for t in self.tasks]
        if name not in names:
            raise InputError(f"without: no task named '{name}'{did_you_mean(name, names)}")
        kept = [Level([t for t in lvl.tasks if t.name != name]) for lvl in self.levels]
        return Stack([lvl for lvl in kept if lvl.tasks])

    def _index(self, i: int, n: int) -> int:
        if not isinstance(i, int) or not 0 <= i < n:
            raise InputError(f"level {i!r}: expected a level index in 0 .. {n - 1}")
        return i

    def describe(self, robot=None, n_features: int | None = None) -> str:
        """Levels, tasks and (with a robot and a feature count) their row counts."""
        lines = [f"Stack of {len(self.levels)} level(s), highest priority first:"]
        for i, lvl in enumerate(self.levels):
            lines.append(f"  level {i}: {lvl.name()}")
            if robot is not None and n_features is not None:
                for t in lvl.tasks:
                    eq, ineq = t.counts(robot, n_features)
                    lines.append(f"      {t.name}: {eq} equality rows, {ineq} inequality rows")
        return "\n".join(lines)

    __str__ = describe

    def __repr__(self) -> str:
        return f"Stack({' / '.join(f'[{lvl.name()}]' for lvl in self.levels)})"


def _parameter(spec: Table, f, kind: str):
    """The value of task parameter `f` (a dataclass field made by wbc.tasks.param) in `spec`."""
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
    one of its parameters (wbc.tasks.toml_fields), read and checked as the parameter says."""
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
