"""A rig file proposed for a robot of one's own (`wbc rig URDF`).

From a bare URDF, on a free-flyer base, at its neutral pose (the SRDF's `standing` reference
when there is an SRDF, else q = 0 moved inside the joint limits), the proposal is:

- **joint order**: the model's joints as they appear in u and q[7:] (the order of
  `neutral.joints`), with their limits;
- **feet**: the leaf frames (no frame below them) lowest at the neutral pose, within
  FOOT_TOLERANCE_M + FOOT_TOLERANCE_REL x the base's height above them, one per leg (a leg: the
  subtree below one joint of the base), the lowest of each leg, legs in joint order;
- **sole** (fewer than three feet: flat feet, a humanoid's): the corners of the rectangle, in
  each foot's frame, around the points of its collision geometry within SOLE_TOLERANCE_M of its
  lowest at the neutral pose (its sole), the feet's rectangles averaged (one `sole` serves every
  foot); without collision geometry a DEFAULT_SOLE_M rectangle around the foot frame;
- **cameras**: the frames on the base whose name holds "camera" and that look forward (within
  CAMERA_CONE_DEG of the base's +x; an `optical` frame looks along its z with its y down, any
  other along its x with its -z down: the ROS conventions), else a stereo pair 0.1 m apart,
  looking forward, CAMERA_AHEAD_M ahead of the front hips and CAMERA_UP_M above them (the
  scenarios place the target ahead of the cameras, so they must look the same way);
- **package_dirs**: for every `package://PKG/...` mesh, the nearest folder above the URDF that
  holds PKG; **srdf**: `--srdf`, else `STEM.srdf` in `../srdf` or beside the URDF, else the one
  SRDF file there.

It also notes what will need a hand: a leg that is straight (singular) at the neutral pose, a
joint outside its limits at q = 0, a missing velocity limit. The rig is written only if no file
is there, then loaded back as `wbc.load_robot` would.
"""

from __future__ import annotations

import os
import re
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..base.config import read_regular_file
from ..base.errors import InputError, WbcError, WbcWarning
from ..base.limits import check_feet
from ..core.solvers import ClosedForm
from ..core.collision import mesh_points
from ..core.robot import MAX_URDF_BYTES, joint_positions, load_collision, load_urdf, reference_poses
from ..base.text import did_you_mean

FOOT_TOLERANCE_M = 0.01      # m, a leaf frame this close to the lowest one touches the ground
FOOT_TOLERANCE_REL = 0.02    # of the base's height above the lowest leaf frame
CAMERA_AHEAD_M = 0.05        # m, a proposed camera ahead of the front hips
CAMERA_UP_M = 0.05           # m, and above them
CAMERA_CONE_DEG = 45.0       # a URDF camera within this angle of +x looks forward
LEG_SINGULAR_RTOL = ClosedForm().leg_singular_rtol   # the law damps a leg below this s_min / s_max
BEND_MARGIN = 1.5            # a bent leg clears the law's threshold by at least this factor
BEND_STEP, MAX_BEND = 0.1, 2.5   # rad: the hip and knee angles searched, in these steps, at most this far
LIMIT_MARGIN = 0.05          # q = 0 outside a joint's limits goes this fraction of the range inside
SOLE_TOLERANCE_M = 0.005     # m, a collision point this close to a foot's lowest is on its sole
DEFAULT_SOLE_M = (0.2, 0.1)  # m, the sole proposed (length along x, width along y) where a foot has no geometry


@dataclass(frozen=True)
class JointRow:
    """One joint of the joint order: its index in u (and in neutral.joints), limits in rad (m for a
    prismatic joint) and its velocity limit in rad/s (m/s)."""

    index: int
    name: str
    kind: str
    lower: float
    upper: float
    velocity: float


@dataclass(frozen=True)
class CameraProposal:
    """A camera on the base: optical centre (m), optical axis and image-down direction, in the
    base frame; `frame` is the URDF frame it came from (None: proposed at the front)."""

    name: str
    position: np.ndarray
    optical_axis: np.ndarray
    image_down: np.ndarray
    frame: str | None = None


