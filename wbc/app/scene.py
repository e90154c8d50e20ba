"""The meshcat scene of a run: what the browser view and the static export draw.

Objects (paths under /meshcat): the robot's visual meshes (`robot/visuals/...`, placed by
Pinocchio's MeshcatVisualizer), the target plate and its points (`target/...`), each camera
as a frustum (`cameras/NAME`), the rays from each camera to the points (`rays/NAME_i`), the
initial foot positions (`footholds/i`), the support polygon (`support_polygon`), the
centre of mass projected on the ground (`com`) and each foot's contact force as an arrow from
the foot (`forces/i`: FORCE_SCALE m per the robot's weight; none on the kinematic plant).
Rendered camera images (wbc.lab.render) ride on some steps as PNG data URLs (`frames`).

Nothing here talks to a server: commands are meshcat command dicts (``cmd.lower()``), sent
by wbc.app.server to live browsers or written by wbc.app.export into a self-contained HTML file.
"""

from __future__ import annotations

import base64
import contextlib
import functools
import io
import os
from xml.etree import ElementTree

import meshcat
import meshcat.geometry as g
import numpy as np
import pinocchio as pin
from meshcat.commands import SetTransform
from pinocchio.visualize import MeshcatVisualizer

from .. import _kernel
from ..core.kinematics import Kinematics
from ..core.robot import Robot

COLOURS = {
    "plate": 0xDDDDDD, "points": (0xE41A1C, 0x4DAF4A, 0x377EB8, 0xFF7F00, 0x984EA3, 0xA65628),
    "frustum": 0x00A0C0, "ray": 0xE6B800, "foothold": 0x222222, "polygon": 0x2CA02C, "com": 0xD62AD6,
    "force": 0xFF4500, "obstacle": 0x8C6D46, "goal": 0x17BECF,
}
PLANE_SIDE = 2.0   # m, the square drawn for a plane obstacle
FRUSTUM_DEPTH = 0.15  # m, how far each camera's drawn frustum reaches
FORCE_SCALE = 0.5     # m of arrow per the robot's weight m g
GRAVITY = 9.81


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


MAX_MESH_BYTES = 16 << 20   # the meshes a scene sends (and a recording holds): heavier files become boxes


@functools.lru_cache(maxsize=256)
def viewer_can_draw(mesh_path: str) -> bool:
    """Whether meshcat's viewer draws this mesh file. Its COLLADA loader merges a file's
    geometries into one, which fails (nothing drawn, then a page error) when some carry texture
    coordinates and others do not (anymal's base): such a file is refused here."""
    if not mesh_path.lower().endswith(".dae"):
        return True
    try:
        root = ElementTree.parse(mesh_path).getroot()
    except (OSError, ElementTree.ParseError):
        return False
    kinds = {"triangles", "polylist", "polygons", "tristrips", "trifans", "lines", "linestrips"}
    with_uv = {any(i.tag.endswith("input") and i.get("semantic") == "TEXCOORD" for i in prim)
               for prim in root.iter() if prim.tag.rsplit("}", 1)[-1] in kinds}
    return len(with_uv) <= 1


def drawable_visuals(visual: pin.GeometryModel) -> tuple[pin.GeometryModel, list[str]]:
    """The visual model as the viewer will draw it, and the names of the objects replaced: a mesh
    the viewer cannot draw (viewer_can_draw), and the heaviest mesh files (all their objects)
    while the meshes together pass MAX_MESH_BYTES, become their bounding boxes (same link,
    placement and colour)."""
    import coal

    out = pin.GeometryModel()
    files: dict[str, int] = {}   # each object sends its mesh: a file's bytes times its objects
    for g in visual.geometryObjects:
        if g.meshPath and os.path.isfile(g.meshPath):
            files[g.meshPath] = files.get(g.meshPath, 0) + os.path.getsize(g.meshPath)
    boxed = {f for f in files if not viewer_can_draw(f)}
    total = sum(n for f, n in files.items() if f not in boxed)
    for f in sorted(files, key=files.get, reverse=True):   # the heaviest files first, whole
        if total <= MAX_MESH_BYTES:
            break
        if f not in boxed:
            boxed.add(f)
            total -= files[f]
    replace = []
    for g in visual.geometryObjects:
        if g.meshPath in boxed:
            g.geometry.computeLocalAABB()
            lo, hi = g.geometry.aabb_local.min_, g.geometry.aabb_local.max_
            box = pin.GeometryObject(g.name, g.parentJoint, g.parentFrame,
                                     g.placement * pin.SE3(np.eye(3), (lo + hi) / 2), coal.Box(*(hi - lo)))
            box.meshColor = g.meshColor
            out.addGeometryObject(box)
            replace.append(g.name)
        else:
            out.addGeometryObject(g)
    return out, replace


