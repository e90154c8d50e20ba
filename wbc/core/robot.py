"""Robots: a Pinocchio model with its feet, its camera rig and its neutral stance.

A robot is described by a *rig file* (TOML, in robots/ or the user's own): which URDF (or which
example-robot-data robot), which frames are the feet (points, or flat feet on their soles' contact
points), where the cameras sit (on the base or on any frame) and their intrinsics, and the
neutral joint configuration. ``load_robot(name)`` accepts a shipped
rig's name (``titan8``, ``solo12``, ``go1``, ``anymal``), the path of a rig file, or the path of
a URDF with ``rig=`` (or a rig file of the same stem beside it).

The base is a Pinocchio free flyer: q = [p (m), quaternion (x, y, z, w), joint angles (rad)],
v = [linear (m/s), angular (rad/s) velocity of the base in the base frame, joint rates (rad/s)].
"""

from __future__ import annotations

import contextlib
import io
import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from .camera import Intrinsics
from ..base import schema
from ..base.config import read_regular_file, read_toml
from ..base.schema import REQUIRED, Tables, matrix, names, setting, vector
from ..base.errors import InputError, ModelError, WbcWarning
from ..base.limits import check_cameras, check_feet, check_joints, check_names
from ..base.resources import shipped_dir
from ..base.text import did_you_mean



@dataclass(frozen=True)
class NeutralTable:
    """[neutral]: the stance the robot starts in."""

    reference: str = setting(None, str, "a reference pose of the SRDF (e.g. standing)")
    joints: tuple = setting(None, vector(None), "every joint's angle in rad, in the model's joint order")


@dataclass(frozen=True)
class CameraTable:
    """[[cameras]]: a camera fixed on the base, or on a frame of the model (an arm's wrist)."""

    name: str = setting(REQUIRED, str, "the camera's name")
    position: tuple = setting(REQUIRED, vector(3, 10.0, "m"), "its optical centre in its frame")
    optical_axis: tuple = setting((1.0, 0.0, 0.0), vector(3), "its optical axis in its frame")
    image_down: tuple = setting((0.0, 0.0, -1.0), vector(3), "the image's down direction in its frame")
    intrinsics: Intrinsics = setting(None, Intrinsics, "its own intrinsics (default: the rig's [intrinsics])")
    frame: str = setting(None, str, "the model frame it is fixed on (default: the base)")


@dataclass(frozen=True, kw_only=True)
class RigFile:
    """A rig (robots/NAME.toml): which model, which frames are the feet, where the cameras sit
    on the base, the neutral stance."""

    name: str = setting(None, str, "the robot's name (default: the file's)")
    description: str = setting(None, str, "one line on the robot")
    urdf: str = setting(None, str, "the URDF, relative to this file (or example_robot_data)")
    example_robot_data: str = setting(None, str, "a robot of example-robot-data (or urdf)")
    package_dirs: tuple = setting(None, names("folder"), "folders the URDF's package:// meshes are found in")
    srdf: str = setting(None, str, "an SRDF with reference poses, relative to this file")
    feet: tuple = setting(REQUIRED, names("foot frame"), "the foot frames: at least three point feet, or flat "
                          "feet with `sole`")
    sole: tuple = setting(None, matrix(3, 1.0, "m"), "a flat foot's contact points in its frame (at least three, "
                          "not on one line): every foot then stands on these")
    neutral: NeutralTable = setting(None, NeutralTable)
    intrinsics: Intrinsics = setting(None, Intrinsics, "every camera's intrinsics unless it gives its own")
    cameras: tuple = setting((), Tables(CameraTable), "the cameras")


def rig_json_schema() -> dict:
    """The JSON Schema of a rig file (`wbc schema`)."""
    return schema.json_schema(RigFile, "wbc rig", " ".join(RigFile.__doc__.split()))


@dataclass(frozen=True)
class CameraMount:
    """A camera fixed in the frame of the model's joint `joint` (1: the floating base; a later
    joint: a link, e.g. an arm's wrist): pose ^jM_c and intrinsics.

    `rotation` (3 x 3) has the camera axes (x right, y down, z optical axis) as columns,
    expressed in that joint's frame; `position` (m) is the optical centre in it.
    """

    name: str
    rotation: np.ndarray
    position: np.ndarray
    intrinsics: Intrinsics
    joint: int = 1

    @property
    def placement(self) -> pin.SE3:
        """^jM_c: the camera in its joint's frame."""
        return pin.SE3(self.rotation, self.position)

    @property
    def on_link(self) -> bool:
        """Whether it rides on a link (its view moves with joints, not only with the base)."""
        return self.joint != 1


