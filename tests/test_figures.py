"""The pages' figures held against what measures them. The fast ones (a run of seconds) are
computed again here and must appear on their page as the page writes it: a figure that moves
fails this test until its page says the new value. The bench's (timings) are held against the
stored output of `wbc bench --out docs/figures`, dated: every block of its report on its page,
and no step time (µs) on either page that is not in one of them; the rendered runs' against
their stored outputs in docs/figures/rendered.
"""

from __future__ import annotations

import functools
import json
import re

import numpy as np
import pinocchio as pin
import pytest

import wbc
from wbc.app.benchreport import blocks, markdown
from wbc.base.resources import shipped_dir
from wbc.core.kinematics import Kinematics
from wbc.core.solvers import resolve_solver
from wbc.lab.scenario import load_any_scenario, load_scenario
from wbc.lab.taskrun import run_tasks

pytestmark = pytest.mark.xdist_group("figures")   # one worker: the runs the figures share are made once
ROOT = shipped_dir("tasks").parent
README = (ROOT / "README.md").read_text()
MEASUREMENTS = (ROOT / "docs" / "measurements.md").read_text()
STORED = ROOT / "docs" / "figures"
BENCH = json.loads((STORED / "bench.json").read_text())
RENDERED = {path.stem: json.loads(path.read_text()) for path in sorted((STORED / "rendered").glob("*.json"))}
BENCH_PAGES = {"README.md": (README, ("headline", "arm")),
               "docs/measurements.md": (MEASUREMENTS, ("date", "steps", "scaling", "api", "runs", "arm"))}


def sway(scenario: str = "sway_horizontal", plant: str = "kinematic", robot: str | None = None,
         solver: str = "auto") -> dict:
    """The run's summary, computed once per solver it resolves to ("auto" and the solver it
    picks are one run)."""
    return _sway(scenario, plant, robot, resolve_solver(solver, load_scenario(scenario).stack))


@functools.cache
def _sway(scenario: str, plant: str, robot: str | None, solver: str) -> dict:
    from wbc.lab.sim import RunStopped

    sc = load_scenario(scenario).with_plant(plant)
    try:
        return wbc.summarize(wbc.run(wbc.load_robot(robot or sc.robot), sc, solver))
    except RunStopped as stopped:   # a fall, say: the summary of the steps it made
        return wbc.summarize(stopped.result)


def plants_row(robot: str) -> str:
    """The README's row of `wbc plants --robot R` for the paper's sway: the peak ratio on each
    plant, then MuJoCo's stance error, foot slide / rise / contact roll, cone use, feet off."""
    k, m = sway(robot=robot), sway(robot=robot, plant="mujoco")
    return (f"| {robot} | {k['peak_ratio']:.4f} | {m['peak_ratio']:.4f} | {1e3 * m['stance_error_max_m']:.2f} mm | "
            f"{1e3 * m['foot_slide_max_m']:.3f} / {1e3 * m['foot_rise_max_m']:.3f} / "
            f"{1e3 * m['contact_roll_max_m']:.2f} mm | {m['friction_cone_max']:.2f} | {m['foot_lift_steps']} steps |")


def sway_row(robot: str) -> str:
    """The measurements page's row of the paper's sway on `robot` (kinematic plant), up to the
    share of the model's velocity limit."""
    s = sway(robot=robot)
    return (f"| {robot} | {s['peak_ratio']:.4f} | {s['error_peak_px']:.3f} / {s['error_rms_px']:.3f} | "
            f"{s['still_error_peak_px']:.3f} | {1e3 * s['stance_error_max_m']:.3f} mm | {1e3 * s['foot_slip_max_m']:.3f} mm | "
            f"{s['u_max_rad_s']:.3f} rad/s ({100 * s['u_over_limit_max']:.1f} %")