class RunScene:
    """Builds the scene of one robot and target, then the transforms of any state. A robot
    without feet (an arm) gets no footholds, support polygon, centre of mass or forces; without
    target points no plate; `goals` (name, position m) are marked where a task servoes a frame to;
    the robot's obstacles (wbc.core.collision) are drawn where they stand (`obstacles/NAME`)."""

    def __init__(self, robot: Robot, footholds: np.ndarray, n_points: int, plate_size=(0.25, 0.2), goals=()):
        self.robot = robot
        self.footholds = np.asarray(footholds, dtype=float).reshape(-1, 3)
        self.n_points = n_points
        self.plate_size = plate_size
        self.goals = tuple((name, np.asarray(p, float)) for name, p in goals)
        self._window = _Recorder()
        self._vis = meshcat.Visualizer(window=self._window)
        visuals, self.replaced = drawable_visuals(robot.visual_model)
        with contextlib.redirect_stdout(io.StringIO()):
            self._robot_viz = MeshcatVisualizer(robot.model, None, visuals)
            self._robot_viz.initViewer(viewer=self._vis)
        self._com_data = robot.model.createData()
        self._feet = Kinematics(robot, 0)
        self.weight = pin.computeTotalMass(robot.model) * GRAVITY
        self._moving: list[str] | None = None
        self._setup = self._build()

    def setup_commands(self) -> list[dict]:
        """set_object (and camera-view) commands for everything the scene draws."""
        return list(self._setup)

    def _build(self) -> list[dict]:
        self._robot_viz.loadViewerModel(rootNodeName="robot")
        v = self._vis
        for ob in self.robot.obstacles:
            draw_obstacle(v[f"obstacles/{ob.name}"], ob)
        for name, p in self.goals:
            v[f"goals/{name}"].set_object(g.Sphere(0.01), g.MeshLambertMaterial(color=COLOURS["goal"]))
            v[f"goals/{name}"].set_transform(pin.SE3(np.eye(3), p).homogeneous)
        if self.n_feet >= 3:
            self._feet_objects(v)
        v["/Grid"].set_property("visible", self.n_feet < 3)   # the footholds and polygon mark a legged robot's ground
        if self.n_points == 0:
            v["/Cameras/default/rotated/<object>"].set_property("position", [1.4, 1.0, -1.6])
            return [c.lower() for c in self._window.take()]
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
        # look at the robot and the target from the robot's left, above; the camera's position
        # is given in meshcat's y-up frame: (x, height, -y)
        v["/Cameras/default/rotated/<object>"].set_property("position", [0.9, 1.1, -2.3])
        return [c.lower() for c in self._window.take()]

    @property
    def n_feet(self) -> int:
        return self.robot.n_feet

    def _feet_objects(self, v) -> None:
        """The footholds, the support polygon, the centre of mass and the force arrows."""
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
        for i in range(self.robot.n_feet):   # unit length along y, scaled by each step's matrix
            v[f"forces/{i}"].set_object(g.Cylinder(1.0, 0.006), g.MeshLambertMaterial(color=COLOURS["force"]))

    @staticmethod
    def _polygon_vertices(N, h) -> np.ndarray:
        """Vertices of the convex polygon N p >= h (consecutive edges meet at vertices)."""
        verts = []
        for k in range(len(h)):
            A = np.vstack((N[k - 1], N[k]))
            verts.append(np.linalg.solve(A, np.array([h[k - 1], h[k]])))
        return np.array(verts)

    # -- per state ------------------------------------------------------------------
    def state_commands(self, q: np.ndarray, targets: np.ndarray, forces: np.ndarray | None = None) -> list[dict]:
        """set_transform commands placing every moving object at configuration q."""
        return [SetTransform(M, meshcat.path.Path(("meshcat",)).append(path)).lower()
                for path, M in self.state_matrices(q, targets, forces)]

    def _arrow(self, foot: np.ndarray, f: np.ndarray) -> np.ndarray:
        """The matrix of a force arrow: meshcat's unit cylinder (along y, centred) turned onto f,
        stretched to FORCE_SCALE |f| / (m g) and set on the foot; shrunk to nothing for f = 0."""
        n = float(np.linalg.norm(f))
        if not n > 1e-9 * self.weight:
            return np.diag([1e-9, 1e-9, 1e-9, 1.0])
        d = f / n
        a = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 0.0, 1.0])
        a /= np.linalg.norm(a)
        length = FORCE_SCALE * n / self.weight
        M = np.eye(4)
        M[:3, :3] = np.column_stack((a, d * length, np.cross(a, d)))
        M[:3, 3] = foot + 0.5 * length * d
        return M

    def state_matrices(self, q: np.ndarray, targets: np.ndarray,
                       forces: np.ndarray | None = None) -> list[tuple[str, np.ndarray]]:
        """(path below /meshcat, 4 x 4 matrix) of every moving object at configuration q, with the
        feet's contact forces (n, 3) N (None: no arrows)."""
        self._robot_viz.display(q)
        out = [(c.path.lower().removeprefix("/meshcat/"), c.matrix) for c in self._window.take()]
        if self.n_feet < 3:   # an arm: only its links move
            return out
        # the plate faces the robot's start (its normal along the ground x axis), at the points' centre
        if self.n_points:
            out.append(("target/plate", pin.SE3(np.eye(3), targets.mean(axis=0)).homogeneous))
        for i, t in enumerate(targets):
            out.append((f"target/p{i}", pin.SE3(np.eye(3), t).homogeneous))
        poses = self.robot.camera_poses(q) if self.n_points else ()   # (no target: no frustum drawn)
        for cam, M in zip(self.robot.cameras, poses):
            out.append((f"cameras/{cam.name}", M.homogeneous))
            for i, t in enumerate(targets):
                out.append((f"rays/{cam.name}_{i}", _ray_matrix(M.translation, t)))
        com = pin.centerOfMass(self.robot.model, self._com_data, q)
        upright = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # meshcat cylinders run along y
        ground = np.array([com[0], com[1], self.footholds[:, 2].mean() + 0.004])
        out.append(("com", pin.SE3(upright, ground).homogeneous))
        feet = self._feet.feet_world(q)
        for i in range(self.robot.n_feet):
            out.append((f"forces/{i}", self._arrow(feet[i], np.zeros(3) if forces is None else forces[i])))
        return out

    # -- the run's messages (viz/wbc.js): the same for the live view and the recording ---------
    def meta_message(self, scenario, solver: str, x_d: np.ndarray) -> dict:
        """The run's header: names, timing, cameras, desired features and the moving objects."""
        if self._moving is None:
            self._moving = [path for path, _ in self.state_matrices(self.robot.q_neutral, np.zeros((self.n_points, 3)))]
        return {"type": "meta", "robot": self.robot.name, "scenario": scenario.name, "solver": solver,
                "dt": scenario.dt, "duration": scenario.steps * scenario.dt, "n_points": self.n_points,
                "cameras": [{"name": c.name, "width": c.intrinsics.width, "height": c.intrinsics.height}
                            for c in self.robot.cameras],
                "camera_label": self.robot.cameras[0].name if self.robot.cameras else "", "x_d": _finite(x_d),
                "scene_commands": len({(c["type"], c.get("path", ""), c.get("property", "")) for c in self._setup}),
                "moving": ["/meshcat/" + path for path in self._moving]}

    def task_meta_message(self, scenario, solver: str, first: str | None) -> dict:
        """A task scenario's run header (wbc.lab.taskrun): its two curves are the first servo
        task's error (`first`, mm) and the closest pair's distance (mm)."""
        meta = self.meta_message(scenario, solver, np.zeros(0))
        meta["curve"] = {"label": f"error of {first} and the closest pair's distance [mm]" if first else
                         "the closest pair's distance [mm]", "unit": "mm",
                         "legend": [f"{first} error" if first else "(no servo task)", "closest pair"]}
        return meta

    def task_step_message(self, k: int, t: float, q: np.ndarray, e: float, e2: float) -> dict:
        """Step k of a task scenario's run (wbc.lab.taskrun): the two curves' values (the
        header's `curve` names them) and the moving objects' matrices."""
        flat = np.concatenate([M.T.ravel() for _, M in self.state_matrices(q, np.zeros((0, 3)))]).round(MATRIX_DECIMALS)
        return {"type": "step", "k": int(k), "t": float(t), "x": [], "e": _finite(e), "e_still": _finite(e2),
                "m": flat.tolist()}

    def step_message(self, k: int, t: float, q: np.ndarray, x: np.ndarray, targets: np.ndarray,
                     x_d: np.ndarray, x_still: np.ndarray, forces: np.ndarray | None = None,
                     images: np.ndarray | None = None) -> dict:
        """Step k at t (s): the features x (px), point 1's error with the controller and still,
        and the moving objects' matrices (column-major, in meta's `moving` order); with the
        contact forces (n, 3) N, their arrows; with the rendered images (cameras, h, w, 3) uint8,
        each camera's as a PNG data URL (`frames`)."""
        mats = [M for _, M in self.state_matrices(q, targets, forces)]
        flat = np.concatenate([M.T.ravel() for M in mats]).round(MATRIX_DECIMALS)
        msg = {"type": "step", "k": int(k), "t": float(t), "x": _finite(x),
               "e": _finite(np.linalg.norm(x[:2] - x_d[:2])), "e_still": _finite(np.linalg.norm(x_still[:2] - x_d[:2])),
               "m": flat.tolist()}
        if images is not None:
            msg["frames"] = [png_data_url(im) for im in images]
        return msg


