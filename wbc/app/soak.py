"""`wbc soak`: the scenario's motion repeated for many control steps without a log, to show that
memory and the errors stay bounded."""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

from ..base.errors import InputError
from ..core.robot import Robot
from ..lab.scenario import Scenario
from ..lab.sim import Simulation

MAX_SOAK_STEPS = 10**9


def rss_mib() -> float:
    """This process's resident memory (MiB), from /proc."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak(robot: Robot, scenario: Scenario, steps: int, solver: str = "auto", report=None,
         progress=None) -> dict:
    """`steps` control steps of the scenario's motion repeated without end, keeping no log:
    the largest stance error, slip and |u|, and the resident memory at the start and the end."""
    if not 1 <= steps <= MAX_SOAK_STEPS:
        raise InputError(f"--steps {steps}: expected a number of control steps in 1 .. {MAX_SOAK_STEPS}")
    scenario = replace(scenario, motion=replace(scenario.motion, periodic=True), duration=steps * scenario.dt)
    sim = Simulation(robot, scenario, solver)
    stance = slip = umax = 0.0
    rss = [rss_mib()]
    tic = time.perf_counter()
    for k in range(steps):
        st = sim.step(k)
        stance = max(stance, float(np.abs(st.l - sim.l_d).max()))
        slip = max(slip, float(np.linalg.norm(sim.slip, axis=1).max()))
        umax = max(umax, float(np.abs(st.u).max()))
        sim.advance(st)
        if progress is not None:
            progress(k + 1)
        if report is not None and (k + 1) % max(steps // 10, 1) == 0:
            rss.append(rss_mib())
            report(k + 1, rss[-1])
    rss.append(rss_mib())
    return {"robot": robot.name, "scenario": scenario.name, "steps": steps,
            "seconds": time.perf_counter() - tic, "rss_start_mib": rss[0], "rss_end_mib": rss[-1],
            "rss_max_mib": max(rss), "stance_error_max_m": stance, "foot_slip_max_m": slip, "u_max_rad_s": umax}