@dataclass
class Robot:
    """A legged robot as wbc sees it.

    Attributes:
        name: the rig's name.
        model: Pinocchio model with a free-flyer root.
        visual_model: Pinocchio visual geometry (for the browser view), or None.
        foot_frames: names of the foot frames, one per leg, in the order of r = [r_1 .. r_n].
        foot_ids: Pinocchio frame ids of the feet.
        leg_joints: for each foot, the indices into the joint-velocity vector u (0 .. nj-1) of
            the joints that move it (its leg); legs share no joint, but the contact points of one
            flat foot (a rig's `sole`) share their foot's.
        cameras: the camera rig.
        q_neutral: neutral configuration, base level, mean foot height 0 (on the ground z = 0).
        source: the file the model came from (URDF path or example-robot-data name).
        collision_model: its collision geometry with the pairs to watch (wbc.core.collision), or None.
        obstacles: the obstacles around it (wbc.core.collision.Obstacle; `with_obstacles`).
    """

    name: str
    model: pin.Model
    visual_model: pin.GeometryModel | None
    foot_frames: tuple[str, ...]
    foot_ids: tuple[int, ...]
    leg_joints: tuple[np.ndarray, ...]
    cameras: tuple[CameraMount, ...]
    q_neutral: np.ndarray
    source: str
    collision_model: pin.GeometryModel | None = None
    obstacles: tuple = ()

    def with_obstacles(self, obstacles) -> "Robot":
        """This robot among `obstacles` (wbc.core.collision.Obstacle, or tables of their fields):
        the collision_avoidance task keeps it clear of them too. A new Robot; this one is unchanged."""
        from .collision import Obstacle

        obs = tuple(o if isinstance(o, Obstacle) else Obstacle.from_table(o, f"obstacles[{i}]")
                    for i, o in enumerate(obstacles))
        return replace(self, obstacles=obs)

    def __repr__(self) -> str:
        if not self.floating:
            return f"Robot({self.name}: {self.n_joints} joints, fixed base)"
        cams = f"cameras {', '.join(c.name for c in self.cameras)}" if self.cameras else "no camera"
        return f"Robot({self.name}: {self.n_joints} joints, feet {', '.join(self.foot_frames)}, {cams})"

    @property
    def floating(self) -> bool:
        """Whether the base is a free flyer standing on its feet (else it is fixed in the ground frame)."""
        return self.model.joints[1].shortname() == "JointModelFreeFlyer"

    @property
    def base_q(self) -> int:
        """Where the joints' coordinates start in q: after the free flyer's 7 (x, y, z, quaternion), or 0."""
        return 7 if self.floating else 0

    @property
    def n_feet(self) -> int:
        return len(self.foot_frames)

    @property
    def n_joints(self) -> int:
        """Number of actuated joint velocities nj (nv - 6 on a floating base): the columns of u."""
        return self.model.nv - (6 if self.floating else 0)

    @property
    def _joints(self) -> range:
        """The model's joints after the base, one per column of u (one-DOF each: _check_joints)."""
        return _columns(self.model)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints' names, column by column."""
        return tuple(self.model.names[j] for j in self._joints)

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits (rad/s or m/s) from the model, shape (nj,)."""
        return np.asarray(self.model.velocityLimit[6 if self.floating else 0:], dtype=float)

    @property
    def joint_lower(self) -> np.ndarray:
        """Each column's lower position limit (rad or m; -inf for a continuous joint)."""
        return self._bound(True)

    @property
    def joint_upper(self) -> np.ndarray:
        """Each column's upper position limit (rad or m; +inf for a continuous joint)."""
        return self._bound(False)

    def _bound(self, lower: bool) -> np.ndarray:
        limits = self.model.lowerPositionLimit if lower else self.model.upperPositionLimit
        return np.array([(-np.inf if lower else np.inf) if self.model.joints[j].nq == 2
                         else limits[self.model.joints[j].idx_q] for j in self._joints], dtype=float)

    def camera_poses(self, q: np.ndarray) -> list[pin.SE3]:
        """Each camera's pose ^0M_c in the ground frame at configuration q (forward kinematics)."""
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return [data.oMi[c.joint] * c.placement for c in self.cameras]

    def positions(self, q: np.ndarray) -> np.ndarray:
        """Each column's position at q (nj,): its angle (rad; atan2(sin, cos) for a continuous
        joint) or length (m)."""
        return joint_positions(self.model, q)


def _columns(model: pin.Model) -> range:
    """The model's joints after the base (a free flyer, or none), one per column of u."""
    return range(2 if model.joints[1].shortname() == "JointModelFreeFlyer" else 1, model.njoints)


