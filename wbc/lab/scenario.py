"""Scenarios: every number of an experiment (timing, gains, tolerances, target, motion), from TOML.

The schema (all lengths in m, times in s, gains in 1/s; see tasks/sway_horizontal.toml)::

    extends                           a scenario (name or file) this one changes: its tables are
                                      merged into the base's, key by key (arrays replaced)
    name, description, robot          strings; robot = the default robot of the scenario
    [timing]   dt, duration, latency_frames
    [numerics] rank_rtol (default of every level), leg_singular_rtol
    [target]   distance (plate centre ahead of the cameras), points = [[right, up], ...] on the plate
    [motion]   type = "sway" (default: direction, amplitude, segment, pattern = [+-1 ...]) | "circle"
               | "rotation" | "spline", with that type's keys (see wbc.lab.motion)
    [stack]    levels = [[task names], ...], constraints = [task names]   (see wbc.core.stack_toml)
    [tasks.NAME] type = "stance_distances" | "image_points" | ..., gain, weight, ...  (see wbc.core.tasks)
    [sensing]  noise, rounding, dropouts, outliers and their gate, target loss  (see wbc.lab.sensing)
    [faults]   calibration errors of the law's model, feet sliding  (see wbc.lab.faults)
    [plant]    type = "kinematic" | "mujoco", velocity_saturation (true: a joint runs at most at its
               model's velocity limit), the physics, the servos, the encoders, the fall bounds (see wbc.lab.plant)
    [vision]   depth = "triangulated" | "desired" | metres: where the law's depths come from (wbc.core.depth)
    [feedforward] the target's image velocity estimated and fed forward (see wbc.lab.feedforward)
    [estimation] the image Jacobian estimated on line, Broyden or RLS (see wbc.lab.estimation)
    [expect]   the bounds of the run's verdict (wbc.lab.verdict): stance_error_max_m, foot_slip_max_m,
               u_over_limit_max, violation_max, peak_ratio_max, error_peak_px_max
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from typing import Annotated, Literal

from msgspec import Meta

from ..base import schema
from ..base.config import read_toml
from ..base.errors import InputError
from ..base.limits import DT_RANGE, MAX_LATENCY, check_points
from ..base.schema import REQUIRED, integer, matrix, number, setting
from ..base.text import did_you_mean
from ..base.resources import shipped_dir
from .faults import Faults
from .feedforward import FeedForward
from .estimation import Estimation
from .sensing import CAMERAS, SensingModel
from .motion import MOTION, CallableMotion, CircleMotion, RotationMotion, SplineMotion, SwayMotion
from ..core.stack_toml import TASKS, LevelEntry, StackTable, stack_from_toml
from ..core.task import Stack
from .plant import PLANTS, PlantSettings
from ..core.depth import DEPTH_POLICIES, MAX_DEPTH
from .verdict import Expect
from .taskscenario import TaskScenario, is_task_scenario, task_scenario_from_data, task_scenario_json_schema

Motion = SwayMotion | CircleMotion | RotationMotion | SplineMotion | CallableMotion

MAX_EXTENDS = 8                 # scenarios extending scenarios
DEFAULT_SCENARIO = "sway_horizontal"
# The physical range of every number of a scenario (README, "Faults and bad input"). A run's
# length is bounded again by the memory of its log (wbc.lab.log.MAX_LOG_BYTES).
MAX_DURATION = 1e6              # s (11.6 days)
MAX_TARGET_DISTANCE = 100.0     # m
MAX_PLATE = 10.0                # m, template offsets on the plate
MAX_RTOL = 0.5                  # a relative rank cut at or above 1/2 keeps at most the strongest direction


@dataclass(frozen=True)
class Timing:
    """[timing]: the control period, the run's length and the image's latency."""

    dt: float = setting(0.033, number(*DT_RANGE, "s"), "the control period")
    duration: float | None = setting(None, number(0.0, MAX_DURATION, "s", open_low=True),
                                     "the run's length (default: the motion's)")
    latency_frames: int = setting(1, integer(0, MAX_LATENCY, "frames"),
                                  "control periods between an image and the command computed from it")


@dataclass(frozen=True)
class Numerics:
    """[numerics]: the rank cuts."""

    rank_rtol: float = setting(1e-6, number(0.0, MAX_RTOL, open_low=True),
                               "every level's relative rank cut (a level may set its own)")
    leg_singular_rtol: float = setting(0.1, number(0.0, 1.0, open_low=True),
                                       "a leg counts as singular below this share of its largest singular value")


@dataclass(frozen=True)
class Target:
    """[target]: the plate the cameras look at."""

    distance: float = setting(REQUIRED, number(0.0, MAX_TARGET_DISTANCE, "m", open_low=True),
                              "the plate's centre ahead of the cameras")
    points: tuple = setting(REQUIRED, matrix(2, MAX_PLATE, "m"), "the target points [right, up] on the plate")


@dataclass(frozen=True)
class Vision:
    """[vision]: where the law's depths come from (wbc.core.depth)."""

    depth: str | float = setting("triangulated", Literal[DEPTH_POLICIES] | Annotated[float, Meta(gt=0, le=MAX_DEPTH)],
                                 "triangulated, desired, or a fixed depth in m",
                                 expect=f'"triangulated", "desired" or a depth in m in (0, {MAX_DEPTH:g}]')


