"""`wbc bench`: the cost of one control step, wbc's and its peers', measured side by side.

Candidates (each a full control step: the kinematics snapshot, every task's rows, the solve,
the level reports), all in the compiled controller (wbc.core.controller):
  - closed form (eq. 14), titan8, the default sway stack (12 joints, 12 features);
  - HQP on the same stack;
  - HQP with joint-velocity limits and field-of-view rows added (as in the sway: inactive), and
    with the velocity bound at half the joint rate eq. 14 asks (binding: the levels' QPs run);
  - HQP with a task written in Python (a PythonTask: its rows from a numpy callback) as a level;
  - the closed-chain integration step, timed on its own;
  - peers on their closest problem (solo12, 4 feet fixed + a 6-DOF base task): pink's
    solve_ik and placo's KinematicsSolver, each in a virtual environment of its own that this
    harness creates under .bench/ (placo 0.10 pins pin 3.8; neither is a wbc dependency).
Rounds alternate between the candidates (`rounds` rounds of `calls` calls each, after a
warm-up), so that a slow moment of the machine hits all of them alike; the medians and the
10th-90th percentiles are over every call. The result is printed and saved as JSON.

Scaling: the closed-form and HQP steps against the number of legs (4: titan8, 6: hexapod, 8: a
synthetic octopod built here) and of feature points per camera (3, 30, 300), with the fitted
exponent of a power law (the slope in log-log), as a table, in the JSON and as a PNG.
Runs: the wall time of whole default sway runs (wbc.lab.sim.run) at 33 ms and at 1 kHz.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..core.robot import load_robot
from ..lab.scenario import load_scenario
from ..core.controller import Controller
from ..core.state import Chain, Measurement
from ..lab.aids import ImageAids
from ..lab.sim import Simulation, run
from ..core.solvers import ClosedForm, HierarchicalQP
from ..core.task import Rows, Stack
from ..core.tasks import FieldOfView, JointVelocityLimits, PythonTask

# The peers, pinned: the versions timed are the versions named in the table (`versions`).
PEER_COMMON = ["example-robot-data-loaders==5.0.0"]
PEERS = {
    "pink solve_ik (solo12)": ("pink", ["pin-pink==4.4.0", "qpsolvers[proxqp]==4.13.0"], "pink_worker.py"),
    "placo KinematicsSolver (solo12)": ("placo", ["placo==0.10.2"], "placo_worker.py"),
}
PEER_DISTRIBUTIONS = ("pin-pink", "placo", "mink", "qpsolvers", "proxsuite", "daqp", "pin")
CLOSED_FORM, HQP = "wbc closed form (eq. 14), titan8", "wbc HQP, titan8"   # the two headline candidates
AXES = {"legs": "legs", "points_per_camera": "feature points per camera"}   # the scaling's axes


def _state(robot, scenario):
    """The scenario's state 0.1 s in (the target has started to move) and what the law sees."""
    sim = Simulation(robot, scenario)
    points = sim.target(0.1)
    return sim, sim.q.copy(), points, sim.truth.snapshot(sim.q, points)["x"]


def _step(robot, scenario, solver, stack):
    """One full control step in the kernel (wbc.core.controller): snapshot, every task's rows, the solve."""
    sim, q, points, x = _state(robot, scenario)
    ctl = Controller(robot, stack, solver, points.shape[0])
    ctl.set_references(sim.x_d, sim.l_d, sim.state.footholds, scenario.dt)

    def step():
        ctl.sense_and_solve(q, points, x)
        return ctl.u
    return step


def _api_step(robot, scenario, solver, stack):
    """The one-call API's step: `Controller.step(state, Measurement)`, its command read (what a
    loop does with it), at the state of `_step`."""
    sim, q, points, x = _state(robot, scenario)
    ctl = Controller(robot, stack, solver, points.shape[0], dt=scenario.dt, x_d=sim.x_d, l_d=sim.l_d)
    state, measurement = sim.state.copy(), Measurement(x, points=points)
    return lambda: ctl.step(state, measurement).u