def joint_positions(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Each column's position at q: its angle (rad; atan2(sin, cos) for a continuous joint,
    whose q holds (cos, sin)) or length (m)."""
    out = []
    for j in _columns(model):
        i = model.joints[j].idx_q
        out.append(np.arctan2(q[i + 1], q[i]) if model.joints[j].nq == 2 else q[i])
    return np.array(out, dtype=float)


def with_joint_positions(model: pin.Model, q: np.ndarray, positions) -> np.ndarray:
    """A copy of q with each column's position set (a continuous joint's (cos, sin) from its angle)."""
    q = np.array(q, dtype=float)
    for c, j in enumerate(_columns(model)):
        i = model.joints[j].idx_q
        if model.joints[j].nq == 2:
            q[i:i + 2] = np.cos(positions[c]), np.sin(positions[c])
        else:
            q[i] = positions[c]
    return q


def shipped_robots() -> list[str]:
    """Names of the rig files shipped in robots/."""
    return sorted(p.stem for p in shipped_dir("robots").glob("*.toml"))


ERD = "example-robot-data:"   # a robot of example-robot-data by name, as it is: "example-robot-data:panda"


def load_robot(name: "str | Path | pin.Model" = "titan8", rig: str | Path | None = None,
               package_dirs=(), srdf: str | Path | None = None) -> Robot:
    """Load a robot by shipped name, rig-file path, URDF path (with `rig` or a same-stem rig, else
    the URDF as it is), ``example-robot-data:NAME``, or a pinocchio.Model (robot_from_model).

    A rig names the feet and cameras of a legged robot on a floating base. A URDF or an
    example-robot-data robot without a rig is taken as it is: a fixed base (an arm), no feet, no
    cameras (wbc.core.robot.robot_from_model); a floating one needs a rig naming its feet. A URDF
    taken as it is finds its meshes in `package_dirs` (folders holding its packages), its folder
    and ROS_PACKAGE_PATH, and its disabled collision pairs in `srdf` (default: NAME.srdf beside
    it or ../srdf/NAME.srdf); a rig names its own.
    Raises :class:`InputError` / :class:`ModelError` with a one-line message on bad input.
    """
    if (package_dirs or srdf is not None) and not (str(name).endswith(".urdf") and rig is None):
        raise InputError(f"load_robot({name!r}): package_dirs and srdf are a bare URDF's (a rig names its own)")
    if isinstance(name, pin.Model):
        return robot_from_model(name)
    if rig is not None:
        return _from_rig(Path(rig), urdf_override=Path(name) if str(name).endswith(".urdf") else None)
    if str(name).startswith(ERD):
        return _from_example_robot_data(str(name)[len(ERD):])
    path = Path(name)
    if path.suffix == ".toml":
        return _from_rig(path)
    if path.suffix == ".urdf":
        beside = path.with_suffix(".toml")
        if beside.is_file():
            return _from_rig(beside, urdf_override=path)
        if not path.is_file():
            raise InputError(f"robot '{name}': no such URDF file")
        dirs = [Path(d) for d in package_dirs]
        for d in dirs:
            if not d.is_dir():
                raise InputError(f"robot '{name}': package_dirs entry '{d}': no such folder")
        if srdf is not None and not Path(srdf).is_file():
            raise InputError(f"robot '{name}': srdf '{srdf}': no such file")
        model, visual = load_urdf(path, dirs, floating=False)
        return robot_from_model(model, path.stem, visual, source=str(path),
                                collision_model=load_collision(model, path, dirs),
                                srdf=srdf_beside(path) if srdf is None else Path(srdf))
    shipped = shipped_dir("robots") / f"{name}.toml"
    if not shipped.is_file():
        raise InputError(f"unknown robot '{name}'{did_you_mean(name, shipped_robots())} (a shipped robot's "
                         f"name, a rig file (.toml), a URDF (.urdf) or {ERD}NAME; `wbc rig URDF` writes a rig)")
    return _from_rig(shipped)


def robot_from_model(model: pin.Model, name: str = "robot", visual_model: pin.GeometryModel | None = None,
                     q: np.ndarray | None = None, source: str | None = None,
                     collision_model: pin.GeometryModel | None = None, srdf: str | Path | None = None,
                     feet=None, sole=None, cameras=()) -> Robot:
    """A robot from a Pinocchio model, no rig file needed. A fixed base (an arm): no feet; a free
    flyer stands on `feet` (frame names: at least three point feet, or flat feet whose contact
    points `sole` gives, (k, 3) m in each foot's frame, as a rig's keys), placed so that they stand
    on the ground. Its neutral configuration `q` (default: Pinocchio's neutral one, each joint
    moved into its limits: to the middle of them where 0 is outside); its `cameras`
    (CameraMount); its collision geometry `collision_model`, whose pairs are set by
    wbc.core.collision's rule (less the pairs `srdf` disables). The model is not changed (flat
    feet's frames go to a copy). Unsupported joints and bad limits are ModelErrors."""
    if not isinstance(model, pin.Model):
        raise InputError(f"robot_from_model: {type(model).__name__}: expected a pinocchio.Model")
    if collision_model is not None and not isinstance(collision_model, pin.GeometryModel):
        raise InputError(f"robot_from_model: collision_model {type(collision_model).__name__}: expected a "
                         "pinocchio.GeometryModel")
    source = source or f"pinocchio model '{name}'"
    floating = model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"
    if floating and feet is None:
        raise ModelError(f"{source}: a floating base stands on its feet: expected a rig naming them (`wbc rig "
                         "URDF` proposes one) or robot_from_model(model, feet=[...]), or a fixed-base model")
    if not floating and (feet is not None or cameras):
        raise InputError(f"robot_from_model: feet and cameras are a floating base's; {source} has a fixed base")
    if model.njoints < 2:
        raise ModelError(f"{source}: no joint: expected at least one")
    _check_joints(model, source)
    contacts = ((), (), ())
    if floating:
        model = pin.Model(model) if sole is not None else model
        contacts = _contacts(model, list(feet), sole, f"robot_from_model({name!r})", source)
    robot = Robot(name, model, visual_model, tuple(contacts[0]), tuple(contacts[1]), tuple(contacts[2]),
                  tuple(cameras), pin.neutral(model), source)
    if q is None:
        q = pin.neutral(model)
        lo, hi = robot.joint_lower, robot.joint_upper
        for c, j in enumerate(robot._joints):
            i = model.joints[j].idx_q
            if model.joints[j].nq == 1 and not lo[c] <= q[i] <= hi[c]:
                q[i] = 0.5 * (lo[c] + hi[c])
    q = np.array(q, dtype=float)
    if q.shape != (model.nq,) or not np.all(np.isfinite(q)):
        raise InputError(f"robot_from_model: q of shape {q.shape}: expected {model.nq} finite numbers")
    if floating:   # level, its feet on the ground
        q[:7] = [0, 0, 0, 0, 0, 0, 1]
        q = _standing(model, q, list(robot.foot_ids))
    robot.q_neutral = q
    if collision_model is not None and collision_model.ngeoms:
        from .collision import collision_geometry

        robot.collision_model = collision_geometry(model, collision_model.copy(),
                                                   None if srdf is None else Path(srdf), source)
    return robot