def both_plants_row(robot: str, solver: str) -> str:
    """The measurements page's row of `wbc plants --robot R --solver S`."""
    k, m = sway(robot=robot, solver=solver), sway(robot=robot, plant="mujoco", solver=solver)
    return (f"| {robot} | {'closed form' if solver == 'analytic' else 'HQP'} | {k['peak_ratio']:.4f} / "
            f"{m['peak_ratio']:.4f} | {1e3 * m['stance_error_max_m']:.3f} mm | {1e3 * m['foot_slip_max_m']:.3f} mm | "
            f"{m['friction_cone_max']:.3f} | {m['foot_lift_steps']} | {1e3 * m['base_estimate_error_max_m']:.3f} mm | "
            f"{'passed' if m['verdict']['passed'] else 'failed'} |")


def scenario_on_mujoco_row(names: tuple[str, ...], solver: str = "auto") -> str:
    """The measurements page's row of shipped scenarios on both plants (titan8), up to the
    verdict: every scenario of the row must give the same figures."""
    def row(name):
        k, m = sway(name, solver=solver), sway(name, "mujoco", solver=solver)
        return (f"{k['peak_ratio']:.4f} → {m['peak_ratio']:.4f} | {1e3 * m['stance_error_max_m']:.2f} / "
                f"{1e3 * m['foot_slip_max_m']:.2f} mm | {m['friction_cone_max']:.2f} | "
                f"{'passed' if m['verdict']['passed'] else 'failed'}")
    rows = {row(name) for name in names}
    assert len(rows) == 1, rows
    label = ", ".join(f"`{n}`" for n in names) + (", HQP" if solver == "hqp" else "")
    return f"| {label} | {rows.pop()}"


@functools.cache
def task(name: str):
    sc = load_any_scenario(name)
    return run_tasks(wbc.load_robot(sc.robot), sc)


def humanoid_contacts() -> tuple[float, float]:
    """(the contact points' largest distance from their footholds, the CoM's largest horizontal
    distance from where it stood), m, over humanoid_reach's logged configurations (Pinocchio)."""
    run = task("humanoid_reach")
    kin, data = Kinematics(run.robot, 0), run.robot.model.createData()
    f0 = kin.feet_world(run.q[0])
    feet = max(np.linalg.norm(kin.feet_world(q) - f0, axis=1).max() for q in run.q)
    com = np.array([pin.centerOfMass(run.robot.model, data, q)[:2] for q in run.q])
    return feet, float(np.linalg.norm(com - com[0], axis=1).max())


ROBOTS = ("titan8", "solo12", "go1", "anymal", "hexapod")
FIGURES = [   # (what, its value now, the text the page writes, the page)
    ("the paper's sway: peak ratio", lambda: sway()["peak_ratio"], "**{:.4f}**", README),
    ("the paper's sway: the still robot's peak", lambda: sway()["still_error_peak_px"], "{:.2f} px", README),
    ("the paper's sway: the controlled peak", lambda: sway()["error_peak_px"], "{:.2f} px", README),
    ("the paper's sway: the controlled RMS", lambda: sway()["error_rms_px"], "{:.2f} px", README),
    ("feed-forward", lambda: sway("sway_feedforward")["peak_ratio"], "fed forward {:.4f}", README),
    *[(f"{robot} on both plants", functools.partial(plants_row, robot), "{}", README) for robot in ROBOTS],
    *[(f"{robot}'s sway", functools.partial(sway_row, robot), "{}", MEASUREMENTS) for robot in ROBOTS],
    *[(f"{names[0]} on both plants", functools.partial(scenario_on_mujoco_row, names, solver), "{}", MEASUREMENTS)
      for names, solver in ((("sway_horizontal", "sway_fixed_feet", "sway_limits"), "auto"), (("sway_vertical",), "auto"),
                            (("yaw_rotation",), "auto"), (("sway_miscalibrated_broyden",), "auto"),
                            (("sway_miscalibrated_exploration",), "auto"), (("sway_miscalibrated_rls",), "auto"),
                            (("fov_edge",), "hqp"), (("balance_forward",), "hqp"))],
    *[(f"{robot} on both plants, {solver}", functools.partial(both_plants_row, robot, solver), "{}", MEASUREMENTS)
      for robot in ROBOTS for solver in ("analytic", "hqp")],
    ("RLS from the wrong model", lambda: sway("sway_miscalibrated_rls")["peak_ratio"], "**{:.4f}**", MEASUREMENTS),
    ("Broyden from the wrong model", lambda: sway("sway_miscalibrated_broyden")["peak_ratio"], "**{:.4f}**",
     MEASUREMENTS),
    ("the wrist sway", lambda: sway("wrist_sway")["peak_ratio"], "peak ratio {:.4f}", README),
    ("arm_obstacle's closest watched pair", lambda: 1e3 * task("arm_obstacle").summary()["distance_min_m"],
     "every watched pair at {:.3f} mm", README),
    ("crouch_rock's clearance", lambda: 1e3 * task("crouch_rock").summary()["distance_min_m"],
     "stops {:.3f} mm above a rock", README),
    # (a bound: the run's closest approach moves by 0.09 mm with a 1e-12 rad change of its start)
    ("quadruped_arm_reach's closest pair", lambda: 1e3 * task("quadruped_arm_reach").summary()["distance_min_m"],
     "passes a ball at 10.3 mm or more", README),
    ("the humanoid's hand", lambda: 1e3 * task("humanoid_reach").summary()["final_error"]["reach"],
     "to {:.2f} mm, its", README),
    ("the humanoid's contacts and CoM", lambda: (1e6 * humanoid_contacts()[0], 1e3 * humanoid_contacts()[1]),
     "within {:.1f} µm of their footholds, its CoM within {:.3f} mm", README),
]


