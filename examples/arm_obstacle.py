"""An arm among obstacles, in a loop of one's own: example-robot-data's panda_collision (its
capsules and spheres, the pairs its SRDF leaves) next to a ball and a table top, its hand sent
past the ball. The joint limits and collision avoidance (one strict row per pair closer than
5 cm) sit above the reach; each step's report names the closest pairs.

    python examples/arm_obstacle.py
"""

import numpy as np

import wbc
from wbc.core.kinematics import collision_distances, collision_pairs
from wbc.core.tasks import CollisionAvoidance, FrameTask, JointPositionLimits, JointVelocityLimits, Regularization

robot = wbc.load_robot("example-robot-data:panda_collision").with_obstacles([
    dict(name="ball", shape="sphere", radius=0.08, position=(0.36, 0.2, 0.6)),
    dict(name="table", shape="box", size=(0.6, 0.8, 0.04), position=(0.5, 0.0, 0.1)),
])
print(f"{robot}, {len(collision_pairs(robot))} pairs watched")
stack = (FrameTask(name="hand", frame="panda_hand", position=np.array([0.36, 0.4, 0.64]), gain=4.0)
         / Regularization(name="rest", space="joints")) << (
    JointPositionLimits(name="limits") + JointVelocityLimits(name="speed")
    + CollisionAvoidance(name="collision", influence=0.05, safety=0.005, damping=0.5))
controller = wbc.Controller(robot, stack, "hqp", dt=0.01)
state = wbc.State.standing(robot)
closest = np.inf
for k in range(300):                                   # 3 s at 100 Hz
    step = controller.step(state)
    if k == 60:
        print(step.levels[0].line())                   # names the close pairs with their distances
    state.integrate(step.u, 0.01)
    closest = min(closest, collision_distances(robot, state.q).min())

hand = step.levels[1]
print(f"closest pair over the run: {closest * 1e3:.3f} mm (kept at 5 mm); {hand.name} "
      f"{'met' if hand.met else 'not met'}")
