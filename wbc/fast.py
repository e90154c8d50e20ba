"""The compiled control step: the same law, tasks and solvers as the Python reference, in C++.

A step of eq. 14 written in numpy costs ~470 µs here, nearly all of it the per-call cost of
small numpy and Pinocchio calls (35-80 µs per small linear-algebra call). wbc._kernel
(wbc/kernel/src, C++ over Pinocchio's and Eigen's C++ APIs, bound with nanobind)
does the whole step in one call: the kinematic snapshot (wbc.kinematics), every task's rows
(wbc.tasks), and the solve: eq. 14, the recursive null space or the strict HQP cascade
(wbc.solvers). Its buffers are allocated once; the outputs are numpy views of them, overwritten
by the next step (copy what you keep).

The Python modules stay the readable reference: tests/test_kernel.py checks the kernel against
them on random states (to 1e-10), and the solvers fall back to them for what the kernel does not
do. What it does not do, with the reason `compile_controller` gives:
  - robots with joints other than one-DOF revolute ones (RX, RY, RZ, unaligned) on a free flyer;
  - the HQP on another backend than its own active-set solver (backend="proxsuite" or
    "qpsolvers:NAME", kept for comparison).

    ctl = compile_controller(robot, stack, HierarchicalQP(), n_points=3)
    ctl.set_references(x_d, l_d, footholds, dt)   # kept until changed
    ctl.sense(q, points)                          # snapshot at q, features in ctl.x_model
    ctl.solve(x)                                  # u in ctl.u (rad/s), reports in ctl.residual ...
    ctl.step(q, points, x)                        # both in one call
"""

from __future__ import annotations

import numpy as np

from . import _kernel
from .robot import Robot
from .errors import InputError
from .solvers import ClosedForm, HierarchicalQP, LevelReport, StackSolution
from .stack import Stack

JOINT_TYPES = {"JointModelFreeFlyer": _kernel.JointType.FreeFlyer, "JointModelRX": _kernel.JointType.RX,
               "JointModelRY": _kernel.JointType.RY, "JointModelRZ": _kernel.JointType.RZ,
               "JointModelRevoluteUnaligned": _kernel.JointType.RevoluteUnaligned}
STATUS = {_kernel.LevelStatus.Solved: "solved", _kernel.LevelStatus.Ignored: "ignored",
          _kernel.LevelStatus.Minimised: "minimised"}


class Unsupported(Exception):
    """The kernel cannot run this robot, stack or solver (the message says why)."""


def kernel_robot(robot: Robot) -> _kernel.Robot:
    """The kernel's copy of `robot` (built once per Robot object): the same Pinocchio model
    (joint by joint, in order, with each body's inertia), feet, legs, cameras and joint limits."""
    cached = robot.__dict__.get("_kernel_robot")
    if cached is not None:
        return cached
    model = robot.model
    joints = []
    for i in range(1, model.njoints):
        name = model.joints[i].shortname()
        if name not in JOINT_TYPES or (i == 1) != (name == "JointModelFreeFlyer"):
            raise Unsupported(f"joint {model.names[i]} is a {name}: the kernel takes one-DOF revolute joints "
                              "on a free-flyer base")
        axis = np.asarray(model.joints[i].extract().axis, float) if name == "JointModelRevoluteUnaligned" else np.zeros(3)
        M, I = model.jointPlacements[i], model.inertias[i]
        joints.append(_kernel.Joint(parent=int(model.parents[i]), type=JOINT_TYPES[name], axis=axis,
                                    rotation=M.rotation, translation=M.translation, mass=float(I.mass),
                                    lever=I.lever, inertia=I.inertia))
    feet = [_kernel.Foot(joint=int(model.frames[f].parentJoint), rotation=model.frames[f].placement.rotation,
                         translation=model.frames[f].placement.translation) for f in robot.foot_ids]
    cams = [_kernel.Camera(rotation=c.rotation, position=c.position, fx=c.intrinsics.fx, fy=c.intrinsics.fy,
                           cx=c.intrinsics.cx, cy=c.intrinsics.cy, width=float(c.intrinsics.width),
                           height=float(c.intrinsics.height)) for c in robot.cameras]
    kr = _kernel.make_robot(joints=joints, feet=feet, legs=[list(map(int, cols)) for cols in robot.leg_joints],
                            cameras=cams, lower=robot.joint_lower, upper=robot.joint_upper)
    robot.__dict__["_kernel_robot"] = kr
    return kr


def build_task(task, robot: Robot, n_points: int) -> _kernel.Task:
    """The compiled form of `task` (its builder's `build`), its flags checked against the builder's."""
    built = task.build(robot, n_points)
    if (built.is_constraint, built.is_objective) != (task.is_constraint, task.is_objective):
        raise AssertionError(f"task type {type(task).__name__}: the builder's flags (constraint "
                             f"{task.is_constraint}, objective {task.is_objective}) differ from its compiled form's")
    return built


