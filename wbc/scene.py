"""The meshcat scene of a run: what the browser view and the static export draw.

Objects (paths under /meshcat): the robot's visual meshes (`robot/visuals/...`, placed by
Pinocchio's MeshcatVisualizer), the target plate and its points (`target/...`), each camera
as a frustum (`cameras/NAME`), the rays from each camera to the points (`rays/NAME_i`), the
initial foot positions (`footholds/i`), the support polygon (`support_polygon`) and the
centre of mass projected on the ground (`com`).

Nothing here talks to a server: commands are meshcat command dicts (``cmd.lower()``), sent
by wbc.server to live browsers or written by wbc.export into a self-contained HTML file.
"""

from __future__ import annotations

import contextlib
import io

import meshcat
import meshcat.geometry as g
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation, AnimationClip
from meshcat.commands import SetAnimation, SetTransform
from pinocchio.visualize import MeshcatVisualizer

from . import _kernel
from .kinematics import base_pose
from .robot import Robot

COLOURS = {
    "plate": 0xDDDDDD, "points": (0xE41A1C, 0x4DAF4A, 0x377EB8, 0xFF7F00, 0x984EA3, 0xA65628),
    "frustum": 0x00A0C0, "ray": 0xE6B800, "foothold": 0x222222, "polygon": 0x2CA02C, "com": 0xD62AD6,
}
FRUSTUM_DEPTH = 0.15  # m, how far each camera's drawn frustum reaches


class _Recorder:
    """Stands in for meshcat's ViewerWindow: keeps the commands instead of sending them."""

    def __init__(self):
        self.commands = []

    def send(self, command):
        self.commands.append(command)

    def take(self):
        out, self.commands = self.commands, []
        return out


def frustum_segments(K) -> np.ndarray:
    """Line segments (3, 2 * 8) of a camera's frustum, in its frame, FRUSTUM_DEPTH deep."""
    z = FRUSTUM_DEPTH
    corners = [np.array([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z])
               for u, v in ((0, 0), (K.width, 0), (K.width, K.height), (0, K.height))]
    seg = []
    for i, c in enumerate(corners):
        seg += [np.zeros(3), c, c, corners[(i + 1) % 4]]
    return np.array(seg, dtype=np.float32).T


def _decompose(M: np.ndarray):
    """(position, quaternion x y z w, scale) of an affine 4 x 4 matrix without shear."""
    scale = np.linalg.norm(M[:3, :3], axis=0)
    R = M[:3, :3] / scale
    return M[:3, 3].tolist(), pin.Quaternion(R).coeffs().tolist(), scale.tolist()


