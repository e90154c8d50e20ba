"""A task scenario's run (wbc.lab.taskscenario): the robot from its neutral configuration under
the scenario's stack, integrated kinematically (State.integrate: each joint by u dt, stopped at its
limits), with what a user of the stack wants to see logged at every step:

- each servo task's error, the norm of the error its rows servo (b = K e: ||e|| = ||b|| / K, in its
  units: m, rad), measured by a controller of that task alone at the logged state; a pose task
  with both parts logs two errors, NAME.position (m) and NAME.orientation (rad);
- the closest of the pairs the stack's collision tasks watch (every pair of the robot's if it has
  none) and its distance (m, negative: overlapping), as the kernel measures them (coal, meshes as
  their hulls);
- each level met or not, and the controller's step time (s).

The verdict (`summary()["verdict"]`): the run completed, every value is finite, and the bounds of
the scenario's [expect] hold: the least distance at or above distance_min_m, every servo error's
final value in metres (its rows in m/s: positions, distances, the centre of mass) at most
error_max_m and every one in radians (orientations, joint postures) at most error_max_rad (a
scenario that bounds one unit bounds both where its stack servoes both), every |u_j| / limit_j
at most u_over_limit_max (+ U_TOLERANCE), every inequality level's violation at every step at
most violation_max (default 1e-6 in its rows' units: a constraint the solver could not meet
fails the run; the summary names the rows that conflicted, at the step of the level's largest
violation).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError
from ..core.controller import Controller, build_task
from ..core.kinematics import Kinematics, collision_distances, collision_pairs, touching_pairs
from ..core.robot import Robot
from ..core.solvers import ClosedForm, HierarchicalQP
from ..core.state import State
from ..core.task import Stack
from .log import MAX_LOG_BYTES
from .taskscenario import TaskScenario

SOLVERS = {"hqp": HierarchicalQP, "closed-form": ClosedForm}
U_TOLERANCE = 1e-6   # of a joint's velocity limit: a command on its bound, as a QP meets it


@dataclass
class TaskRun:
    """The log of a task scenario's run (module doc): K = steps + 1 samples."""

    robot: Robot
    scenario: TaskScenario
    solver: str
    t: np.ndarray                 # (K,) s
    q: np.ndarray                 # (K, nq)
    u: np.ndarray                 # (K - 1, nj) rad/s (m/s for a prismatic joint), the commands
    errors: np.ndarray            # (K, servo errors): each one's norm (its unit)
    servo_names: tuple[str, ...]  # each servo error's name (servo_parts)
    servo_units: tuple[str, ...]  # each one's unit: m or rad
    closest: np.ndarray           # (K,) m: the least distance of a guarded pair (NaN: none)
    closest_pair: np.ndarray      # (K,) its index into pair_names (-1: none)
    pair_names: tuple[str, ...]   # the guarded pairs (guarded_pairs)
    met: np.ndarray               # (K - 1, levels) bool
    violation: np.ndarray         # (K - 1, levels) each level's inequality violation (its rows' units)
    conflicts: tuple              # per level: the rows left violated at the step of its largest violation
    level_names: tuple[str, ...]
    step_time: np.ndarray         # (K - 1,) s, each controller step
    stop_reason: str = "completed"

    def summary(self) -> dict:
        """Plain numbers (JSON-ready) and the verdict."""
        lim = self.robot.velocity_limit
        u_over = float(np.max(np.abs(self.u) / lim)) if self.u.size else 0.0
        finite = bool(np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.u)) and np.all(np.isfinite(self.errors)))
        watched = bool(self.pair_names)
        k_min = int(np.nanargmin(self.closest)) if watched and np.any(np.isfinite(self.closest)) else -1
        final = {n: float(self.errors[-1, i]) for i, n in enumerate(self.servo_names)} if self.t.size else {}
        out = {"robot": self.robot.name, "scenario": self.scenario.name, "solver": self.solver,
               "steps": int(self.u.shape[0]), "duration_s": float(self.t[-1]) if self.t.size else 0.0,
               "stop_reason": self.stop_reason, "final_error": final,
               "initial_error": {n: float(self.errors[0, i]) for i, n in enumerate(self.servo_names)} if self.t.size else {},
               "pairs_watched": len(self.pair_names),
               "pairs_not_watched": list(touching_pairs(self.robot)),   # in contact at the neutral pose
               "distance_min_m": float(self.closest[k_min]) if k_min >= 0 else None,
               "distance_min_pair": self.pair_names[int(self.closest_pair[k_min])] if k_min >= 0 else None,
               "distance_min_t_s": float(self.t[k_min]) if k_min >= 0 else None,
               "u_over_limit_max": u_over, "levels_met": {n: float(np.mean(self.met[:, i])) if self.met.size else 1.0
                                                           for i, n in enumerate(self.level_names)},
               "violation_max": {n: float(self.violation[:, i].max()) if self.violation.size else 0.0
                                 for i, n in enumerate(self.level_names)},
               "conflicts": {n: list(c) for n, c in zip(self.level_names, self.conflicts) if c},
               "step_time_median_us": float(np.median(self.step_time) * 1e6) if self.step_time.size else None}
        e = self.scenario.expect
        checks = {"completed": self.stop_reason == "completed", "finite": finite}
        if e.distance_min_m is not None:
            checks["distance_min_m"] = out["distance_min_m"] is not None and out["distance_min_m"] >= e.distance_min_m
        for key, unit in (("error_max_m", "m"), ("error_max_rad", "rad")):
            bound = getattr(e, key)
            if bound is not None and unit in self.servo_units:
                over = [f"{n} {v:.4g} {unit}" for (n, v), u in zip(final.items(), self.servo_units)
                        if u == unit and not v <= bound]
                checks[key] = not over and bool(final)
                if over:   # the errors past their bound, named in the verdict
                    out.setdefault("over_bounds", {})[key] = over
        if e.u_over_limit_max is not None:   # up to the solver's tolerance on a velocity bound met exactly
            checks["u_over_limit_max"] = u_over <= e.u_over_limit_max + U_TOLERANCE
        if e.violation_max is not None:   # every inequality level met, the closed form's ignored ones too
            checks["violation_max"] = all(v <= e.violation_max for v in out["violation_max"].values())
        out["verdict"] = {"passed": all(checks.values()), "checks": checks}
        return out