@dataclass(frozen=True, kw_only=True)
class ScenarioFile:
    """A scenario (tasks/NAME.toml): every number of an experiment. Lengths in m, times in s,
    gains in 1/s. A file that `extends` another gives only what it changes."""

    kind: str = setting(None, Literal["servo"], 'the paper\'s kind of scenario, "servo" (the default; "tasks": '
                        'wbc.lab.taskscenario)')
    extends: str = setting(None, str, "a scenario (a shipped name or a file) this one changes, table by table")
    name: str = setting(None, str, "the scenario's name (default: the file's)")
    description: str = setting(None, str, "one line on what the scenario shows")
    robot: str = setting(None, str, "the scenario's default robot")
    timing: Timing = setting(None, Timing)
    numerics: Numerics = setting(None, Numerics)
    target: Target = setting(REQUIRED, Target)
    motion: object = setting(REQUIRED, MOTION, "how the target moves: type and that type's keys")
    stack: StackTable = setting(REQUIRED, StackTable)
    tasks: dict = setting(None, TASKS, "the tasks the stack names, [tasks.NAME] with a type and its keys")
    sensing: SensingModel = setting(None, SensingModel)
    faults: Faults = setting(None, Faults)
    plant: PlantSettings = setting(None, PlantSettings)
    vision: Vision = setting(None, Vision)
    feedforward: FeedForward = setting(None, FeedForward)
    estimation: Estimation = setting(None, Estimation)
    expect: Expect = setting(None, Expect)


