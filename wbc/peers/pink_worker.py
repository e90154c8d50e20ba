"""pink's solve_ik: 4 foot frame tasks (position cost 1, orientation cost 0: pink has no
position-only task) + a base frame task, on proxqp (see wbc.peers)."""

import json
import sys
import time

import numpy as np
import pinocchio as pin
import pink
from pink.tasks import FrameTask


def main():
    setup = json.loads(sys.stdin.readline())
    model = pin.buildModelFromXML(setup["urdf"], pin.JointModelFreeFlyer())
    data = model.createData()
    q = np.asarray(setup["q"])
    configuration = pink.Configuration(model, data, q)
    tasks = [FrameTask(foot, position_cost=1.0, orientation_cost=0.0) for foot in setup["feet"]]
    tasks.append(FrameTask(setup["base"], position_cost=1.0, orientation_cost=1.0))
    for task in tasks:
        task.set_target_from_configuration(configuration)
    print(json.dumps({"ready": pink.__name__}), flush=True)
    for line in sys.stdin:
        msg = json.loads(line)
        if msg.get("quit"):
            return
        times = []
        for _ in range(msg["calls"]):
            tic = time.perf_counter_ns()
            configuration = pink.Configuration(model, data, q)
            pink.solve_ik(configuration, tasks, 0.033, solver="proxqp")
            times.append((time.perf_counter_ns() - tic) / 1e3)
        print(json.dumps(times), flush=True)


if __name__ == "__main__":
    main()
