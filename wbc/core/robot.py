"""Robots: a Pinocchio model with its feet, its camera rig and its neutral stance.

A robot is described by a *rig file* (TOML, in robots/ or the user's own): which URDF (or which
example-robot-data robot), which frames are the feet, where the cameras sit on the base and
their intrinsics, and the neutral joint configuration. ``load_robot(name)`` accepts a shipped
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .camera import Intrinsics
from ..base.config import Table, read_regular_file, read_toml
from ..base.errors import InputError, ModelError, WbcWarning
from ..base.limits import check_cameras, check_feet, check_joints, check_names
from ..base.resources import shipped_dir
from ..base.text import did_you_mean

RIG_KEYS = {"name", "description", "urdf", "example_robot_data", "package_dirs", "srdf", "feet", "neutral",
            "intrinsics", "cameras"}
NEUTRAL_KEYS = {"reference", "joints"}
INTRINSICS_KEYS = {"width", "height", "fx", "fy", "cx", "cy"}
CAMERA_KEYS = {"name", "position", "optical_axis", "image_down", "intrinsics"}


@dataclass(frozen=True)
class CameraMount:
    """A camera fixed on the base: pose ^bM_c and intrinsics.

    `rotation` (3 x 3) has the camera axes (x right, y down, z optical axis) as columns,
    expressed in the base frame; `position` (m) is the optical centre in the base frame.
    """

    name: str
    rotation: np.ndarray
    position: np.ndarray
    intrinsics: Intrinsics

    @property
    def placement(self) -> pin.SE3:
        return pin.SE3(self.rotation, self.position)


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
            the joints that move it (its leg); legs share no joint.
        cameras: the camera rig.
        q_neutral: neutral configuration, base level, mean foot height 0 (on the ground z = 0).
        source: the file the model came from (URDF path or example-robot-data name).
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

    def __repr__(self) -> str:
        return (f"Robot({self.name}: {self.n_joints} joints, feet {', '.join(self.foot_frames)}, cameras "
                f"{', '.join(c.name for c in self.cameras)})")

    @property
    def n_feet(self) -> int:
        return len(self.foot_frames)

    @property
    def n_joints(self) -> int:
        """Number of actuated joint velocities nj = nv - 6."""
        return self.model.nv - 6

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits (rad/s) from the model, shape (nj,)."""
        return np.asarray(self.model.velocityLimit[6:], dtype=float)

    @property
    def joint_lower(self) -> np.ndarray:
        return np.asarray(self.model.lowerPositionLimit[7:], dtype=float)

    @property
    def joint_upper(self) -> np.ndarray:
        return np.asarray(self.model.upperPositionLimit[7:], dtype=float)


def shipped_robots() -> list[str]:
    """Names of the rig files shipped in robots/."""
    return sorted(p.stem for p in shipped_dir("robots").glob("*.toml"))


def load_robot(name: str = "titan8", rig: str | Path | None = None) -> Robot:
    """Load a robot by shipped name, rig-file path, or URDF path (with `rig` or a same-stem rig).

    Raises :class:`InputError` / :class:`ModelError` with a one-line message on bad input.
    """
    if rig is not None:
        return _from_rig(Path(rig), urdf_override=Path(name) if str(name).endswith(".urdf") else None)
    path = Path(name)
    if path.suffix == ".toml":
        return _from_rig(path)
    if path.suffix == ".urdf":
        beside = path.with_suffix(".toml")
        if not beside.is_file():
            raise InputError(f"robot '{name}': a URDF needs a rig file (feet, cameras); expected {beside} "
                             "or --rig FILE")
        return _from_rig(beside, urdf_override=path)
    shipped = shipped_dir("robots") / f"{name}.toml"
    if not shipped.is_file():
        raise InputError(f"unknown robot '{name}'{did_you_mean(name, shipped_robots())} (a shipped robot's "
                         "name, a rig file (.toml) or a URDF (.urdf); `wbc rig URDF` writes a rig)")
    return _from_rig(shipped)


