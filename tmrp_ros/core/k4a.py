# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Azure Kinect: the factory calibration and the Sensor SDK's point conversions, congruent with the SDK.

Built from the description in shared/docs/azure-kinect.md (SDK commit 8bb59caa), not from SDK code. The SDK's
conventions differ from the rest of this package in three ways, all handled here: its 3D unit is the millimetre,
its arithmetic is float32, and its per-mode intrinsics come from unitized, corner-origin factory values by
c = c_n * B - O - 0.5 and f = f_n * B with the mode's binned size B and crop O (the paper's "three unknown
constants" are exactly that scale and offset). Pixel coordinates are centre-origin, as everywhere in tmrp_ros.

- Parameters in the JSON: cx, cy, fx, fy, k1..k6, codx, cody, p2, p1 (p2 before p1).
- A MetricRadius <= 0.0001 becomes 1.7; projection refuses normalized radii beyond it.
- Brown-Conrady and the deprecated Rational6KT (tangential cross terms without the factor 2).
- The colour camera's Rt maps depth-camera points into the colour camera (translation in metres in the JSON).
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from tmrp_ros.core.errors import CalibrationError, InputError
from tmrp_ros.core.k4a_lens import K4aIntrinsics, _project, _unproject, xy_table
from tmrp_ros.core.registration import Registration
from tmrp_ros.core.transform import RigidTransform

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray


__all__ = ['COLOR_RESOLUTIONS', 'DEPTH_MODES', 'K4aCalibration', 'K4aIntrinsics', 'xy_table']

F32 = np.float32
Camera = Literal['depth', 'color']

#: depth mode -> (binned calibration size B, crop offset O, output size), pixels (width, height)
DEPTH_MODES: dict[str, tuple[tuple[int, int], tuple[int, int], tuple[int, int]]] = {
    'NFOV_2X2BINNED': ((512, 512), (96, 90), (320, 288)),
    'NFOV_UNBINNED': ((1024, 1024), (192, 180), (640, 576)),
    'WFOV_2X2BINNED': ((512, 512), (0, 0), (512, 512)),
    'WFOV_UNBINNED': ((1024, 1024), (0, 0), (1024, 1024)),
    'PASSIVE_IR': ((1024, 1024), (0, 0), (1024, 1024)),
}
#: colour resolution -> (binned calibration size B, crop offset O, output size)
COLOR_RESOLUTIONS: dict[str, tuple[tuple[int, int], tuple[int, int], tuple[int, int]]] = {
    '720P': ((1280, 960), (0, 120), (1280, 720)),
    '1080P': ((1920, 1440), (0, 180), (1920, 1080)),
    '1440P': ((2560, 1920), (0, 240), (2560, 1440)),
    '1536P': ((2048, 1536), (0, 0), (2048, 1536)),
    '2160P': ((3840, 2880), (0, 360), (3840, 2160)),
    '3072P': ((4096, 3072), (0, 0), (4096, 3072)),
}
BROWN_CONRADY = 'CALIBRATION_LensDistortionModelBrownConrady'
RATIONAL_6KT = 'CALIBRATION_LensDistortionModelRational6KT'
_MIN_METRIC_RADIUS = 0.0001
_DEFAULT_METRIC_RADIUS = 1.7


def _mode_intrinsics(
    params: list[float],
    sensor: tuple[int, int],
    mode: tuple[tuple[int, int], tuple[int, int], tuple[int, int]],
    metric_radius: float,
    rational: bool,
    *,
    color: bool,
) -> K4aIntrinsics:
    cx_n, cy_n, fx_n, fy_n = (F32(v) for v in params[:4])
    sw, sh = sensor
    if color:
        if sw * 3 // 4 == sh:
            pass
        elif sw * 9 // 16 == sh:
            # legacy 16:9 calibration: first onto the 4:3 4096x3072 frame (B = 4096x2304, O = (0, -384)), normalized
            cy_n = F32((cy_n * F32(2304) + F32(384)) / F32(3072))
            fy_n = F32(fy_n * F32(2304) / F32(3072))
        else:
            msg = f'a colour calibration must be 4:3 or 16:9, got {sw}x{sh}'
            raise CalibrationError(msg)
    (bw, bh), (ox, oy), (w, h) = mode
    half = F32(0.5)
    return K4aIntrinsics(
        width=w,
        height=h,
        cx=float(F32(cx_n * F32(bw) - F32(ox) - half)),
        cy=float(F32(cy_n * F32(bh) - F32(oy) - half)),
        fx=float(F32(fx_n * F32(bw))),
        fy=float(F32(fy_n * F32(bh))),
        k=tuple(float(F32(v)) for v in params[4:10]),  # type: ignore[arg-type]
        codx=float(F32(params[10])),
        cody=float(F32(params[11])),
        p2=float(F32(params[12])),
        p1=float(F32(params[13])),
        metric_radius=float(F32(metric_radius)),
        rational_6kt=rational,
    )


