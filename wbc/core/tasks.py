"""Task types: each turns the per-step snapshot into rows in joint-velocity space u (rad/s).

A task returns equalities A u = b (a least-squares objective ||A u - b||^2 at its level) and/or
inequalities C u <= d. Every task has a name, a gain (1/s, where it servoes an error) and a
weight (its share of its level's cost: w ||A u - b||^2). The rows are expressed through the
closed leg/ground loop: r-dot = J_rtheta u, and the base moves as the feet allow,
p-dot = J_rp^+ r-dot (eq. 12). The types (written from their declarations at import)::

{types}

Each type is stated once, in its C++ file (``wbc/kernel/src/tasks/*.cpp``): its class computes
its rows, row counts and row names, and its declaration (``WBC_TASK_TYPE``, task_type.hpp) gives
its TOML type name, Python class name and doc, its flags, and each parameter's kind, default,
range, unit and doc. The Python classes here are derived from those declarations when wbc is
imported (`task_class`): their fields are the parameters (`param`: the Python signature, the
TOML keys and their checks), `build` hands the values over (names resolved on the robot),
`set_target` moves the declared targets. Only PythonTask, whose rows come from a Python
function, is written here. docs/adding-a-task.md walks through adding one.
"""

from __future__ import annotations

import inspect
import weakref
from collections.abc import Callable
from dataclasses import dataclass, make_dataclass
from typing import ClassVar

import numpy as np

from .. import _kernel
from ..base.errors import InputError
from ..base.text import did_you_mean
from .kinematics import kernel_robot
from .robot import Robot
from .task import VECTOR_KINDS, Task, _check_range, _field, param, vector_value




# how each kind of declared parameter (task_type.hpp's ParamKind) is a field: its type, and
# `param`'s kind and item name (the checks and the TOML key follow from them)
FIELD_KINDS = {"number": (float, "number", ""), "bool": (bool, "bool", ""), "choice": (str, "string", ""),
               "axes": (str, "string", ""), "frame": (str, "string", ""),
               "cameras": (tuple[str, ...], "names", "camera"), "joints": (tuple[str, ...], "names", "joint"),
               "points": (tuple[int, ...], "indices", "point"), "angles": (tuple[float, ...], "angles", ""),
               "vector3": (tuple[float, float, float], "vector3", ""),
               "quaternion": (tuple[float, float, float, float], "quaternion", ""),
               "rotation": (tuple[tuple[float, float, float], ...], "rotation", "")}
UNIT_RTOL = 1e-3   # a quaternion's norm, a rotation's R^T R - I: within this of a rotation (then made exact)


def _field_of(p: dict):
    """(name, type, field) of a declared parameter `p` (wbc._kernel.task_types())."""
    kind = p["kind"]
    typ, how, what = FIELD_KINDS[kind]
    if kind == "number":
        how = "number" if p["default"] is not None else "optional number"
        within = (p["lo"], p["hi"])
    else:
        within = (p["lo"], p["hi"]) if kind in VECTOR_KINDS else None
    default = p["default"]
    typ = typ if default is not None else typ | None
    return p["name"], typ, param(default, how, within=within, unit=p["unit"], open_low=p["open_low"], what=what,
                                 target=p["target"], doc=p["doc"], choices=tuple(p["choices"]) if kind == "choice" else ())


