"""Rendered cameras: MuJoCo draws what each rig camera sees, and the features are detected.

The scene is the robot (wbc.lab.mujoco_plant's model, posed at the true configuration of either
plant), the floor, and the target plate: a white board carrying one flat coloured dot of
DOT_RADIUS_M per target point (the dot's centre is the point), posed by the target's motion
(its rigid motion from rest, wbc.lab.motion `pose`). Plate and dots glow (emission 1, no specular
highlight), so a dot's colour does not depend on the light. Each rig camera renders at its intrinsics' size
with the field of view 2 atan(h / 2 f_y) (square pixels, the principal point at the image
centre: other intrinsics are refused), on the CPU through OSMesa (Debian's libosmesa6).

**The detector** (`detect`), for each point j (its colour PALETTE[j], at most len(PALETTE)
points): every pixel p is written as a blend of the plate's white w and a palette colour c,
p = w + a (c - w); a pixel belongs to the colour whose blend fits it best (residual below
MAX_RESIDUAL) with a >= MIN_ALPHA. The point's feature is the a-weighted centroid of its
colour's pixels, u = column + 1/2, v = row + 1/2 (px; pixel (0, 0) spans [0, 1) x [0, 1)).
A dot is **not measured** (NaN) when:

- its colour covers fewer than MIN_PIXELS pixels (out of the image, too far, hidden);
- its pixels touch the image's border (cut by the border: the centroid would be biased);
- its pixels form more than one connected piece (split by an occluder);
- its weight sum a is less than FILL of the area 4 pi sqrt(det C) of the ellipse with its
  pixels' covariance C, or its pixels' skewness |m_3| / sigma^3 along either principal axis
  exceeds MAX_SKEW (a disc's image is an ellipse: symmetric about its centre; one more than
  about a third covered — by another dot merged over it, by anything — is not).

A cover smaller than that is not detected and biases the centroid (measured on a dot of radius
5 px: 0.25 px with a tenth of its diameter covered, 0.64 px with 15 %: tests/test_render.py
draws them); a dot under 8 pixels (radius ~1.6 px) is not measured.
"""

from __future__ import annotations

import weakref

import numpy as np
from scipy import ndimage

from ..base.errors import InputError
from .mujoco_plant import build_spec, mj_quat, mujoco, set_qpos
from ..core.robot import Robot

# channels 0 or 1 only: the light adds to a channel in proportion to it, so 0 stays 0 and 1 saturates
PALETTE = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0],
                    [1.0, 1.0, 0.0]])
DOT_RADIUS_M = 0.015   # m: 4.2 px at 1 m with f = 280 px
PLATE_MARGIN_M = 0.05  # m, the board beyond the outermost dots
MIN_ALPHA, MAX_RESIDUAL = 0.15, 0.12
MIN_PIXELS = 8
FILL = 0.75
MAX_SKEW = 0.15
OSMESA_PACKAGE = "libosmesa6"


def check_renderable(robot: Robot, n_points: int, motion) -> None:
    """InputError unless the rig's cameras, the points and the motion can be rendered."""
    for c in robot.cameras:
        k = c.intrinsics
        if abs(k.fx - k.fy) > 1e-9 * k.fx or abs(k.cx - k.width / 2) > 1e-9 or abs(k.cy - k.height / 2) > 1e-9:
            raise InputError(f"camera '{c.name}': rendered cameras need square pixels (fx = fy) and the principal "
                             f"point at the image centre, got fx {k.fx:g}, fy {k.fy:g}, c ({k.cx:g}, {k.cy:g})")
    if n_points > len(PALETTE):
        raise InputError(f"{n_points} target points: rendered cameras tell at most {len(PALETTE)} dots apart "
                         "(one colour each)")
    if not callable(getattr(motion, "pose", None)):
        raise InputError("a motion written in Python gives points, not the plate's pose: rendered cameras need "
                         "one of wbc.lab.motion's motions")