@dataclass
class RigProposal:
    """What `propose` found in a URDF; `toml(rig_path)` is the rig file's text."""

    name: str
    urdf: Path
    package_dirs: list[Path]
    srdf: Path | None
    reference: str | None
    references: list[str]
    q: np.ndarray                                   # the neutral pose, base at the origin, level
    joints: list[JointRow]
    leaves: list[tuple[str, float]]                 # (leaf frame, height at the neutral pose, m)
    feet: list[str]
    cameras: list[CameraProposal]
    notes: list[str] = field(default_factory=list)
    positions: np.ndarray | None = None             # each joint's neutral angle (rad; neutral.joints)
    sole: np.ndarray | None = None                  # flat feet: their contact points (k, 3), m, foot frame

    def toml(self, rig_path: Path) -> str:
        """The rig file, with paths relative to `rig_path`'s folder where they can be."""
        here = rig_path.resolve().parent

        def rel(p: Path) -> str:   # relative when inside the rig's folder, else absolute
            p = p.resolve()
            return _string(p.relative_to(here) if p.is_relative_to(here) else p)

        lines = [f"# A rig for {_comment(self.urdf.name)}, proposed by `wbc rig`; check the feet and the cameras.",
                 f"name = {_string(self.name)}", f"urdf = {rel(self.urdf)}"]
        if self.package_dirs:
            lines.append(f"package_dirs = [{', '.join(rel(d) for d in self.package_dirs)}]   # package:// meshes")
        if self.srdf is not None:
            lines.append(f"srdf = {rel(self.srdf)}   # reference poses: {_comment(', '.join(self.references))}")
        leaves = _comment(", ".join(f"{n} ({z:+.3f} m)" for n, z in self.leaves))
        lines += ["# one foot frame per leg; the leaf frames and their heights at the neutral pose:",
                  f"# {leaves}", f"feet = [{', '.join(_string(f) for f in self.feet)}]"]
        if self.sole is not None:
            lines.append(f"sole = [{', '.join(_vector(p) for p in self.sole)}]   # m in each foot's frame: its "
                         "contact points (flat feet)")
        lines += ["", "[neutral]"]
        if self.reference is not None:
            lines.append(f"reference = {_string(self.reference)}   # from the SRDF; or joints = [...]")
        else:
            lines.append("# joint order: " + _comment(", ".join(j.name for j in self.joints)))
            lines.append(f"joints = [{', '.join(_number(v) for v in self.positions)}]   # rad")
        lines += ["", "[intrinsics]   # every camera's, unless [cameras.intrinsics] says otherwise",
                  "width = 256", "height = 256", "fx = 280.0", "fy = 280.0"]
        for cam in self.cameras:
            origin = f"frame '{_comment(cam.frame)}'" if cam.frame else "proposed at the front of the base"
            lines += ["", f"[[cameras]]   # {origin}", f"name = {_string(cam.name)}",
                      f"position = {_vector(cam.position)}   # m, in the base frame",
                      f"optical_axis = {_vector(cam.optical_axis)}",
                      f"image_down = {_vector(cam.image_down)}"]
        return "\n".join(lines) + "\n"


def _escaped(text) -> str:
    """`text` with backslashes, quotes and every control character escaped as TOML 1.0 says
    (a name from a URDF can hold any of them, and must neither end a string nor a comment)."""
    out = []
    for ch in str(text):
        code = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04x}")
        else:
            out.append(ch)
    return "".join(out)


def _string(s) -> str:
    """A TOML basic string holding `s` exactly."""
    return f'"{_escaped(s)}"'


def _comment(text) -> str:
    """Text for a TOML comment: one line, control characters shown as escapes."""
    return _escaped(text)


def _number(v: float) -> str:
    text = f"{float(v):.6g}"
    return text if any(c in text for c in ".en") else text + ".0"


def _vector(v) -> str:
    return "[" + ", ".join(_number(0.0 if abs(x) < 1e-12 else x) for x in v) + "]"


