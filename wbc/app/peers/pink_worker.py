"""pink's solve_ik: 4 foot frame tasks (position cost 1, orientation cost 0: pink has no
position-only task) + a base frame task, on proxqp (see wbc.app.peers)."""

import numpy as np
import pink
import pinocchio as pin
from pink.tasks import FrameTask
from protocol import read_setup, serve


def main():
    setup = read_setup()
    model = pin.buildModelFromXML(setup["urdf"], pin.JointModelFreeFlyer())
    data = model.createData()
    q = np.asarray(setup["q"])
    configuration = pink.Configuration(model, data, q)
    tasks = [FrameTask(foot, position_cost=1.0, orientation_cost=0.0) for foot in setup["feet"]]
    tasks.append(FrameTask(setup["base"], position_cost=1.0, orientation_cost=1.0))
    for task in tasks:
        task.set_target_from_configuration(configuration)

    def step():
        pink.solve_ik(pink.Configuration(model, data, q), tasks, 0.033, solver="proxqp")

    serve(step, "pink")


if __name__ == "__main__":
    main()