def _ray_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Affine map of the unit segment (0,0,0)-(1,0,0) onto the segment a-b (scaled along x)."""
    d = b - a
    length = max(np.linalg.norm(d), 1e-9)
    x = d / length
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    M = np.eye(4)
    M[:3, :3] = np.column_stack((x * length, y, np.cross(x, y)))
    M[:3, 3] = a
    return M


class RunScene:
    """Builds the scene of one robot and target, then the transforms of any state."""

    def __init__(self, robot: Robot, footholds: np.ndarray, n_points: int, plate_size=(0.25, 0.2)):
        self.robot = robot
        self.footholds = np.asarray(footholds, dtype=float)
        self.n_points = n_points
        self.plate_size = plate_size
        self._window = _Recorder()
        self._vis = meshcat.Visualizer(window=self._window)
        with contextlib.redirect_stdout(io.StringIO()):
            self._robot_viz = MeshcatVisualizer(robot.model, None, robot.visual_model)
            self._robot_viz.initViewer(viewer=self._vis)
        self._com_data = robot.model.createData()
        self._setup = self._build()

    def setup_commands(self) -> list[dict]:
        """set_object (and camera-view) commands for everything the scene draws."""
        return list(self._setup)

    def _build(self) -> list[dict]:
        self._robot_viz.loadViewerModel(rootNodeName="robot")
        v = self._vis
        w, h = self.plate_size
        v["target/plate"].set_object(g.Box([0.005, w, h]), g.MeshLambertMaterial(color=COLOURS["plate"]))
        for i in range(self.n_points):
            colour = COLOURS["points"][i % len(COLOURS["points"])]
            v[f"target/p{i}"].set_object(g.Sphere(0.012), g.MeshLambertMaterial(color=colour))
        line = g.LineBasicMaterial(color=COLOURS["ray"])
        for cam in self.robot.cameras:
            seg = frustum_segments(cam.intrinsics)
            v[f"cameras/{cam.name}"].set_object(
                g.LineSegments(g.PointsGeometry(seg), g.LineBasicMaterial(color=COLOURS["frustum"])))
            for i in range(self.n_points):
                v[f"rays/{cam.name}_{i}"].set_object(
                    g.LineSegments(g.PointsGeometry(np.array([[0, 1], [0, 0], [0, 0]], dtype=np.float32)), line))
        for i, f in enumerate(self.footholds):
            v[f"footholds/{i}"].set_object(g.Sphere(0.015), g.MeshLambertMaterial(color=COLOURS["foothold"]))
            v[f"footholds/{i}"].set_transform(pin.SE3(np.eye(3), f).homogeneous)
        N, hh = _kernel.support_polygon(np.ascontiguousarray(self.footholds[:, :2]))
        verts = self._polygon_vertices(N, hh)
        loop = np.vstack((verts, verts[:1]))
        pts = np.column_stack((loop, np.full(len(loop), self.footholds[:, 2].mean() + 0.002))).T
        v["support_polygon"].set_object(g.Line(g.PointsGeometry(pts.astype(np.float32)),
                                               g.LineBasicMaterial(color=COLOURS["polygon"], linewidth=3)))
        v["com"].set_object(g.Cylinder(0.004, 0.025), g.MeshLambertMaterial(color=COLOURS["com"]))
        # look at the robot and the target from the robot's left, above; the camera's position
        # is given in meshcat's y-up frame: (x, height, -y). meshcat's grid is hidden: the
        # footholds and the support polygon mark the ground.
        v["/Grid"].set_property("visible", False)
        v["/Cameras/default/rotated/<object>"].set_property("position", [0.9, 1.1, -2.3])
        return [c.lower() for c in self._window.take()]

    @staticmethod
    def _polygon_vertices(N, h) -> np.ndarray:
        """Vertices of the convex polygon N p >= h (consecutive edges meet at vertices)."""
        verts = []
        for k in range(len(h)):
            A = np.vstack((N[k - 1], N[k]))
            verts.append(np.linalg.solve(A, np.array([h[k - 1], h[k]])))
        return np.array(verts)

    # -- per state ------------------------------------------------------------------
    def state_commands(self, q: np.ndarray, targets: np.ndarray) -> list[dict]:
        """set_transform commands placing every moving object at configuration q."""
        return [SetTransform(M, meshcat.path.Path(("meshcat",)).append(path)).lower()
                for path, M in self.state_matrices(q, targets)]

    def state_matrices(self, q: np.ndarray, targets: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """(path below /meshcat, 4 x 4 matrix) of every moving object at configuration q."""
        self._robot_viz.display(q)
        out = [(c.path.lower().removeprefix("/meshcat/"), c.matrix) for c in self._window.take()]
        R, p = base_pose(q)
        # the plate faces the robot's start (its normal along the ground x axis), at the points' centre
        out.append(("target/plate", pin.SE3(np.eye(3), targets.mean(axis=0)).homogeneous))
        for i, t in enumerate(targets):
            out.append((f"target/p{i}", pin.SE3(np.eye(3), t).homogeneous))
        for cam in self.robot.cameras:
            Rc, pc = R @ cam.rotation, p + R @ cam.position
            out.append((f"cameras/{cam.name}", pin.SE3(Rc, pc).homogeneous))
            for i, t in enumerate(targets):
                out.append((f"rays/{cam.name}_{i}", _ray_matrix(pc, t)))
        com = pin.centerOfMass(self.robot.model, self._com_data, q)
        upright = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # meshcat cylinders run along y
        ground = np.array([com[0], com[1], self.footholds[:, 2].mean() + 0.004])
        out.append(("com", pin.SE3(upright, ground).homogeneous))
        return out

    def animation(self, qs: np.ndarray, targets: np.ndarray, dt: float) -> dict:
        """A set_animation command replaying the states qs[k] (one per dt), paused at t = 0."""
        fps = 1.0 / dt
        anim = Animation(default_framerate=fps)
        for k, (q, tg) in enumerate(zip(qs, targets)):
            for path, M in self.state_matrices(q, tg):
                key = meshcat.path.Path(("meshcat",)).append(path)
                clip = anim.clips.setdefault(key, AnimationClip(fps=fps))
                position, quaternion, scale = _decompose(M)
                clip.set_property(k, "position", "vector3", position)
                clip.set_property(k, "quaternion", "quaternion", quaternion)
                clip.set_property(k, "scale", "vector3", scale)
        return SetAnimation(anim, play=False, repetitions=1).lower()