def write_rig(proposal: RigProposal, out: Path):
    """Write the proposal's rig file to `out` only if it loads back (as wbc.load_robot loads it,
    from a temporary name beside `out`, so its relative paths hold); returns the loaded Robot.
    A rig that does not load is never left: the loader's one-line error is raised instead."""
    from ..base.files import atomic_write
    from ..core.robot import load_robot

    fd, name = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=".toml", dir=out.parent)
    tmp = Path(name)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(proposal.toml(out).encode())
        with warnings.catch_warnings():   # what loading says, the proposal said
            warnings.simplefilter("ignore", WbcWarning)
            robot = load_robot(str(tmp))
        text = tmp.read_bytes()
    except WbcError as exc:
        why = str(exc).replace(f"{tmp}: ", "").replace(str(tmp), str(out))
        raise type(exc)(f"{out}: not written, the rig would not load: {why}") from None
    finally:
        tmp.unlink(missing_ok=True)
    atomic_write(out, lambda fh: fh.write(text))
    return robot


def propose(urdf: str | Path, package_dirs: list[str | Path] | None = None, srdf: str | Path | None = None,
            feet: list[str] | None = None, name: str | None = None) -> RigProposal:
    """The rig `wbc rig` proposes for `urdf` (see the module doc); `feet` (frame names) replaces
    the proposed feet. Raises InputError / ModelError with one line on a bad file or name."""
    urdf = Path(urdf)
    if not urdf.is_file():
        raise InputError(f"{urdf}: no such file: expected a URDF")
    dirs = [Path(d) for d in package_dirs] if package_dirs else _package_dirs(urdf)
    for d in dirs:
        if not d.is_dir():
            raise InputError(f"--package-dir {d}: no such folder")
    model, _ = load_urdf(urdf, dirs)
    notes: list[str] = []
    srdf = Path(srdf) if srdf is not None else _srdf_beside(urdf)
    refs = reference_poses(model, srdf, f"--srdf {srdf}") if srdf is not None else {}
    reference = ("standing" if "standing" in refs else next(iter(refs))) if refs else None
    if reference is not None:
        q = refs[reference].copy()
    else:
        q = _inside_limits(model, pin.neutral(model), notes)
        notes.append("no SRDF: the neutral pose is q = 0 within the limits; a robot that stands on bent legs "
                     "needs them in neutral.joints (or --srdf FILE with a standing pose)")
    q[:7] = [0, 0, 0, 0, 0, 0, 1]
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    joints = _joint_rows(model, notes)
    leaves = _leaf_frames(model, data)
    if feet is None:
        feet = _feet(model, data, leaves)
    else:
        names = [f.name for f in model.frames]
        for f in feet:
            if f not in names:
                raise InputError(f"--feet {','.join(feet)}: '{f}' is not a frame of {urdf}{did_you_mean(f, names)}")
    check_feet(len(feet), str(urdf))
    if not feet:
        raise InputError(f"{urdf}: found no foot among the leaf frames lowest at the neutral pose: expected at "
                         "least one (give them with --feet A,B,C,...)")
    q = _stand_on_bent_legs(model, data, q, feet, reference is None, notes)
    pin.framesForwardKinematics(model, data, q)
    sole = _sole(model, data, urdf, dirs, feet, notes) if len(feet) < 3 else None
    return RigProposal(name or urdf.stem, urdf, dirs, srdf, reference, list(refs), q, joints,
                       [(model.frames[i].name, float(data.oMf[i].translation[2])) for i in leaves],
                       feet, _cameras(model, data, feet, notes), notes, joint_positions(model, q), sole)


