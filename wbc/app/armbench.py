"""`wbc bench`'s arm reach: wbc's HQP, pink, placo and mink on their own kind of problem, the same run.

The problem: example-robot-data's panda_collision URDF as it is (its <collision> cylinders and
spheres: 39 shapes), the pairs its SRDF leaves (less those touching at the start: 242 pairs),
from the neutral configuration (joint 4 at -pi/2) the hand servoed to a point near the robot's own base (0.15, 0, 0.25) m at the
exponential rate K = 2 1/s under the joint position and velocity limits, every pair kept at
d_s = 5 mm (influence d_i = 5 cm), 300 steps of 10 ms. Each solver in its own way:

- wbc: collision_avoidance (the velocity damper, xi = 0.5 m/s) + limits strictly above the reach,
  a joint regularisation below; Controller.step + State.integrate;
- pink (wbc.app.peers.arm_pink_worker): solve_ik with a position-only frame task of gain K dt, a
  posture task of cost 1e-3, its default limits and SelfCollisionBarrier(d_min = d_s, gain 10);
- placo (wbc.app.peers.arm_placo_worker): a soft position task moved to K dt of the error each
  step, joint and velocity limits, its hard self-collision constraint (margin d_s, trigger d_i);
- mink (wbc.app.peers.arm_mink_worker): the same URDF through MuJoCo's own importer, a
  position-only frame task of gain K dt, a posture task, its configuration and velocity limits
  and CollisionAvoidanceLimit on the same geometry pairs (d_s, d_i); DAQP.

Per solver: the median step time (us, over `repeats` runs, alternated), the hand's distance to
the target after the run (m) and the least distance any pair reached (m), both measured here on
the configurations each solver produced (the kernel's distances: the same shapes for all).
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..core.controller import Controller
from ..core.kinematics import collision_distances, collision_pairs
from ..core.robot import Robot, load_collision, load_urdf, robot_from_model
from ..core.state import State
from ..core.tasks import CollisionAvoidance, FrameTask, JointPositionLimits, JointVelocityLimits, Regularization
from .bench import peer_versions

TARGET = (0.15, 0.0, 0.25)   # m: near the base, where the unguarded reach runs the hand into link 1
GAIN, DT, STEPS = 2.0, 0.01, 300
SAFETY, INFLUENCE, DAMPING = 0.005, 0.05, 0.5
FRAME = "panda_hand"
# mink's environment (pink's and placo's are wbc.app.bench.PEERS'): pinned, as the others
MINK_PACKAGES = ["mink==1.3.0", "qpsolvers[daqp]==4.13.0"]
WBC_ARM = "wbc HQP (panda arm reach)"
ARM_PEERS = {"pink solve_ik (panda arm reach)": ("pink", "arm_pink_worker.py"),
             "placo KinematicsSolver (panda arm reach)": ("placo", "arm_placo_worker.py"),
             "mink solve_ik (panda arm reach)": ("mink", "arm_mink_worker.py")}
SETTINGS = {   # what each candidate is given (the module doc), as the report states it
    WBC_ARM: "limits and collisions strictly above the reach; a joint regularisation, no posture task",
    "pink solve_ik (panda arm reach)": "SelfCollisionBarrier, gain 10 (at 1 its QP turns infeasible at step 149); "
                                       "a posture task, cost 1e-3",
    "placo KinematicsSolver (panda arm reach)": "a hard self-collision constraint; no posture task",
    "mink solve_ik (panda arm reach)": "CollisionAvoidanceLimit at its default gain, on MuJoCo's import of the URDF; "
                                       "a posture task, cost 1e-3",
}


def arm_robot() -> tuple[Robot, str]:
    """panda_collision from its URDF as it is (no capsules) with its SRDF, at Pinocchio's neutral
    configuration moved into the limits (joint 4 at -pi/2: robot_from_model), and
    the URDF's text with its mesh paths made absolute (for the peers)."""
    from example_robot_data.robots_loader import ROBOTS

    loader = ROBOTS["panda_collision"]()
    path, root = Path(loader.df_path), Path(loader.model_path)
    model, visual = load_urdf(path, [root.parent.parent], floating=False)
    srdf = os.path.join(loader.model_path, loader.path, loader.srdf_subpath, loader.srdf_filename)
    robot = robot_from_model(model, "panda_collision (URDF shapes)", visual, source=str(path),
                             collision_model=load_collision(model, path, [root.parent.parent]), srdf=srdf)
    urdf = path.read_text().replace("package://example-robot-data/robots/", str(root) + "/")
    return robot, urdf