def _points_of(robot: Robot, n_features: int) -> int:
    """The target points per camera of n_features features (at least 1; 0 for a robot without cameras)."""
    return max(n_features // (2 * len(robot.cameras)), 1) if robot.cameras else 0


class CompiledTask(Task):
    """A task type declared by its C++ class (module doc); `declaration` is that declaration."""

    declaration: ClassVar[dict] = {}

    def __post_init__(self):
        super().__post_init__()
        for p in self.declaration["params"]:
            key, value = p["name"], getattr(self, p["name"])
            if value is None:
                if p["required"]:
                    unit = f" in {p['unit']}" if p["unit"] else ""
                    raise InputError(f"task '{self.name}': {key} is missing, expected {p['doc']}{unit}")
            elif p["kind"] == "choice" and value not in p["choices"]:
                raise InputError(f"task '{self.name}': {key} = {value!r}, expected "
                                 f"{' or '.join(repr(c) for c in p['choices'])}")
            elif p["kind"] == "axes" and not (value and set(value) <= set(p["choices"][0])
                                              and len(set(value)) == len(value)):
                raise InputError(f"task '{self.name}': {key} = {value!r}, expected some of "
                                 f"{', '.join(repr(a) for a in p['choices'][0])} once each")
            elif p["kind"] in ("quaternion", "rotation"):
                check_rotation(self.name, key, value)
        for group in self.declaration["one_of"]:
            if all(getattr(self, key) is None for key in group):
                raise InputError(f"task '{self.name}': neither {' nor '.join(group)}, expected a target for at least one")
        for group in self.declaration["at_most_one"]:
            given = [key for key in group if getattr(self, key) is not None]
            if len(given) > 1:
                raise InputError(f"task '{self.name}': {' and '.join(given)} both given, expected at most one of "
                                 f"{', '.join(group)}")

    def build(self, robot: Robot, n_points: int) -> "_kernel.Task":
        given = {"numbers": {}, "flags": {}, "texts": {}, "indices": {}, "vectors": {}, "frames": {}}
        for p in self.declaration["params"]:
            key, kind, value = p["name"], p["kind"], getattr(self, p["name"])
            if value is None:
                continue
            if kind == "number":
                given["numbers"][key] = float(value)
            elif kind == "bool":
                given["flags"][key] = bool(value)
            elif kind in ("choice", "axes"):
                given["texts"][key] = value
            elif kind in ("cameras", "joints", "points"):
                given["indices"][key] = RESOLVE[kind](self.name, robot, value)
            elif kind in VECTOR_KINDS:
                given["vectors"][key] = np.asarray(value, dtype=float).ravel()
            else:
                given["frames"][key] = frame_placement(self.name, robot, value)
        try:
            built = _kernel.make_task(self.kind, self.name, float(self.gain), float(self.weight), **given)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        if self.targets:
            _live(self).add(built)
        return built

    def counts(self, robot: Robot, n_features: int) -> tuple[int, int]:
        built = self.build(robot, _points_of(robot, n_features))
        if self.targets:
            _live(self).discard(built)
        try:
            return tuple(built.counts(kernel_robot(robot), n_features))
        except ValueError as exc:   # a robot the task cannot serve
            raise InputError(str(exc)) from None

    def watched(self, robot: Robot, n_features: int) -> tuple[str, ...]:
        built = self.build(robot, _points_of(robot, n_features))
        if self.targets:
            _live(self).discard(built)
        return tuple(built.watched(kernel_robot(robot)))

    def row_name(self, i: int, robot: Robot, n_features: int) -> str:
        built = self.build(robot, _points_of(robot, n_features))
        if self.targets:
            _live(self).discard(built)
        return built.row_name(i, kernel_robot(robot), n_features)

    targets: ClassVar[tuple[str, ...]] = ()

    def set_target(self, *values, **named) -> None:
        """New values of the type's targets (None: keep that one's), in every controller built from
        this task, from its next step on."""
        if len(values) > len(self.targets):
            raise InputError(f"task '{self.name}': {len(values)} targets, expected at most {len(self.targets)} "
                             f"({', '.join(self.targets)})")
        named = {**dict(zip(self.targets, values)), **named}
        for key, value in named.items():
            if key not in self.targets:
                raise InputError(f"task '{self.name}': '{key}' is not a target{did_you_mean(key, list(self.targets))}")
            if value is None:
                continue
            f = _field(self, key)
            if f.metadata["kind"] in ("number", "optional number"):
                value = float(value)
                _check_range(self.name, f, value)
            else:
                value = vector_value(self.name, f, value)
                if f.metadata["kind"] in ("quaternion", "rotation"):
                    check_rotation(self.name, key, value)
            for built in _live(self):
                try:
                    built.set_target(key, np.atleast_1d(np.asarray(value, dtype=float)).ravel())
                except ValueError as exc:
                    raise InputError(str(exc)) from None
            self._set(**{key: value})


def check_rotation(task: str, key: str, value) -> None:
    """A `quaternion` (x, y, z, w) of unit norm, or a `rotation` matrix with R^T R = I and det R = 1,
    each to UNIT_RTOL (decimals typed in a file)."""
    a = np.asarray(value, dtype=float)
    if a.shape == (4,):
        if abs(np.linalg.norm(a) - 1.0) > UNIT_RTOL:
            raise InputError(f"task '{task}': {key} = {list(value)}: expected a unit quaternion x, y, z, w "
                             f"(norm {np.linalg.norm(a):.6g})")
    elif a.shape != (3, 3) or np.abs(a.T @ a - np.eye(3)).max() > UNIT_RTOL or np.linalg.det(a) < 0:
        raise InputError(f"task '{task}': {key} = {[list(r) for r in value]}: expected a rotation matrix "
                         "(3 orthonormal rows, det +1)")


def _live(task) -> weakref.WeakSet:
    """The compiled copies of `task` that its set_target moves, while a controller holds them
    (weak references: a copy goes with the last controller that used it)."""
    return task.__dict__.setdefault("_built", weakref.WeakSet())


def camera_indices(task: str, robot: Robot, cameras) -> list[int]:
    """The indices of the cameras named `cameras` in the rig."""
    names = [c.name for c in robot.cameras]
    for c in cameras:
        if c not in names:
            raise InputError(f"task '{task}': camera '{c}' is not in the rig{did_you_mean(c, names)}")
    return [names.index(c) for c in cameras]


def joint_columns(task: str, robot: Robot, joints) -> list[int]:
    """The columns in u of the joints named `joints`."""
    names = list(robot.joint_names)
    for j in joints:
        if j not in names:
            raise InputError(f"task '{task}': robot '{robot.name}' has no joint '{j}'{did_you_mean(j, names)}")
    return [names.index(j) for j in joints]


def frame_placement(task: str, robot: Robot, frame: str) -> tuple:
    """(parent joint, rotation, translation) of the model's frame named `frame`."""
    model = robot.model
    if not model.existFrame(frame):
        names = [f.name for f in model.frames]
        raise InputError(f"task '{task}': robot '{robot.name}' has no frame '{frame}'{did_you_mean(frame, names)}")
    f = model.frames[model.getFrameId(frame)]
    return int(f.parentJoint), f.placement.rotation, f.placement.translation


RESOLVE = {"cameras": camera_indices, "joints": joint_columns, "points": lambda task, robot, pts: [int(p) for p in pts]}


def task_class(declaration: dict) -> type[Task]:
    """The Python class of a task type from its C++ declaration (module doc)."""
    d = declaration
    gain = (param(d["gain"], within=(0.0, 1e4), unit="1/s", doc="the task's gain")
            if d["gain"] is not None else param(1.0, toml=False))
    fields = [("gain", float, gain)] + [_field_of(p) for p in d["params"]]
    targets = tuple(p["name"] for p in d["params"] if p["target"])
    args = "\n".join(f"    {p['name']}: {p['doc']}" + (f" ({p['unit']})" if p["unit"] else "") for p in d["params"])
    doc = d["doc"] + (f"\n\nParameters (wbc/kernel/src/tasks/{d['kind']}.cpp):\n{args}" if args else "")
    ns = {"kind": d["kind"], "declaration": d, "targets": targets, "is_constraint": d["constraint"],
          "is_objective": d["objective"], "needs_com": d["com"], "__doc__": doc, "__module__": __name__}
    cls = make_dataclass(d["class_name"], fields, bases=(CompiledTask,), frozen=True, namespace=ns)
    if targets:
        cls.set_target = _set_target_of(targets)
    return cls


def _set_target_of(targets: tuple[str, ...]):
    def set_target(self, *values, **named) -> None:
        CompiledTask.set_target(self, *values, **named)
    set_target.__doc__ = (f"New {', '.join(targets)} (None: keep that one's), in every controller built from "
                          "this task, from its next step on.")
    set_target.__signature__ = inspect.Signature(
        [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
        + [inspect.Parameter(t, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None) for t in targets])
    return set_target


TASK_TYPES: dict[str, type[Task]] = {d["kind"]: task_class(d) for d in _kernel.task_types()}
"""The task types a TOML [tasks.NAME] table may name in its `type` (PythonTask is Python only)."""
globals().update({cls.__name__: cls for cls in TASK_TYPES.values()})
__doc__ = __doc__.replace("{types}", "\n".join(
    [f"    {kind:24s}  {cls.__name__:20s}  "
     f"{'inequalities' if cls.is_constraint else 'a cost minimised' if cls.is_objective else 'a servo, gain K'}"
     for kind, cls in TASK_TYPES.items()] + [f"    {'(Python only)':24s}  {'PythonTask':20s}  rows from a Python function"]))

@dataclass(frozen=True)
class PythonTask(Task):
    """A task whose rows come from a Python function, run with the compiled solvers:
    `rows_fn(ctx) -> Rows` is called at every step with the step's context, a wbc._kernel
    StepView: ctx.snap (q, R, p, r, J_rtheta, l, J_lr, J_rp, J_rp_pinv, x, depth, J_xp, J_xr, J_xq, J_x, and
    com, J_com with `com`; wbc/kernel/src/snapshot.hpp), ctx.x (the measured features), ctx.x_d,
    ctx.l_d, ctx.footholds, ctx.dt; valid during the call only. `constraint`: its rows are inequalities only; `objective`: a cost only minimised.
    `n_rows(robot, n_features)` gives its (equality, inequality) row counts for reports.
    Not a TOML type (a function is not data). Its step costs what the function costs."""

    rows_fn: Callable | None = param(None, toml=False)
    n_rows: Callable | None = param(None, toml=False)
    constraint: bool = param(False, toml=False)
    objective: bool = param(False, toml=False)
    com: bool = param(False, toml=False)
    unit: str = param("", toml=False)
    kind = "python"

    def __post_init__(self):
        super().__post_init__()
        if not callable(self.rows_fn):
            raise InputError(f"task '{self.name}': rows_fn = {self.rows_fn!r}, expected a function ctx -> Rows")
        self._set(is_constraint=self.constraint, is_objective=self.objective, needs_com=self.com)


    def build(self, robot, n_points):
        fn = self.rows_fn

        def rows(view):
            r = fn(view)
            return (np.asarray(r.A, float), np.asarray(r.b, float).reshape(-1), np.asarray(r.C, float),
                    np.asarray(r.d, float).reshape(-1))

        return _kernel.PythonTask(name=self.name, gain=self.gain, weight=self.weight, rows=rows,
                                  constraint=self.constraint, objective=self.objective, needs_com=self.com,
                                  unit=self.unit)

    def counts(self, robot, n_features):
        return (0, 0) if self.n_rows is None else tuple(self.n_rows(robot, n_features))