def _sole(model: pin.Model, data: pin.Data, urdf: Path, dirs: list[Path], feet: list[str],
          notes: list[str]) -> np.ndarray:
    """Flat feet's contact points (4, 3), m in each foot's frame (module doc), at the neutral pose
    of `data`."""
    geometry = load_collision(model, urdf, dirs)
    boxes = []
    for foot in feet:
        fid = model.getFrameId(foot)
        oMf = data.oMf[fid]
        points = []
        for g in geometry.geometryObjects if geometry is not None else ():
            if g.parentJoint == model.frames[fid].parentJoint:
                M = data.oMi[g.parentJoint] * g.placement
                points.append(_shape_points(g.geometry) @ M.rotation.T + M.translation)
        world = np.vstack(points) if points else np.zeros((0, 3))
        if not world.size:
            notes.append(f"foot '{foot}' has no collision geometry: its sole is a {DEFAULT_SOLE_M[0]:g} x "
                         f"{DEFAULT_SOLE_M[1]:g} m rectangle around its frame; measure it (sole = ...)")
            half = np.array(DEFAULT_SOLE_M) / 2
            boxes.append([-half[0], half[0], -half[1], half[1], 0.0])
            continue
        on_sole = world[world[:, 2] <= world[:, 2].min() + SOLE_TOLERANCE_M]
        local = (on_sole - oMf.translation) @ oMf.rotation
        boxes.append([local[:, 0].min(), local[:, 0].max(), local[:, 1].min(), local[:, 1].max(), local[:, 2].mean()])
    x0, x1, y0, y1, z = np.mean(boxes, axis=0)
    notes.append(f"{len(feet)} feet: flat feet on their soles, {x1 - x0:.3f} x {y1 - y0:.3f} m (the corners of "
                 "their collision geometry's lowest face, averaged over the feet)")
    return np.round([[x1, y1, z], [x1, y0, z], [x0, y1, z], [x0, y0, z]], 4)


def _shape_points(g) -> np.ndarray:
    """Points (k, 3) of a collision shape in its own frame: a mesh's vertices, a box's corners, a
    sphere's, capsule's or cylinder's extreme points along its axes."""
    import coal

    points = mesh_points(g)
    if points is not None:
        return points
    if isinstance(g, coal.Box):
        h = np.asarray(g.halfSide, float)
    elif isinstance(g, coal.Sphere):
        h = np.full(3, g.radius)
    elif isinstance(g, (coal.Capsule, coal.Cylinder)):
        h = np.array([g.radius, g.radius, g.halfLength + (g.radius if isinstance(g, coal.Capsule) else 0.0)])
    else:
        return np.zeros((0, 3))
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h


def _package_dirs(urdf: Path) -> list[Path]:
    """For each package:// package a mesh names, the nearest folder above the URDF holding it."""
    text = read_regular_file(urdf, MAX_URDF_BYTES, "URDF file").decode("utf-8", "replace")
    dirs: list[Path] = []
    for package in sorted(set(re.findall(r'filename\s*=\s*"package://([^/"]+)/', text))):
        for folder in urdf.resolve().parents:
            if (folder / package).is_dir():
                if folder not in dirs:
                    dirs.append(folder)
                break
    return dirs


def _srdf_beside(urdf: Path) -> Path | None:
    """STEM.srdf in ../srdf or beside the URDF, else the one SRDF file there (the ROS layout)."""
    folders = (urdf.parent.parent / "srdf", urdf.parent)
    for folder in folders:
        if (folder / f"{urdf.stem}.srdf").is_file():
            return folder / f"{urdf.stem}.srdf"
    for folder in folders:
        found = sorted(folder.glob("*.srdf"))
        if len(found) == 1:
            return found[0]
    return None


def _inside_limits(model: pin.Model, q: np.ndarray, notes: list[str]) -> np.ndarray:
    """q with every joint outside its limits moved LIMIT_MARGIN of its range inside them."""
    q = q.copy()
    for j in range(2, model.njoints):
        i = model.joints[j].idx_q
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        if np.isfinite(lo) and np.isfinite(hi) and not lo <= q[i] <= hi:
            q[i] = lo + LIMIT_MARGIN * (hi - lo) if q[i] < lo else hi - LIMIT_MARGIN * (hi - lo)
            notes.append(f"joint '{model.names[j]}' is outside its limits [{lo:.4g}, {hi:.4g}] at q = 0: "
                         f"neutral {q[i]:.4g}")
    return q