def _from_example_robot_data(erd_name: str) -> Robot:
    """An example-robot-data robot as it is (a fixed base: robot_from_model), at its q0."""
    from example_robot_data.robots_loader import ROBOTS

    if erd_name not in ROBOTS:
        raise InputError(f"robot '{ERD}{erd_name}': not a robot that example-robot-data knows"
                         f"{did_you_mean(erd_name, sorted(ROBOTS))}")
    wrapper, srdf = _erd_load(erd_name)
    q0 = np.asarray(getattr(wrapper, "q0", pin.neutral(wrapper.model)), dtype=float)
    robot = robot_from_model(wrapper.model, erd_name, wrapper.visual_model, source=f"{ERD}{erd_name}",
                             collision_model=wrapper.collision_model, srdf=srdf)
    at = robot.positions(q0) if q0.shape == (wrapper.model.nq,) else None
    if at is not None and np.all((robot.joint_lower <= at) & (at <= robot.joint_upper)):
        robot.q_neutral = q0.copy()
    return robot


def _erd_load(erd_name: str):
    """(robot wrapper, SRDF path or None) of an example-robot-data robot (a name it knows)."""
    from example_robot_data.robots_loader import ROBOTS

    with contextlib.redirect_stdout(io.StringIO()):
        loader = ROBOTS[erd_name]()
    srdf = (Path(loader.model_path) / loader.path / loader.srdf_subpath / loader.srdf_filename
            if loader.srdf_filename else None)
    return loader.robot, srdf


def _from_rig(rig_path: Path, urdf_override: Path | None = None) -> Robot:
    where = str(rig_path)
    cfg = schema.given(RigFile, read_toml(rig_path), where, keep=("intrinsics", "cameras"))
    name = cfg.get("name", rig_path.stem)
    model, visual, collision, references, source = _load_model(cfg, rig_path, urdf_override)
    _check_joints(model, source)

    feet, foot_ids, legs = _contacts(model, list(cfg["feet"]), cfg.get("sole"), where, source)

    default_k = _intrinsics(cfg.get("intrinsics", {}), Intrinsics(), f"{where}.intrinsics")
    cams = []
    raw_cams = cfg.get("cameras", [])
    if not isinstance(raw_cams, list):
        raise InputError(f"{where}.cameras = {raw_cams!r}: expected an array of tables")
    for i, raw in enumerate(raw_cams):
        at = f"{where}.cameras[{i}]"
        cam = schema.given(CameraTable, raw, at, keep=("intrinsics",))
        joint, on = _camera_frame(model, cam.get("frame"), f"{at}.frame", source)
        cams.append(CameraMount(
            name=cam["name"],
            rotation=on.rotation @ _camera_rotation(cam, at),
            position=on.act(np.asarray(cam["position"], dtype=float)),
            intrinsics=_intrinsics(cam.get("intrinsics", {}), default_k, f"{at}.intrinsics"),
            joint=joint,
        ))
    check_cameras(len(cams), str(rig_path))
    names = [c.name for c in cams]
    if len(set(names)) != len(names):
        raise InputError(f"{rig_path}: camera names {names} are not unique")

    q = _neutral(cfg.get("neutral", NeutralTable()), model, references, rig_path)
    q = _standing(model, q, foot_ids)
    if collision is not None:
        from .collision import collision_geometry

        collision = collision_geometry(model, collision[0], collision[1], source)
    return Robot(name, model, visual, tuple(feet), tuple(foot_ids), legs, tuple(cams), q, source, collision)


