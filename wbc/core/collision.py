"""Collision geometry: the robot's shapes (a URDF's <collision> elements, as Pinocchio loads them),
the pairs of them watched (less the pairs an SRDF disables), and the obstacles of a scenario.

The kernel measures the distances with coal (wbc/kernel/src/collision.cpp) and the task
``collision_avoidance`` turns each close pair into one inequality row (the velocity damper). A
mesh is taken as its convex hull (coal's GJK then gives a distance with a well-defined gradient);
spheres, capsules, cylinders and boxes stay what they are.

Which pairs are watched: every two shapes on different joints, less those the SRDF's
``<disable_collisions>`` names (without an SRDF: less the pairs of shapes on adjacent joints, a
joint's parent and child touching at the joint), less the pairs within 1 mm of each other at the
robot's neutral configuration (as the kernel measures them: a mesh's hull may touch where the mesh
does not; they would be infeasible rows from the first step). Each obstacle is paired with every
shape that moves.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..base import schema
from ..base.errors import InputError, ModelError
from ..base.limits import MAX_COLLISION_PAIRS, MAX_HULL_POINTS, MAX_OBSTACLES, check_names
from ..base.schema import REQUIRED, choice, number, setting, vector

SHAPES = ("sphere", "box", "capsule", "plane")
MAX_EXTENT, MAX_SIZE = 1000.0, 100.0   # m: where an obstacle may be, and how large
SIZE = number(0.0, MAX_SIZE, "m", open_low=True)
CONTACT_AT_NEUTRAL = 1e-3   # m: without an SRDF, pairs this close at the neutral configuration are not watched


@dataclass(frozen=True)
class Obstacle:
    """A fixed obstacle in the ground frame (a scenario's ``[[obstacles]]`` table): `shape`
    "sphere" (radius), "box" (size: its full sides x, y, z), "capsule" (radius, length: between
    the centres of its end caps, along its z axis) or "plane" (the half-space below the plane
    through `position` with upward `normal`: a floor, a wall). `position` (m) is its centre; `rpy`
    (rad, R = Rz Ry Rx) its orientation."""

    name: str = setting(REQUIRED, str, "its name in the reports (unique among the robot's shapes)")
    shape: str = setting(REQUIRED, choice(*SHAPES), "sphere, box, capsule or plane")
    position: tuple = setting((0.0, 0.0, 0.0), vector(3, MAX_EXTENT, "m"), "its centre (a plane: a point of it)")
    rpy: tuple = setting((0.0, 0.0, 0.0), vector(3, 2 * np.pi, "rad"), "its orientation, roll, pitch, yaw")
    radius: float | None = setting(None, SIZE, "a sphere's or capsule's radius")
    length: float | None = setting(None, SIZE, "a capsule's length between its caps' centres (along its z)")
    size: tuple | None = setting(None, vector(3, MAX_SIZE, "m"), "a box's full sides x, y, z")
    normal: tuple | None = setting(None, vector(3, MAX_EXTENT), "a plane's upward normal (default: +z)")

    def __post_init__(self):
        """Each key's type and range (the schema's own checks, for an obstacle built in Python too),
        then what relates them: the keys a shape needs and takes, a box's sides, a plane's normal."""
        where = f"obstacle '{self.name}'"
        schema.check(self, where)
        wants = {"sphere": ("radius",), "box": ("size",), "capsule": ("radius", "length"), "plane": ()}[self.shape]
        for key in ("radius", "length", "size", "normal"):
            given = getattr(self, key) is not None
            if key in wants and not given:
                raise InputError(f"{where}: a {self.shape} needs '{key}'")
            if given and key not in wants and not (key == "normal" and self.shape == "plane"):
                raise InputError(f"{where}: a {self.shape} takes no '{key}' (it takes {', '.join(wants) or 'normal'})")
        if self.size is not None and not all(s > 0 for s in self.size):
            raise InputError(f"{where}: size = {list(self.size)} m, expected positive sides (at most {MAX_SIZE:g})")
        if self.normal is not None and np.linalg.norm(self.normal) < 1e-9:
            raise InputError(f"{where}: normal = {list(self.normal)}, expected a non-zero vector")

    @classmethod
    def from_table(cls, table, where: str = "obstacle") -> "Obstacle":
        """An obstacle from a table of its fields, read as a scenario's [[obstacles]] are (numpy
        numbers and arrays taken as the plain numbers they hold)."""
        if isinstance(table, dict):
            table = {k: schema.plain(v) for k, v in table.items()}
        return schema.read(cls, table, where)

    def placement(self) -> pin.SE3:
        """Its frame in the ground frame (a plane's z axis along its normal)."""
        if self.shape == "plane":
            n = np.asarray(self.normal if self.normal is not None else (0.0, 0.0, 1.0), float)
            n /= np.linalg.norm(n)
            R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), n).matrix()
        else:
            R = pin.rpy.rpyToMatrix(*map(float, self.rpy))
        return pin.SE3(R, np.asarray(self.position, float))

    def kernel_shape(self) -> tuple[str, np.ndarray]:
        """(kind, sizes) as the kernel takes them (half lengths)."""
        if self.shape == "sphere":
            return "sphere", np.array([self.radius], float)
        if self.shape == "capsule":
            return "capsule", np.array([self.radius, self.length / 2], float)
        if self.shape == "box":
            return "box", np.asarray(self.size, float) / 2
        return "plane", np.zeros(0)