def scenario_json_schema() -> dict:
    """The JSON Schema of a scenario file (`wbc schema`); a file that `extends` another gives
    only what it changes (schema.partial: no key required)."""
    full = schema.json_schema(ScenarioFile, "wbc scenario", " ".join(ScenarioFile.__doc__.split()), also=(LevelEntry,))
    defs = full.pop("$defs")
    head = {k: full.pop(k) for k in ("$schema", "title", "description")}
    changes = schema.partial(full)
    tasks = task_scenario_json_schema()
    task_defs = tasks.pop("$defs")
    for k in ("$schema", "title", "description"):
        tasks.pop(k)
    servo = {"if": {"required": ["extends"]}, "then": changes, "else": full}
    return {**head, "if": {"required": ["kind"], "properties": {"kind": {"const": "tasks"}}}, "then": tasks,
            "else": servo, "$defs": {**task_defs, **defs, **{f"Partial{name}": schema.partial(d) for name, d in defs.items()}}}


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    robot: str
    dt: float
    duration: float
    latency_frames: int
    stack: Stack
    rank_rtol: float
    leg_singular_rtol: float
    target_distance: float
    target_points: np.ndarray   # (p, 2): (right, up) on the plate, m
    motion: Motion
    source: str
    sensing: SensingModel = SensingModel()
    faults: Faults = Faults()
    plant: PlantSettings = PlantSettings()
    depth: str | float = "triangulated"
    expect: Expect = Expect()
    feedforward: FeedForward = FeedForward()
    estimation: Estimation = Estimation()

    def __post_init__(self):
        check_points(int(np.shape(self.target_points)[0]), f"{self.source}: target.points")
        if self.sensing.camera == "rendered" and self.rank_rtol < RENDERED_RANK_RTOL:
            object.__setattr__(self, "rank_rtol", RENDERED_RANK_RTOL)

    @property
    def velocity_saturation(self) -> bool:
        """Whether a joint runs at most at its model's velocity limit ([plant])."""
        return self.plant.velocity_saturation

    def with_plant(self, kind: str) -> "Scenario":
        """This scenario on another plant ("kinematic" or "mujoco", wbc.lab.plant), its settings kept."""
        if kind not in PLANTS:
            raise InputError(f"--plant {kind!r}: expected one of {', '.join(PLANTS)}")
        return replace(self, plant=replace(self.plant, type=kind), expect=self.expect.on_plant(kind))

    def with_camera(self, kind: str) -> "Scenario":
        """This scenario with its features "projected" (the truth's projection) or "rendered"
        (detected in MuJoCo's images, wbc.lab.render), its other sensing kept; rendered, its rank
        cut is at least RENDERED_RANK_RTOL."""
        if kind not in CAMERAS:
            raise InputError(f"--camera {kind!r}: expected one of {', '.join(CAMERAS)}")
        return replace(self, sensing=replace(self.sensing, camera=kind))

    @property
    def steps(self) -> int:
        """Number of control periods: the run logs steps + 1 samples, t = 0 .. steps * dt."""
        return int(np.ceil(self.duration / self.dt - 1e-9))

    def gain(self, kind: str) -> float | None:
        """The gain of the stack's first task of this type (e.g. K_l of 'stance_distances')."""
        task = self.stack.find(kind)
        return None if task is None else task.gain

    def __repr__(self) -> str:
        levels = " / ".join(lvl.name() for lvl in self.stack.levels)
        return f"Scenario({self.name}: {self.duration:g} s at {self.dt * 1e3:g} ms on {self.robot}, stack {levels})"

    def with_motion(self, motion) -> "Scenario":
        """This scenario with another target motion (wbc.lab.motion), its duration the motion's (as in
        a file that sets a [motion]), named for it: "sway_horizontal (circle motion)"."""
        if not callable(getattr(motion, "points", None)):
            raise InputError(f"with_motion: {motion!r} is not a motion, expected one of wbc.lab.motion's")
        kind = type(motion).__name__.removesuffix("Motion").lower() or "own"
        return replace(self, motion=motion, duration=float(motion.duration), name=f"{self.name} ({kind} motion)")

    def with_stack(self, stack: Stack) -> "Scenario":
        """This scenario with another task stack (e.g. `sc.with_stack(sc.stack << limits)`)."""
        if not isinstance(stack, Stack):
            raise InputError(f"with_stack: {stack!r} is not a Stack, expected e.g. stance / vision / reg")
        return replace(self, stack=stack)

    def with_dt(self, dt: float) -> "Scenario":
        """This scenario with another control period (s), the duration kept."""
        lo, hi = DT_RANGE
        if not (np.isfinite(dt) and lo <= dt <= hi):
            raise InputError(f"with_dt: dt = {dt!r}: expected a number in [{lo:g}, {hi:g}] s")
        return replace(self, dt=float(dt))

    def with_duration(self, duration: float) -> "Scenario":
        if not (np.isfinite(duration) and 0 < duration <= MAX_DURATION):
            raise InputError(f"--duration {duration!r}: expected a positive number of seconds, at most "
                             f"{MAX_DURATION:g}")
        return replace(self, duration=float(duration))


