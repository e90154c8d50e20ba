"""pink's solve_ik on the arm reach (see wbc.app.peers): a position-only frame task (orientation
cost 0) with gain K dt (pink corrects that share of the error per step: wbc's exponential rate K),
a posture task of weight 1e-3 as the rest, the configuration and velocity limits (pink's default
limits), and the self-collision barrier on the same pairs with d_min = d_s; proxqp."""

import numpy as np
import pink
import pinocchio as pin
from pink.barriers import SelfCollisionBarrier
from pink.tasks import FrameTask, PostureTask
from protocol import read_setup, serve


def main():
    setup = read_setup()
    model = pin.buildModelFromXML(setup["urdf"])
    geom = pin.buildGeomFromUrdfString(model, setup["urdf"], pin.GeometryType.COLLISION)
    index = {o.name: k for k, o in enumerate(geom.geometryObjects)}
    for a, b in setup["pairs"]:
        geom.addCollisionPair(pin.CollisionPair(index[a], index[b]))
    q0, dt = np.asarray(setup["q"]), setup["dt"]
    reach = FrameTask(setup["frame"], position_cost=1.0, orientation_cost=0.0, gain=setup["gain"] * dt)
    reach.set_target(pin.SE3(np.eye(3), np.asarray(setup["target"])))
    posture = PostureTask(cost=1e-3)
    posture.set_target(q0)
    # gain 10: with the default gain 1 the QP turns infeasible at step 149 (measured: docs/measurements.md)
    barrier = SelfCollisionBarrier(n_collision_pairs=len(geom.collisionPairs), d_min=setup["safety"], gain=10.0)
    state = {}

    def reset():
        state["c"] = pink.Configuration(model, model.createData(), q0.copy(), collision_model=geom,
                                        collision_data=pin.GeometryData(geom))

    def step():
        c = state["c"]
        v = pink.solve_ik(c, [reach, posture], dt, solver="proxqp", barriers=[barrier], safety_break=False)
        c.integrate_inplace(v, dt)

    reset()
    serve(step, "pink", (reset, step, lambda: state["c"].q.tolist()))


if __name__ == "__main__":
    main()