def kernel_shapes(model: pin.Model, geometry: pin.GeometryModel | None, obstacles=()):
    """(shapes, pairs) for wbc._kernel.with_collision: the robot's collision objects (each on its
    parent joint) then the obstacles (on joint 0), and the watched pairs: the geometry model's
    collision pairs, then each obstacle with every shape that moves. ModelError for a shape the
    kernel cannot take (ellipsoids, cones, height fields, octrees)."""
    if len(obstacles) > MAX_OBSTACLES:
        raise InputError(f"{len(obstacles)} obstacles: expected at most {MAX_OBSTACLES} (wbc.base.limits)")
    shapes, pairs = [], []
    if geometry is not None:
        for obj in geometry.geometryObjects:
            kind, size, points, faces = _coal_shape(obj)
            M = obj.placement
            shapes.append(_shape(obj.name, int(obj.parentJoint), M, kind, size, points, faces, False))
        pairs = [(int(p.first), int(p.second)) for p in geometry.collisionPairs]
    moving = [i for i, s in enumerate(shapes) if s.joint > 0]
    for ob in obstacles:
        kind, size = ob.kernel_shape()
        k = len(shapes)
        shapes.append(_shape(ob.name, 0, ob.placement(), kind, size, None, None, True))
        pairs += [(i, k) for i in moving]
    if len(pairs) > MAX_COLLISION_PAIRS:
        raise ModelError(f"{len(pairs)} collision pairs to watch: expected at most {MAX_COLLISION_PAIRS} "
                         "(wbc.base.limits; an SRDF's disabled pairs, fewer shapes or obstacles)")
    names = [s.name for s in shapes]
    check_names(names, "collision shapes")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"collision shapes and obstacles share the names {dup}: expected unique names")
    return shapes, pairs


def _shape(name, joint, M: pin.SE3, kind, size, points, faces, obstacle):
    from .. import _kernel

    return _kernel.Shape(name=name, joint=joint, rotation=M.rotation, translation=M.translation, kind=kind,
                         size=np.asarray(size, float), points=np.zeros((0, 3)) if points is None else points,
                         triangles=np.zeros((0, 3), np.int32) if faces is None else faces, obstacle=obstacle)


def mesh_points(g) -> np.ndarray | None:
    """A collision mesh's (or convex's) vertices (k, 3), m in its own frame; None for a primitive."""
    import coal

    if isinstance(g, coal.BVHModelBase):
        return np.asarray(g.vertices(), float).reshape(-1, 3)
    if isinstance(g, coal.ConvexBase):
        return np.asarray(g.points(), float).reshape(-1, 3)
    return None


def _coal_shape(obj: pin.GeometryObject):
    """(kind, sizes, points, faces) of a Pinocchio geometry object's coal shape; a mesh as its
    convex hull (scipy's Qhull)."""
    import coal

    g = obj.geometry
    if isinstance(g, coal.Sphere):
        return "sphere", [g.radius], None, None
    if isinstance(g, coal.Capsule):
        return "capsule", [g.radius, g.halfLength], None, None
    if isinstance(g, coal.Cylinder):
        return "cylinder", [g.radius, g.halfLength], None, None
    if isinstance(g, coal.Box):
        return "box", list(np.asarray(g.halfSide, float)), None, None
    points = mesh_points(g)
    if points is not None:
        if len(points) > MAX_HULL_POINTS:
            raise ModelError(f"collision mesh '{obj.name}': {len(points)} points: expected at most {MAX_HULL_POINTS} "
                             "(wbc.base.limits)")
        return ("convex", [], *convex_hull(points, obj.name))
    raise ModelError(f"collision object '{obj.name}': a {type(g).__name__}, expected a sphere, capsule, cylinder, "
                     "box or mesh")


def convex_hull(points: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (k, 3), faces (f, 3) indices into them) of the convex hull of `points` (m)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError) as exc:
        raise ModelError(f"collision mesh '{name}': no solid convex hull of its {len(points)} points "
                         f"({str(exc).splitlines()[0]})") from None
    used = np.unique(hull.simplices)
    index = np.full(len(points), -1)
    index[used] = np.arange(len(used))
    return np.ascontiguousarray(points[used]), np.ascontiguousarray(index[hull.simplices], dtype=np.int32)


def collision_geometry(model: pin.Model, geometry: pin.GeometryModel, srdf: Path | None,
                       source: str) -> pin.GeometryModel:
    """`geometry` with its pairs set: every two shapes on different joints, less the SRDF's
    disabled pairs, or without an SRDF less those on adjacent joints (the pairs touching at the
    neutral configuration are dropped later, on the kernel's shapes: `touching`)."""
    geometry.removeAllCollisionPairs()
    geometry.addAllCollisionPairs()
    if srdf is not None:
        try:
            pin.removeCollisionPairs(model, geometry, str(srdf))
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"{source}: its SRDF {srdf} cannot be read ({str(exc).splitlines()[0]})") from None
        return geometry
    objs = geometry.geometryObjects
    keep = [p for p in geometry.collisionPairs
            if model.parents[objs[p.first].parentJoint] != objs[p.second].parentJoint
            and model.parents[objs[p.second].parentJoint] != objs[p.first].parentJoint]
    geometry.removeAllCollisionPairs()
    for p in keep:
        geometry.addCollisionPair(p)
    return geometry
