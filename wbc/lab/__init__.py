"""The simulated lab: the world the law runs in, what it measures, and what a run records.

scenario (an experiment's every number, from TOML, each section read by its own module below),
plant and mujoco_plant (the kinematic closed chain and MuJoCo's physics), sensing (the cameras'
noise, latency and outlier gate), render (rendered cameras and the feature detector), faults
(what the law's model gets wrong), motion (how the target moves), feedforward and estimation
(the image task's aids), aids (both around any control loop), sim (the control loop), log
(RunResult, run.npz, the summary), runfile (run.npz read as untrusted), verdict (a run against
its bounds).

May import: wbc.base and wbc.core.
"""
