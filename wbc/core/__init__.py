"""The control core: a robot, its tasks, their stack, and the compiled controller that steps it.

camera (intrinsics), robot (a Pinocchio model with feet and cameras, from a rig file),
kinematics (the kernel's kinematics for the world outside the law), task (a task, and tasks
composed into levels and stacks), tasks (the task types), stack_toml (stacks read from TOML),
state (State and Measurement, the one-call API's inputs; the closed chain's integration),
depth (target points from pixels), solvers/ (the closed form and the strict HQP's settings),
controller (the compiled controller, the one place a stack is stepped).

May import: wbc.base and the compiled kernel (wbc._kernel). Nothing here knows of scenarios,
plants or files other than rigs.
"""