# Rendered pixels carry the detector's noise (~0.02 px RMS, wbc.lab.render). Two directions of the
# vision level's J_xr N are weakly observable (on titan8's sway s / s_max = 7e-4 and 6e-4: the
# body's motion along the optical axes and the stereo disparity), and a pseudo-inverse that keeps
# them turns that noise into ~2 rad/s of joint rates (measured: feet lift on the MuJoCo plant).
# A rendered scenario's rank cut is therefore at least this (README, "Physics and pixels").
RENDERED_RANK_RTOL = 3e-3


def shipped_scenarios(kind: str | None = None) -> list[str]:
    """The shipped scenarios' names (``tasks/*.toml``); `kind`: only those of that kind ("servo", the
    paper's, or "tasks")."""
    names = sorted(p.stem for p in shipped_dir("tasks").glob("*.toml"))
    if kind is None:
        return names
    return [n for n in names if is_task_scenario(read_toml(shipped_dir("tasks") / f"{n}.toml")) == (kind == "tasks")]


def scenario_path(name_or_path: str | Path | None) -> Path:
    """A shipped scenario by name (tasks/NAME.toml), or a user's file."""
    if name_or_path is None:
        name_or_path = DEFAULT_SCENARIO
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    return shipped_scenario(str(name_or_path))


def shipped_scenario(name: str) -> Path:
    """The shipped scenario NAME (tasks/NAME.toml): a name is resolved inside tasks/ only."""
    shipped = shipped_dir("tasks") / f"{name}.toml"
    if name not in shipped_scenarios() or not shipped.is_file():
        raise InputError(f"unknown scenario '{name}'{did_you_mean(name, shipped_scenarios())} "
                         "(a shipped scenario's name, or a .toml file)")
    return shipped


def load_scenario(name_or_path: str | Path | None = None) -> Scenario:
    """Read and validate a scenario of the paper's kind; every error is a one-line InputError
    naming the key (a task scenario is load_any_scenario's)."""
    path = scenario_path(name_or_path)
    data = read_toml(path)
    if is_task_scenario(data):
        raise InputError(f"{path}: a task scenario (kind = \"tasks\"), not a target servoed by cameras: "
                         "`wbc run` and `wbc stack` take it (wbc.lab.scenario.load_any_scenario)")
    return scenario_from_data(_extended(path, data), path)


def load_any_scenario(name_or_path: str | Path | None = None) -> "Scenario | TaskScenario":
    """A scenario of either kind (a shipped name or a file): the paper's (a Scenario) or a task
    scenario (kind = "tasks": a TaskScenario)."""
    path = scenario_path(name_or_path)
    data = read_toml(path)
    if is_task_scenario(data):
        return task_scenario_from_data(data, path)
    return scenario_from_data(_extended(path, data), path)


def scenario_data(name_or_path: str | Path | None = None) -> tuple[dict, Path]:
    """A scenario's tables as read (merged over the scenarios it extends), and its file: the
    plain data `scenario_from_data` builds a Scenario from (e.g. with some keys changed)."""
    path = scenario_path(name_or_path)
    return _extended(path), path