def guarded_pairs(robot: Robot, stack: Stack) -> tuple[str, ...]:
    """The pairs the stack's collision tasks watch, in the robot's order (every pair of the robot's
    where the stack has no collision task)."""
    watched = {name for task in stack.tasks for name in task.watched(robot, 0)}
    every = collision_pairs(robot)
    return tuple(p for p in every if p in watched) if watched else every


def servo_tasks(stack: Stack) -> list:
    """The stack's servo tasks, whose errors a task run logs: those with a gain that are neither a
    constraint nor an objective."""
    return [t for t in stack.tasks if not (t.is_constraint or t.is_objective or not getattr(t, "gain", None))]


ERROR_UNITS = {"m/s": "m", "rad/s": "rad"}   # a servo's rows' unit -> its error's


def servo_parts(task, unit: str) -> list[tuple[str, str, slice]]:
    """(the error's name, its unit, the task's rows it is the norm of) for each error of a servo
    task: one, in its rows' unit; two for a pose task with both parts (rows "m/s, rad/s"):
    NAME.position (m, its position rows first) and NAME.orientation (rad, the rest; with error =
    "log6" the twist's linear and angular parts)."""
    units = [u.strip() for u in unit.split(",")]
    if len(units) == 1:
        return [(task.name, ERROR_UNITS.get(unit, unit), slice(None))]
    n = len(task.position_axes)
    return [(f"{task.name}.position", "m", slice(0, n)), (f"{task.name}.orientation", "rad", slice(n, None))]


def servo_probes(robot: Robot, stack: Stack, dt: float) -> list[tuple[float, Controller, list]]:
    """(K sqrt(weight), a controller of that task alone, its servo_parts) for each servo task of
    the stack (servo_tasks)."""
    return [(task.gain * np.sqrt(task.weight), Controller(robot, Stack([task]), "hqp", 0, dt=dt),
             servo_parts(task, build_task(task, robot, 0).unit)) for task in servo_tasks(stack)]


NO_POINTS = np.zeros((0, 3))


def servo_errors(probes, state: State, l_d: np.ndarray, dt: float) -> np.ndarray:
    """Each probe's errors at the state, ||b_part|| / (K sqrt(w)) for each of its parts, in their
    units (the stance distances asked: l_d, m)."""
    out = []
    for scale, c, parts in probes:
        c.set_references(np.zeros(0), l_d, np.ascontiguousarray(state.footholds, float), dt)
        c.sense(np.asarray(state.q, float), NO_POINTS)
        b = c.level_rows(0, np.zeros(0))[1]
        out += [np.linalg.norm(b[rows]) / scale for _, _, rows in parts]
    return np.array(out)


def _check_bounds(scenario: TaskScenario, parts: list) -> None:
    """A scenario that bounds the servo errors of one unit bounds every unit its stack servoes
    (module doc): InputError naming the first error left without its bound."""
    e = scenario.expect
    bounds = {"m": e.error_max_m, "rad": e.error_max_rad}
    if all(b is None for b in bounds.values()):
        return
    for name, unit, _ in parts:
        if unit in bounds and bounds[unit] is None:
            raise InputError(f"{scenario.source}: [expect] bounds the servo errors but not '{name}' (in {unit}): "
                             f"expected error_max_{unit} as well")


def scenario_robot(robot: Robot, scenario: TaskScenario) -> Robot:
    """The robot as the scenario runs it: among its obstacles."""
    return robot.with_obstacles(robot.obstacles + tuple(scenario.obstacles)) if scenario.obstacles else robot