def task_scene(robot: Robot, scenario) -> "RunScene":
    """The scene of a task scenario's run: the robot (with its obstacles; a legged one's footholds
    where it stands), a goal marked at each frame task's target position, no target points."""
    goals = [(t.name, t.position) for t in scenario.stack.tasks
             if getattr(t, "kind", "") == "frame_task" and getattr(t, "position", None) is not None]
    return RunScene(robot, Kinematics(robot, 0).feet_world(robot.q_neutral), 0, goals=goals)


def draw_obstacle(node, ob) -> None:
    """An obstacle (wbc.core.collision.Obstacle) where it stands: a sphere, a box, a capsule (a
    cylinder and its two caps; meshcat's cylinders run along y, the capsule along its z) or a
    plane (a thin square on it, PLANE_SIDE wide)."""
    material = g.MeshLambertMaterial(color=COLOURS["obstacle"], opacity=0.6, transparent=True)
    M = ob.placement().homogeneous
    if ob.shape == "sphere":
        node.set_object(g.Sphere(ob.radius), material)
    elif ob.shape == "box":
        node.set_object(g.Box(list(ob.size)), material)
    elif ob.shape == "plane":
        node.set_object(g.Box([PLANE_SIDE, PLANE_SIDE, 0.002]), material)
    else:
        node["body"].set_object(g.Cylinder(ob.length, ob.radius), material)
        node["body"].set_transform(np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]]))
        for k, z in enumerate((-ob.length / 2, ob.length / 2)):
            node[f"cap{k}"].set_object(g.Sphere(ob.radius), material)
            node[f"cap{k}"].set_transform(pin.SE3(np.eye(3), np.array([0.0, 0.0, z])).homogeneous)
    node.set_transform(M)


def forces_of(result, k: int) -> np.ndarray | None:
    """Step k's contact forces for the view: the MuJoCo plant's, None on the kinematic one (a
    RunResult's or a SavedRun's)."""
    plant = result.plant if isinstance(result.plant, str) else result.plant.item()
    return result.contact_force[k] if plant == "mujoco" else None


def png_data_url(image: np.ndarray) -> str:
    """An image (h, w, 3) uint8 as a data: URL of its PNG (matplotlib's writer)."""
    import matplotlib.image

    buf = io.BytesIO()
    matplotlib.image.imsave(buf, image, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


MATRIX_DECIMALS = 5   # the matrices sent per step: 10 µm and 1e-5 of a rotation


def _finite(v):
    """A number or an array as JSON values, NaN and infinities as null."""
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        return float(a) if np.isfinite(a) else None
    return [float(x) if np.isfinite(x) else None for x in a]