class Controller:
    """One stack compiled for one robot and one solver; see the module doc."""

    def __init__(self, robot: Robot, stack: Stack, solver, n_points: int):
        kr = kernel_robot(robot)
        if isinstance(solver, HierarchicalQP):
            if solver.backend != "active-set":
                raise Unsupported(f"HQP backend '{solver.backend}': the kernel has its own active-set solver")
            kind, use_eq14, leg_rtol = _kernel.SolverKind.Hqp, False, 0.1
        elif isinstance(solver, ClosedForm):
            kind, use_eq14, leg_rtol = _kernel.SolverKind.ClosedForm, solver.use_eq14, solver.leg_singular_rtol
        else:
            raise Unsupported(f"solver {type(solver).__name__} has no compiled form")
        levels = [[build_task(t, robot, n_points) for t in lvl.tasks] for lvl in stack.levels]
        try:
            c = _kernel.Controller(robot=kr, levels=levels, solver=kind, n_points=n_points, use_eq14=use_eq14,
                                   rtol=solver.rtol, tol=solver.tol, leg_singular_rtol=leg_rtol)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        self._c = c
        self.robot, self.stack, self.solver = robot, stack, solver
        self._names = [lvl.name() for lvl in stack.levels]
        # the compiled calls themselves (no Python frame in between; a point behind a camera
        # raises CameraError, a wrong size ValueError):
        #   set_references(x_d (m) px, l_d (nC2) m, footholds (n, 3) m, dt s): kept until changed
        #   sense(q (nq), points (p, 3) m): the snapshot; features in x_model, distances in l
        #   solve(x (m) px, NaN: not measured): the tasks and the solve at the sensed state
        #   step(q, points, x): sense then solve
        # solve and step return None: the command is in the view u (rad/s).
        self.set_references, self.sense, self.solve, self.step = c.set_references, c.sense, c.solve, c.step
        # views of the kernel's output buffers (valid as long as this object lives)
        self.u, self.xdot, self.l, self.x_model = c.u, c.xdot, c.l, c.x_model
        self.residual, self.violation, self.active, self.met = c.residual, c.violation, c.active, c.met
        self.status, self.damped, self.certificate = c.status, c.damped, c.certificate
        self.equalities, self.inequalities = c.equalities, c.inequalities

    def solution(self) -> StackSolution:
        """The last step as a StackSolution (copies, with a LevelReport per level)."""
        reports = []
        n_features = self.x_model.size
        for i, (name, level) in enumerate(zip(self._names, self.stack.levels)):
            status = STATUS.get(_kernel.LevelStatus(int(self.status[i]))) or self._c.message(i)
            cert = tuple(float(v) for v in self.certificate[i]) if self.certificate[i, 4] > 0 else ()
            conflicts = tuple(level.tasks[t].row_name(r, self.robot, n_features) for t, r in self._c.conflicts(i))
            reports.append(LevelReport(i, name, int(self.equalities[i]), int(self.inequalities[i]),
                                       float(self.residual[i]), float(self.violation[i]), int(self.active[i]),
                                       bool(self.met[i]), status, conflicts, cert))
        return StackSolution(self.u.copy(), reports, tuple(np.flatnonzero(self.damped).tolist()))

    def snapshot(self) -> dict:
        """The last snapshot's arrays (copies; for tests)."""
        return self._c.snapshot()

    @property
    def form(self) -> str:
        """How the solve runs: "eq14", "recursive null space" or "hqp" (decided from the stack's flags)."""
        return {_kernel.Form.Eq14: "eq14", _kernel.Form.RecursiveNullSpace: "recursive null space",
                _kernel.Form.Hqp: "hqp"}[self._c.form]

    def level_rows(self, level: int, x: np.ndarray):
        """(A, b, C, d, unreachable) of level `level` at the sensed state for features x (copies)."""
        return self._c.level_rows(level, x)

    @property
    def ranks(self) -> tuple[int, int]:
        """(rank of J_lr, rank of J_xr N) of the last eq. 14 step; (-1, -1) for other solvers."""
        return self._c.ranks


def compile_controller(robot: Robot, stack: Stack, solver, n_points: int) -> Controller:
    """The compiled step of `solver` (ClosedForm or HierarchicalQP) on `stack`; raises
    Unsupported with the reason where the kernel cannot run it."""
    return Controller(robot, stack, solver, n_points)


class Chain:
    """The closed-chain step of wbc.sim.ClosedChain in the kernel: theta += u dt stopped at the
    joint limits, then the Kabsch fit of the base onto the footholds. Outputs are views."""

    def __init__(self, robot: Robot):
        self._c = c = _kernel.Chain(kernel_robot(robot))
        self.q, self.feet, self.at_limit = c.q, c.feet, c.at_limit

    def step(self, q: np.ndarray, u: np.ndarray, dt: float, footholds: np.ndarray) -> None:
        self._c.step(q, u, dt, footholds)
