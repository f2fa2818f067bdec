# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The coloured point cloud of a registered depth image: sensor_msgs/PointCloud2 in depth_image_proc's layout. ROS-free.

Layout (depth_image_proc's point_cloud_xyzrgb, ``setPointCloud2FieldsByString(2, "xyz", "rgb")``): fields x, y, z
(float32 at bytes 0, 4, 8) and rgb (float32 at byte 16: the bits of the uint32 ``0x00RRGGBB``), point_step 32,
little-endian. Points are in the RGB optical frame (the registered image's frame), metres: pixel (u, v) with
depth Z becomes Z * (x, y, 1), (x, y) the RGB camera model's undistorted ray through the pixel centre (the same
model the registration projected with). Organized: height x width of the image, NaN x, y, z where the depth is
invalid, is_dense false. Dense: one row of the valid points only, in row-major order, is_dense true.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from tmrp_ros.core.errors import EncodingError, InputError
from tmrp_ros.core.kernels.points import count_valid_rows, write_points

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from tmrp_ros.core import CameraModel

__all__ = ['POINT_DTYPE', 'POINT_FIELDS', 'PointCloud', 'PointCloudBuilder', 'pack_rgb', 'warm_up_points']

#: (name, offset, PointField datatype, count); 7 is PointField.FLOAT32
POINT_FIELDS: tuple[tuple[str, int, int, int], ...] = (
    ('x', 0, 7, 1),
    ('y', 4, 7, 1),
    ('z', 8, 7, 1),
    ('rgb', 16, 7, 1),
)
POINT_DTYPE = np.dtype(
    {'names': ['x', 'y', 'z', 'rgb'], 'formats': ['<f4', '<f4', '<f4', '<u4'], 'offsets': [0, 4, 8, 16], 'itemsize': 32}
)


@dataclasses.dataclass(frozen=True)
class PointCloud:
    """The PointCloud2 fields of one cloud (header left to the caller)."""

    height: int
    width: int
    #: (height * width,) of POINT_DTYPE; ``data.view(np.uint8)`` is the message's data
    points: NDArray[Any]
    is_dense: bool

    @property
    def point_step(self) -> int:
        """Bytes per point."""
        return POINT_DTYPE.itemsize

    @property
    def row_step(self) -> int:
        """Bytes per row."""
        return POINT_DTYPE.itemsize * self.width


def pack_rgb(rgb_u8: NDArray[np.uint8]) -> NDArray[np.uint32]:
    """(..., 3) uint8 R, G, B -> (...,) uint32 0x00RRGGBB (PCL's packed rgb)."""
    c = rgb_u8.astype(np.uint32)
    packed: NDArray[np.uint32] = np.bitwise_or(
        np.left_shift(c[..., 0], 16), np.left_shift(c[..., 1], 8), dtype=np.uint32
    )
    packed |= c[..., 2]
    return packed


def _as_rgb(image: NDArray[Any], encoding: str, height: int, width: int) -> NDArray[np.uint8]:
    """An RGB image (rgb8, bgr8, rgba8, bgra8, mono8) as (height, width, 3) uint8 R, G, B, resized if it differs."""
    if encoding in ('rgb8', 'rgba8'):
        rgb = image[:, :, :3]
    elif encoding in ('bgr8', 'bgra8'):
        rgb = image[:, :, 2::-1]
    elif encoding in ('mono8', '8UC1'):
        rgb = np.repeat(image[:, :, None], 3, axis=2)
    else:
        msg = f'the RGB image for points must be rgb8, bgr8, rgba8, bgra8 or mono8, got {encoding}'
        raise EncodingError(msg)
    if rgb.shape[:2] != (height, width):  # a target scaled against the RGB image: sample it at the output's pixels
        rgb = cv2.resize(np.ascontiguousarray(rgb), (width, height), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(rgb, dtype=np.uint8)


class PointCloudBuilder:
    """Turns registered depth plus the RGB image into a cloud; the target's rays are computed once."""

    def __init__(self, target: CameraModel) -> None:
        """Rays of every target pixel (float32 x and y planes), from the target camera model."""
        rays = target.ray_table
        self.target = target
        self._rx = np.ascontiguousarray(rays[..., 0], dtype=np.float32)
        self._ry = np.ascontiguousarray(rays[..., 1], dtype=np.float32)
        self._row_start = np.zeros(target.height, dtype=np.int64)

    def build(
        self, depth: NDArray[Any], rgb: NDArray[Any] | None, rgb_encoding: str = 'rgb8', *, organized: bool = True
    ) -> PointCloud:
        """
        The cloud of one frame.

        Args:
            depth: (Ht, Wt) registered depth, uint16 mm (0 invalid) or float32 m (NaN invalid), target raster.
            rgb: the RGB image in the target camera (any size; resized to the target's), or None for white.
            rgb_encoding: its encoding.
            organized: keep the image's shape (NaN where invalid) or only the valid points.

        Raises:
            InputError: depth of another shape or dtype.
            EncodingError: an RGB encoding that is not a colour or mono8 image.
        """
        h, w = self.target.height, self.target.width
        if depth.shape != (h, w) or depth.dtype not in (np.uint16, np.float32):
            msg = f'depth for points must be ({h}, {w}) uint16 or float32, got {depth.dtype} {depth.shape}'
            raise InputError(msg)
        colour = _as_rgb(rgb, rgb_encoding, h, w) if rgb is not None else np.zeros((1, 1, 3), np.uint8)
        scale = np.float32(0.001) if depth.dtype == np.uint16 else np.float32(1.0)
        count = h * w if organized else count_valid_rows(depth, scale, self._rx, self._row_start)
        words = np.empty((count, 8), dtype=np.uint32)
        write_points(
            depth,
            scale,
            self._rx,
            self._ry,
            colour,
            rgb is not None,
            organized,
            self._row_start,
            words.view(np.float32),
            words,
        )
        points = words.view(POINT_DTYPE).reshape(-1)
        return PointCloud(
            height=h if organized else 1, width=w if organized else count, points=points, is_dense=not organized
        )


def warm_up_points() -> None:
    """Compile (or load from numba's cache) the point kernels for uint16 and float32 depth, organized and dense."""
    from tmrp_ros.core import CameraModel

    cam = CameraModel(width=4, height=3, K=np.array([[4.0, 0, 1.5], [0, 4.0, 1.0], [0, 0, 1]]))
    builder = PointCloudBuilder(cam)
    rgb = np.zeros((3, 4, 3), np.uint8)
    for depth in (np.full((3, 4), 1000, np.uint16), np.full((3, 4), 1.0, np.float32)):
        builder.build(depth, rgb, organized=True)
        builder.build(depth, None, organized=False)
