# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
A ray-cast synthetic scene seen by a depth camera and a target camera, with exact ground truth for both.

The scene holds the paper's challenges: a back wall with a patch that returns no depth (valid gaps, A), a slanted
floor and a sphere (surfaces that must stay gap-free, B), a board with a round hole and a thin pole in front of the
wall (false neighbours and foreground/background separation, C and D), and the occlusion shadows they cast in the
target view. The world frame is the depth (source) camera's optical frame, metres. The sphere moves with time.

The camera pairs mimic an Azure Kinect (depth NFOV -> colour), at the paper's experiment sizes:
#1 320x288 -> 2560x1440 and #2 640x576 -> 4096x3072, with the device's lens models and extrinsic.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Protocol

import numpy as np

from tmrp_ros.core.camera import CameraModel
from tmrp_ros.core.transform import RigidTransform

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = ['Caster', 'GroundTruth', 'Scene', 'SyntheticFrame', 'camera_pair', 'render_frame']

# material ids (also the synthetic "labels" channel)
NOTHING = 0
WALL = 1
NO_RETURN = 2
FLOOR = 3
SPHERE = 4
BOARD = 5
POLE = 6
_ALBEDO = np.array([0.0, 0.6, 0.05, 0.4, 0.9, 0.7, 1.0])

#: Azure Kinect depth (NFOV, unbinned 640x576) lens, in ROS rational_polynomial order k1 k2 p1 p2 k3 k4 k5 k6.
_DEPTH_D = (0.5479398, -0.0209714, 2.0557534e-05, -7.2104158e-05, -0.0026522, 0.8896791, 0.0861302, -0.0139104)
#: Azure Kinect colour lens, same order.
_COLOR_D = (0.3301213, -2.4893966, -0.00016178, -0.00012945, 1.4536709, 0.2089121, -2.3029151, 1.3751276)
#: Azure Kinect depth -> colour extrinsic (a retail unit's factory calibration).
_R_COLOR_DEPTH = np.array(
    [
        [0.99999922513961792, 0.0011817576596513391, -0.00044814043212682009],
        [-0.0011387512786313891, 0.99628061056137085, 0.0861603245139122],
        [0.0005482942215166986, -0.086159750819206238, 0.9962812066078186],
    ]
)
_T_COLOR_DEPTH = np.array([-0.032083429396152496, -0.0022053730208426714, 0.0038836926687508821])


def camera_pair(
    source_size: tuple[int, int] = (320, 288), target_size: tuple[int, int] = (2560, 1440), *, distorted: bool = True
) -> tuple[CameraModel, CameraModel, RigidTransform]:
    """
    An Azure-Kinect-like (source, target, T_target_source) at any sizes (width, height).

    The source is the NFOV depth lens scaled to ``source_size`` (640x576 is unbinned, 320x288 binned); the target
    is the colour lens with a 16:9 or 4:3 crop matching ``target_size``'s aspect.
    """
    sw, sh = source_size
    # NFOV unbinned: fx = fy = 504.6 at 640x576, principal point (332.8, 348.8)
    s = sw / 640.0
    k_src = np.array(
        [[504.6 * s, 0, (332.8 + 0.5) * s - 0.5], [0, 504.7 * sh / 576.0, (348.8 + 0.5) * sh / 576.0 - 0.5], [0, 0, 1]]
    )
    tw, th = target_size
    # colour at 4096x3072 (4:3): fx 1957.7, fy 1958.2, cx 2047.4, cy 1555.8; 16:9 modes crop rows of the 4:3 image
    sc = tw / 4096.0
    full_h = 3072.0 * sc
    crop = (full_h - th) / 2.0
    k_dst = np.array(
        [[1957.7 * sc, 0, (2047.4 + 0.5) * sc - 0.5], [0, 1958.2 * sc, (1555.8 + 0.5) * sc - 0.5 - crop], [0, 0, 1]]
    )
    d_src = _DEPTH_D if distorted else ()
    d_dst = _COLOR_D if distorted else ()
    model = 'rational_polynomial' if distorted else 'plumb_bob'
    source = CameraModel(width=sw, height=sh, K=k_src, D=d_src, distortion_model=model)
    target = CameraModel(width=tw, height=th, K=k_dst, D=d_dst, distortion_model=model)
    return source, target, RigidTransform(rotation=_R_COLOR_DEPTH, translation=_T_COLOR_DEPTH)