def _load_model(cfg: dict, rig_path: Path, urdf_override: Path | None):
    """(model, visual model, (collision model, SRDF) or None, reference configurations by name,
    source) of a rig: its example-robot-data robot, or its URDF (meshes found in `package_dirs`,
    then beside the URDF, then ROS_PACKAGE_PATH), with the reference poses and disabled collision
    pairs of its `srdf` (paths relative to the rig; an example-robot-data robot's own otherwise)."""
    erd_name = cfg.get("example_robot_data")
    urdf = cfg.get("urdf")
    if urdf_override is not None:
        own = rig_path.parent / urdf if urdf is not None else None
        if erd_name is not None or (own is not None and own.resolve() != urdf_override.resolve()):
            named = f"example_robot_data = '{erd_name}'" if erd_name is not None else f"urdf = '{urdf}'"
            raise InputError(f"{rig_path}: {named} names another model than {urdf_override}: expected one "
                             "(give the rig alone, or drop the rig's model key)")
        erd_name, urdf = None, str(urdf_override)
    elif (erd_name is None) == (urdf is None):
        raise InputError(f"{rig_path}: expected exactly one of 'urdf' or 'example_robot_data'")
    if erd_name is not None:
        model, visual, collision, srdf_path, refs, source = _example_robot_data(erd_name, rig_path)
    else:
        path = Path(urdf) if urdf_override is not None else (rig_path.parent / urdf)
        if not path.exists():
            raise InputError(f"{rig_path}: urdf = '{urdf}': no such file {path}")
        dirs = [rig_path.parent / d for d in cfg.get("package_dirs", ())]
        for d, given in zip(dirs, cfg.get("package_dirs", ())):
            if not d.is_dir():
                raise InputError(f"{rig_path}: package_dirs entry '{given}': no such folder {d}")
        model, visual = load_urdf(path, dirs)
        collision, srdf_path = load_collision(model, path, dirs), srdf_beside(path)
        refs, source = {}, str(path)
    srdf = cfg.get("srdf")
    if srdf is not None:
        srdf_path = rig_path.parent / srdf
        refs.update(reference_poses(model, srdf_path, f"{rig_path}: srdf = '{srdf}'"))
    return model, visual, None if collision is None else (collision, srdf_path), refs, source


def _example_robot_data(erd_name: str, rig_path: Path):
    from example_robot_data.robots_loader import ROBOTS

    if erd_name not in ROBOTS:
        raise InputError(f"{rig_path}: example_robot_data = '{erd_name}' is not a robot that example-robot-data "
                         f"knows{did_you_mean(erd_name, sorted(ROBOTS))}")
    wrapper, srdf = _erd_load(erd_name)
    model = wrapper.model
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelError(f"{rig_path}: example-robot-data robot '{erd_name}' has no free-flyer base")
    refs = {e.key(): np.array(e.data()) for e in model.referenceConfigurations}
    collision = wrapper.collision_model if wrapper.collision_model.ngeoms else None
    return model, wrapper.visual_model, collision, srdf, refs, f"example-robot-data:{erd_name}"


def load_urdf(path: Path, package_dirs: list[Path] = (), floating: bool = True) -> tuple[pin.Model, pin.GeometryModel]:
    """A URDF's model on a free-flyer base (or, not `floating`, its root fixed in the ground
    frame) and its visual geometry; `package://PKG/...` meshes are looked for in `package_dirs`
    (folders holding PKG), the URDF's folder, ROS_PACKAGE_PATH. A file Pinocchio cannot read, or
    a mesh not found, is a one-line ModelError."""
    text = _utf8(read_regular_file(path, MAX_URDF_BYTES, "URDF file"), path, "URDF")   # before the parser
    dirs = [str(d) for d in package_dirs] + [str(path.parent)]
    check_mesh_sizes(text, path, dirs)
    model = visual = None
    with _native_stderr() as said:
        try:
            model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating else \
                pin.buildModelFromUrdf(str(path))
            check_joints(model.nv - (6 if floating else 0), str(path))
            check_names([*model.names, *(f.name for f in model.frames)], str(path))
            visual = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL, None, dirs)
        except (RuntimeError, ValueError) as exc:
            failure = exc
        else:
            failure = None
    if failure is None:
        return model, visual
    text = str(failure)
    if model is not None and text.startswith("Mesh ") and text.endswith("could not be found."):
        # the kinematics need no mesh: load them, and draw the robot as primitives
        uri = text[len("Mesh "):-len(" could not be found.")]
        package = uri[len("package://"):].split("/")[0] if uri.startswith("package://") else None
        where = f"the folder holding the package '{package}'" if package else "the mesh's folder"
        warnings.warn(f"{path}: mesh '{uri}' not found: the kinematics are loaded and the view draws the robot as "
                      f"primitives (for its meshes: {where} in the rig's package_dirs, wbc rig --package-dir, "
                      "or ROS_PACKAGE_PATH)", WbcWarning, stacklevel=2)
        return model, primitive_visuals(model)
    if isinstance(failure, ModelError):
        raise failure
    raise ModelError(f"{path}: not a URDF Pinocchio can read ({_why(text, said())})")