@pytest.mark.slow
@pytest.mark.parametrize("what, value, text, page", FIGURES, ids=[f[0] for f in FIGURES])
def test_the_page_states_the_figure_as_measured_now(what, value, text, page):
    v = value()
    if "or more" in text:   # a bound the page states
        assert v >= float(text.split(" at ")[1].split()[0]) and text in page, (what, v)
        return
    shown = text.format(*v) if isinstance(v, tuple) else text.format(v)
    assert shown in page, f"{what}: the page should say {shown!r}"


def test_the_stored_bench_is_a_whole_run_and_its_report():
    """docs/figures holds one complete `wbc bench` (the peers, the whole runs, the arm reach's
    four solvers) and the report that command wrote from it."""
    assert len(BENCH["steps"]) == 9 and len(BENCH["arm_reach"]) == 4 and len(BENCH["runs"]) == 4
    assert all(r["failure"] is None for r in BENCH["arm_reach"].values())
    assert (STORED / "bench.md").read_text() == markdown(BENCH)
    assert (STORED / "scaling.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("page", BENCH_PAGES)
def test_the_page_states_the_stored_bench_and_no_other_time(page):
    """Each of the page's bench blocks as the stored run's report writes it, the run's date on
    the page; with those blocks taken out, no figure in µs is left on the page (none of an
    earlier run, none measured by hand)."""
    text, names = BENCH_PAGES[page]
    report = blocks(BENCH)
    assert f"`wbc bench` on {BENCH['machine']['time'][:10]}" in text
    for name in names:
        assert report[name] in text, f"{page}: its '{name}' block should read\n{report[name]}"
        text = text.replace(report[name], "")
    left = re.findall(r"[^\n]{0,40}[0-9] µs", text)
    assert not left, f"{page}: times that are not the stored bench's: {left}"


def flat(text: str) -> str:
    return " ".join(text.split())


def rendered_row(name: str) -> str:
    """The measurements page's row of the rendered-camera table for a stored summary."""
    s = RENDERED[name]
    plant = {"kinematic": "kinematic", "mujoco": "MuJoCo"}[s["plant"]]
    solver = {"analytic": "closed form", "hqp": "HQP"}[s["solver"]]
    cone = "—" if s["friction_cone_max"] is None else f"{s['friction_cone_max']:.3f}"
    return (f"| {s['robot']} | {plant} | {solver} | {s['peak_ratio']:.4f} | {s['detection_error_rms_px']:.3f} px | "
            f"{1e3 * s['stance_error_max_m']:.3f} mm | {1e3 * s['foot_slide_max_m']:.3f} mm | {cone} |")


RENDERED_FIGURES = [   # (the stored run, its figure as a page writes it, the page)
    *[(n, rendered_row, MEASUREMENTS) for n in ("titan8-kinematic-analytic", "titan8-kinematic-hqp",
                                               "titan8-mujoco-analytic", "titan8-mujoco-hqp",
                                               "solo12-mujoco-analytic", "go1-mujoco-analytic",
                                               "anymal-mujoco-analytic")],
    ("rls-kinematic-analytic", lambda n: f"**{RENDERED[n]['peak_ratio']:.4f} on the kinematic plant, failed**",
     MEASUREMENTS),
    ("rls-mujoco-analytic", lambda n: f"{RENDERED[n]['peak_ratio']:.4f} on MuJoCo, passed", MEASUREMENTS),
    ("titan8-kinematic-analytic", lambda n: f"peak ratio {RENDERED[n]['peak_ratio']:.4f} on the kinematic plant",
     README),
    ("titan8-mujoco-analytic", lambda n: f"{RENDERED[n]['peak_ratio']:.4f} on MuJoCo", README),
    ("titan8-kinematic-analytic", lambda n: "features {:.3f}–{:.3f} px RMS".format(*sorted(
        RENDERED[f"titan8-{p}"]["detection_error_rms_px"] for p in ("kinematic-analytic", "kinematic-hqp",
                                                                   "mujoco-analytic", "mujoco-hqp"))[::3]), README),
    ("rls-kinematic-analytic", lambda n: f"RLS from rendered pixels {RENDERED[n]['peak_ratio']:.4f}", README),
    ("rls-kinematic-analytic", lambda n: f"the stance error to {1e3 * RENDERED[n]['stance_error_max_m']:.0f} mm",
     MEASUREMENTS),
    ("rls-mujoco-analytic", lambda n: f"/ {RENDERED[n]['peak_ratio']:.4f}", README),
    ("wrist-kinematic-hqp", lambda n: (f"| HQP, `--camera rendered` (MuJoCo's images of the wrist pair) | "
                                       f"{RENDERED[n]['peak_ratio']:.4f} | {1e3 * RENDERED[n]['stance_error_max_m']:.4f} mm |"),
     MEASUREMENTS),
]


def test_the_stored_rendered_runs_are_the_commands_they_name():
    """docs/figures/rendered/ROBOT-PLANT-SOLVER.json (rls-, wrist-: their scenarios) is
    `wbc sway --camera rendered [--robot R] [--scenario S] [--plant P] [--solver S] --json` of this
    code's version, a whole run."""
    from wbc.base.version import __version__

    scenarios = {"rls": "sway_miscalibrated_rls", "wrist": "wrist_sway"}
    for name, s in RENDERED.items():
        who, plant, solver = name.split("-")
        assert (s["camera"], s["plant"], s["solver"], s["stop_reason"]) == ("rendered", plant, solver, "completed")
        assert s["scenario"] == scenarios.get(who, "sway_horizontal") and (who in scenarios or s["robot"] == who)
        assert s["wbc_version"] == __version__


@pytest.mark.parametrize("name, shown, page", RENDERED_FIGURES, ids=[f"{f[0]}:{i}" for i, f in enumerate(RENDERED_FIGURES)])
def test_the_page_states_the_stored_rendered_run(name, shown, page):
    """The rendered runs take half a minute each: their figures are held against the stored runs."""
    assert flat(shown(name)) in flat(page), f"the page should say {shown(name)!r}"


@functools.cache
def variants(scenario: str, plant: str = "kinematic", solver: str = "auto") -> dict:
    """`wbc variants --scenario S --plant P --solver S --json`'s variants, by name."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as out:
        done = subprocess.run([sys.executable, "-m", "wbc.app.cli", "variants", "--scenario", scenario, "--plant", plant,
                               "--solver", solver, "--json", "--out", out], capture_output=True, text=True, timeout=600, check=True)
    return json.loads(done.stdout)["variants"]


def page_row(page: str, header: str, label: str) -> str:
    """The row starting with `label` of the table of `page` whose header starts with `header`
    (its bold marks dropped)."""
    table = page[page.index(f"| {header}"):].split("\n\n")[0].splitlines()
    rows = [line for line in table if line.startswith(f"| {label} |") or line.startswith(f"| {label} (")]
    assert len(rows) == 1, (label, rows)
    return rows[0].replace("**", "")


FEEDFORWARD_ROWS = {"sway_horizontal": "`sway_horizontal`", "sway_noisy": "`sway_noisy`",
                    "sway_vertical": "`sway_vertical`", "yaw_rotation": "`yaw_rotation`", "approach": "`approach`"}
ESTIMATION_ROWS = {"feedback": "fixed (wrong) model, feedback", "feed-forward": "fixed model, feed-forward",
                   "RLS": "RLS from the wrong model", "Broyden": "Broyden from the wrong model",
                   "RLS from exploration": "RLS from no model"}


@pytest.mark.slow
@pytest.mark.parametrize("scenario", FEEDFORWARD_ROWS)
def test_the_feedforward_table_is_wbc_variants(scenario):
    """Each row of the feed-forward table: `wbc variants`' feedback and feed-forward figures."""
    v = variants(scenario)
    fb, ff = v["feedback"], v["feed-forward"]
    row = page_row(MEASUREMENTS, "scenario | feedback: peak ratio", FEEDFORWARD_ROWS[scenario])
    cells = [f"| {fb['peak_ratio']:.4f} ({fb['error_peak_px']:.3f}) |", f"| {ff['peak_ratio']:.4f} ({ff['error_peak_px']:.3f})",
             f"| {1e3 * fb['stance_error_max_m']:.3f} / {1e3 * ff['stance_error_max_m']:.3f} mm |",
             f"| {fb['u_max_rad_s']:.3f} / {ff['u_max_rad_s']:.3f} rad/s"]
    if scenario == "sway_noisy":   # its HQP figures too
        hqp = variants(scenario, solver="hqp")
        cells.append(f"HQP {hqp['feedback']['peak_ratio']:.4f} → {hqp['feed-forward']['peak_ratio']:.4f} |")
    assert all(c in row for c in cells), (row, cells)


@pytest.mark.slow
@pytest.mark.parametrize("variant", ESTIMATION_ROWS)
def test_the_estimation_table_is_wbc_variants(variant):
    """Each estimator's row on the miscalibrated rig: `wbc variants --scenario sway_miscalibrated`'s
    figures on the kinematic plant, and its peak ratio with `--plant mujoco`."""
    k, m = variants("sway_miscalibrated")[variant], variants("sway_miscalibrated", "mujoco")[variant]
    row = page_row(MEASUREMENTS, "variant | peak ratio", ESTIMATION_ROWS[variant])
    cells = [f"| {k['peak_ratio']:.4f}", f"| {1e3 * k['stance_error_max_m']:.2f} mm |", f"| {k['u_max_rad_s']:.3f} rad/s",
             f"| {100 * k['jacobian_error_end']:.1f} %", f"| {m['peak_ratio']:.4f}"]
    assert all(c in row for c in cells), (row, cells)


def test_the_sweeps_boundary_is_the_sweeps_runs():
    """The latency x gain sweep's figures on the page: the first gain that oscillates at each
    latency (its peak ratio by each solver), from the sweep's own runs."""
    from wbc.app.sweep import load_sweep, run_batch

    sweep = load_sweep(ROOT / "examples" / "sweeps" / "latency_gain.toml")
    wanted = {(1, 40), (2, 26), (3, 17), (4, 11)}    # (frames, K_x rounded) as the page names them
    specs = [s for s in sweep.runs()
             if (s["values"]["timing.latency_frames"], round(s["values"]["tasks.vision.gain"])) in wanted]
    rows = {(r["solver"], r["values"]["timing.latency_frames"]): r for r in run_batch(sweep.data, str(sweep.path), specs)}
    cf, hqp = ([rows[(s, k)]["peak_ratio"] for k in (1, 2, 3, 4)] for s in ("analytic", "hqp"))
    passing = "passing" if rows[("analytic", 4)]["passed"] and rows[("hqp", 4)]["passed"] else "failing"
    shown = (f"K_x = 40 already at 1 frame of latency (closed form / HQP {cf[0]:.3f} / {hqp[0]:.3f}), 26 at 2 "
             f"({cf[1]:.3f} / {hqp[1]:.3f}), 17 at 3 ({cf[2]:.3f} / {hqp[2]:.3f}), 11 at 4 ({cf[3]:.3f} / {hqp[3]:.3f}, "
             f"still {passing})")
    assert flat(shown) in flat(MEASUREMENTS), shown


def task_variant(name: str, *changes: tuple[str, str]) -> dict:
    """The summary of the shipped task scenario `name` with its file's text changed by each
    (old, new) of `changes` (the page's variants: another damping, period, no collision task)."""
    return task_variant_run(name, *changes).summary()


@functools.cache
def task_variant_run(name: str, *changes: tuple[str, str]):
    """The run of task_variant."""
    import tempfile
    from pathlib import Path

    from wbc.lab.taskscenario import load_task_scenario

    text = (shipped_dir("tasks") / f"{name}.toml").read_text()
    for old, new in changes:
        assert old in text, (name, old)
        text = text.replace(old, new)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{name}.toml"
        path.write_text(text)
        sc = load_task_scenario(path)
        return run_tasks(wbc.load_robot(sc.robot), sc)


ARM_PERIODS = {"10 ms (shipped)": "0.01", "2 ms": "0.002", "1 ms": "0.001"}
NO_COLLISION = {"arm_obstacle": ('["limits", "speed", "collision"]', '["limits", "speed"]'),
                "crouch_rock": ('["speed", "collision"]', '["speed"]'),
                "quadruped_arm_reach": ('["speed", "collision"]', '["speed"]')}
NO_COM = ('[["feet"], ["com"], ["reach"], ["rest"]]', '[["feet"], ["reach"], ["rest"]]')   # humanoid_reach less its CoM level


def arm_run(period: str, xi: str) -> dict:
    return task_variant("arm_obstacle", ("damping = 0.5 ", f"damping = {xi} "), ("dt = 0.01 ", f"dt = {ARM_PERIODS[period]} "))


@pytest.mark.slow
@pytest.mark.parametrize("period", ARM_PERIODS)
def test_the_arm_obstacles_damping_table_is_its_runs(period):
    """arm_obstacle's closest pair by the damper's xi and the control period, and the hand's
    final error over the table's runs."""
    d = [1e3 * arm_run(period, xi)["distance_min_m"] for xi in ("0.5", "1.0", "2.0")]
    row = page_row(MEASUREMENTS, "period | ξ = 0.5 m/s", period)
    assert row == f"| {period} | {d[0]:.3f} mm | {d[1]:.3f} mm | {d[2]:.3f} mm |", row
    worst = max(arm_run(period, xi)["final_error"]["reach"] for xi in ("0.5", "1.0", "2.0"))
    assert worst < 6e-6 and "The hand ends within 6 µm of its target in every case" in MEASUREMENTS


@pytest.mark.slow
def test_the_collision_scenarios_figures_are_their_runs():
    """crouch_rock's and quadruped_arm_reach's figures, and each scenario without its collision
    task (how far into the obstacle it goes), as the page writes them."""
    without = {n: -1e3 * task_variant(n, change)["distance_min_m"] for n, change in NO_COLLISION.items()}
    crouch, reach = task("crouch_rock").summary(), task("quadruped_arm_reach").summary()
    shown = [f"without the collision task (limits kept)\nit goes through the ball: −{without['arm_obstacle']:.1f} mm",
             f"the crouch {1e3 * crouch['final_error']['crouch']:.1f} mm short of its target",
             f"first order; {crouch['final_error']['stance']:.0e} m at the end)",
             f"without the collision task the body goes {without['crouch_rock']:.2f} mm into the rock",
             f"the gripper {1e3 * reach['final_error']['reach']:.2f} mm from\nits target at the end",
             f"without the collision task the gripper goes {without['quadruped_arm_reach']:.1f} mm into the ball"]
    for xi in ("0.25", "0.2"):
        d = 1e3 * task_variant("quadruped_arm_reach", ("damping = 0.15 ", f"damping = {xi} "))["distance_min_m"]
        shown.append(f"{d:.3f} {'mm ' if xi == '0.25' else ''}with ξ = {xi}")
    for text in shown:
        assert flat(text) in flat(MEASUREMENTS), text
    lo, hi = (float(x) for x in MEASUREMENTS.split("the closest of them ")[1].split(" mm")[0].split("–"))
    assert lo - 5e-3 <= 1e3 * reach["distance_min_m"] <= hi + 5e-3


@pytest.mark.slow
def test_the_wrist_sway_table_is_its_runs():
    """wrist_sway's rows (the rendered one is held against its stored run): both solvers on the
    kinematic plant, the HQP on MuJoCo."""
    rows = {"HQP": sway("wrist_sway", solver="hqp"), "closed form": sway("wrist_sway", solver="analytic")}
    for label, s in rows.items():
        row = page_row(MEASUREMENTS, "run | peak ratio | stance error", label)
        assert row.endswith(f"| {s['peak_ratio']:.4f} | {1e3 * s['stance_error_max_m']:.4f} mm | "
                            f"{1e3 * s['foot_slip_max_m']:.4f} mm | {s['u_max_rad_s']:.3f} rad/s |"), row
    m = sway("wrist_sway", "mujoco", solver="hqp")
    row = page_row(MEASUREMENTS, "run | peak ratio | stance error", "HQP, `--plant mujoco`")
    assert row.endswith(f"| {m['peak_ratio']:.4f} | {1e3 * m['stance_error_max_m']:.3f} mm | "
                        f"{1e3 * m['foot_slip_max_m']:.3f} mm | — |"), row


@pytest.mark.slow
def test_the_humanoids_figures_are_its_runs():
    """humanoid_reach's start, its fixed feet at the end, and the run without its CoM level."""
    s = task("humanoid_reach").summary()
    alone = task_variant("humanoid_reach", NO_COM)
    shown = [f"the right hand from {s['initial_error']['reach']:.2f} m away",
             f"the fixed-feet error\n{s['final_error']['feet']:.1e} m at the end".replace("e-0", "e-"),
             f"without the CoM level the hand gets there too ({1e3 * alone['final_error']['reach']:.2f} mm)"]
    for text in shown:
        assert flat(text) in flat(MEASUREMENTS), text


@pytest.mark.slow
def test_the_readmes_prose_figures_are_their_runs():
    """The README's figures in its prose that no table above holds: the sway's stance and slip,
    the humanoid without its CoM level, the wrist sway's stance, arm_obstacle without its
    collision task and under the closed form that ignores it."""
    s, wrist = sway(), sway("wrist_sway")
    alone = task_variant_run("humanoid_reach", NO_COM)
    data = alone.robot.model.createData()
    com = np.array([pin.centerOfMass(alone.robot.model, data, q)[:2] for q in alone.q])
    sc = load_any_scenario("arm_obstacle")
    ignored = run_tasks(wbc.load_robot(sc.robot), sc, "closed-form", ignore_inequalities=True).summary()
    assert s["stance_error_max_m"] < 0.02e-3 and "the stance error stays below 0.02 mm" in README
    shown = [f"the feet slip by {1e3 * s['foot_slip_max_m']:.3f} mm",
             f"({1e2 * np.linalg.norm(com - com[0], axis=1).max():.1f} cm without that\nlevel)",
             f"peak ratio {wrist['peak_ratio']:.4f}, stance\n{1e3 * wrist['stance_error_max_m']:.3f} mm",
             f"the closed form went {-1e3 * ignored['distance_min_m']:.0f} mm into the ball",
             f"−{-1e3 * task_variant('arm_obstacle', NO_COLLISION['arm_obstacle'])['distance_min_m']:.1f} mm without the task"]
    for text in shown:
        assert flat(text) in flat(README), text
    travel = np.abs(com - com[0]).max(axis=0)   # forward, sideways
    shown = f"the centre of mass moves\n{1e2 * travel[0]:.1f} cm forward and {1e2 * travel[1]:.1f} cm sideways"
    assert flat(shown) in flat(MEASUREMENTS), shown


@pytest.mark.slow
def test_the_cross_check_figures_are_wbc_compare():
    """`wbc compare`'s lockstep and free-run differences on the default sway and on sway_limits
    (its bounds dropped for the closed form: every one is inactive there)."""
    from wbc.app.compare import compare

    robot = wbc.load_robot("titan8")
    sway_ = compare(robot, load_scenario("sway_horizontal")).summary
    limits = compare(robot, load_scenario("sway_limits"), ignore_inequalities=True).summary
    shown = [f"lockstep max |u_analytic − u_hqp| = {sway_['lockstep_u_diff_max_rad_s']:.1e} rad/s on `sway_horizontal`",
             f"and {limits['lockstep_u_diff_max_rad_s']:.1e} rad/s on\n`sway_limits` (every bound inactive",
             f"free runs\ndiffer by {sway_['trajectory_joint_diff_max_rad']:.1e} / {limits['trajectory_joint_diff_max_rad']:.1e} "
             "rad in the joints",
             f"Fixed feet against distances in lockstep: {sway_['fixed_vs_distance_u_diff_max_rad_s']:.1e} rad/s"]
    for text in shown:
        assert flat(text) in flat(MEASUREMENTS), text


@pytest.mark.slow
def test_the_mujoco_tables_rows_of_several_runs_are_their_runs():
    """The rows of the shipped scenarios on MuJoCo that carry several runs: sway_noisy by both
    solvers, the four fed-forward sways, the miscalibrated rig's fixed model by both solvers."""
    row = page_row(MEASUREMENTS, "scenario | peak ratio kinematic → MuJoCo", "`sway_noisy`")
    k, m = [sway("sway_noisy", solver=s) for s in ("analytic", "hqp")], [sway("sway_noisy", "mujoco", solver=s)
                                                                       for s in ("analytic", "hqp")]
    assert row.startswith(f"| `sway_noisy` | {k[0]['peak_ratio']:.4f} / {k[1]['peak_ratio']:.4f} → "
                          f"{m[0]['peak_ratio']:.4f} / {m[1]['peak_ratio']:.4f} | {1e3 * m[0]['stance_error_max_m']:.2f} / "
                          f"{1e3 * m[0]['foot_slip_max_m']:.2f} mm | {m[0]['friction_cone_max']:.2f} | passed |"), row
    names = ("sway_feedforward", "sway_vertical_feedforward", "yaw_rotation_feedforward", "sway_noisy_feedforward")
    k, m = [sway(n) for n in names], [sway(n, "mujoco") for n in names]
    row = page_row(MEASUREMENTS, "scenario | peak ratio kinematic → MuJoCo", "the `_feedforward` sways")
    stance, slip = (max(1e3 * s[key] for s in m) for key in ("stance_error_max_m", "foot_slip_max_m"))
    ratios = [", ".join(f"{s['peak_ratio']:.4f}" for s in runs) for runs in (k, m)]
    assert row == (f"| the `_feedforward` sways (horizontal, vertical, yaw, noisy) | {ratios[0]} → {ratios[1]} | "
                   f"≤ {stance:.2f} / {slip:.2f} mm | "
                   f"{max(s['friction_cone_max'] for s in m):.2f} | "
                   f"{'passed' if all(s['verdict']['passed'] for s in m) else 'failed'} |"), row
    k, m = [sway("sway_miscalibrated", solver=s) for s in ("analytic", "hqp")], [
        sway("sway_miscalibrated", "mujoco", solver=s) for s in ("analytic", "hqp")]
    row = page_row(MEASUREMENTS, "scenario | peak ratio kinematic → MuJoCo", "`sway_miscalibrated`")
    assert (f"| {k[0]['peak_ratio']:.4f} / {k[1]['peak_ratio']:.4f} → {m[0]['peak_ratio']:.4f} / "
            f"{m[1]['peak_ratio']:.4f} |") in row, row