class K4aCalibration:
    """
    An Azure Kinect's calibration for one depth mode and colour resolution.

    Attributes:
        depth_mode, color_resolution: the modes.
        depth_intrinsics, color_intrinsics: :class:`K4aIntrinsics` of the modes.
        depth_camera, color_camera: the same as :class:`~tmrp_ros.core.CameraModel` (rational_polynomial).
        depth_to_color: ``T_color_depth`` as a :class:`~tmrp_ros.core.RigidTransform` (metres).
    """

    def __init__(
        self,
        depth: K4aIntrinsics,
        color: K4aIntrinsics,
        rotation: ArrayLike,
        translation_mm: ArrayLike,
        depth_mode: str,
        color_resolution: str,
    ) -> None:
        """Hold the mode intrinsics and the depth -> colour extrinsic (float32, mm)."""
        self.depth_intrinsics = depth
        self.color_intrinsics = color
        self.rotation = np.asarray(rotation, dtype=F32).reshape(3, 3)
        self.translation_mm = np.asarray(translation_mm, dtype=F32).reshape(3)
        self.depth_mode = depth_mode
        self.color_resolution = color_resolution
        self.depth_camera = depth.camera_model()
        self.color_camera = color.camera_model()
        self.depth_to_color = RigidTransform(
            rotation=_orthonormalize(self.rotation.astype(np.float64)),
            translation=self.translation_mm.astype(np.float64) / 1000.0,
        )

    @classmethod
    def from_json(cls, text: str, depth_mode: str = 'NFOV_UNBINNED', color_resolution: str = '720P') -> K4aCalibration:
        """
        Parse the raw calibration JSON (a device's, or an MKV recording's calibration.json attachment).

        Raises:
            CalibrationError: malformed JSON, a missing camera, an unknown mode, a bad model or parameter count.
        """
        if depth_mode not in DEPTH_MODES:
            msg = f'unknown depth mode {depth_mode!r}; one of {", ".join(DEPTH_MODES)}'
            raise CalibrationError(msg)
        if color_resolution not in COLOR_RESOLUTIONS:
            msg = f'unknown colour resolution {color_resolution!r}; one of {", ".join(COLOR_RESOLUTIONS)}'
            raise CalibrationError(msg)
        try:
            doc = json.loads(text)
            cams = doc['CalibrationInformation']['Cameras']
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            msg = f'not an Azure Kinect calibration JSON: {err}'
            raise CalibrationError(msg) from None
        found: dict[str, dict[str, Any]] = {}
        for cam in cams:
            loc = cam.get('Location')
            if loc == 'CALIBRATION_CameraLocationD0':
                found['depth'] = cam
            elif loc == 'CALIBRATION_CameraLocationPV0':
                found['color'] = cam
        for need in ('depth', 'color'):
            if need not in found:
                msg = f'the calibration has no {need} camera'
                raise CalibrationError(msg)
        intr = {}
        for name, cam in found.items():
            try:
                model = cam['Intrinsics']['ModelType']
                params = [float(p) for p in cam['Intrinsics']['ModelParameters']]
                count = int(cam['Intrinsics']['ModelParameterCount'])
                sensor = (int(cam['SensorWidth']), int(cam['SensorHeight']))
                radius = float(cam.get('MetricRadius', 0.0))
            except (KeyError, TypeError, ValueError) as err:
                msg = f'{name} camera: malformed intrinsics: {err!r}'
                raise CalibrationError(msg) from None
            if model not in (BROWN_CONRADY, RATIONAL_6KT):
                msg = f'{name} camera: unsupported lens model {model!r}'
                raise CalibrationError(msg)
            if count < 14 or len(params) < 14:
                msg = f'{name} camera: need at least 14 model parameters, got {count} ({len(params)} given)'
                raise CalibrationError(msg)
            if not all(math.isfinite(p) for p in params[:14]):
                msg = f'{name} camera: non-finite model parameters'
                raise CalibrationError(msg)
            if radius <= _MIN_METRIC_RADIUS:
                radius = _DEFAULT_METRIC_RADIUS
            if name == 'depth':
                if sensor != (1024, 1024):
                    msg = f'the depth calibration must be 1024x1024, got {sensor[0]}x{sensor[1]}'
                    raise CalibrationError(msg)
                mode = DEPTH_MODES[depth_mode]
            else:
                mode = COLOR_RESOLUTIONS[color_resolution]
            intr[name] = _mode_intrinsics(params, sensor, mode, radius, model == RATIONAL_6KT, color=name == 'color')
        try:
            rt = found['color']['Rt']
            rot = np.asarray(rt['Rotation'], dtype=F32).reshape(3, 3)
            trans_mm = np.asarray(rt['Translation'], dtype=F32).reshape(3) * F32(1000.0)
        except (KeyError, TypeError, ValueError) as err:
            msg = f'colour camera: malformed Rt: {err!r}'
            raise CalibrationError(msg) from None
        return cls(intr['depth'], intr['color'], rot, trans_mm, depth_mode, color_resolution)

    # ---------------------------------------------------------------- conversions (mm, float32, SDK semantics)
    def _intr(self, camera: str) -> NDArray[np.float32]:
        if camera == 'depth':
            return self.depth_intrinsics.array()
        if camera == 'color':
            return self.color_intrinsics.array()
        msg = f"camera must be 'depth' or 'color', got {camera!r}"
        raise InputError(msg)

    def convert_3d_to_3d(self, xyz_mm: ArrayLike, source: Camera, target: Camera) -> NDArray[np.float32]:
        """(N, 3) points in the source camera (mm) -> the target camera (mm); source == target passes through."""
        self._intr(source)
        self._intr(target)
        pts: NDArray[np.float32] = np.asarray(xyz_mm, dtype=F32).reshape(-1, 3)
        if source == target:
            same: NDArray[np.float32] = pts.copy()
            return same
        if source == 'depth':
            out = pts @ self.rotation.T + self.translation_mm
        else:
            out = (pts - self.translation_mm) @ self.rotation
        result: NDArray[np.float32] = out.astype(F32)
        return result

    def convert_3d_to_2d(
        self, xyz_mm: ArrayLike, source: Camera, target: Camera
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """(N, 3) source-camera points (mm) -> (N, 2) target pixels and validity (Z > 0, within the metric radius)."""
        pts = self.convert_3d_to_3d(xyz_mm, source, target)
        z = pts[:, 2]
        with np.errstate(divide='ignore', invalid='ignore'):
            x = np.where(z > 0, pts[:, 0] / z, F32(0)).astype(F32)
            y = np.where(z > 0, pts[:, 1] / z, F32(0)).astype(F32)
        u, v, ok, *_ = _project(self._intr(target), x, y)
        valid = ok & (z > 0)
        uv = np.where(valid[:, None], np.column_stack([u, v]), F32(0)).astype(F32)
        return uv, valid

    def convert_2d_to_3d(
        self, uv: ArrayLike, depth_mm: ArrayLike, source: Camera, target: Camera
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """(N, 2) source pixels with depth (mm) -> (N, 3) points in the target camera (mm) and validity."""
        pix = np.asarray(uv, dtype=F32).reshape(-1, 2)
        d = np.broadcast_to(np.asarray(depth_mm, dtype=F32), (pix.shape[0],))
        x, y, valid = _unproject(self._intr(source), pix[:, 0].copy(), pix[:, 1].copy())
        valid = valid & (d != 0)
        pts = np.column_stack([x * d, y * d, d]).astype(F32)
        pts[~valid] = 0
        out = self.convert_3d_to_3d(pts, source, target)
        out[~valid] = 0
        return out, valid

    def convert_2d_to_2d(
        self, uv: ArrayLike, depth_mm: ArrayLike, source: Camera, target: Camera
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """(N, 2) source pixels with depth (mm) -> (N, 2) target pixels; source == target returns the input, valid."""
        pix = np.asarray(uv, dtype=F32).reshape(-1, 2)
        if source == target:
            self._intr(source)
            return pix.copy(), np.ones(pix.shape[0], bool)
        pts, valid3 = self.convert_2d_to_3d(pix, depth_mm, source, target)
        out, valid2 = self.convert_3d_to_2d(pts, target, target)
        valid = valid3 & valid2
        out[~valid] = 0
        return out, valid

    def xy_table(self, camera: Camera) -> NDArray[np.float32]:
        """(H, W, 2) float32 normalized rays at every pixel centre, as the SDK precomputes them (x = NaN invalid)."""
        return xy_table(self.depth_intrinsics if camera == 'depth' else self.color_intrinsics)

    def registration(self, method: str = 'k4a', **options: Any) -> Registration:
        """
        A :class:`~tmrp_ros.core.Registration` from this device's depth camera into its colour camera.

        ``method='k4a'`` is the SDK's CPU algorithm with the SDK's exact (float32) intrinsics; the other methods use
        the same cameras as CameraModels.
        """
        if method == 'k4a':
            options.setdefault(
                'sdk_calibration', (self.depth_intrinsics, self.color_intrinsics, self.rotation, self.translation_mm)
            )
        return Registration(self.depth_camera, self.color_camera, self.depth_to_color, method, **options)  # type: ignore[arg-type]


def _orthonormalize(rot: NDArray[np.float64]) -> NDArray[np.float64]:
    """The nearest rotation to a float32-rounded matrix (SVD), for the float64 RigidTransform."""
    u, _, vt = np.linalg.svd(rot)
    r: NDArray[np.float64] = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    return r