def mesh_files(text: str, urdf: Path, dirs: list[str]) -> list[Path]:
    """The files of the URDF's <mesh filename=...> elements (visual and collision) that exist,
    found as Pinocchio finds them: package://PKG/REST in a folder of `dirs` or ROS_PACKAGE_PATH
    holding PKG, file:// and absolute paths as they are, other paths relative to the URDF."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return []   # Pinocchio's parser says what is wrong with it
    roots = [*dirs, *filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep))]
    found = []
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith("package://"):
            candidates = [Path(d) / name[len("package://"):] for d in roots]
        elif name.startswith("file://"):
            candidates = [Path(name[len("file://"):])]
        else:
            candidates = [urdf.parent / name]
        found += [c for c in candidates if c.is_file()][:1]
    return found


def check_mesh_sizes(text: str, urdf: Path, dirs: list[str]) -> None:
    """Every mesh file of the URDF at most MAX_MESH_BYTES, checked by its size before any is
    parsed: a one-line ModelError naming the first one past it."""
    for mesh in mesh_files(text, urdf, dirs):
        size = mesh.stat().st_size
        if size > MAX_MESH_BYTES:
            raise ModelError(f"{urdf}: mesh {mesh} is {size / 2**20:.1f} MiB: expected at most "
                             f"{MAX_MESH_BYTES >> 20} MiB (wbc.core.robot.MAX_MESH_BYTES)")


def load_collision(model: pin.Model, path: Path, package_dirs: list[Path] = ()) -> pin.GeometryModel | None:
    """The URDF's collision geometry (its <collision> elements), or None where it has none or a
    mesh of it is not found (a warning says so: collision avoidance then has nothing to watch)."""
    dirs = [str(d) for d in package_dirs] + [str(path.parent)]
    with _native_stderr():
        try:
            geometry = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION, None, dirs)
        except (RuntimeError, ValueError) as exc:
            warnings.warn(f"{path}: its collision geometry is not loaded ({str(exc).splitlines()[0]}): no "
                          "collision pair to watch", WbcWarning, stacklevel=3)
            return None
    return geometry if geometry.ngeoms else None


def srdf_beside(urdf: Path) -> Path | None:
    """The SRDF of a URDF, where the usual layouts put it: NAME.srdf beside it, or ../srdf/NAME.srdf."""
    for candidate in (urdf.with_suffix(".srdf"), urdf.parent.parent / "srdf" / f"{urdf.stem}.srdf"):
        if candidate.is_file():
            return candidate
    return None


PRIMITIVE_RADIUS = 0.015   # m, the links of a robot drawn without its meshes


def primitive_visuals(model: pin.Model) -> pin.GeometryModel:
    """A robot without its meshes drawn as a stick figure: a sphere at every joint and a
    capsule along every link, from a joint to each joint it carries (and to each leaf frame)."""
    import coal

    geom = pin.GeometryModel()

    def capsule(name: str, joint: int, tip: np.ndarray) -> None:
        length = float(np.linalg.norm(tip))
        if length < 1e-6:
            return
        z = tip / length
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        R = np.column_stack((x, np.cross(z, x), z))
        geom.addGeometryObject(pin.GeometryObject(name, joint, pin.SE3(R, tip / 2),
                                                  coal.Capsule(PRIMITIVE_RADIUS, length / 2)))

    for j in range(1, model.njoints):
        geom.addGeometryObject(pin.GeometryObject(f"joint_{j}", j, pin.SE3.Identity(),
                                                  coal.Sphere(1.5 * PRIMITIVE_RADIUS)))
        if j > 1:   # joint 1 is the free flyer: its "link" is the base, drawn by the capsules to the hips
            capsule(f"link_{model.parents[j]}_{j}", model.parents[j], model.jointPlacements[j].translation)
    parents = {f.parentFrame for f in model.frames}
    for i, f in enumerate(model.frames):
        if i not in parents and f.parentJoint > 1 and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME):
            capsule(f"tip_{f.name}", f.parentJoint, f.placement.translation)
    return geom


def reference_poses(model: pin.Model, srdf: Path, where: str) -> dict[str, np.ndarray]:
    """The reference configurations (the ``<group_state>`` elements) of an SRDF file, by name."""
    if not srdf.is_file():
        raise InputError(f"{where}: no such file {srdf}")
    _utf8(read_regular_file(srdf, MAX_URDF_BYTES, "SRDF file"), srdf, "SRDF")
    with _native_stderr() as said:
        try:
            pin.loadReferenceConfigurations(model, str(srdf))
        except (RuntimeError, ValueError) as exc:
            failure = exc
        else:
            failure = None
    if failure is not None:
        raise ModelError(f"{where}: not an SRDF Pinocchio can read ({_why(str(failure), said())})")
    return {e.key(): np.array(e.data()) for e in model.referenceConfigurations}


def _utf8(data: bytes, path: Path, what: str) -> str:
    """The text of a robot description: UTF-8 (the names it holds become Python strings)."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: byte 0x{data[exc.start]:02x} at offset {exc.start} is not UTF-8: expected a "
                         f"UTF-8 {what} file") from None