@dataclasses.dataclass(frozen=True)
class Scene:
    """The geometry at time ``t`` (seconds); everything in the world (= source camera) frame, metres."""

    t: float = 0.0

    @property
    def sphere_center(self) -> NDArray[np.float64]:
        """The moving sphere's centre."""
        return np.array([-0.42 + 0.12 * math.sin(2 * math.pi * self.t / 4.0), 0.08, 1.45])

    def cast(
        self, origin: NDArray[np.float64], dirs: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
        """
        First hit along rays ``origin + s * dirs``.

        Args:
            origin: (3,) ray origin.
            dirs: (N, 3) ray directions (any length; s is measured in units of it).

        Returns:
            s: (N,) float64 ray parameter of the first hit, inf for none; material: (N,) int8 id.
        """
        n = dirs.shape[0]
        best = np.full(n, np.inf)
        mat = np.zeros(n, np.int8)

        def keep(s: NDArray[np.float64], m: int | NDArray[np.int8]) -> None:
            nearer = (s > 1e-9) & (s < best)
            best[nearer] = s[nearer]
            mat[nearer] = m if isinstance(m, int) else m[nearer]

        with np.errstate(divide='ignore', invalid='ignore'):
            # back wall: plane n.p = c, tilted; with a patch that returns nothing
            nw = np.array([0.12, -0.08, -1.0])
            nw /= np.linalg.norm(nw)
            cw = float(nw @ np.array([0.0, 0.0, 3.0]))
            s = (cw - nw @ origin) / (dirs @ nw)
            p = origin + s[:, None] * dirs
            patch = (p[:, 0] > 0.55) & (p[:, 0] < 0.95) & (p[:, 1] > -0.65) & (p[:, 1] < -0.3)
            keep(s, np.where(patch, NO_RETURN, WALL).astype(np.int8))
            # floor y = 0.75 up to the wall
            s = (0.75 - origin[1]) / dirs[:, 1]
            keep(s, FLOOR)
            # sphere
            c = self.sphere_center
            oc = origin - c
            a = np.einsum('ij,ij->i', dirs, dirs)
            b = 2 * (dirs @ oc)
            disc = b * b - 4 * a * (oc @ oc - 0.28**2)
            s = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf)
            keep(s, SPHERE)
            # board with a round hole: rectangle rotated 30 degrees about y
            ang = math.radians(30.0)
            nb = np.array([math.sin(ang), 0.0, -math.cos(ang)])
            ex = np.array([math.cos(ang), 0.0, math.sin(ang)])
            cb = np.array([0.42, -0.05, 1.9])
            s = ((cb - origin) @ nb) / (dirs @ nb)
            p = origin + s[:, None] * dirs - cb
            lx = p @ ex
            ly = p[:, 1]
            inside = (np.abs(lx) < 0.3) & (np.abs(ly) < 0.28) & (lx * lx + ly * ly > 0.09**2)
            keep(np.where(inside, s, np.inf), BOARD)
            # thin vertical pole (cylinder about the y axis through x = 0.05, z = 1.1), radius 15 mm
            ox, oz = origin[0] - 0.05, origin[2] - 1.1
            a2 = dirs[:, 0] ** 2 + dirs[:, 2] ** 2
            b2 = 2 * (dirs[:, 0] * ox + dirs[:, 2] * oz)
            c2 = ox * ox + oz * oz - 0.015**2
            disc = b2 * b2 - 4 * a2 * c2
            s = np.where(disc >= 0, (-b2 - np.sqrt(np.maximum(disc, 0))) / (2 * a2), np.inf)
            py = origin[1] + s * dirs[:, 1]
            keep(np.where(py < 0.75, s, np.inf), POLE)
        return best, mat


@dataclasses.dataclass(frozen=True)
class GroundTruth:
    """
    What the target camera sees, by ray casting.

    Attributes:
        depth_m: (Ht, Wt) float64 target Z of the first hit, NaN where nothing is hit.
        material: (Ht, Wt) int8 material id of the first hit.
        measurable: (Ht, Wt) bool: the hit returns depth *and* the source camera sees that very point (inside its
            image, not occluded). Pixels that are not measurable must stay empty in an ideal registration.
        occluded: (Ht, Wt) bool: the hit returns depth and lies inside the source image, but something nearer hides
            it from the source camera: the occlusion shadows.
        source_uv: (Ht, Wt, 2) float64: where the hit lies in the source image (pixels; NaN where nothing is hit
            or it does not project).
        seen: (Ht, Wt) bool: the hit returns depth and the source camera's ray to it meets nothing nearer (wherever
            it lies in the source image).
    """

    depth_m: NDArray[np.float64]
    material: NDArray[np.int8]
    measurable: NDArray[np.bool_]
    occluded: NDArray[np.bool_]
    source_uv: NDArray[np.float64]
    seen: NDArray[np.bool_]