def wbc_run(robot: Robot) -> tuple[list[float], np.ndarray, None]:
    stack = (FrameTask(name="reach", frame=FRAME, position=np.array(TARGET), gain=GAIN)
             / Regularization(name="rest", space="joints")) << (
        JointPositionLimits(name="limits") + JointVelocityLimits(name="speed")
        + CollisionAvoidance(name="self", influence=INFLUENCE, safety=SAFETY, damping=DAMPING))
    c = Controller(robot, stack, "hqp", dt=DT)
    state = State.standing(robot)
    times, qs = [], [state.q.copy()]
    for _ in range(STEPS):
        tic = time.perf_counter_ns()
        state.integrate(c.step(state).u, DT)
        times.append((time.perf_counter_ns() - tic) / 1e3)
        qs.append(state.q.copy())
    return times, np.array(qs), None


class ArmWorker:
    """A peer's worker process on the arm reach (wbc.app.peers.protocol: {"run": N})."""

    def __init__(self, python: Path, script: str, setup: dict):
        self.proc = subprocess.Popen([str(python), str(Path(__file__).parent / "peers" / script)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        self._send(setup)
        if not self.proc.stdout.readline().startswith("{"):
            raise RuntimeError(f"peer {script} did not start")

    def _send(self, msg) -> None:
        self.proc.stdin.write(json.dumps(msg) + "\n")
        self.proc.stdin.flush()

    def run(self) -> tuple[list[float], np.ndarray, str | None]:
        self._send({"run": STEPS})
        out = json.loads(self.proc.stdout.readline())
        return out["times"], np.array(out["q"]), out["failure"]

    def close(self) -> None:
        if self.proc.poll() is None:
            self._send({"quit": True})
            self.proc.wait(timeout=10)


def figures(robot: Robot, qs: np.ndarray) -> dict:
    """The hand's final distance to the target and the least pair distance over the run (m)."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, qs[-1])
    reach = float(np.linalg.norm(data.oMf[model.getFrameId(FRAME)].translation - np.array(TARGET)))
    closest = min(float(collision_distances(robot, q).min()) for q in qs)
    return {"reach_error_m": reach, "distance_min_m": closest}


def arm_reach(peer_pythons: dict[str, Path], repeats: int = 3) -> dict:
    """Each solver's figures (module doc), `repeats` runs each, alternated; `peer_pythons`: the
    peers' interpreters by ARM_PEERS label (none: wbc alone)."""
    robot, urdf = arm_robot()
    pairs = collision_pairs(robot)
    setup = {"urdf": urdf, "q": robot.q_neutral.tolist(), "frame": FRAME, "target": list(TARGET),
             "pairs": [p.split(" - ") for p in pairs], "dt": DT, "gain": GAIN, "safety": SAFETY,
             "influence": INFLUENCE, "joints": list(robot.joint_names), "velocity": robot.velocity_limit.tolist()}
    workers = {label: ArmWorker(python, ARM_PEERS[label][1], setup) for label, python in peer_pythons.items()}
    runners = {WBC_ARM: lambda: wbc_run(robot), **{k: w.run for k, w in workers.items()}}
    times = {label: [] for label in runners}
    last, failures = {}, {}
    try:
        for _ in range(repeats):
            for label, fn in runners.items():
                t, qs, failure = fn()
                times[label] += t
                last[label] = qs
                if failure:
                    failures[label] = failure
    finally:
        for w in workers.values():
            w.close()
    out = {}
    for label in runners:
        t = np.asarray(times[label])
        out[label] = {"median_us": float(np.median(t)), "p10_us": float(np.percentile(t, 10)),
                      "p90_us": float(np.percentile(t, 90)), "steps": len(last[label]) - 1, "runs": repeats,
                      "pairs": len(pairs), "failure": failures.get(label), "settings": SETTINGS[label],
                      **figures(robot, last[label])}
    for label, python in peer_pythons.items():
        out[label]["versions"] = peer_versions(python)
        out[label]["wbc_step_ratio"] = out[WBC_ARM]["median_us"] / out[label]["median_us"]
    return out