def _why(message: str, native: str) -> str:
    """The first two non-blank lines of an exception's message and the parser's own output, each
    on one line."""
    why = [" ".join(line.split()) for line in (message + "\n" + native).splitlines() if line.strip()]
    return "; ".join(why[:2]) or "no reason given"


MAX_URDF_BYTES = 64 << 20   # 64 MiB
MAX_MESH_BYTES = 64 << 20   # a mesh file: twice example-robot-data's largest (go1's trunk.dae, 28.8 MB)


@contextlib.contextmanager
def _native_stderr():
    """Capture what native code (urdfdom's parser) writes to file descriptor 2, so that its
    own 'Error: ...' lines become part of wbc's one-line message instead of preceding it.
    Yields a function returning the captured text."""
    import sys
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        text = []
        try:
            yield lambda: "".join(text)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text.append(tmp.read().decode("utf-8", "replace"))


def _check_joints(model: pin.Model, source: str) -> None:
    """wbc's joints after the base are one-DOF (revolute or prismatic, nq = nv = 1, or continuous,
    nq = 2, nv = 1) with a positive velocity limit."""
    floating = model.joints[1].shortname() == "JointModelFreeFlyer"
    check_joints(model.nv - (6 if floating else 0), source)
    for j in range(2 if floating else 1, model.njoints):
        jm = model.joints[j]
        if jm.nv != 1 or jm.nq not in (1, 2):
            raise ModelError(f"{source}: joint '{model.names[j]}' is a {jm.shortname()} (nq = {jm.nq}, "
                             f"nv = {jm.nv}): expected one-DOF revolute, continuous or prismatic joints")
        limit = float(model.velocityLimit[jm.idx_v])
        if not (np.isfinite(limit) and limit > 0):
            raise ModelError(f"{source}: joint '{model.names[j]}' has velocity limit {limit:g} rad/s: "
                             "expected a positive number (set <limit velocity=...> in the URDF)")


def _contacts(model: pin.Model, feet: list[str], sole, where: str, source: str):
    """(names, frame ids, legs) of the contact points of `feet` (frame names): the frames
    themselves (at least three), or with `sole` ((k, 3) m in each foot's frame) each foot's sole
    points (_sole_points, added to `model`). ModelError / InputError in one line."""
    if sole is None and len(feet) < 3:
        raise ModelError(f"{where}: feet = {feet}: expected at least 3 foot frames (or flat feet: sole = "
                         "[[x, y, z], ...], their contact points)")
    foot_ids = []
    for f in feet:
        if not model.existFrame(f):
            raise ModelError(f"{where}: foot frame '{f}' is not in the model {source}"
                             f"{did_you_mean(f, [fr.name for fr in model.frames])}")
        foot_ids.append(model.getFrameId(f))
    legs = _leg_joints(model, foot_ids, feet, where)
    if sole is not None:
        sole = np.asarray(sole, dtype=float)
        if sole.ndim != 2 or sole.shape[1] != 3 or not np.all(np.isfinite(sole)):
            raise InputError(f"{where}.sole: an array of shape {sole.shape}: expected points [x, y, z] in m")
        feet, foot_ids, legs = _sole_points(model, feet, foot_ids, legs, sole, f"{where}.sole")
    check_feet(len(feet), where)
    return feet, foot_ids, legs


def _sole_points(model: pin.Model, feet: list[str], foot_ids: list[int], legs: tuple, sole: np.ndarray,
                 where: str):
    """Flat feet: each foot frame's sole points (k, 3), m in its frame, become contact points of
    their own, frames FOOT_sole0 .. added to the model on the foot's joint, each moved by its
    foot's leg. (names, frame ids, legs) of the contact points, foot by foot."""
    centred = sole - sole.mean(axis=0)
    if sole.shape[0] < 3 or np.linalg.svd(centred, compute_uv=False)[1] < 1e-3 * max(np.abs(centred).max(), 1e-300):
        raise InputError(f"{where} = {sole.tolist()}: expected at least 3 contact points not on one line, m in the "
                         "foot's frame")
    names, ids, point_legs = [], [], []
    for foot, fid, leg in zip(feet, foot_ids, legs):
        frame = model.frames[fid]
        for k, point in enumerate(sole):
            name = f"{foot}_sole{k}"
            placement = frame.placement * pin.SE3(np.eye(3), point)
            ids.append(model.addFrame(pin.Frame(name, frame.parentJoint, fid, placement, pin.FrameType.OP_FRAME)))
            names.append(name)
            point_legs.append(leg)
    return names, ids, tuple(point_legs)