def _loops(robot, scenario, solver, aided: bool = False):
    """One period of a user's loop, twice: through the one-call API (a new Measurement, the
    step — `aided`: through ImageAids.step —, State.integrate) and through the compiled calls
    alone (sense_and_solve, the chain's step); both start from the same state every call."""
    sim, q, points, x = _state(robot, scenario)
    ctl = Controller(robot, scenario.stack, solver, points.shape[0], dt=scenario.dt, x_d=sim.x_d, l_d=sim.l_d)
    state, dt = sim.state.copy(), scenario.dt

    aids, t = ImageAids(ctl, sim.x_d, dt), 0.1

    def api():
        state.q[:] = q
        state.integrate(ctl.step(state, Measurement(x, points=points)).u, dt)

    def api_aided():   # a loop of one's own around ImageAids.step, as its module doc writes it
        state.q[:] = q
        state.integrate(aids.step(t, state, Measurement(x, points=points)).u, dt)

    raw_ctl = Controller(robot, scenario.stack, solver, points.shape[0])
    raw_ctl.set_references(sim.x_d, sim.l_d, sim.state.footholds, dt)
    chain, q1, holds = Chain(robot), q.copy(), sim.state.footholds.copy()

    def compiled():
        q1[:] = q
        raw_ctl.sense_and_solve(q1, points, x)
        chain.advance(q1, raw_ctl.u, dt, holds)
    return api_aided if aided else api, compiled


LOOP = "loop: Measurement + step + integrate / sense_and_solve + Chain.advance, closed form"
AIDED_LOOP = "the same loop through ImageAids.step (no aid on) / sense_and_solve + Chain.advance, closed form"


