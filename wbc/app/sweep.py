"""Sweeps: one scenario over many values of its keys, robots, solvers and plants, run on Dask.

A sweep file (TOML)::

    scenario = "sway_horizontal"            # a shipped scenario's name or a file (relative to this one)
    robots = ["titan8"]                     # default: the scenario's robot
    solvers = ["analytic", "hqp"]           # default: ["analytic"]
    plants = ["kinematic"]                  # default: the scenario's plant
    repetitions = 1                         # runs of each point with sensing seeds seed, seed + 1, ...
    max_runs = 10000                        # the product of the axes may not exceed it (<= MAX_RUNS)

    [axes]                                  # any scenario key by its dotted path
    "timing.latency_frames" = [0, 1, 2, 3, 4]                       # a list of values
    "tasks.vision.gain" = { from = 2.0, to = 40.0, n = 8, scale = "log" }   # a grid
    "sensing.noise_px" = { random = [0.0, 2.0], n = 4, seed = 1 }   # seeded uniform samples

Every value of every axis is checked before any run starts: applied alone to the scenario's
tables, the scenario must load (the same ranges and did-you-mean as a scenario file). The runs
are the product of robots × solvers × plants × the axes × repetitions, in that order; each has
an index, its `run` number.

**The engine** is Dask distributed: a LocalCluster of `workers` processes (one thread each) by
default, or the scheduler at `scheduler` (``dask scheduler`` and ``dask worker ADDRESS`` start
one). A run is shipped as plain data (the scenario's tables with the run's values, names) and
built in the worker (nanobind objects do not pickle); runs go in batches of BATCH_SECONDS of
expected work, so the per-task overhead of Dask (~1 ms) stays small against short runs.

**Nothing lost**: each run's row — its values, seed, the summary's figures, the verdict, the
one-line error of a run that failed, its wall time and worker — is written to the sweep's
store (SQLite, `DIR/sweep.sqlite`) as its batch returns. `resume` runs only the runs the store
lacks (after a client or worker was killed); a run that fails records its error and the sweep
goes on. Each run is deterministic (seeded), so one worker, many and a cluster give bitwise
the same rows but for wall time and worker. A robot of one's own (a rig or URDF, relative to
the sweep file) must be at the same path on every worker of a cluster.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import socket
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..base import schema
from ..base.config import read_toml
from ..base.schema import REQUIRED, choice, integer, names, number, setting, vector
from ..base.errors import InputError, WbcError
from ..lab.plant import PLANTS
from ..core.robot import shipped_robots
from ..lab.scenario import scenario_data, scenario_from_data, shipped_scenarios
from ..base.text import did_you_mean

SOLVERS = ("analytic", "hqp")
MAX_RUNS = 1_000_000
BATCH_SECONDS = 0.5                 # expected work per Dask task
CONNECT_SECONDS = 30                # to reach a cluster's scheduler
PEER_BYTES = 2 << 30                # what a joined cluster may make this process hold (above what it held)
FIGURES = ("peak_ratio", "error_peak_px", "stance_error_max_m", "foot_slip_max_m", "u_max_rad_s",
           "friction_cone_max", "foot_lift_steps")
COLUMNS = ("run", "robot", "solver", "plant", "seed", "values", "passed", "error", "seconds", "worker",
           *FIGURES)


@dataclass(frozen=True)
class AxisCells:
    """An axis' values: a grid {from, to, n, scale} or n samples {random = [lo, hi], n, seed}."""

    n: int = setting(REQUIRED, integer(1, MAX_RUNS), "how many values")
    from_: float = setting(None, number(), "the grid's first value", key="from")
    to: float = setting(None, number(), "the grid's last value")
    scale: str = setting("linear", choice("linear", "log"), "the grid's spacing")
    random: tuple = setting(None, vector(2), "[lo, hi]: n values drawn uniformly")
    seed: int = setting(0, integer(0, 2**63 - 1), "the draw's random seed")


_AXIS = {"anyOf": [{"type": "array", "minItems": 1}, {"$ref": "#/$defs/AxisCells"}]}