def scenario_from_data(data: dict, path: Path) -> Scenario:
    """The Scenario of the tables `data` (as a scenario file holds them), validated as
    load_scenario validates a file; `path` names it in messages and gives its default name."""
    path = Path(path)
    where = str(path)
    cfg = schema.check_keys(ScenarioFile, data, where)
    keys = schema.settings(ScenarioFile)

    def section(key: str):
        """The table `key` read as ScenarioFile declares it (an absent table: its defaults)."""
        return schema.value(keys[key].metadata, cfg.get(key, {}), f"{where}.{key}")

    timing, num, target, vision, plant = (section(k) for k in ("timing", "numerics", "target", "vision", "plant"))
    stack = stack_from_toml(section("stack"), section("tasks"), f"{where}.stack")
    motion = section("motion")
    expect = replace(section("expect"), given=frozenset(cfg.get("expect", {})))
    top = {key: section(key) for key in ("name", "description", "robot") if key in cfg}
    return Scenario(
        name=top.get("name", path.stem),
        description=top.get("description", ""),
        robot=top.get("robot", "titan8"),
        dt=timing.dt,
        duration=min(motion.duration, MAX_DURATION) if timing.duration is None else timing.duration,
        latency_frames=timing.latency_frames,
        stack=stack,
        rank_rtol=num.rank_rtol,
        leg_singular_rtol=num.leg_singular_rtol,
        target_distance=target.distance,
        target_points=np.asarray(target.points, dtype=float),
        motion=motion,
        source=where,
        sensing=section("sensing"),
        faults=section("faults"),
        plant=plant,
        depth=vision.depth if isinstance(vision.depth, str) else float(vision.depth),
        expect=expect.on_plant(plant.type),
        feedforward=section("feedforward"),
        estimation=section("estimation"),
    )


def _extended(path: Path, data: dict | None = None) -> dict:
    """The scenario file at `path` merged over the scenarios it extends (`extends = NAME|FILE`,
    a file relative to this one): tables key by key, any other value replaced; a motion (or a
    task) of another type replaces the base's whole; the name and description are never
    inherited. The duration follows one rule, here as in `Scenario.with_motion`: a file that
    sets a [motion] runs for that motion's duration unless its own [timing] says otherwise."""
    chain, data = [path], read_toml(path) if data is None else data   # (data: the file's, read already)
    layers = [data]
    while "extends" in data:
        base = data["extends"]
        if not isinstance(base, str) or not base.strip():
            raise InputError(f"{chain[-1]}: extends = {base!r}: expected a scenario name or file")
        base_path = chain[-1].parent / base if base.endswith(".toml") else shipped_scenario(base)
        if base_path.resolve() in {p.resolve() for p in chain}:
            raise InputError(f"{chain[-1]}: extends = '{base}': a cycle through {', '.join(p.name for p in chain)}")
        if len(chain) > MAX_EXTENDS:
            raise InputError(f"{path}: extends {len(chain)} scenarios deep: expected at most {MAX_EXTENDS}")
        chain.append(base_path)
        data = read_toml(base_path)
        layers.append(data)
    merged: dict = {}
    for depth, layer in reversed(list(enumerate(layers))):   # a base's name and description are its own
        own_timing, timing = layer.get("timing"), merged.get("timing")
        if "motion" in layer and not (isinstance(own_timing, dict) and "duration" in own_timing) \
                and isinstance(timing, dict):
            timing.pop("duration", None)   # a new motion brings its own duration
        merged = _merge(merged, {k: v for k, v in layer.items()
                                 if k != "extends" and (depth == 0 or k not in ("name", "description"))})
    return merged


def _merge(base: dict, over: dict, top: bool = True) -> dict:
    out = dict(base)
    for key, value in over.items():
        old = base.get(key)
        if isinstance(value, dict) and isinstance(old, dict) and _same_type(key, old, value, top):
            out[key] = _merge(old, value, top=False)
        else:
            out[key] = value
    return out


def _same_type(key: str, old: dict, new: dict, top: bool) -> bool:
    """Whether table `new` changes `old` key by key: a table with a `type` (the motion, whose
    type defaults to "sway"; a task) that names another type replaces the base's whole."""
    if top and key == "motion":
        return new.get("type", "sway") == old.get("type", "sway")
    return "type" not in new or new["type"] == old.get("type")