def api_costs(calls: int = 2000, batches: int = 5) -> dict:
    """The one-call API against the compiled calls it makes, timed call by call in alternation
    (so that the machine's slow moments hit both alike): Controller.step (its command read)
    against sense_and_solve, both solvers; and one period of a user's loop (Measurement, step,
    State.integrate) against sense_and_solve + Chain.advance. `batches` batches of `calls`
    pairs: each batch's ratio is of its two medians; the row gives the median batch (its times)
    and the batches' range of ratios."""
    titan8, scenario = load_robot("titan8"), load_scenario()
    cf, hqp = ClosedForm(rtol=scenario.rank_rtol), HierarchicalQP(rtol=scenario.rank_rtol)
    pairs = {"Controller.step / sense_and_solve, closed form": (_api_step(titan8, scenario, cf, scenario.stack),
                                                                _step(titan8, scenario, cf, scenario.stack)),
             "Controller.step / sense_and_solve, HQP": (_api_step(titan8, scenario, hqp, scenario.stack),
                                                        _step(titan8, scenario, hqp, scenario.stack)),
             LOOP: _loops(titan8, scenario, cf), AIDED_LOOP: _loops(titan8, scenario, cf, aided=True)}
    out = {}
    for label, (api, compiled) in pairs.items():
        _times(api, 100), _times(compiled, 100)
        rows = []
        for _ in range(batches):
            a, c = [], []
            for _ in range(calls):
                a += _times(api, 1)
                c += _times(compiled, 1)
            rows.append((float(np.median(a) / np.median(c)), float(np.median(a)), float(np.median(c))))
        rows.sort()
        ratio, api_us, compiled_us = rows[len(rows) // 2]
        out[label] = {"api_us": api_us, "compiled_us": compiled_us, "ratio": ratio,
                      "ratio_range": [rows[0][0], rows[-1][0]], "batches": batches}
    return out


def per_step(runs_: dict, api: dict) -> dict:
    """The whole runs' wall time per control step (us, set-up and log included): over the
    compiled step timed inside the same runs (the mean of their step_seconds: the points from
    the pixels, the snapshot, the rows, the solve) and over the compiled loop of `api_costs`."""
    loop = api[LOOP]["compiled_us"]
    out = {}
    for label, r in runs_.items():
        each = 1e3 * r["median_ms"] / r["steps"]
        out[label] = {"per_step_us": each, "ratio_to_compiled_step": each / r["step_us"],
                      "ratio_to_compiled_loop": each / loop}
    return out


def _base_height(height: float) -> PythonTask:
    """A task written in Python: the base's height servoed through the closed chain, the z row of
    p-dot = J_rp^+ J_rtheta u, J u = 2 (height - p_z) (m/s): a user's own task, timed as one."""
    def rows(ctx):
        J = (ctx.snap.J_rp_pinv @ ctx.snap.J_rtheta)[2:3]
        return Rows.make(J.shape[1], J, np.array([2.0 * (height - ctx.snap.p[2])]))
    return PythonTask(name="base_height", rows_fn=rows, n_rows=lambda robot, m: (1, 0), unit="m/s")


def _integration(robot, scenario):
    sim = Simulation(robot, scenario)
    st = sim.step(3)
    chain, q, u, dt, holds = Chain(robot), sim.q.copy(), st.u, scenario.dt, sim.state.footholds.copy()
    return lambda: chain.step(q, u, dt, holds)


def _active_limit(robot, scenario, stack, fraction: float = 0.5) -> float:
    """`fraction` of the largest joint rate eq. 14 asks at the bench state: a velocity bound that binds."""
    return fraction * float(np.abs(_step(robot, scenario, ClosedForm(rtol=scenario.rank_rtol), stack)()).max())


def _times(fn, calls: int) -> list[float]:
    out = []
    for _ in range(calls):
        tic = time.perf_counter_ns()
        fn()
        out.append((time.perf_counter_ns() - tic) / 1e3)
    return out


# -- peers ----------------------------------------------------------------------------------
def peer_python(name: str, packages: list[str], root: Path, say) -> Path:
    """The peer's virtual environment under root (created with pip on first use)."""
    venv = root / name
    python = venv / "bin" / "python"
    stamp = venv / ".installed"
    wanted = "\n".join([*PEER_COMMON, *packages])
    if not stamp.exists() or stamp.read_text() != wanted:   # a new pin re-installs
        say(f"creating the peer environment {venv} (pip install {' '.join(packages)}; not a wbc dependency)")
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", *PEER_COMMON, *packages], check=True)
        stamp.write_text(wanted)
    return python


def peer_versions(python: Path) -> dict[str, str]:
    """The installed versions of the peer's distributions (those of PEER_DISTRIBUTIONS it has)."""
    code = ("import importlib.metadata as m, json\nout = {}\nfor d in %r:\n    try: out[d] = m.version(d)\n"
            "    except m.PackageNotFoundError: pass\nprint(json.dumps(out))" % (PEER_DISTRIBUTIONS,))
    return json.loads(subprocess.run([str(python), "-c", code], capture_output=True, text=True, check=True).stdout)


def _solo12_setup() -> dict:
    from example_robot_data.robots_loader import Solo12Loader

    loader = Solo12Loader()
    urdf = Path(loader.df_path).read_text().replace("package://example-robot-data/robots/", loader.model_path + "/")
    rob = load_robot("solo12")
    return {"urdf": urdf, "q": rob.q_neutral.tolist(), "feet": list(rob.foot_frames), "base": "base_link"}


class PeerWorker:
    def __init__(self, python: Path, script: str, setup: dict):
        self.proc = subprocess.Popen([str(python), str(Path(__file__).parent / "peers" / script)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True)
        self._send(setup)
        ready = self.proc.stdout.readline()
        if not ready.startswith("{"):
            raise RuntimeError(f"peer {script} did not start")

    def _send(self, msg):
        self.proc.stdin.write(json.dumps(msg) + "\n")
        self.proc.stdin.flush()

    def times(self, calls: int) -> list[float]:
        self._send({"calls": calls})
        return json.loads(self.proc.stdout.readline())

    def close(self):
        if self.proc.poll() is None:
            self._send({"quit": True})
            self.proc.wait(timeout=10)


# -- the benchmark --------------------------------------------------------------------------
def stats(times) -> dict:
    a = np.asarray(times)
    return {"median_us": float(np.median(a)), "p10_us": float(np.percentile(a, 10)),
            "p90_us": float(np.percentile(a, 90)), "calls": int(a.size)}


def benchmark(calls: int = 250, rounds: int = 8, peers: bool = True, root: Path = Path(".bench"), say=print,
              progress=None) -> dict:
    """Medians over rounds * calls calls per candidate (>= 2000 with the defaults)."""
    titan8, scenario = load_robot("titan8"), load_scenario()
    stack = scenario.stack
    cf, hqp = ClosedForm(rtol=scenario.rank_rtol), HierarchicalQP(rtol=scenario.rank_rtol)
    bounded = stack << (JointVelocityLimits(name="velocity_limits") + FieldOfView(name="field_of_view", margin=5.0))
    binding = stack << (JointVelocityLimits(name="velocity_limits", limit=_active_limit(titan8, scenario, stack))
                        + FieldOfView(name="field_of_view", margin=5.0))
    tight = stack << (JointVelocityLimits(name="velocity_limits", limit=_active_limit(titan8, scenario, stack, 0.2))
                      + FieldOfView(name="field_of_view", margin=5.0))
    base_z = Simulation(titan8, scenario).q[2]
    python_task = Stack([*stack.levels[:-1], _base_height(base_z - 0.01), stack.levels[-1]])
    ours = {
        CLOSED_FORM: _step(titan8, scenario, cf, stack),
        HQP: _step(titan8, scenario, hqp, stack),
        "wbc HQP + velocity limits + field of view, titan8": _step(titan8, scenario, hqp, bounded),
        "wbc HQP + velocity limits (binding) + field of view, titan8": _step(titan8, scenario, hqp, binding),
        "wbc HQP + velocity limits (binding at 0.2 x) + field of view, titan8": _step(titan8, scenario, hqp, tight),
        "wbc HQP + a Python-defined task (base height), titan8": _step(titan8, scenario, hqp, python_task),
        "wbc closed-chain integration step, titan8": _integration(titan8, scenario),
    }
    workers, versions = {}, {}
    if peers:
        setup = _solo12_setup()
        for label, (name, packages, script) in PEERS.items():
            python = peer_python(name, packages, root, say)
            versions[label] = peer_versions(python)
            workers[label] = PeerWorker(python, script, setup)
    try:
        samples = {label: [] for label in [*ours, *workers]}
        for fn in ours.values():
            _times(fn, 100)                      # warm-up
        for w in workers.values():
            w.times(100)
        for r in range(rounds):
            for label, fn in ours.items():
                samples[label] += _times(fn, calls)
            for label, w in workers.items():
                samples[label] += w.times(calls)
            if progress is not None:
                progress(r + 1)
    finally:
        for w in workers.values():
            w.close()
    result = {label: stats(t) for label, t in samples.items()}
    for label, r in result.items():
        for peer in workers:
            r[f"ratio_to {peer}"] = r["median_us"] / result[peer]["median_us"]
    for label, v in versions.items():
        result[label]["versions"] = v
    return result


LEG = """  <link name="{n}_coxa"/><link name="{n}_thigh"/>
  <link name="{n}_shank"><inertial><mass value="0.3"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
  <link name="{n}_foot"/>
  <joint name="{n}_hip_yaw" type="revolute"><parent link="base_link"/><child link="{n}_coxa"/>
    <origin xyz="{x} {y} 0"/><axis xyz="0 0 1"/><limit lower="-0.8" upper="0.8" effort="20" velocity="2.0"/></joint>
  <joint name="{n}_hip_pitch" type="revolute"><parent link="{n}_coxa"/><child link="{n}_thigh"/>
    <origin xyz="0 {c} 0"/><axis xyz="{s} 0 0"/><limit lower="-1.2" upper="1.5" effort="20" velocity="2.0"/></joint>
  <joint name="{n}_knee" type="revolute"><parent link="{n}_thigh"/><child link="{n}_shank"/>
    <origin xyz="0 {t} 0"/><axis xyz="{s} 0 0"/><limit lower="-2.8" upper="0.0" effort="20" velocity="2.0"/></joint>
  <joint name="{n}_foot_fixed" type="fixed"><parent link="{n}_shank"/><child link="{n}_foot"/><origin xyz="0 {f} 0"/></joint>
"""


def octopod_rig(tmp: Path) -> Path:
    """A synthetic 8-legged robot for the scaling curve: titan8's legs (coxa 0.05, thigh 0.20,
    shank 0.25 m), four per side on a 0.9 m body, titan8's cameras and neutral angles."""
    legs, feet = [], []
    for i, x in enumerate((0.375, 0.125, -0.125, -0.375)):
        for side, sign in (("L", 1), ("R", -1)):
            name = f"{side}{i}"
            legs.append(LEG.format(n=name, x=x, y=0.15 * sign, c=0.05 * sign, t=0.20 * sign, f=0.25 * sign, s=sign))
            feet.append(f"{name}_foot")
    (tmp / "octopod.urdf").write_text(
        '<?xml version="1.0"?>\n<robot name="octopod">\n  <link name="base_link"><inertial><mass value="20.0"/>'
        '<inertia ixx="0.2" ixy="0" ixz="0" iyy="1.4" iyz="0" izz="1.5"/></inertial></link>\n'
        + "".join(legs) + "</robot>\n")
    rig = (Path(load_robot("titan8").source).parent / "titan8.toml").read_text()
    rig = rig.replace('name = "titan8"', 'name = "octopod"').replace('"titan8.urdf"', '"octopod.urdf"')
    rig = rig.replace('feet = ["LF_foot", "RF_foot", "LH_foot", "RH_foot"]', f"feet = {json.dumps(feet)}")
    rig = rig.replace("joints = [0.0, 0.5, -1.9, 0.0, 0.5, -1.9, 0.0, 0.5, -1.9, 0.0, 0.5, -1.9]",
                      f"joints = {[0.0, 0.5, -1.9] * 8}")
    rig = rig.replace("position = [0.25,", "position = [0.45,")
    (tmp / "octopod.toml").write_text(rig)
    return tmp / "octopod.toml"


def _grid(n: int) -> np.ndarray:
    """n template positions (right, up) on a 0.2 m square plate."""
    side = int(np.ceil(np.sqrt(n)))
    g = np.array([(i, j) for i in range(side) for j in range(side)][:n], dtype=float)
    return (g / max(side - 1, 1) - 0.5) * 0.2


def scaling(tmp: Path, calls: int = 300) -> dict:
    """Kernel step cost (closed form and HQP, default stack) against legs and feature points."""
    scenario = load_scenario()
    solvers = {"closed form": ClosedForm(rtol=scenario.rank_rtol), "HQP": HierarchicalQP(rtol=scenario.rank_rtol)}
    cases = {"legs": [(n, rob, scenario) for n, rob in
                      ((4, load_robot("titan8")), (6, load_robot("hexapod")), (8, load_robot(str(octopod_rig(tmp)))))],
             "points_per_camera": [(p, load_robot("titan8"), replace(scenario, target_points=_grid(p)))
                                   for p in (3, 30, 300)]}
    out = {}
    for axis, rows in cases.items():
        out[axis] = {}
        for label, solver in solvers.items():
            medians = {}
            for n, rob, sc in rows:
                fn = _step(rob, sc, solver, sc.stack)
                _times(fn, 50)
                medians[n] = float(np.median(_times(fn, calls)))
            out[axis][label] = {"median_us": medians, **exponents(medians)}
    return out


FIT_TOLERANCE = np.log(1.1)   # a power law "fits" when every point is within 10 % of it


def exponents(medians: dict) -> dict:
    """How the cost grows with the size: the exponent of each segment between consecutive sizes
    (log-log slope), and one power law's only where it fits every point within 10 % (None
    where the curve bends: the segments tell its shape)."""
    x, y = np.log([float(k) for k in medians]), np.log(list(medians.values()))
    segments = {f"{a}-{b}": float((y[i + 1] - y[i]) / (x[i + 1] - x[i]))
                for i, (a, b) in enumerate(zip(list(medians)[:-1], list(medians)[1:]))}
    slope, intercept = np.polyfit(x, y, 1)
    fits = bool(np.abs(y - (slope * x + intercept)).max() <= FIT_TOLERANCE)
    return {"segment_exponents": segments, "exponent": float(slope) if fits else None}


def runs(repeats: int = 10) -> dict:
    """Wall time of whole runs of the default sway (wbc.lab.sim.run, titan8): at the paper's 33 ms
    (426 control steps: t = 0 .. 14 s) and at 1 kHz (14 001), and on the MuJoCo plant (1 ms
    physics), medians over `repeats` (1 kHz and MuJoCo: a third of them); with rendered cameras
    on the MuJoCo plant once; and each one's compiled step (`step_us`: the median over the runs
    of the mean of their step_seconds). No repeats: none."""
    if repeats <= 0:
        return {}
    titan8, scenario = load_robot("titan8"), load_scenario()
    physics = scenario.with_plant("mujoco")
    out = {}
    for label, sc, n in (("sway run, 33 ms (paper)", scenario, repeats),
                         ("sway run, 1 kHz", replace(scenario, dt=0.001), max(repeats // 3, 1)),
                         ("sway run, MuJoCo plant (1 ms physics)", physics, max(repeats // 3, 1)),
                         ("sway run, MuJoCo plant, rendered cameras", physics.with_camera("rendered"), 1)):
        if n > 1:
            run(titan8, sc)                    # warm-up
        seconds, step = [], []
        for _ in range(n):
            tic = time.perf_counter()
            result = run(titan8, sc)
            seconds.append(time.perf_counter() - tic)
            step.append(float(np.mean(result.step_seconds)))
        out[label] = {"steps": sc.steps + 1, "median_ms": 1e3 * float(np.median(seconds)),
                      "min_ms": 1e3 * float(np.min(seconds)), "runs": n, "step_us": 1e6 * float(np.median(step))}
    return out


def plot_scaling(result: dict, fh) -> None:
    """The scaling's medians, log-log, as a PNG into the open binary file `fh`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.9), dpi=120)
    for ax, (key, label) in zip(axes, AXES.items()):
        for (solver, d), color in zip(result[key].items(), ("tab:blue", "tab:orange")):
            x = np.array([float(k) for k in d["median_us"]])
            ax.loglog(x, list(d["median_us"].values()), "o-", color=color, label=f"{solver}: {growth(d)}")
            ax.set_xticks(x)
        ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_formatter(ScalarFormatter())
            axis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("control step, median [µs]")
        ax.set_title(f"step cost against {label}", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("wbc's compiled control step (default stack, this machine), log-log", fontsize=11)
    fig.tight_layout()
    fig.savefig(fh, format="png")
    plt.close(fig)


def growth(d: dict) -> str:
    """'exponent 2.06', or the segments' where one power law does not fit: 'exponents 0.27, 0.75'."""
    if d["exponent"] is not None:
        return f"exponent {d['exponent']:.2f}"
    return "exponents " + ", ".join(f"{e:.2f} ({k})" for k, e in d["segment_exponents"].items())


def machine() -> dict:
    return {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
