"""Task scenarios: a stack of tasks on any robot, without a target seen by cameras: an arm
reaching around obstacles, a legged robot keeping its stance clear of a rock. ``kind = "tasks"`` in the file picks
this schema (the paper's scenarios, wbc.lab.scenario, are ``kind = "servo"``, the default)::

    kind = "tasks"
    name, description, robot          strings; robot: any robot load_robot takes (required)
    [timing]   dt, duration           the control period and the run's length, s
    [numerics] rank_rtol              every level's relative rank cut
    solver = "hqp" | "closed-form"    the solver (default hqp: the only one that honours inequalities)
    [[obstacles]] name, shape, ...    fixed obstacles (wbc.core.collision.Obstacle)
    [stack], [tasks.NAME]             the stack (wbc.core.stack_toml); its tasks carry their targets
    [expect]   distance_min_m, error_max_m, error_max_rad, u_over_limit_max  the run's verdict (wbc.lab.taskrun)

`wbc run` runs one (and the paper's kind too), `wbc stack` prints its stack with its rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from ..base import schema
from ..base.config import read_toml
from ..base.errors import InputError
from ..base.limits import DT_RANGE
from ..base.schema import REQUIRED, Tables, choice, number, setting
from ..core.collision import Obstacle
from ..core.stack_toml import TASKS, LevelEntry, StackTable, stack_from_toml
from ..core.task import Stack

KIND = "tasks"
SOLVERS = ("hqp", "closed-form")
MAX_DURATION = 1e5   # s


@dataclass(frozen=True)
class TaskTiming:
    """[timing]: the control period and the run's length."""

    dt: float = setting(REQUIRED, number(*DT_RANGE, "s"), "the control period")
    duration: float = setting(REQUIRED, number(0.0, MAX_DURATION, "s", open_low=True), "the run's length")


@dataclass(frozen=True)
class TaskNumerics:
    """[numerics]: the rank cut."""

    rank_rtol: float = setting(1e-6, number(0.0, 0.5, open_low=True), "every level's relative rank cut")


@dataclass(frozen=True)
class TaskExpect:
    """[expect]: the bounds of the run's verdict (None: not checked)."""

    distance_min_m: float | None = setting(None, number(None, None, "m"),
                                           "the least distance any watched collision pair may reach")
    error_max_m: float | None = setting(None, number(0.0, None, "m"),
                                        "the largest final error of a servo task in metres (rows in m/s)")
    error_max_rad: float | None = setting(None, number(0.0, None, "rad"),
                                          "the largest final error of a servo task in radians (orientations, "
                                          "postures: rows in rad/s)")
    u_over_limit_max: float | None = setting(1.0, number(0.0, None), "the largest |u_j| / the model's limit")
    violation_max: float | None = setting(1e-6, number(0.0, None),
                                          "the largest violation of an inequality level at any step, in its rows' "
                                          "units (a constraint the solver could not meet fails the run)")


@dataclass(frozen=True, kw_only=True)
class TaskScenarioFile:
    """A task scenario (tasks/NAME.toml, kind = "tasks"): a stack on any robot, its targets in its
    tasks, obstacles around it. Lengths in m, times in s, gains in 1/s."""

    kind: str = setting(REQUIRED, choice(KIND), 'this schema\'s files: "tasks"')
    name: str = setting(None, str, "the scenario's name (default: the file's)")
    description: str = setting(None, str, "one line on what the scenario shows")
    robot: str = setting(REQUIRED, str, "the robot: a shipped name, a rig or URDF file, example-robot-data:NAME")
    solver: str = setting("hqp", choice(*SOLVERS), "the solver")
    timing: TaskTiming = setting(REQUIRED, TaskTiming)
    numerics: TaskNumerics = setting(None, TaskNumerics)
    obstacles: tuple = setting((), Tables(Obstacle), "fixed obstacles, [[obstacles]] tables")
    stack: StackTable = setting(REQUIRED, StackTable)
    tasks: dict = setting(None, TASKS, "the tasks the stack names, [tasks.NAME] with a type and its keys")
    expect: TaskExpect = setting(None, TaskExpect)


@dataclass(frozen=True)
class TaskScenario:
    """A task scenario as read (module doc)."""

    name: str
    description: str
    robot: str
    dt: float
    duration: float
    stack: Stack
    solver: str
    obstacles: tuple[Obstacle, ...]
    rank_rtol: float
    expect: TaskExpect
    source: str

    @property
    def steps(self) -> int:
        """Control periods: the run logs steps + 1 samples, t = 0 .. steps * dt."""
        return int(math.ceil(self.duration / self.dt - 1e-9))

    def with_duration(self, duration: float) -> "TaskScenario":
        if not (0 < duration <= MAX_DURATION):
            raise InputError(f"--duration {duration!r}: expected a positive number of seconds, at most {MAX_DURATION:g}")
        return replace(self, duration=float(duration))

    def with_stack(self, stack: Stack) -> "TaskScenario":
        """This scenario with another stack (e.g. without its collision level)."""
        if not isinstance(stack, Stack):
            raise InputError(f"with_stack: {stack!r} is not a Stack")
        return replace(self, stack=stack)

    def __repr__(self) -> str:
        levels = " / ".join(lvl.name() for lvl in self.stack.levels)
        return f"TaskScenario({self.name}: {self.duration:g} s at {self.dt * 1e3:g} ms on {self.robot}, stack {levels})"


def is_task_scenario(data: dict) -> bool:
    """Whether a scenario file's tables are a task scenario's (kind = "tasks")."""
    return isinstance(data, dict) and data.get("kind") == KIND


def task_scenario_from_data(data: dict, path: Path) -> TaskScenario:
    """The TaskScenario of a file's tables, every error a one-line InputError naming the key."""
    where = str(path)
    cfg = schema.check_keys(TaskScenarioFile, data, where)
    keys = schema.settings(TaskScenarioFile)

    def section(key: str):
        return schema.value(keys[key].metadata, cfg.get(key, {}), f"{where}.{key}")

    timing, num = section("timing"), section("numerics")
    expect = section("expect")
    obstacles = section("obstacles") if "obstacles" in cfg else ()
    top = {key: section(key) for key in ("name", "description", "robot", "solver") if key in cfg}
    return TaskScenario(name=top.get("name", Path(path).stem), description=top.get("description", ""),
                        robot=top["robot"], dt=timing.dt, duration=timing.duration,
                        stack=stack_from_toml(section("stack"), section("tasks"), f"{where}.stack"),
                        solver=top.get("solver", "hqp"), obstacles=tuple(obstacles), rank_rtol=num.rank_rtol,
                        expect=expect, source=where)


def load_task_scenario(path: str | Path) -> TaskScenario:
    """Read and validate a task scenario file."""
    path = Path(path)
    return task_scenario_from_data(read_toml(path), path)


def task_scenario_json_schema() -> dict:
    """The JSON Schema of a task scenario file (part of `wbc schema`'s scenario schema)."""
    return schema.json_schema(TaskScenarioFile, "wbc task scenario", " ".join(TaskScenarioFile.__doc__.split()),
                              also=(LevelEntry,))