def _from_rig(rig_path: Path, urdf_override: Path | None = None) -> Robot:
    cfg = Table(read_toml(rig_path), str(rig_path), RIG_KEYS)
    name = cfg.string("name", default=rig_path.stem)
    model, visual, references, source = _load_model(cfg, rig_path, urdf_override)
    _check_joints(model, source)

    feet = cfg.strings("feet", required=True)
    if len(feet) < 3:
        raise ModelError(f"{rig_path}: feet = {feet}: expected at least 3 foot frames")
    check_feet(len(feet), str(rig_path))
    foot_ids = []
    for f in feet:
        if not model.existFrame(f):
            raise ModelError(f"{rig_path}: foot frame '{f}' is not in the model {source}"
                             f"{did_you_mean(f, [fr.name for fr in model.frames])}")
        foot_ids.append(model.getFrameId(f))
    legs = _leg_joints(model, foot_ids, feet, rig_path)

    default_k = _intrinsics(cfg.table("intrinsics", INTRINSICS_KEYS), Intrinsics())
    cams = []
    for cam in cfg.tables("cameras", CAMERA_KEYS):
        cams.append(CameraMount(
            name=cam.string("name", required=True),
            rotation=_camera_rotation(cam),
            position=cam.vector("position", 3, required=True, bound=10.0, unit="m"),
            intrinsics=_intrinsics(cam.table("intrinsics", INTRINSICS_KEYS), default_k),
        ))
    if not cams:
        raise ModelError(f"{rig_path}: no [[cameras]]: expected at least one camera")
    check_cameras(len(cams), str(rig_path))
    names = [c.name for c in cams]
    if len(set(names)) != len(names):
        raise InputError(f"{rig_path}: camera names {names} are not unique")

    q = _neutral(cfg.table("neutral", NEUTRAL_KEYS), model, references, rig_path)
    q = _standing(model, q, foot_ids)
    return Robot(name, model, visual, tuple(feet), tuple(foot_ids), legs, tuple(cams), q, source)


def _load_model(cfg: Table, rig_path: Path, urdf_override: Path | None):
    """(model, visual model, reference configurations by name, source) of a rig: its
    example-robot-data robot, or its URDF (meshes found in `package_dirs`, then beside the URDF,
    then ROS_PACKAGE_PATH), with the reference poses of its `srdf` (paths relative to the rig)."""
    erd_name = cfg.string("example_robot_data")
    urdf = cfg.string("urdf")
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
        model, visual, refs, source = _example_robot_data(erd_name, rig_path)
    else:
        path = Path(urdf) if urdf_override is not None else (rig_path.parent / urdf)
        if not path.exists():
            raise InputError(f"{rig_path}: urdf = '{urdf}': no such file {path}")
        dirs = [rig_path.parent / d for d in cfg.strings("package_dirs") or []]
        for d, given in zip(dirs, cfg.strings("package_dirs") or []):
            if not d.is_dir():
                raise InputError(f"{rig_path}: package_dirs entry '{given}': no such folder {d}")
        model, visual = load_urdf(path, dirs)
        refs, source = {}, str(path)
    srdf = cfg.string("srdf")
    if srdf is not None:
        refs.update(reference_poses(model, rig_path.parent / srdf, f"{rig_path}: srdf = '{srdf}'"))
    return model, visual, refs, source


def _example_robot_data(erd_name: str, rig_path: Path):
    import example_robot_data as erd
    from example_robot_data.robots_loader import ROBOTS

    if erd_name not in ROBOTS:
        raise InputError(f"{rig_path}: example_robot_data = '{erd_name}' is not a robot that example-robot-data "
                         f"knows{did_you_mean(erd_name, sorted(ROBOTS))}")
    with contextlib.redirect_stdout(io.StringIO()):
        wrapper = erd.load(erd_name)
    model = wrapper.model
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelError(f"{rig_path}: example-robot-data robot '{erd_name}' has no free-flyer base")
    refs = {e.key(): np.array(e.data()) for e in model.referenceConfigurations}
    return model, wrapper.visual_model, refs, f"example-robot-data:{erd_name}"


def load_urdf(path: Path, package_dirs: list[Path] = ()) -> tuple[pin.Model, pin.GeometryModel]:
    """A URDF's model on a free-flyer base and its visual geometry; `package://PKG/...` meshes
    are looked for in `package_dirs` (folders holding PKG), the URDF's folder, ROS_PACKAGE_PATH.
    A file Pinocchio cannot read, or a mesh not found, is a one-line ModelError."""
    _utf8(read_regular_file(path, MAX_URDF_BYTES, "URDF file"), path, "URDF")   # before the parser
    dirs = [str(d) for d in package_dirs] + [str(path.parent)]
    model = visual = None
    with _native_stderr() as said:
        try:
            model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
            check_joints(model.nv - 6, str(path))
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
    """wbc's joints are one-DOF (revolute or prismatic, nq = nv = 1) with a positive velocity limit."""
    check_joints(model.nv - 6, source)
    for j in range(2, model.njoints):
        jm = model.joints[j]
        if jm.nq != 1 or jm.nv != 1:
            raise ModelError(f"{source}: joint '{model.names[j]}' is a {jm.shortname()} (nq = {jm.nq}, "
                             f"nv = {jm.nv}): expected one-DOF revolute or prismatic joints (a continuous "
                             "joint needs limits: make it revolute)")
        limit = float(model.velocityLimit[jm.idx_v])
        if not (np.isfinite(limit) and limit > 0):
            raise ModelError(f"{source}: joint '{model.names[j]}' has velocity limit {limit:g} rad/s: "
                             "expected a positive number (set <limit velocity=...> in the URDF)")