@dataclass(frozen=True, kw_only=True)
class SweepFile:
    """A sweep (wbc sweep): a scenario run over axes of its keys, robots, solvers and plants."""

    scenario: str = setting(REQUIRED, str, "the base scenario: a shipped name or a file, relative to this one")
    robots: tuple = setting(None, names("robot", nonempty=True),
                            "shipped robots, rigs or URDFs (default: the scenario's robot)")
    solvers: tuple = setting(None, names("solver", nonempty=True), f"any of {', '.join(SOLVERS)} (default: analytic)",
                             json={"type": "array", "minItems": 1, "items": {"enum": list(SOLVERS)}})
    plants: tuple = setting(None, names("plant", nonempty=True), f"any of {', '.join(PLANTS)} (default: the scenario's)",
                            json={"type": "array", "minItems": 1, "items": {"enum": list(PLANTS)}})
    repetitions: int = setting(1, integer(1, MAX_RUNS), "runs of each point, seeds counted up from [sensing].seed")
    max_runs: int = setting(10_000, integer(1, MAX_RUNS), "the most runs the sweep may make")
    axes: dict = setting(None, Any, "each scenario key (dotted) and its values",
                         json={"type": "object", "additionalProperties": _AXIS})


def sweep_json_schema() -> dict:
    """The JSON Schema of a sweep file (`wbc schema`)."""
    return schema.json_schema(SweepFile, "wbc sweep", " ".join(SweepFile.__doc__.split()), also=(AxisCells,))