class RenderedCameras:
    """The rig's cameras rendered in MuJoCo (module doc).

    Args:
        robot: the true robot (its rig).
        settings: the plant's settings (the floor and feet of the scene).
        q0: the true configuration at the start; floor_z: the floor's height, m.
        rest: (p, 3) the target points at rest, m; plate_axes: (3, 3) the plate's right, up and
            normal (towards the cameras) as columns, ground frame.
    """

    def __init__(self, robot: Robot, settings, q0: np.ndarray, floor_z: float, rest: np.ndarray,
                 plate_axes: np.ndarray):
        self.robot, self.n_points = robot, rest.shape[0]
        spec = build_spec(robot, settings, q0, floor_z)
        centre = rest.mean(axis=0)
        U, _, Vt = np.linalg.svd(plate_axes)
        axes = U @ Vt                                              # the nearest rotation (cameras not parallel)
        self.rest_centre, self.rest_axes = centre, axes
        plate = spec.worldbody.add_body(name="plate", mocap=True, pos=centre, quat=mj_quat(axes))
        local = (rest - centre) @ axes                             # the dots in the plate's frame
        half = np.abs(local[:, :2]).max(axis=0) + PLATE_MARGIN_M
        spec.add_material(name="white", rgba=[1, 1, 1, 1], emission=1.0, specular=0.0)
        plate.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[half[0], half[1], 0.002], pos=[0, 0, -0.003],
                       material="white", contype=0, conaffinity=0)
        for j, p in enumerate(local):
            spec.add_material(name=f"dot{j}", rgba=[*PALETTE[j], 1.0], emission=1.0, specular=0.0)
            plate.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[DOT_RADIUS_M, 0.0005, 0],
                           pos=[p[0], p[1], p[2] - 0.0005], material=f"dot{j}", contype=0, conaffinity=0)
        for c in robot.cameras:   # on the body of its joint (build_spec names bodies by their joint)
            k = c.intrinsics
            cam_axes = c.rotation @ np.diag([1.0, -1.0, -1.0])         # MuJoCo's camera: x right, y up, -z ahead
            body = spec.body(robot.model.names[c.joint])
            body.add_camera(name=c.name, pos=c.position, quat=mj_quat(cam_axes),
                            fovy=float(np.degrees(2 * np.arctan2(k.height / 2, k.fy))))
        spec.visual.quality.shadowsize = 0
        spec.visual.global_.offwidth = max(c.intrinsics.width for c in robot.cameras)
        spec.visual.global_.offheight = max(c.intrinsics.height for c in robot.cameras)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.renderers = {}
        # freed at the latest when the interpreter exits, while OSMesa is still loaded (an
        # unclosed mujoco.Renderer would free its context during teardown and fail)
        weakref.finalize(self, _close, self.renderers)
        try:
            for c in robot.cameras:
                size = (c.intrinsics.height, c.intrinsics.width)
                if size not in self.renderers:
                    self.renderers[size] = mujoco.Renderer(self.model, *size)
        except Exception as exc:   # noqa: BLE001 - no OpenGL: the package it needs, in one line
            self.close()
            raise InputError(f"rendered cameras need OSMesa, Debian's package {OSMESA_PACKAGE} (apt-get install "
                             f"{OSMESA_PACKAGE}), and MUJOCO_GL=osmesa when mujoco is imported (wbc sets it unless "
                             f"mujoco was imported first): {type(exc).__name__}: {exc}") from None

    def render(self, q: np.ndarray, plate: tuple[np.ndarray, np.ndarray]) -> list[np.ndarray]:
        """Each camera's image (h, w, 3) uint8 at the true configuration q with the plate moved
        from rest by the rigid motion plate = (R, p)."""
        d = self.data
        set_qpos(d, q)
        R, p = plate
        d.mocap_pos[0] = R @ self.rest_centre + p
        d.mocap_quat[0] = mj_quat(R @ self.rest_axes)
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        images = []
        for c in self.robot.cameras:
            r = self.renderers[(c.intrinsics.height, c.intrinsics.width)]
            r.update_scene(d, camera=c.name)
            images.append(r.render().copy())
        return images

    def close(self) -> None:
        """Free the OpenGL contexts (idempotent)."""
        _close(self.renderers)


def _close(renderers: dict) -> None:
    for r in renderers.values():
        r.close()
    renderers.clear()


def detect(image: np.ndarray, n_points: int) -> np.ndarray:
    """The features (n_points, 2) px of the dots in one image (module doc), NaN: not measured."""
    pix = image.astype(float) / 255.0 - 1.0                               # p - w
    dirs = PALETTE[:n_points] - 1.0                                        # c - w
    alpha = np.einsum("hwk,jk->hwj", pix, dirs) / (dirs * dirs).sum(axis=1)
    resid = np.linalg.norm(pix[:, :, None, :] - alpha[..., None] * dirs, axis=3)
    best = np.argmin(np.where(alpha >= MIN_ALPHA, resid, np.inf), axis=2)
    out = np.full((n_points, 2), np.nan)
    h, w = image.shape[:2]
    for j in range(n_points):
        a = np.where((best == j) & (alpha[:, :, j] >= MIN_ALPHA) & (resid[:, :, j] < MAX_RESIDUAL),
                     np.clip(alpha[:, :, j], 0, 1), 0.0)
        mask = a > 0
        if mask.sum() < MIN_PIXELS:
            continue
        if mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
            continue
        if ndimage.label(mask, structure=np.ones((3, 3)))[1] != 1:
            continue
        rows, cols = np.nonzero(mask)
        weights = a[rows, cols]
        total = weights.sum()
        centre = np.array([(weights * cols).sum(), (weights * rows).sum()]) / total
        offsets = np.vstack((cols, rows)) - centre[:, None]
        cov = (weights * offsets) @ offsets.T / total
        moments, axes = np.linalg.eigh(cov)
        along = axes.T @ offsets                                           # principal coordinates
        skew = np.abs((weights * along ** 3).sum(axis=1) / total) / np.maximum(moments, 1e-12) ** 1.5
        if total < FILL * 4 * np.pi * np.sqrt(max(np.linalg.det(cov), 0.0)) or skew.max() > MAX_SKEW:
            continue
        out[j] = centre + 0.5
    return out
