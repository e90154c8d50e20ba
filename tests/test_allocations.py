"""The compiled solve allocates nothing once warm (issue 11: "no allocation in the step").

The kernel brackets the solve and the reports of every step (Controller::solve, after the
task rows are built) with a weak probe, wbc_alloc_probe; tests/alloc_count.c, compiled here
and preloaded into a child Python, defines it and counts the heap allocations made inside.
Checked on every robot, with eq. 14 and the HQP, with velocity limits binding at 0.5 x and
0.2 x eq. 14's rate and the field of view: a whole run again on the controller of a first run
allocates nothing (in the first, buffers are sized as each path is first taken: a level's QP
when a bound first binds, the names of conflicting rows when a level is first violated);
repeated steps at one binding state allocate nothing. A new controller's first step must count some allocations:
that proves the probe is live, so a zero cannot come from a counter that never ran.
The snapshot and the task rows are outside the probe (they still allocate, see
wbc/kernel/README.md).
"""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent

CHILD = r"""
import ctypes, dataclasses, json, sys
from wbc.app import bench
from wbc.core.robot import load_robot
from wbc.lab.scenario import load_scenario
from wbc.lab.sim import Simulation
from wbc.core.solvers import HierarchicalQP
from wbc.core.tasks import FieldOfView, JointVelocityLimits

count = ctypes.CDLL(None).wbc_alloc_count
count.restype = ctypes.c_long
out = {}
for name in ("titan8", "solo12", "hexapod"):
    rob, sc = load_robot(name), load_scenario()
    for fraction in (None, 0.5, 0.2):
        stack = sc.stack if fraction is None else sc.stack << (
            JointVelocityLimits(name="velocity_limits", limit=bench._active_limit(rob, sc, sc.stack, fraction))
            + FieldOfView(name="field_of_view", margin=5.0))
        for solver in ("analytic", "hqp"):
            scenario = dataclasses.replace(sc, stack=stack)
            controller = None
            for run in ("first", "again"):
                sim = Simulation(rob, scenario, solver, ignore_inequalities=True)
                if controller is not None:   # the run again, on the controller of the first
                    sim.controller = sim.aids.controller = controller   # (the aids read its u)
                    sim.controller.set_references(sim.x_d, sim.l_d, sim.state.footholds, scenario.dt)
                controller = sim.controller
                per_step = []
                for k in range(sc.steps + 1):
                    c0 = count()
                    st = sim.step(k)
                    per_step.append(count() - c0)
                    if k < sc.steps:
                        sim.advance(st)
                out[f"{name} {fraction} {solver} {run} run"] = per_step
        if fraction is not None:
            step = bench._step(rob, sc, HierarchicalQP(rtol=sc.rank_rtol), stack)
            counts = []
            for _ in range(200):
                c0 = count()
                step()
                counts.append(count() - c0)
            out[f"{name} {fraction} hqp repeated"] = counts
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def counts(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        if os.environ.get("CI"):
            pytest.fail("no C compiler (cc) in CI: the allocation counter cannot be built")
        pytest.skip("no C compiler (cc) here: allocation counts skipped")
    lib = tmp_path_factory.mktemp("alloc") / "alloc_count.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", str(lib), str(HERE / "alloc_count.c")], check=True)
    env = dict(os.environ, LD_PRELOAD=str(lib))
    done = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_the_probe_counts(counts):
    # a new controller's first step sizes its buffers: a live probe sees those allocations
    first = {k: v[0] for k, v in counts.items() if k.endswith("first run")}
    assert len(first) == 18
    assert all(n > 0 for n in first.values()), first


def test_a_warm_controller_allocates_nothing(counts):
    # a whole run again on a controller that has been through it: not one allocation, whatever
    # the active sets, ranks and visible features do from step to step
    again = {k: sum(v) for k, v in counts.items() if k.endswith("again run")}
    assert len(again) == 18
    assert all(n == 0 for n in again.values()), again


def test_no_allocation_at_a_binding_state(counts):
    repeated = {k: sum(v[1:]) for k, v in counts.items() if k.endswith("repeated")}
    assert len(repeated) == 6
    assert all(n == 0 for n in repeated.values()), repeated
