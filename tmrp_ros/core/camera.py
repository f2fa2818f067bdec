# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Camera models: intrinsics, lens distortion, projection and per-pixel ray tables.

Conventions of the whole package, stated once here:

- **Pixels.** Pixel centres sit at integer coordinates (OpenCV): pixel (u, v) = (column, row) is sampled at the
  continuous point (u, v); the top-left pixel's centre is (0, 0). Images are (H, W) row-major arrays, v pointing down.
- **Frames.** Optical frames (x right, y down, z forward). Normalized image coordinates are (x, y) = (X/Z, Y/Z).
- **Units.** Metres for 3D points and depth; depth images are float32 metres with NaN (and inf, 0) invalid, or
  uint16 millimetres with 0 invalid (REP 118). Depth is Z along the optical axis, never Euclidean range.
- **Extrinsics.** ``T_target_source`` maps source-frame points into the target frame (:mod:`.transform`).

Distortion models follow ROS' CameraInfo names: ``plumb_bob`` (k1 k2 p1 p2 k3), ``rational_polynomial``
(k1 k2 p1 p2 k3 k4 k5 k6) and ``equidistant`` (k1 k2 k3 k4, OpenCV's fisheye model). An empty D means no distortion.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np
import yaml

from tmrp_ros.core import _lens
from tmrp_ros.core.errors import CalibrationError, InputError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, NDArray

__all__ = ['CameraInfoLike', 'CameraModel', 'DistortionModel', 'RoiLike']

DistortionModel = Literal['plumb_bob', 'rational_polynomial', 'equidistant']

#: Residual, in pixels, at which iterative undistortion counts as converged.
UNDISTORT_TOLERANCE_PX = 1e-6

_D_LENGTHS: dict[str, tuple[int, ...]] = {
    'plumb_bob': (0, 4, 5),
    'rational_polynomial': (0, 4, 5, 6, 7, 8),
    'equidistant': (0, 4),
}
_MODEL_ALIASES = {'': 'plumb_bob', 'none': 'plumb_bob', 'fisheye': 'equidistant'}


class RoiLike(Protocol):
    """The fields of sensor_msgs/RegionOfInterest that matter here."""

    x_offset: int
    y_offset: int
    width: int
    height: int


class CameraInfoLike(Protocol):
    """The fields of sensor_msgs/CameraInfo (rclpy or rosbags message, or anything with those names)."""

    width: int
    height: int
    distortion_model: str
    d: Sequence[float]
    k: Sequence[float]
    p: Sequence[float]
    binning_x: int
    binning_y: int
    roi: RoiLike


class CameraModel:
    """
    A calibrated camera: image size, intrinsic matrix and lens distortion.

    Attributes:
        width: image width in pixels.
        height: image height in pixels.
        K: (3, 3) float64 intrinsic matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]], pixels.
        D: distortion coefficients in the order of ``distortion_model``; empty for none.
        distortion_model: ``plumb_bob``, ``rational_polynomial`` or ``equidistant``.

    Raises:
        CalibrationError: zero, negative or non-finite focal lengths, a malformed K, a D of the wrong length, an
            unknown distortion model, or a non-positive size.
    """

    width: int
    height: int
    K: NDArray[np.float64]
    D: tuple[float, ...]
    distortion_model: str

    def __init__(
        self, width: int, height: int, K: ArrayLike, D: ArrayLike = (), distortion_model: str = 'plumb_bob'
    ) -> None:
        """Validate and normalise the fields."""
        if isinstance(width, bool) or isinstance(height, bool):
            msg = f'camera size must be integers, got width={width!r}, height={height!r}'
            raise CalibrationError(msg)
        try:
            w_int = int(width)
            h_int = int(height)
        except (TypeError, ValueError):
            msg = f'camera size must be integers, got width={width!r}, height={height!r}'
            raise CalibrationError(msg) from None
        if w_int != width or h_int != height or w_int <= 0 or h_int <= 0:
            msg = f'camera size must be positive integers, got width={width!r}, height={height!r}'
            raise CalibrationError(msg)
        try:
            k_mat = np.array(K, dtype=np.float64)
        except (TypeError, ValueError):
            msg = f'K must be a 3x3 numeric matrix, got {K!r}'
            raise CalibrationError(msg) from None
        if k_mat.size == 9:
            k_mat = k_mat.reshape(3, 3)
        if k_mat.shape != (3, 3) or not np.all(np.isfinite(k_mat)):
            msg = f'K must be a finite 3x3 matrix, got {k_mat.tolist()}'
            raise CalibrationError(msg)
        fx, fy = k_mat[0, 0], k_mat[1, 1]
        if not (fx > 0 and fy > 0):
            msg = f'focal lengths must be positive, got fx={fx}, fy={fy} (an uncalibrated camera_info?)'
            raise CalibrationError(msg)
        if k_mat[1, 0] != 0 or k_mat[2, 0] != 0 or k_mat[2, 1] != 0 or abs(k_mat[2, 2] - 1.0) > 1e-9:
            msg = f'K must have the form [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {k_mat.tolist()}'
            raise CalibrationError(msg)
        k_mat.setflags(write=False)
        model = _MODEL_ALIASES.get(str(distortion_model), str(distortion_model))
        if model not in _D_LENGTHS:
            msg = f'unknown distortion_model {distortion_model!r}; supported: {", ".join(sorted(_D_LENGTHS))}'
            raise CalibrationError(msg)
        try:
            d = tuple(float(c) for c in np.asarray(D, dtype=np.float64).ravel())
        except (TypeError, ValueError):
            msg = f'D must be a sequence of numbers, got {D!r}'
            raise CalibrationError(msg) from None
        if len(d) not in _D_LENGTHS[model]:
            msg = f'{model} takes {_D_LENGTHS[model]} distortion coefficients, got {len(d)}: {list(d)}'
            raise CalibrationError(msg)
        if not all(math.isfinite(c) for c in d):
            msg = f'distortion coefficients must be finite, got {list(d)}'
            raise CalibrationError(msg)
        object.__setattr__(self, 'width', w_int)
        object.__setattr__(self, 'height', h_int)
        object.__setattr__(self, 'K', k_mat)
        object.__setattr__(self, 'D', d)
        object.__setattr__(self, 'distortion_model', model)

    def __setattr__(self, name: str, value: object) -> None:
        """Camera models are immutable (their ray tables are cached)."""
        msg = f'CameraModel is immutable; cannot set {name!r}'
        raise AttributeError(msg)

    def __repr__(self) -> str:
        """Readable form."""
        return (
            f'CameraModel(width={self.width}, height={self.height}, K={self.K.tolist()}, D={self.D}, '
            f'distortion_model={self.distortion_model!r})'
        )

    # ---------------------------------------------------------------- equality
    def __eq__(self, other: object) -> bool:
        """Two models are equal when size, K, D and model are equal."""
        if not isinstance(other, CameraModel):
            return NotImplemented
        return (
            self.width == other.width
            and self.height == other.height
            and bool(np.array_equal(self.K, other.K))
            and self.D == other.D
            and self.distortion_model == other.distortion_model
        )

    def __hash__(self) -> int:
        """Hash of the defining values."""
        return hash((self.width, self.height, self.K.tobytes(), self.D, self.distortion_model))

    # ---------------------------------------------------------------- accessors
    @property
    def fx(self) -> float:
        """Focal length along x, pixels."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Focal length along y, pixels."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point x, pixels."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point y, pixels."""
        return float(self.K[1, 2])

    @property
    def pixel_count(self) -> int:
        """Width times height."""
        return self.width * self.height

    @property
    def is_distorted(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return any(c != 0.0 for c in self.D)

    @functools.cached_property
    def kernel_params(self) -> tuple[NDArray[np.float64], int, NDArray[np.float64], float]:
        """(intr [fx, fy, cx, cy, skew], model code, 8 coefficients, max r^2) as the numba kernels take them."""
        intr = np.array([self.fx, self.fy, self.cx, self.cy, float(self.K[0, 1])], dtype=np.float64)
        coeffs = np.zeros(8, dtype=np.float64)
        if not self.is_distorted:
            return intr, _lens.MODEL_NONE, coeffs, math.inf
        coeffs[: len(self.D)] = self.D
        code = _lens.MODEL_EQUIDISTANT if self.distortion_model == 'equidistant' else _lens.MODEL_RATIONAL
        return intr, code, coeffs, _monotonic_radius2(code, coeffs)

    @property
    def max_radius2(self) -> float:
        """
        Largest squared normalized radius (X/Z)^2 + (Y/Z)^2 the lens model is used for.

        Polynomial lens models fold back beyond some radius (the distorted radius stops growing), where a point
        would project to a wrong pixel; such points are treated as invalid. inf when the model never folds.
        """
        return self.kernel_params[3]

    # ---------------------------------------------------------------- projection
    def project(self, points_xyz: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """
        Project camera-frame points to pixels, distortion included.

        Args:
            points_xyz: (N, 3) points in this camera's optical frame, metres (any unit works).

        Returns:
            uv: (N, 2) float64 pixel coordinates (u, v); NaN where invalid.
            valid: (N,) bool; False for Z <= 0, non-finite points and points beyond :attr:`max_radius2`.
                Points outside the image are valid (no bounds check).
        """
        pts = np.ascontiguousarray(points_xyz, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            msg = f'points_xyz must have shape (N, 3), got {pts.shape}'
            raise InputError(msg)
        intr, code, coeffs, max_r2 = self.kernel_params
        uv = np.empty((pts.shape[0], 2), dtype=np.float64)
        valid = np.empty(pts.shape[0], dtype=np.bool_)
        _lens.project_points(pts, intr, code, coeffs, max_r2, uv, valid)
        return uv, valid

    def unproject(self, uv: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """
        Undistort pixels to normalized rays at Z = 1.

        Args:
            uv: (N, 2) pixel coordinates.

        Returns:
            rays: (N, 2) float64 (x, y) with the ray (x, y, 1); NaN where not converged.
            valid: (N,) bool; True where the iteration reached a residual of 1e-6 px inside the lens' domain.
        """
        pix = np.ascontiguousarray(uv, dtype=np.float64)
        if pix.ndim != 2 or pix.shape[1] != 2:
            msg = f'uv must have shape (N, 2), got {pix.shape}'
            raise InputError(msg)
        intr, code, coeffs, max_r2 = self.kernel_params
        rays = np.empty_like(pix)
        valid = np.empty(pix.shape[0], dtype=np.bool_)
        _lens.unproject_pixels(pix, intr, code, coeffs, max_r2, UNDISTORT_TOLERANCE_PX, rays, valid)
        return rays, valid

    @functools.cached_property
    def ray_table(self) -> NDArray[np.float64]:
        """
        Per-pixel normalized rays, computed once per calibration.

        Returns:
            (H, W, 2) float64, read-only: (x, y) of the ray (x, y, 1) through each pixel centre, by Newton
            undistortion run to a residual of at most 1e-6 px (OpenCV's default of 5 fixed-point iterations is off
            by pixels at the edges of wide lenses). NaN where the iteration does not converge.
        """
        intr, code, coeffs, max_r2 = self.kernel_params
        rays = np.empty((self.height, self.width, 2), dtype=np.float64)
        _lens.build_ray_table(self.width, self.height, intr, code, coeffs, max_r2, UNDISTORT_TOLERANCE_PX, rays)
        rays.setflags(write=False)
        return rays

    # ---------------------------------------------------------------- constructors
    @classmethod
    def from_camera_info(cls, info: CameraInfoLike, calibration: Literal['raw', 'rectified'] = 'raw') -> CameraModel:
        """
        Build the model of the image a CameraInfo describes.

        Args:
            info: a sensor_msgs/CameraInfo or anything with its fields.
            calibration: ``raw`` uses K and D (images straight from the driver, ``image_raw``); ``rectified`` uses
                P and no distortion (``image_rect``, as depth_image_proc does). P's Tx/Ty are ignored.

        Binning and ROI are applied: the model describes the binned crop that is actually published. With pixel
        centres at integer coordinates a binned pixel i covers full-resolution pixels b*i .. b*i+b-1, so
        cx' = (cx - x_offset - (b-1)/2) / b.

        Raises:
            CalibrationError: zero or non-finite intrinsics (for example an all-zero, uncalibrated P), an unknown
                distortion model, a bad binning or ROI.
        """
        if calibration not in ('raw', 'rectified'):
            msg = f"calibration must be 'raw' or 'rectified', got {calibration!r}"
            raise CalibrationError(msg)
        full_w = int(info.width)
        full_h = int(info.height)
        bx = int(info.binning_x) or 1
        by = int(info.binning_y) or 1
        if bx < 1 or by < 1:
            msg = f'binning must be >= 0, got binning_x={info.binning_x}, binning_y={info.binning_y}'
            raise CalibrationError(msg)
        roi = info.roi
        if int(roi.width) == 0 and int(roi.height) == 0 and int(roi.x_offset) == 0 and int(roi.y_offset) == 0:
            x0, y0, roi_w, roi_h = 0, 0, full_w, full_h
        else:
            x0, y0, roi_w, roi_h = int(roi.x_offset), int(roi.y_offset), int(roi.width), int(roi.height)
            if roi_w <= 0 or roi_h <= 0 or x0 + roi_w > full_w or y0 + roi_h > full_h:
                msg = f'ROI (x={x0}, y={y0}, w={roi_w}, h={roi_h}) does not fit the {full_w}x{full_h} image'
                raise CalibrationError(msg)
        if calibration == 'rectified':
            p_flat = np.asarray(info.p, dtype=np.float64).ravel()
            if p_flat.size != 12:
                msg = f'P must have 12 elements, got {p_flat.size}'
                raise CalibrationError(msg)
            p = p_flat.reshape(3, 4)
            k = np.array([[p[0, 0], p[0, 1], p[0, 2]], [0.0, p[1, 1], p[1, 2]], [0.0, 0.0, 1.0]])
            d: tuple[float, ...] = ()
            model = 'plumb_bob'
        else:
            k_flat = np.asarray(info.k, dtype=np.float64).ravel()
            if k_flat.size != 9:
                msg = f'K must have 9 elements, got {k_flat.size}'
                raise CalibrationError(msg)
            k = k_flat.reshape(3, 3).copy()
            d = tuple(float(c) for c in info.d)
            model = info.distortion_model
        k = k.copy()
        k[0, 0] /= bx
        k[0, 1] /= bx
        k[0, 2] = (k[0, 2] - x0 - (bx - 1) / 2.0) / bx
        k[1, 1] /= by
        k[1, 2] = (k[1, 2] - y0 - (by - 1) / 2.0) / by
        return cls(width=roi_w // bx, height=roi_h // by, K=k, D=d, distortion_model=model)

    @classmethod
    def from_yaml(cls, source: str | Path, calibration: Literal['raw', 'rectified'] = 'raw') -> CameraModel:
        """
        Read the camera_calibration YAML format (what camera_info_manager loads).

        Args:
            source: a path to the file, or the YAML text itself.
            calibration: ``raw`` (camera_matrix + distortion) or ``rectified`` (projection_matrix).

        Raises:
            CalibrationError: the file lacks a field or holds unusable values.
        """
        text = Path(source).read_text() if isinstance(source, Path) else source
        if isinstance(source, str) and '\n' not in source and Path(source).is_file():
            text = Path(source).read_text()
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as err:
            msg = f'camera calibration YAML does not parse: {err}'
            raise CalibrationError(msg) from None
        if not isinstance(doc, dict):
            msg = 'camera calibration YAML must be a mapping'
            raise CalibrationError(msg)
        try:
            width = doc['image_width']
            height = doc['image_height']
            if calibration == 'rectified':
                p34 = np.asarray(doc['projection_matrix']['data'], dtype=np.float64).reshape(3, 4)
                k = np.array([[p34[0, 0], p34[0, 1], p34[0, 2]], [0.0, p34[1, 1], p34[1, 2]], [0.0, 0.0, 1.0]])
                return cls(width=width, height=height, K=k)
            k = np.asarray(doc['camera_matrix']['data'], dtype=np.float64).reshape(3, 3)
            dist = doc.get('distortion_coefficients') or {'data': []}
            return cls(
                width=width,
                height=height,
                K=k,
                D=tuple(dist.get('data') or ()),
                distortion_model=doc.get('distortion_model', 'plumb_bob') or 'plumb_bob',
            )
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, CalibrationError):
                raise
            msg = f'camera calibration YAML lacks or mangles a field: {err!r}'
            raise CalibrationError(msg) from None

    def to_yaml(self, camera_name: str = 'camera') -> str:
        """Write the camera_calibration YAML format (identity R, P = [K | 0])."""
        n_d = len(self.D)
        p = np.zeros((3, 4))
        p[:, :3] = self.K
        doc = {
            'image_width': self.width,
            'image_height': self.height,
            'camera_name': camera_name,
            'camera_matrix': {'rows': 3, 'cols': 3, 'data': [float(v) for v in self.K.ravel()]},
            'distortion_model': self.distortion_model,
            'distortion_coefficients': {'rows': 1, 'cols': n_d, 'data': list(self.D)},
            'rectification_matrix': {'rows': 3, 'cols': 3, 'data': [float(v) for v in np.eye(3).ravel()]},
            'projection_matrix': {'rows': 3, 'cols': 4, 'data': [float(v) for v in p.ravel()]},
        }
        return str(yaml.safe_dump(doc, sort_keys=False))

    def scaled(self, width: int, height: int) -> CameraModel:
        """The same lens resampled to another image size (pixel-centre convention kept)."""
        sx = width / self.width
        sy = height / self.height
        k = self.K.copy()
        k[0, 0] *= sx
        k[0, 1] *= sx
        k[0, 2] = (k[0, 2] + 0.5) * sx - 0.5
        k[1, 1] *= sy
        k[1, 2] = (k[1, 2] + 0.5) * sy - 0.5
        return CameraModel(width=width, height=height, K=k, D=self.D, distortion_model=self.distortion_model)


def _monotonic_radius2(code: int, coeffs: NDArray[np.float64]) -> float:
    """Squared normalized radius up to which the radial distortion keeps growing (inf if it always does)."""
    theta = np.linspace(1e-6, np.deg2rad(89.9), 200_001)
    r = np.tan(theta)
    k = coeffs
    if code == _lens.MODEL_EQUIDISTANT:
        t2 = theta * theta
        rd = theta * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
    else:
        r2 = r * r
        with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
            rd = r * (1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]))) / (1.0 + r2 * (k[5] + r2 * (k[6] + r2 * k[7])))
    with np.errstate(invalid='ignore'):
        bad = ~(np.diff(rd) > 0) | ~np.isfinite(rd[1:])
    if not bad.any():
        return math.inf
    first = int(np.argmax(bad))
    return float(r[first] ** 2)