def _joint_rows(model: pin.Model, notes: list[str]) -> list[JointRow]:
    rows = []
    for j in range(2, model.njoints):
        jm = model.joints[j]
        if jm.nq != 1 or jm.nv != 1:
            notes.append(f"joint '{model.names[j]}' is a {jm.shortname()}: wbc needs one-DOF joints "
                         "(make it revolute with limits)")
            continue
        vel = float(model.velocityLimit[jm.idx_v])
        if not (np.isfinite(vel) and vel > 0):
            notes.append(f"joint '{model.names[j]}' has no velocity limit: set <limit velocity=...> in the URDF")
        rows.append(JointRow(jm.idx_v - 6, model.names[j], jm.shortname().replace("JointModel", ""),
                             float(model.lowerPositionLimit[jm.idx_q]), float(model.upperPositionLimit[jm.idx_q]),
                             vel))
    return rows


def _leaf_frames(model: pin.Model, data: pin.Data) -> list[int]:
    """Body and operational frames no other frame hangs below, off the base's joint, by height."""
    parents = {f.parentFrame for f in model.frames}
    kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    leaves = [i for i, f in enumerate(model.frames) if i not in parents and f.type in kinds and f.parentJoint > 1]
    return sorted(leaves, key=lambda i: data.oMf[i].translation[2])


def _leg(model: pin.Model, frame: int) -> int:
    """The joint of the base that carries `frame` (the root of its leg)."""
    return int(model.supports[model.frames[frame].parentJoint][2])


def _feet(model: pin.Model, data: pin.Data, leaves: list[int]) -> list[str]:
    if not leaves:
        return []
    lowest = data.oMf[leaves[0]].translation[2]
    base_height = data.oMi[1].translation[2] - lowest
    tol = FOOT_TOLERANCE_M + FOOT_TOLERANCE_REL * max(base_height, 0.0)
    per_leg: dict[int, int] = {}
    for i in leaves:   # lowest first: the first of each leg is its foot
        if data.oMf[i].translation[2] - lowest <= tol:
            per_leg.setdefault(_leg(model, i), i)
    return [model.frames[per_leg[leg]].name for leg in sorted(per_leg)]


