"""mink's solve_ik on the arm reach (see wbc.app.peers): the URDF loaded by MuJoCo's own importer
(its <visual> elements dropped: MuJoCo reads no .dae; fixed links kept as bodies), a
position-only frame task on the hand's body with gain K dt, a posture task of cost 1e-3, the
configuration and velocity limits, and CollisionAvoidanceLimit on the same geometry pairs
(minimum distance d_s, detection distance d_i); DAQP."""

import re

import mink
import mujoco
import numpy as np
from protocol import read_setup, serve


def geom_ids(model, names):
    """MuJoCo's geom ids of Pinocchio's collision objects named LINK_INDEX: the INDEX-th geom of
    body LINK (both importers keep a link's <collision> elements in the file's order)."""
    by_body = {}
    for g in range(model.ngeom):
        by_body.setdefault(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g]), []).append(g)
    out = []
    for name in names:
        link, index = name.rsplit("_", 1)
        out.append(by_body[link][int(index)])
    return out


def main():
    setup = read_setup()
    urdf = re.sub(r"<visual>.*?</visual>", "", setup["urdf"], flags=re.S)
    urdf = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler fusestatic="false"/></mujoco>', urdf, count=1)
    model = mujoco.MjModel.from_xml_string(urdf)
    q0, dt = np.asarray(setup["q"]), setup["dt"]
    pairs = [(geom_ids(model, [a]), geom_ids(model, [b])) for a, b in setup["pairs"]]
    reach = mink.FrameTask(setup["frame"], "body", position_cost=1.0, orientation_cost=0.0, gain=setup["gain"] * dt)
    target = np.eye(4)
    target[:3, 3] = setup["target"]
    reach.set_target(mink.SE3.from_matrix(target))
    posture = mink.PostureTask(model, cost=1e-3)
    limits = [mink.ConfigurationLimit(model),
              mink.VelocityLimit(model, dict(zip(setup["joints"], setup["velocity"]))),
              mink.CollisionAvoidanceLimit(model, pairs, minimum_distance_from_collisions=setup["safety"],
                                           collision_detection_distance=setup["influence"])]
    state = {}

    def reset():
        state["c"] = mink.Configuration(model, q0.copy())
        posture.set_target(q0)

    def step():
        c = state["c"]
        v = mink.solve_ik(c, [reach, posture], dt, solver="daqp", limits=limits)
        c.integrate_inplace(v, dt)

    reset()
    serve(step, "mink", (reset, step, lambda: state["c"].q.tolist()))


if __name__ == "__main__":
    main()