def run_tasks(robot: Robot, scenario: TaskScenario, solver: str | None = None,
              progress: Callable[[int], None] | None = None,
              observe: Callable[[int, float, np.ndarray, np.ndarray, float], None] | None = None,
              ignore_inequalities: bool = False,
              stop_reason: Callable[[BaseException], str] | None = None) -> TaskRun:
    """The scenario's run (module doc) on `robot` among the scenario's obstacles, by `solver`
    ("hqp" or "closed-form"; default: the scenario's; the closed form refuses a stack with
    inequality tasks unless `ignore_inequalities`). `progress(k)` after every step; `observe(k,
    t, q, errors, closest)` at every logged state (a live view). A stop (an error, Ctrl-C) keeps
    every completed step: the run is returned with the reason, `stop_reason(exception)` where
    given (its verdict fails). A log past MAX_LOG_BYTES is refused before the run."""
    solver = solver or scenario.solver
    if solver not in SOLVERS:
        raise InputError(f"solver {solver!r}: expected one of {', '.join(SOLVERS)}")
    robot = scenario_robot(robot, scenario)
    # no target point: a robot's cameras see nothing here (an image task is refused by name)
    settings = dict(ignore_inequalities=ignore_inequalities) if solver == "closed-form" else {}
    c = Controller(robot, scenario.stack, SOLVERS[solver](rtol=scenario.rank_rtol, **settings), 0, dt=scenario.dt)
    probes = servo_probes(robot, scenario.stack, scenario.dt)
    parts = [part for _, _, ps in probes for part in ps]   # every servo error, in the log's order
    _check_bounds(scenario, parts)
    pairs = guarded_pairs(robot, scenario.stack)
    every = collision_pairs(robot)
    columns = np.array([every.index(p) for p in pairs], dtype=int)
    K, dt = scenario.steps + 1, scenario.dt
    n_levels = len(scenario.stack.levels)
    per_step = 8 * (robot.model.nq + robot.n_joints + len(parts) + 4 + n_levels) + n_levels   # t, closest, pair, time; met
    if K * per_step > MAX_LOG_BYTES:
        raise InputError(f"{scenario.source}: {K} steps (duration / dt) of {per_step} bytes: the log would take "
                         f"{K * per_step / 2**30:.3g} GiB: expected at most {MAX_LOG_BYTES // per_step} steps "
                         f"({MAX_LOG_BYTES / 2**30:g} GiB)")
    state = State.standing(robot)
    t = np.arange(K) * dt
    q = np.zeros((K, robot.model.nq))
    u = np.zeros((K - 1, robot.n_joints))
    errors = np.zeros((K, len(parts)))
    closest, closest_pair = np.full(K, np.nan), np.full(K, -1)
    met = np.zeros((K - 1, n_levels), bool)
    violation = np.zeros((K - 1, n_levels))
    conflicts = [()] * n_levels
    step_time = np.zeros(K - 1)
    done, reason = 0, "completed"

    l_d = Kinematics(robot, 0).snapshot(state.q, NO_POINTS)["l"]   # the stance held: the first state's

    def record(k: int) -> None:
        q[k] = state.q
        errors[k] = servo_errors(probes, state, l_d, dt)
        if pairs:
            d = collision_distances(robot, state.q)[columns]
            closest_pair[k] = int(np.nanargmin(d))
            closest[k] = d[closest_pair[k]]
        if observe is not None:
            observe(k, t[k], q[k], errors[k], closest[k])

    try:
        record(0)
        done = 1
        for k in range(K - 1):
            start = time.perf_counter()
            sol = c.step(state)
            step_time[k] = time.perf_counter() - start
            u[k] = sol.u
            met[k] = [lv.met or lv.status == "minimised" for lv in sol.levels]
            for i, lv in enumerate(sol.levels):
                if lv.violation > violation[:k, i].max(initial=0.0) and lv.conflicts:
                    conflicts[i] = lv.conflicts   # the rows that conflict where the level is worst
                violation[k, i] = lv.violation
            state.integrate(sol.u, dt)
            record(k + 1)
            done = k + 2
            if progress is not None:
                progress(done)
    except (Exception, KeyboardInterrupt) as exc:   # noqa: BLE001 - every cause keeps the completed steps
        reason = (stop_reason(exc) if stop_reason is not None else "interrupted" if isinstance(exc, KeyboardInterrupt)
                  else f"error: {exc}" if str(exc) else f"stopped: {type(exc).__name__}")
    n = max(done - 1, 0)
    return TaskRun(robot, scenario, solver, t[:done], q[:done], u[:n], errors[:done], tuple(p[0] for p in parts),
                   tuple(p[1] for p in parts),
                   closest[:done], closest_pair[:done], pairs, met[:n], violation[:n], tuple(conflicts),
                   tuple(lvl.name() for lvl in scenario.stack.levels),
                   step_time[:n], reason)