def _leg_joints(model: pin.Model, foot_ids: list[int], feet: list[str], where: str):
    """Joint-velocity indices (into u) of the chain base -> foot, per foot; checks disjointness."""
    legs, owner = [], {}
    for fid, fname in zip(foot_ids, feet):
        chain = [j for j in model.supports[model.frames[fid].parentJoint] if j > 1]
        idx = []
        for j in chain:
            if j in owner:
                raise ModelError(f"{where}: feet '{owner[j]}' and '{fname}' share joint "
                                 f"'{model.names[j]}': expected one independent leg per foot")
            owner[j] = fname
            jm = model.joints[j]
            idx.extend(range(jm.idx_v - 6, jm.idx_v - 6 + jm.nv))
        if len(idx) < 3:
            raise ModelError(f"{where}: foot '{fname}' is moved by {len(idx)} joint velocities, "
                             "expected a leg of at least 3 DOF")
        legs.append(np.array(idx, dtype=int))
    return tuple(legs)


def _intrinsics(raw, default: Intrinsics, where: str) -> Intrinsics:
    """Intrinsics of the table `raw`, `default` where it gives none (wbc.core.camera's ranges),
    the principal point inside the image (at its centre unless given)."""
    given = schema.given(Intrinsics, raw, where)
    width, height = given.get("width", default.width), given.get("height", default.height)
    for key, side, keeps in (("cx", width, "width" not in given), ("cy", height, "height" not in given)):
        value = given.get(key, getattr(default, key) if keeps else None)
        if value is not None and not 0.0 <= value <= side:
            raise InputError(f"{where}.{key} = {value!r}: expected a number in [0, {side:g}] px")
        given[key] = value
    return Intrinsics(**{**default.__dict__, **given})


def _camera_frame(model: pin.Model, frame: str | None, where: str, source: str) -> tuple[int, pin.SE3]:
    """The joint a camera is fixed on and its frame's placement there: the base's (joint 1, the
    identity) where no frame is named, else the named frame's parent joint and placement."""
    if frame is None:
        return 1, pin.SE3.Identity()
    ids = [i for i, f in enumerate(model.frames) if f.name == frame]   # (getFrameId refuses a name on two frames)
    if not ids:
        raise InputError(f"{where} = '{frame}': no such frame in the model {source}"
                         f"{did_you_mean(frame, [f.name for f in model.frames])}")
    f = model.frames[ids[0]]
    if f.parentJoint == 0:
        raise InputError(f"{where} = '{frame}' is fixed in the ground frame: expected a frame of the robot")
    return int(f.parentJoint), f.placement


def _camera_rotation(cam: dict, where: str) -> np.ndarray:
    """Camera axes in its frame from the optical axis (z) and the image's down direction (y)."""
    z = np.asarray(cam.get("optical_axis", CameraTable.optical_axis), dtype=float)
    down = np.asarray(cam.get("image_down", CameraTable.image_down), dtype=float)
    nz = np.linalg.norm(z)
    if nz < 1e-9:
        raise InputError(f"{where}.optical_axis = {z.tolist()}: expected a non-zero vector")
    z = z / nz
    y = down - z * (down @ z)
    ny = np.linalg.norm(y)
    if ny < 1e-6:
        raise InputError(f"{where}.image_down = {down.tolist()}: expected a direction not parallel "
                         "to the optical axis")
    y = y / ny
    return np.column_stack((np.cross(y, z), y, z))


def _neutral(t: NeutralTable, model: pin.Model, refs: dict, rig_path: Path) -> np.ndarray:
    q = pin.neutral(model)
    ref = t.reference
    joints = None if t.joints is None else np.asarray(t.joints, dtype=float)
    if ref is not None:
        if not refs:
            raise InputError(f"{rig_path}: neutral.reference = '{ref}': the model has no reference poses "
                             "(expected srdf = FILE in the rig, or neutral.joints)")
        if ref not in refs:
            raise InputError(f"{rig_path}: neutral.reference = '{ref}': no such reference pose"
                             f"{did_you_mean(ref, sorted(refs))}")
        q = refs[ref].copy()
    columns = list(_columns(model))
    if joints is not None:   # one angle (or length) per joint, a continuous one's too
        if joints.size != len(columns):
            raise InputError(f"{rig_path}: neutral.joints has {joints.size} values, expected {len(columns)}")
        q = with_joint_positions(model, q, joints)
    q[:7] = [0, 0, 0, 0, 0, 0, 1]
    at = joint_positions(model, q)
    for c, j in enumerate(columns):
        i = model.joints[j].idx_q
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        if model.joints[j].nq == 1 and not lo <= at[c] <= hi:
            raise InputError(f"{rig_path}: neutral joint {c} = {at[c]:.4g} rad is outside the model's "
                             f"limits [{lo:.4g}, {hi:.4g}]")
    return q


def _standing(model: pin.Model, q: np.ndarray, foot_ids: list[int]) -> np.ndarray:
    """Lift the level base so that the feet's mean height is 0 (they stand on the ground)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    z = np.mean([data.oMf[f].translation[2] for f in foot_ids])
    q = q.copy()
    q[2] -= z
    return q