def _leg_conditioning(model: pin.Model, data: pin.Data, q: np.ndarray, foot: str) -> tuple[float, list[int]]:
    """(s_min / s_max of the foot's position Jacobian over its leg's joints at q, the joints' q
    indices from the hip down): the ratio the law damps below (leg_singular_rtol)."""
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    fid = model.getFrameId(foot)
    joints = [j for j in model.supports[model.frames[fid].parentJoint] if j > 1]
    J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    s = np.linalg.svd(J[:, [model.joints[j].idx_v for j in joints]], compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0, [model.joints[j].idx_q for j in joints]


def _stand_on_bent_legs(model: pin.Model, data: pin.Data, q: np.ndarray, feet: list[str], bend: bool,
                        notes: list[str]) -> np.ndarray:
    """q with every leg that the law would damp (s_min / s_max below LEG_SINGULAR_RTOL) bent,
    where `bend` (no SRDF pose): over a grid of its knee (the leg's last joint) and hip (the one
    above it) angles, BEND_STEP apart within the limits, the best-conditioned pose (largest
    s_min / s_max, at least BEND_MARGIN times the threshold) with the foot below the leg's root
    by at least half their distance and within half of it of the vertical; a note either way."""
    q = q.copy()
    for foot in feet:
        ratio, cols = _leg_conditioning(model, data, q, foot)
        if len(cols) < 3 or ratio >= LEG_SINGULAR_RTOL * BEND_MARGIN:
            continue
        found = _bent_pose(model, data, q, foot, cols[-2], cols[-1]) if bend else None
        if found is not None:
            q = found
            notes.append(f"the leg of '{foot}' was near-singular at q = 0 (s_min / s_max {ratio:.2g}, the law damps "
                         f"below {LEG_SINGULAR_RTOL:g}): its knee is bent in neutral.joints")
        else:
            notes.append(f"the leg of '{foot}' is near-singular at the neutral pose (s_min / s_max {ratio:.2g}, the law "
                         f"damps below {LEG_SINGULAR_RTOL:g}): bend it in neutral.joints (or give an SRDF with a "
                         "standing pose)")
    return q


def _bent_pose(model: pin.Model, data: pin.Data, q: np.ndarray, foot: str, hip: int, knee: int) -> np.ndarray | None:
    """The search of _stand_on_bent_legs for one leg (hip, knee: q indices), or None."""
    fid = model.getFrameId(foot)
    root = _leg(model, fid)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    grid = lambda i: np.round(np.arange(max(lo[i], q[i] - MAX_BEND), min(hi[i], q[i] + MAX_BEND) + 1e-9, BEND_STEP), 9) + 0.0
    best, best_key = None, None
    for h in grid(hip):
        for k in grid(knee):
            trial = q.copy()
            trial[hip], trial[knee] = h, k
            r, _ = _leg_conditioning(model, data, trial, foot)
            top, tip = data.oMi[root].translation, data.oMf[fid].translation
            reach = float(np.linalg.norm(top - tip))
            if r < LEG_SINGULAR_RTOL * BEND_MARGIN or top[2] - tip[2] < 0.5 * reach \
                    or np.linalg.norm(tip[:2] - top[:2]) > 0.5 * reach:
                continue
            if best_key is None or r > best_key:
                best, best_key = trial, r
    return best


GENERIC_CAMERA_WORDS = {"camera", "link", "frame", "optical", "color", "depth", "parent", "rgb", "ir", "infra1",
                        "infra2", "aligned", "mount", "base"}


def camera_device(frame: str) -> str:
    """The camera device a frame belongs to, from its name: everything up to the first
    "camera" and the one word after it unless that word names a frame of the device
    (depth_camera_front_color_optical_frame and depth_camera_front_camera: depth_camera_front)."""
    words = frame.lower().split("_")
    at = next(i for i, w in enumerate(words) if "camera" in w)
    keep = at + 1 + (at + 1 < len(words) and words[at + 1] not in GENERIC_CAMERA_WORDS)
    return "_".join(frame.split("_")[:keep])


def _frame_rank(frame: str) -> int:
    """Which of a device's frames images what the law assumes (z forward, y down): a colour
    optical frame first, then any optical frame, then the rest."""
    name = frame.lower()
    return 0 if "color_optical" in name or "rgb_optical" in name else 1 if "optical" in name else 2


def _cameras(model: pin.Model, data: pin.Data, feet: list[str], notes: list[str]) -> list[CameraProposal]:
    base = data.oMi[1]
    found, aside = [], []
    for i, f in enumerate(model.frames):
        if "camera" not in f.name.lower() or f.parentJoint != 1 or f.type not in (pin.FrameType.BODY,
                                                                                  pin.FrameType.OP_FRAME):
            continue
        M = base.actInv(data.oMf[i])
        optical = "optical" in f.name.lower()
        axis, down = (M.rotation[:, 2], M.rotation[:, 1]) if optical else (M.rotation[:, 0], -M.rotation[:, 2])
        if axis[0] < np.cos(np.radians(CAMERA_CONE_DEG)):
            aside.append(f.name)
            continue
        device = camera_device(f.name)
        found.append((device, _frame_rank(f.name),
                      CameraProposal(device, M.translation.copy(), axis.copy(), down.copy(), f.name)))
    if aside:
        notes.append(f"camera frames not looking forward, left out: {', '.join(aside)}")
    devices: dict[str, list] = {}
    for device, rank, cam in found:   # one camera per device: its best-ranked frame
        devices.setdefault(device, []).append((rank, cam))
    chosen = []
    for device, frames in devices.items():
        best = min(frames, key=lambda rc: rc[0])[1]
        chosen.append(best)
        if len(frames) > 1:
            notes.append(f"camera '{device}': took frame {best.frame} of its {len(frames)} frames "
                         f"({', '.join(c.frame for _, c in frames)})")
    if chosen:
        return chosen
    hips = np.array([base.actInv(data.oMi[_leg(model, model.getFrameId(f))]).translation for f in feet])
    front = hips[:, 0].max() + CAMERA_AHEAD_M
    up = hips[:, 2].max() + CAMERA_UP_M
    forward, down = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    return [CameraProposal(side, np.array([front, y, up]), forward, down) for side, y in (("left", 0.05), ("right", -0.05))]