def _leg_joints(model: pin.Model, foot_ids: list[int], feet: list[str], rig_path: Path):
    """Joint-velocity indices (into u) of the chain base -> foot, per foot; checks disjointness."""
    legs, owner = [], {}
    for fid, fname in zip(foot_ids, feet):
        chain = [j for j in model.supports[model.frames[fid].parentJoint] if j > 1]
        idx = []
        for j in chain:
            if j in owner:
                raise ModelError(f"{rig_path}: feet '{owner[j]}' and '{fname}' share joint "
                                 f"'{model.names[j]}': expected one independent leg per foot")
            owner[j] = fname
            jm = model.joints[j]
            idx.extend(range(jm.idx_v - 6, jm.idx_v - 6 + jm.nv))
        if len(idx) < 3:
            raise ModelError(f"{rig_path}: foot '{fname}' is moved by {len(idx)} joint velocities, "
                             "expected a leg of at least 3 DOF")
        legs.append(np.array(idx, dtype=int))
    return tuple(legs)


MAX_IMAGE_SIDE = 100_000   # px
MAX_FOCAL = 1e6            # px


def _intrinsics(t: Table, default: Intrinsics) -> Intrinsics:
    """Intrinsics in their physical ranges: sides 1 .. MAX_IMAGE_SIDE px, focal lengths
    (0, MAX_FOCAL] px, the principal point inside the image."""
    width = t.integer("width", default.width, minimum=1, maximum=MAX_IMAGE_SIDE)
    height = t.integer("height", default.height, minimum=1, maximum=MAX_IMAGE_SIDE)
    return Intrinsics(
        width=width,
        height=height,
        fx=t.number("fx", default.fx, positive=True, within=(0.0, MAX_FOCAL), unit="px"),
        fy=t.number("fy", default.fy, positive=True, within=(0.0, MAX_FOCAL), unit="px"),
        cx=t.number("cx", default.cx if "width" not in t else None, within=(0.0, float(width)), unit="px"),
        cy=t.number("cy", default.cy if "height" not in t else None, within=(0.0, float(height)), unit="px"),
    )


def _camera_rotation(cam: Table) -> np.ndarray:
    """Camera axes in the base frame from the optical axis (z) and the image's down direction (y)."""
    z = cam.vector("optical_axis", 3, default=[1.0, 0.0, 0.0])
    down = cam.vector("image_down", 3, default=[0.0, 0.0, -1.0])
    nz = np.linalg.norm(z)
    if nz < 1e-9:
        raise InputError(f"{cam.where}.optical_axis = {z.tolist()}: expected a non-zero vector")
    z = z / nz
    y = down - z * (down @ z)
    ny = np.linalg.norm(y)
    if ny < 1e-6:
        raise InputError(f"{cam.where}.image_down = {down.tolist()}: expected a direction not parallel "
                         "to the optical axis")
    y = y / ny
    return np.column_stack((np.cross(y, z), y, z))


def _neutral(t: Table, model: pin.Model, refs: dict, rig_path: Path) -> np.ndarray:
    q = pin.neutral(model)
    ref = t.string("reference")
    joints = t.vector("joints")
    if ref is not None:
        if not refs:
            raise InputError(f"{rig_path}: neutral.reference = '{ref}': the model has no reference poses "
                             "(expected srdf = FILE in the rig, or neutral.joints)")
        if ref not in refs:
            raise InputError(f"{rig_path}: neutral.reference = '{ref}': no such reference pose"
                             f"{did_you_mean(ref, sorted(refs))}")
        q = refs[ref].copy()
    if joints is not None:
        if joints.size != model.nq - 7:
            raise InputError(f"{rig_path}: neutral.joints has {joints.size} values, expected {model.nq - 7}")
        q[7:] = joints
    q[:7] = [0, 0, 0, 0, 0, 0, 1]
    lo, hi = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    bad = np.flatnonzero((q[7:] < lo) | (q[7:] > hi))
    if bad.size:
        j = int(bad[0])
        raise InputError(f"{rig_path}: neutral joint {j} = {q[7 + j]:.4g} rad is outside the model's "
                         f"limits [{lo[j]:.4g}, {hi[j]:.4g}]")
    return q


def _standing(model: pin.Model, q: np.ndarray, foot_ids: list[int]) -> np.ndarray:
    """Lift the level base so that the feet's mean height is 0 (they stand on the ground)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    z = np.mean([data.oMf[f].translation[2] for f in foot_ids])
    q = q.copy()
    q[2] -= z
    return q