@dataclass(frozen=True)
class Sweep:
    """A validated sweep (module doc): the base scenario's tables and its file, the axes
    (dotted path -> values), robots, solvers, plants and repetitions."""

    data: dict
    path: Path
    axes: dict
    robots: tuple[str, ...]
    solvers: tuple[str, ...]
    plants: tuple[str, ...]
    repetitions: int

    @property
    def count(self) -> int:
        """How many runs (an exact integer: robots x solvers x plants x axes x repetitions)."""
        return _count(self.robots, self.solvers, self.plants, self.axes.values(), self.repetitions)

    @property
    def key(self) -> str:
        """What identifies the sweep's runs (the base scenario's tables and everything above):
        a store of another sweep is refused."""
        text = json.dumps([self.data, self.axes, self.robots, self.solvers, self.plants, self.repetitions],
                          sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    def runs(self):
        """Every run's plain spec, in run order (module doc), one at a time (a sweep of 10^6 runs
        is never held as a list). A `sensing.seed` axis sets the first seed of a point's
        repetitions."""
        names = list(self.axes)
        seed0 = int(self.data.get("sensing", {}).get("seed", 0))
        products = itertools.product(self.robots, self.solvers, self.plants, itertools.product(*self.axes.values()),
                                     range(self.repetitions))
        for run, (robot, solver, plant, point, rep) in enumerate(products):
            values = dict(zip(names, point))
            yield {"run": run, "robot": robot, "solver": solver, "plant": plant,
                   "seed": int(values.get("sensing.seed", seed0)) + rep, "values": values}


def _count(robots, solvers, plants, axes_values, repetitions: int) -> int:
    return len(robots) * len(solvers) * len(plants) * repetitions * math.prod(len(v) for v in axes_values)


# keys a run takes from the sweep itself, not from an axis: the sweep's own key for each
SWEEP_KEYS = {"robot": "robots", "plant.type": "plants", "plant": "plants"}
NOT_RUN_KEYS = ("extends", "kind", "name", "description")   # not a run's setting at all


def _set(data: dict, dotted: str, value) -> dict:
    """A copy of the tables `data` with the key at `dotted` (a.b.c) set to value."""
    out = json.loads(json.dumps(data))
    node = out
    keys = dotted.split(".")
    for key in keys[:-1]:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise InputError(f"axes.'{dotted}': '{key}' is not a table of the scenario")
    node[keys[-1]] = value
    return out


def _axis_values(spec, where: str) -> list:
    if isinstance(spec, list):
        if not spec:
            raise InputError(f"{where} = []: expected at least one value")
        return spec
    if not isinstance(spec, dict):
        raise InputError(f"{where} = {spec!r}: expected a list of values, a grid {{ from, to, n }} or samples "
                         "{ random = [lo, hi], n, seed }")
    cell = schema.read(AxisCells, spec, where)
    if cell.random is not None:
        lo, hi = cell.random
        if not lo <= hi:
            raise InputError(f"{where}.random = {spec['random']!r}: expected [lo, hi] with lo <= hi")
        rng = np.random.default_rng(cell.seed)
        return [float(v) for v in rng.uniform(lo, hi, cell.n)]
    for key, value in (("from", cell.from_), ("to", cell.to)):
        if value is None:
            raise InputError(f"{where}: missing key '{key}'")
    lo, hi = cell.from_, cell.to
    if cell.scale == "log":
        if not (lo > 0 and hi > 0):
            raise InputError(f"{where}: a log grid from {lo:g} to {hi:g}: expected positive ends")
        return [float(v) for v in np.geomspace(lo, hi, cell.n)]
    return [float(v) for v in np.linspace(lo, hi, cell.n)]


def _names(values, where: str, key: str, default: list[str], allowed=None) -> tuple[str, ...]:
    values = default if values is None else values
    for v in values:
        if allowed is not None and v not in allowed:
            raise InputError(f"{where}.{key}: '{v}' is not one of {', '.join(allowed)}"
                             f"{did_you_mean(v, list(allowed))}")
    return tuple(values)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (module doc) before any run: every error one line."""
    path = Path(path)
    t = schema.read(SweepFile, read_toml(path), str(path))
    name = t.scenario
    base = path.parent / name if name.endswith(".toml") else name
    if not name.endswith(".toml") and name not in shipped_scenarios():
        raise InputError(f"{path}: scenario = '{name}' is not a shipped scenario's name or a .toml file"
                         f"{did_you_mean(name, shipped_scenarios())}")
    data, scenario_path = scenario_data(base)
    scenario = scenario_from_data(data, scenario_path)
    robots = []
    for r in _names(t.robots, str(path), "robots", [scenario.robot]):
        if r.endswith((".toml", ".urdf")):   # a file of one's own, relative to the sweep file
            r = str((path.parent / r).resolve())
            if not Path(r).is_file():
                raise InputError(f"{path}.robots: no such file {r}")
        elif r not in shipped_robots():
            raise InputError(f"{path}.robots: '{r}' is not a shipped robot, a rig (.toml) or a URDF"
                             f"{did_you_mean(r, shipped_robots())}")
        robots.append(r)
    robots = tuple(robots)
    solvers = _names(t.solvers, str(path), "solvers", ["analytic"], SOLVERS)
    plants = _names(t.plants, str(path), "plants", [scenario.plant.type], PLANTS)
    repetitions, max_runs = t.repetitions, t.max_runs
    axes_table = t.axes if t.axes is not None else {}
    if not isinstance(axes_table, dict):
        raise InputError(f"{path}.axes = {axes_table!r}: expected a table")
    axes = {}
    for axis, spec in axes_table.items():
        if axis in SWEEP_KEYS:
            raise InputError(f"{path}: axes.'{axis}': a run's {axis} comes from the sweep's own key: expected "
                             f"{SWEEP_KEYS[axis]} = [...]")
        if axis.split(".")[0] in NOT_RUN_KEYS:
            raise InputError(f"{path}: axes.'{axis}': not a setting of a run (it names or links the scenario): "
                             f"expected a key of the scenario's tables, e.g. 'timing.latency_frames'")
        axes[axis] = _axis_values(spec, f"{path}.axes.'{axis}'")
    count = _count(robots, solvers, plants, axes.values(), repetitions)   # exact: before any value is checked
    if count > max_runs:
        raise InputError(f"{path}: {count} runs (robots x solvers x plants x axes x repetitions): expected at most "
                         f"max_runs = {max_runs}")
    for axis, values in axes.items():
        checked = set()
        for v in values:   # each value alone must give a scenario that loads
            seen = json.dumps(v, sort_keys=True, default=str)
            if seen in checked:
                continue
            checked.add(seen)
            try:
                scenario_from_data(_set(data, axis, v), scenario_path)
            except InputError as exc:
                raise InputError(f"{path}: axes.'{axis}' = {v!r}: {exc}") from None
    return Sweep(data, scenario_path, axes, robots, solvers, plants, repetitions)


# -- in the worker ---------------------------------------------------------------------------------
def run_batch(data: dict, path: str, specs: list[dict]) -> list[dict]:
    """Run each spec (plain data) from the scenario's tables: its row (module doc). Built here,
    in the worker process, from names and tables alone."""
    from ..lab.log import summarize
    from ..core.robot import load_robot
    from ..lab.sim import RunStopped, run

    worker = f"{socket.gethostname()}:{os.getpid()}"
    rows = []
    for spec in specs:
        tic = time.perf_counter()
        row = {"run": spec["run"], "robot": spec["robot"], "solver": spec["solver"], "plant": spec["plant"],
               "seed": spec["seed"], "values": spec["values"], "passed": False, "error": "", "worker": worker}
        try:
            tables = data
            for axis, value in spec["values"].items():
                tables = _set(tables, axis, value)
            tables = _set(tables, "sensing.seed", spec["seed"])
            scenario = scenario_from_data(tables, Path(path)).with_plant(spec["plant"])
            try:
                result = run(load_robot(spec["robot"]), scenario, spec["solver"])
            except RunStopped as stopped:
                if not isinstance(stopped.cause, WbcError):
                    raise
                result, row["error"] = stopped.result, " ".join(str(stopped.cause).split())
            summary = summarize(result)
            row["passed"] = bool(summary["verdict"]["passed"])
            row.update({k: summary[k] for k in FIGURES})
        except WbcError as exc:
            row["error"] = " ".join(str(exc).split())
        for k in FIGURES:
            row.setdefault(k, None)
        row["seconds"] = time.perf_counter() - tic
        rows.append(row)
    return rows


# -- the store ------------------------------------------------------------------------------------
class Store:
    """The sweep's rows in SQLite (`DIR/sweep.sqlite`), one per run, written as they come."""

    def __init__(self, path: Path, key: str):
        """`key` identifies the sweep (its runs): a store of another sweep is refused."""
        self.path = path
        self.db = sqlite3.connect(path)
        self.db.execute("CREATE TABLE IF NOT EXISTS runs (run INTEGER PRIMARY KEY, row TEXT NOT NULL)")
        self.db.execute("CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL)")
        self.db.execute("INSERT OR IGNORE INTO meta (name, value) VALUES ('sweep', ?)", (key,))
        self.db.commit()
        (held,) = self.db.execute("SELECT value FROM meta WHERE name = 'sweep'").fetchone()
        if held != key:
            self.db.close()
            raise InputError(f"{path} holds the runs of another sweep (its file or its base scenario changed): "
                             "expected the same sweep to --resume, or another --out")

    def done(self) -> set[int]:
        return {r for (r,) in self.db.execute("SELECT run FROM runs")}

    def failed(self) -> int:
        """How many of the stored runs stopped (their error is not empty)."""
        return sum(1 for (text,) in self.db.execute("SELECT row FROM runs") if json.loads(text)["error"])

    def add(self, rows: list[dict]) -> None:
        self.db.executemany("INSERT OR REPLACE INTO runs (run, row) VALUES (?, ?)",
                            [(r["run"], json.dumps(r, allow_nan=True)) for r in rows])
        self.db.commit()

    def rows(self) -> list[dict]:
        return [json.loads(text) for (text,) in self.db.execute("SELECT row FROM runs ORDER BY run")]

    def close(self, drop_if_empty: bool = False) -> None:
        """Close the store; with `drop_if_empty`, remove its file if it holds no run (nothing
        ran: a cluster that never answered leaves nothing to --resume)."""
        (n,) = self.db.execute("SELECT COUNT(*) FROM runs").fetchone()
        self.db.close()
        if drop_if_empty and n == 0:
            self.path.unlink(missing_ok=True)


def frame(rows: list[dict]):
    """The rows as a pandas DataFrame: one column per axis (its dotted path), then COLUMNS."""
    import pandas as pd

    flat = []
    for r in rows:
        flat.append({**r["values"], **{k: r.get(k) for k in COLUMNS if k != "values"}})
    return pd.DataFrame(flat)


# -- the client -----------------------------------------------------------------------------------
DASK_LOG = "dask.log"               # the local cluster's own messages (dask_messages_to)
IN_FLIGHT = 4                       # batches submitted ahead per worker: the client's memory is bounded
DASHBOARD = "127.0.0.1:8787"        # the local cluster's dashboard, when asked for


def local_cluster(workers: int, dashboard: bool):
    """A LocalCluster that lets in only its own processes: Dask's temporary mutual TLS
    (`Security.temporary()`: a CA, key and certificate made in memory for this cluster; every
    connection to the scheduler, the nanny or a worker must present a certificate it signed),
    every listener on 127.0.0.1, and no HTTP routes at all (no dashboard, no /info, /json or
    /proxy) unless `dashboard` asks for Dask's dashboard at DASHBOARD."""
    import dask
    from dask.distributed import LocalCluster

    # Dask's scheduler serves HTTP even without a dashboard (on 8787 by default): here on a free
    # port of 127.0.0.1 with no route
    http = {} if dashboard else {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
    with dask.config.set(http):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                            security=True, dashboard_address=DASHBOARD if dashboard else None,
                            scheduler_kwargs=None if dashboard else {"dashboard_address": "127.0.0.1:0"})


@contextlib.contextmanager
def signals_deferred():
    """SIGINT and SIGTERM held while the block runs, the first one then raised again through the
    handler it would have met (a cluster stopped halfway through its start cannot be closed:
    Dask's exit handler fails on it with a traceback). In the main thread only; elsewhere, as is."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []
    before = {s: signal.signal(s, lambda number, frame: got.append(number)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
        if got:
            signal.raise_signal(got[0])


DASK_LOGGERS = ("distributed", "tornado", "asyncio", "bokeh")   # Dask's logging, and its event loop's under it
DASK_FORMAT = "%(asctime)s - %(name)s - %(levelname)s - %(message)s"


def _route_dask_logging(handler) -> list:
    """Every logger of DASK_LOGGERS and under them into `handler` alone, Dask imported first
    (its import gives some children, e.g. tornado.application, a standard-error handler of their
    own that does not propagate): the tops get the handler, the children none and propagate to
    them. Returns each touched logger with its (handlers, propagate) before."""
    import logging

    import distributed  # noqa: F401  (its logging set up now, not over ours later)

    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in DASK_LOGGERS and "." in n]
    touched = []
    for name in [*DASK_LOGGERS, *names]:
        log = logging.getLogger(name)
        touched.append((log, log.handlers, log.propagate))
        log.handlers, log.propagate = ([handler], False) if name in DASK_LOGGERS else ([], True)
    return touched


def log_dask_to(path: Path) -> None:
    """Dask's logging (DASK_LOGGERS) into `path` from now to the end of the process: for a
    command, whose process ends with the sweep. Dask's event loop outlives the cluster it ran,
    and a callback it runs after the cluster has closed (a worker's connection reset during the
    teardown of a Ctrl-C) still logs: into the log, not onto the user's screen."""
    import logging

    handler = logging.FileHandler(path, delay=True)
    handler.setFormatter(logging.Formatter(DASK_FORMAT))
    _route_dask_logging(handler)


@contextlib.contextmanager
def dask_messages_to(path: Path):
    """Dask's own messages into `path` (DIR/dask.log) while the block runs: its logging in this
    process (the scheduler's, the nannies', and tornado's and asyncio's under them: an interrupt
    inside one of Dask's calls is logged there), and everything the worker processes it starts
    here print, from their first line (their standard error is that file: a Ctrl-C, which the
    terminal sends to every process of its group, interrupts them mid-import with tracebacks
    that belong in a log, not on the user's screen)."""
    import logging

    with open(path, "a", buffering=1) as fh:
        handler = logging.StreamHandler(fh)
        handler.setFormatter(logging.Formatter(DASK_FORMAT))
        touched = _route_dask_logging(handler)
        saved = os.dup(2)
        os.dup2(fh.fileno(), 2)
        restored = False

        def restore():   # this process's own standard error back, once the workers have theirs
            nonlocal restored
            if not restored:
                os.dup2(saved, 2)
                os.close(saved)
                restored = True
        try:
            yield restore
        finally:
            restore()
            for log, handlers, propagate in touched:
                log.handlers, log.propagate = handlers, propagate


@contextlib.contextmanager
def data_bounded(extra: int = PEER_BYTES):
    """The process's data segment bounded to what it holds now plus `extra` bytes (RLIMIT_DATA's
    soft limit, the previous one restored after; Linux, where /proc/self/status says VmData).
    Dask reads a peer's message into a buffer of the size the peer claims, so a claim past the
    bound fails its allocation (MemoryError) instead of growing the process by gigabytes."""
    import resource

    try:
        vm_data = next(int(line.split()[1]) * 1024 for line in Path("/proc/self/status").read_text().splitlines()
                       if line.startswith("VmData:"))
    except (OSError, StopIteration, ValueError):   # no /proc: not bounded (docs/reference.md)
        yield
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_DATA)
    bound = vm_data + extra
    if hard != resource.RLIM_INFINITY:
        bound = min(bound, hard)
    resource.setrlimit(resource.RLIMIT_DATA, (bound if soft == resource.RLIM_INFINITY else min(soft, bound), hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_DATA, (soft, hard))


def _connect(scheduler: str):
    """A client of the cluster at `scheduler`, with the security settings of Dask's own config
    (``distributed.comm.tls.*``: a tls:// address and its certificates; docs/reference.md)."""
    from dask.distributed import Client

    try:
        return Client(scheduler, timeout=CONNECT_SECONDS)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {scheduler}: no Dask scheduler answered within {CONNECT_SECONDS} "
                         f"s ({' '.join(str(exc).split())})") from None
    except MemoryError:
        raise InputError(_too_much(scheduler)) from None
    except Exception as exc:   # a peer that is not a scheduler: whatever its bytes made Dask raise
        raise InputError(f"--scheduler {scheduler}: its peer did not answer as a Dask scheduler "
                         f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None


def _too_much(scheduler: str) -> str:
    return (f"--scheduler {scheduler}: its peer sent more than this sweep holds from a cluster "
            f"({PEER_BYTES >> 30} GiB): expected a Dask scheduler")


def run_sweep(sweep: Sweep, out: Path, workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, progress=None, expected_seconds: float = 0.1, dashboard: bool = False):
    """Run the sweep's missing runs on Dask and return every row (a pandas DataFrame); the rows
    go to `out`/sweep.sqlite as they come. At most IN_FLIGHT batches per worker are out at once,
    so a sweep of any size runs in bounded memory. `progress(done, failed)` first with the runs a
    resumed store already holds (if any), then after each batch: its runs, and the stopped runs
    so far. A store the failure of a cluster left with no row is removed."""
    from dask.distributed import as_completed

    out.mkdir(parents=True, exist_ok=True)
    db_path = out / "sweep.sqlite"
    if db_path.exists() and not resume:
        raise InputError(f"{db_path} exists: expected --resume to complete it, or another --out")
    store = Store(db_path, sweep.key)
    try:
        done = store.done()
        seconds, n_workers, ran = 0.0, 0, 0
        failed = store.failed()
        if done and progress is not None:   # a resumed store: its runs count towards the total
            progress(len(done), failed)
        if len(done) < sweep.count:
            cluster = client = None
            stack = contextlib.ExitStack()
            try:
                if scheduler is None:
                    messages = stack.enter_context(dask_messages_to(out / DASK_LOG))
                    with signals_deferred():   # a signal now stops the sweep once `cluster` can be closed
                        cluster = local_cluster(workers or os.cpu_count() or 1, dashboard)
                    messages()
                    from dask.distributed import Client
                    client = Client(cluster)
                else:
                    stack.enter_context(data_bounded())
                    client = _connect(scheduler)
                n_workers = max(1, len(client.scheduler_info()["workers"]))
                per = max(1, int(BATCH_SECONDS / max(expected_seconds, 1e-3)))
                per = max(1, min(per, (sweep.count - len(done)) // (4 * n_workers) or 1))
                missing = (s for s in sweep.runs() if s["run"] not in done)
                batches = iter(lambda: list(itertools.islice(missing, per)), [])
                tic = time.perf_counter()
                pending = as_completed()
                for batch in itertools.islice(batches, IN_FLIGHT * n_workers):
                    pending.add(client.submit(run_batch, sweep.data, str(sweep.path), batch, pure=False))
                for future in pending:
                    rows = future.result()
                    store.add(rows)
                    ran += len(rows)
                    failed += sum(1 for r in rows if r["error"])
                    if progress is not None:
                        progress(len(rows), failed)
                    for batch in itertools.islice(batches, 1):
                        pending.add(client.submit(run_batch, sweep.data, str(sweep.path), batch, pure=False))
                seconds = time.perf_counter() - tic
            except MemoryError:
                if scheduler is None:
                    raise
                raise InputError(_too_much(scheduler)) from None
            finally:
                with stack:   # Dask's messages go to its log until its processes are gone
                    if client is not None:
                        client.close()
                    if cluster is not None:
                        cluster.close()
        table = frame(store.rows())
        # the runs' wall time from the first submission to the last row (the cluster's start
        # not included), the workers that ran them, and how many ran now
        table.attrs.update(seconds=seconds, workers=n_workers, ran=ran)
        return table
    finally:
        store.close(drop_if_empty=True)
