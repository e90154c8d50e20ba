"""A task, and tasks composed into priority levels and stacks (after OpenSoT's AutoStack). ::

    stance / vision / reg            three levels, stance first (highest priority)
    stance / (vision + 0.1 * other)  tasks sharing a level; 0.1 is other's weight
    (stance / vision) << limits      limits constrain every level: they become level 0

Every level is solved as well as possible (least squares, with slack for inequalities)
without degrading any level above it. A task's parameters are dataclass fields made by `param`
(default, kind, range, unit): the same fields are its Python signature, its TOML keys
(wbc.core.stack_toml) and its checks. The task types are in wbc.core.tasks.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, fields

import numpy as np

from .. import _kernel
from ..base import schema
from ..base.errors import InputError
from ..base.limits import check_number
from ..base.text import did_you_mean
from .robot import Robot


def param(default, kind: str = "number", *, within: tuple[float, float] | None = None, unit: str = "",
          open_low: bool = True, what: str = "", toml: bool = True, target: bool = False, doc: str = "",
          choices: tuple[str, ...] = ()):
    """A task parameter: its default, and how its TOML key is read and checked (wbc.core.stack_toml):
    kind "number" (within = (lo, hi) in `unit`, lower end open unless `open_low` is False),
    "optional number", "bool", "string" (checked by the task), "names" (non-empty strings),
    "indices" (non-empty integers >= 0), "vector3" (3 numbers, within = (-b, b)), "angles" (any
    number of numbers within (-b, b)), "quaternion" (x, y, z, w), "rotation" (a 3 x 3 matrix,
    row by row); `what` names one item of "names" and "indices" in
    messages, `choices` the strings a "string" may be, `doc` says what it is. toml=False: not a
    TOML key (set from Python only). A task built from Python is checked against the same
    ranges, except a `target` (a position in a ground frame of the user's own), which needs only
    be finite."""
    meta = {"kind": kind, "within": within, "unit": unit, "open_low": open_low, "what": what, "toml": toml,
            "target": target}
    if toml:
        meta.update(schema.key_meta(schema.choice(*choices) if choices else _annotation(kind, within, unit, open_low,
                                                                                        what), doc))
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    return field(default=default, metadata=meta)


def _annotation(kind: str, within, unit: str, open_low: bool, what: str):
    """The schema of a parameter of `kind` (wbc.base.schema): what its TOML key must hold."""
    if kind in ("number", "optional number"):
        return schema.number(*within, unit, open_low=open_low)
    if kind in ("vector3", "angles", "quaternion"):
        return schema.vector(VECTOR_KINDS[kind], within[1], unit)
    if kind == "rotation":
        row = schema.vector(3, within[1], unit)
        return tuple[row, row, row]
    return {"bool": bool, "string": str, "names": schema.names(what, nonempty=True, every=True),
            "indices": schema.indices(what, every=True)}[kind]


def _real(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and bool(np.isfinite(value))


def _check_range(task: str, f, value) -> None:
    """A number parameter within the range its `param` states (the same range TOML is read with)."""
    lo, hi = (-np.inf, np.inf) if f.metadata["target"] else f.metadata["within"]
    check_number(f"task '{task}'", f.name, value, lo, hi, f.metadata["open_low"], f.metadata["unit"])


@dataclass
class Rows:
    """A u = b (equalities, objective) and C u <= d (inequalities), u in R^nj.

    A task that hands over a compressed, rank-safe form of its equations also gives the norm of
    the part of its right-hand side that no u can reach (`unreachable`): the level reports add
    it to the residual, so an inconsistent task is never reported as met.
    """

    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    d: np.ndarray
    unreachable: float = 0.0

    @staticmethod
    def make(nj: int, A=None, b=None, C=None, d=None, unreachable: float = 0.0) -> "Rows":
        """Rows with nj columns: equalities (A, b) and/or inequalities (C, d), the rest empty."""
        e = np.zeros((0, nj)), np.zeros(0)
        return Rows(*(e if A is None else (A, b)), *(e if C is None else (C, d)), unreachable)


@dataclass(frozen=True)
class Task:
    """Base class: `name`, `gain` (1/s), `weight` (share of its level's cost).

    A task is frozen once built: its parameters are checked against their ranges here, and a
    controller compiled from it can never go stale. Change a task by making a new one
    (`dataclasses.replace(task, gain=20)`, `Stack.replace`), or move its target with
    `set_target` where the type has one (every controller built from it follows). List
    parameters are kept as tuples."""

    name: str = ""
    gain: float = param(1.0, within=(0.0, 1e4), unit="1/s")
    weight: float = param(1.0, within=(0.0, 1e6))
    needs_com = False
    is_constraint = False  # inequality rows only (limits, field of view, balance)
    is_objective = False   # a pure cost to minimise (regularization): never 'met', only minimised
    kind = ""

    def __post_init__(self):
        if not self.name:
            self._set(name=self.kind)
        for attr in ("gain", "weight"):
            value = getattr(self, attr)
            if not _real(value) or value <= 0:
                raise InputError(f"task '{self.name}': {attr} = {value!r}, expected a positive number")
        for f in fields(self):
            value, kind = getattr(self, f.name), f.metadata.get("kind")
            if value is None:
                continue
            if kind in VECTOR_KINDS:
                value = vector_value(self.name, f, value)
            elif isinstance(value, list):
                value = tuple(value)
            elif kind in ("number", "optional number") and f.metadata["within"] and f.name not in ("gain", "weight"):
                _check_range(self.name, f, value)
            self._set(**{f.name: value})

    def _set(self, **values) -> None:
        """Set fields of this frozen task (its own construction and set_target only)."""
        for key, value in values.items():
            object.__setattr__(self, key, value)

    def build(self, robot: Robot, n_points: int) -> "_kernel.Task":
        """The task's compiled form for `robot` with n_points target points per camera (the
        object the kernel's solvers run; its rows are computed in C++)."""
        raise NotImplementedError

    def counts(self, robot: Robot, n_features: int) -> tuple[int, int]:
        """(equality rows, inequality rows) before any rank compression."""
        raise NotImplementedError

    # --- the math of tasks (Level, Stack below): a + b same level, w * a weight, a / b priority
    def __rmul__(self, w: float) -> "Task":
        hi = _field(self, "weight").metadata["within"][1]
        if not _real(w) or w <= 0 or not self.weight * w <= hi:   # NaN fails too
            raise InputError(f"task '{self.name}': weight {w!r}, expected a positive number (the weight at most {hi:g})")
        out = copy.copy(self)
        out._set(weight=self.weight * float(w))
        return out

    def __add__(self, other):
        return Level([self]) + other

    def __truediv__(self, other):
        return Stack([self]) / other

    def __lshift__(self, constraints):
        return Stack([self]) << constraints

    def describe(self) -> str:
        w = "" if self.weight == 1.0 else f"{self.weight:g} * "
        return f"{w}{self.name} ({self.kind})"

    def row_name(self, i: int, robot: Robot, n_features: int) -> str:
        """What inequality row i of this task bounds, for a report of the rows that conflict."""
        return f"{self.name} row {i}"

    def watched(self, robot: Robot, n_features: int) -> tuple[str, ...]:
        """What it watches beyond its rows' count, by name (collision_avoidance: the pairs of
        shapes, one inequality row each while closer than its influence distance)."""
        return ()


def _field(task, name: str):
    return next(f for f in fields(task) if f.name == name)


VECTOR_KINDS = {"angles": None, "vector3": 3, "quaternion": 4, "rotation": 9}   # their numbers (None: any)


def vector_value(task: str, f, value) -> tuple:
    """A vector parameter or target (VECTOR_KINDS) as the task keeps it: finite numbers within
    its bound, a rotation as its three rows."""
    kind = f.metadata["kind"]
    flat = _finite_tuple(task, f.name, value, f.metadata["unit"], VECTOR_KINDS[kind], bound=f.metadata["within"][1])
    return tuple(flat[i:i + 3] for i in range(0, 9, 3)) if kind == "rotation" else flat


def _finite_tuple(task: str, name: str, values, unit: str, length: int | None = None,
                  bound: float = np.inf) -> tuple:
    """A vector parameter or target: finite numbers within +-bound (and `length` of them, where given)."""
    try:
        a = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        a = np.array([np.nan])
    if (length is not None and a.size != length) or not np.all(np.abs(a) <= bound):
        n = f"{length} " if length is not None else ""
        within = f" within +-{bound:g}" if np.isfinite(bound) else ""
        raise InputError(f"task '{task}': {name} = {values!r}: expected {n}finite numbers{within} {unit}".rstrip())
    return tuple(float(v) for v in a)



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
                    watched = t.watched(robot, n_features)
                    if watched:   # one row per pair while it is close
                        lines.append(f"      {t.name}: {eq} equality rows, up to {ineq} inequality rows (one per "
                                     "pair closer than its influence distance), its pairs:")
                        lines += [f"        {w}" for w in watched]
                    else:
                        lines.append(f"      {t.name}: {eq} equality rows, {ineq} inequality rows")
        return "\n".join(lines)

    __str__ = describe

    def __repr__(self) -> str:
        return f"Stack({' / '.join(f'[{lvl.name()}]' for lvl in self.levels)})"