class Caster(Protocol):
    """A ray-cast scene: first hit along rays, and its material id (see :class:`Scene`)."""

    def cast(
        self, origin: NDArray[np.float64], dirs: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
        """(s, material) of the first hit along origin + s * dirs; s inf and material NOTHING for none."""
        ...


@dataclasses.dataclass(frozen=True)
class SyntheticFrame:
    """One source frame and, optionally, the target's ground truth."""

    depth_mm: NDArray[np.uint16]
    depth_m: NDArray[np.float32]
    ir: NDArray[np.uint16]
    labels: NDArray[np.uint8]
    truth: GroundTruth | None


def _pixel_rays(cam: CameraModel) -> NDArray[np.float64]:
    rays = cam.ray_table
    dirs = np.concatenate([rays, np.ones((*rays.shape[:2], 1))], axis=2)
    return dirs.reshape(-1, 3)


def render_frame(
    source: CameraModel,
    target: CameraModel | None = None,
    T_target_source: RigidTransform | None = None,
    t: float = 0.0,
    scene: Caster | None = None,
) -> SyntheticFrame:
    """
    Ray-cast the scene at time ``t`` into the source camera (and, given target and extrinsic, the ground truth).

    Source outputs: depth (uint16 mm and float32 m, invalid where nothing returns), an IR-like uint16 intensity
    (albedo / Z^2) and the uint8 material labels, all (Hs, Ws). ``scene`` replaces the default :class:`Scene` at
    time t (its materials index the albedo table modulo its length).
    """
    if scene is None:
        scene = Scene(t)
    dirs = _pixel_rays(source)
    s, mat = scene.cast(np.zeros(3), dirs)
    ok = np.isfinite(s) & (mat != NO_RETURN) & (mat != NOTHING) & np.isfinite(dirs[:, 0])
    depth_mm = np.where(ok, np.round(s * 1000.0), 0).clip(0, 65535).astype(np.uint16)
    depth_mm = depth_mm.reshape(source.height, source.width)
    # depth in mm is what the camera reports; the float image is the same measurement in metres
    depth_f = np.where(depth_mm > 0, depth_mm.astype(np.float32) * np.float32(0.001), np.float32(np.nan))
    ir = (
        np.where(ok, 3000.0 * _ALBEDO[mat % len(_ALBEDO)] / np.maximum(s, 0.3) ** 2, 0.0)
        .clip(0, 65535)
        .astype(np.uint16)
    )
    labels = np.where(ok, mat, 0).astype(np.uint8)
    truth = None
    if target is not None and T_target_source is not None:
        inv = T_target_source.inverse()  # T_source_target
        origin = inv.translation
        tdirs = _pixel_rays(target) @ inv.rotation.T
        ts, tmat = scene.cast(origin, tdirs)
        hit = np.isfinite(ts) & np.isfinite(tdirs[:, 0])
        p_src = origin + np.where(hit, ts, 0)[:, None] * tdirs
        uv, valid = source.project(p_src)
        inside = (
            valid & (uv[:, 0] >= 0) & (uv[:, 0] <= source.width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= source.height - 1)
        )
        back, _ = scene.cast(np.zeros(3), p_src / np.where(hit, p_src[:, 2], 1.0)[:, None])
        seen = np.abs(back - p_src[:, 2]) <= 1e-6 + 1e-5 * p_src[:, 2]
        measurable = hit & inside & seen & (tmat != NO_RETURN)
        shape = (target.height, target.width)
        truth = GroundTruth(
            depth_m=np.where(hit, ts, np.nan).reshape(shape),
            material=np.where(hit, tmat, NOTHING).astype(np.int8).reshape(shape),
            measurable=measurable.reshape(shape),
            occluded=(hit & inside & ~seen & (tmat != NO_RETURN)).reshape(shape),
            source_uv=np.where((hit & valid)[:, None], uv, np.nan).reshape(*shape, 2),
            seen=(hit & valid & seen & (tmat != NO_RETURN)).reshape(shape),
        )
    return SyntheticFrame(
        depth_mm=depth_mm,
        depth_m=depth_f.astype(np.float32),
        ir=ir.reshape(depth_mm.shape),
        labels=labels.reshape(depth_mm.shape),
        truth=truth,
    )
