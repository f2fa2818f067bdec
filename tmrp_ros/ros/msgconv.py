# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
sensor_msgs/Image <-> numpy without cv_bridge, and CameraInfo -> CameraModel. ROS-free.

Works on anything with the message's field names (rclpy messages, rosbags messages), so the node and the bag tool
share it. In: a zero-copy (H, W[, C]) view of ``msg.data`` honouring ``step`` padding (a byte-swapped copy when
``is_bigendian`` differs from this machine). Out: one copy into a fresh ``array('B')`` assigned past the setter's
second copy. Encodings (REP 118): depth ``16UC1`` (mm, 0 invalid) and ``32FC1`` (m, NaN invalid); channels
``mono8``, ``8UC1``, ``mono16``, ``16UC1``, ``32FC1``; colour ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``.
"""

from __future__ import annotations

import array
import sys
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from tmrp_ros.core.errors import EncodingError

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from tmrp_ros.core.camera import CameraModel

__all__ = [
    'CAMERA_INFO_FIELDS',
    'DEPTH_ENCODINGS',
    'ENCODINGS',
    'ImageBuffer',
    'ImageLike',
    'camera_info_key',
    'convert_depth',
    'copy_camera_info',
    'encoding_for',
    'fill_camera_info',
    'fill_image',
    'fill_image_from_buffer',
    'image_layout',
    'image_to_array',
    'scale_camera_info',
    'target_camera_info',
]

#: encoding -> (dtype, channels)
ENCODINGS: dict[str, tuple[np.dtype[Any], int]] = {
    '16UC1': (np.dtype(np.uint16), 1),
    'mono16': (np.dtype(np.uint16), 1),
    '32FC1': (np.dtype(np.float32), 1),
    'mono8': (np.dtype(np.uint8), 1),
    '8UC1': (np.dtype(np.uint8), 1),
    '16SC1': (np.dtype(np.int16), 1),
    'rgb8': (np.dtype(np.uint8), 3),
    'bgr8': (np.dtype(np.uint8), 3),
    'rgba8': (np.dtype(np.uint8), 4),
    'bgra8': (np.dtype(np.uint8), 4),
}
DEPTH_ENCODINGS = ('16UC1', '32FC1')
_HOST_BIG = sys.byteorder == 'big'


class ImageLike(Protocol):
    """The fields of sensor_msgs/Image."""

    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: Any


def image_to_array(msg: ImageLike, *, allowed: tuple[str, ...] | None = None) -> NDArray[Any]:
    """
    View an Image's pixels as a numpy array, without copying when the byte order is native.

    Args:
        msg: the image message.
        allowed: encodings the caller accepts (default: every encoding in :data:`ENCODINGS`).

    Returns:
        (H, W) or (H, W, C) array of the encoding's dtype; a view of ``msg.data`` (read-write where the buffer is).

    Raises:
        EncodingError: an unsupported encoding, or a step or data length that disagrees with the size.
    """
    enc = str(msg.encoding)
    if enc not in ENCODINGS or (allowed is not None and enc not in allowed):
        accepted = ', '.join(allowed if allowed is not None else ENCODINGS)
        msg_text = f'unsupported encoding {enc!r} (accepted: {accepted})'
        raise EncodingError(msg_text)
    dtype, channels = ENCODINGS[enc]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    row_bytes = width * channels * dtype.itemsize
    if height <= 0 or width <= 0:
        text = f'image size must be positive, got {width}x{height}'
        raise EncodingError(text)
    if step < row_bytes:
        text = f'step {step} does not fit {width} px of {enc} ({row_bytes} bytes per row)'
        raise EncodingError(text)
    buf = np.frombuffer(msg.data, dtype=np.uint8)
    if buf.size != step * height:
        text = f'data holds {buf.size} bytes, but step x height = {step} x {height} = {step * height}'
        raise EncodingError(text)
    big = bool(msg.is_bigendian)
    wire = dtype.newbyteorder('>' if big else '<') if dtype.itemsize > 1 else dtype
    if step % dtype.itemsize:
        # rows not aligned to the pixel size: one copy of the pixel bytes
        rows = np.ascontiguousarray(buf.reshape(height, step)[:, :row_bytes]).view(wire)
    else:
        rows = buf.view(wire).reshape(height, step // dtype.itemsize)[:, : width * channels]
    arr = rows.reshape(height, width, channels) if channels > 1 else rows
    if dtype.itemsize > 1 and big != _HOST_BIG:
        arr = arr.astype(dtype)  # byte-swapped, native copy
    return arr


def encoding_for(arr: NDArray[Any]) -> str:
    """The single-channel encoding of an array's dtype: uint16 -> 16UC1, float32 -> 32FC1, uint8 -> mono8."""
    table = {
        np.dtype(np.uint16): '16UC1',
        np.dtype(np.float32): '32FC1',
        np.dtype(np.uint8): 'mono8',
        np.dtype(np.int16): '16SC1',
    }
    try:
        return table[arr.dtype.newbyteorder('=')]
    except KeyError:
        text = f'no image encoding for dtype {arr.dtype}'
        raise EncodingError(text) from None


def image_layout(arr: NDArray[Any], encoding: str | None = None) -> tuple[dict[str, Any], NDArray[Any]]:
    """
    The Image fields (height, width, encoding, is_bigendian, step) of an array, and the array C-contiguous.

    Raises:
        EncodingError: the dtype or shape does not match the encoding.
    """
    enc = encoding or encoding_for(arr)
    if enc not in ENCODINGS:
        text = f'unsupported encoding {enc!r}'
        raise EncodingError(text)
    dtype, channels = ENCODINGS[enc]
    if (
        arr.dtype.newbyteorder('=') != dtype
        or (arr.ndim == 3 and arr.shape[2] != channels)
        or (arr.ndim == 2 and channels != 1)
    ):
        text = f'array of dtype {arr.dtype} and shape {arr.shape} does not match encoding {enc}'
        raise EncodingError(text)
    data = np.ascontiguousarray(arr, dtype=dtype)
    fields = {
        'height': int(data.shape[0]),
        'width': int(data.shape[1]),
        'encoding': enc,
        'is_bigendian': int(_HOST_BIG),
        'step': int(data.shape[1] * channels * dtype.itemsize),
    }
    return fields, data


def fill_image(msg: Any, arr: NDArray[Any], encoding: str | None = None) -> None:
    """
    Write an array into an Image message: size, encoding, step, endianness flag and one copy of the data.

    Args:
        msg: a sensor_msgs/Image (header is left to the caller).
        arr: (H, W) or (H, W, C) array; made C-contiguous if it is not.
        encoding: defaults to :func:`encoding_for`.
    """
    fields, data = image_layout(arr, encoding)
    for key, value in fields.items():
        setattr(msg, key, value)
    buf = array.array('B')
    buf.frombytes(data.data.cast('B'))
    if hasattr(msg, '_data'):
        msg._data = buf  # rclpy: skip the setter's second copy (ros2-from-pypi.md section 3)
    else:
        msg.data = buf


class ImageBuffer:
    """
    An image's bytes that an Image message can own without a copy, and the (H, W) array over them.

    Registering into ``array`` and handing ``data`` to the message (:func:`fill_image_from_buffer`) replaces the
    per-frame allocation and copy of :func:`fill_image`. rclpy copies a message's data while ``publish`` runs, so
    the buffer can take the next frame once that returned.
    """

    def __init__(self, height: int, width: int, dtype: np.dtype[Any] | type) -> None:
        """Allocate height * width elements of dtype (zeros), once."""
        self.dtype = np.dtype(dtype)
        self.data = array.array('B', bytes(1)) * (height * width * self.dtype.itemsize)
        self.array: NDArray[Any] = np.frombuffer(self.data, self.dtype).reshape(height, width)

    def fits(self, height: int, width: int, dtype: np.dtype[Any] | type) -> bool:
        """Whether this buffer holds an image of that size and dtype."""
        return self.array.shape == (height, width) and self.dtype == np.dtype(dtype)


def fill_image_from_buffer(msg: Any, buffer: ImageBuffer, encoding: str | None = None) -> None:
    """As :func:`fill_image` for ``buffer.array``, the message owning ``buffer.data`` (no copy)."""
    fields, _ = image_layout(buffer.array, encoding)
    for key, value in fields.items():
        setattr(msg, key, value)
    if hasattr(msg, '_data'):
        msg._data = buffer.data  # rclpy: the setter would copy it
    else:
        msg.data = buffer.data


def fill_camera_info(msg: Any, model: CameraModel) -> None:
    """
    Write a CameraModel into a CameraInfo message (header left to the caller).

    K and D as the model has them, R = identity, P = [K | 0], no binning, full-frame ROI.
    """
    p = np.zeros((3, 4))
    p[:, :3] = model.K
    msg.width = int(model.width)
    msg.height = int(model.height)
    msg.distortion_model = model.distortion_model
    msg.d = [float(c) for c in model.D]
    msg.k = [float(c) for c in model.K.ravel()]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(c) for c in p.ravel()]
    msg.binning_x = 0
    msg.binning_y = 0
    msg.roi.x_offset = 0
    msg.roi.y_offset = 0
    msg.roi.width = 0
    msg.roi.height = 0
    msg.roi.do_rectify = False


def scale_camera_info(msg: Any, width: int, height: int) -> None:
    """Resize a CameraInfo in place to width x height (K and P scaled, pixel-centre convention kept)."""
    sx = width / int(msg.width)
    sy = height / int(msg.height)
    k = np.asarray(msg.k, dtype=np.float64).reshape(3, 3).copy()
    p = np.asarray(msg.p, dtype=np.float64).reshape(3, 4).copy()
    for mat in (k, p):
        mat[0, 0] *= sx
        mat[0, 1] *= sx
        mat[0, 2] = (mat[0, 2] + 0.5) * sx - 0.5
        mat[1, 1] *= sy
        mat[1, 2] = (mat[1, 2] + 0.5) * sy - 0.5
    p[0, 3] *= sx
    p[1, 3] *= sy
    msg.k = [float(c) for c in k.ravel()]
    msg.p = [float(c) for c in p.ravel()]
    msg.width = int(width)
    msg.height = int(height)


def camera_info_key(msg: Any) -> tuple[Any, ...]:
    """The calibration content of a CameraInfo, for change detection (header excluded)."""
    roi = msg.roi
    return (
        int(msg.width),
        int(msg.height),
        str(msg.distortion_model),
        tuple(float(c) for c in msg.d),
        tuple(float(c) for c in msg.k),
        tuple(float(c) for c in msg.p),
        int(msg.binning_x),
        int(msg.binning_y),
        (int(roi.x_offset), int(roi.y_offset), int(roi.width), int(roi.height)),
        str(msg.header.frame_id),
    )


def convert_depth(depth: NDArray[Any], encoding: str) -> NDArray[Any]:
    """
    Depth in the requested output encoding.

    ``same`` returns the array; ``16UC1`` turns float metres into millimetres (rounded, 0 where invalid or beyond
    65.535 m); ``32FC1`` turns millimetres into float metres (NaN where 0).
    """
    if encoding == '16UC1' and depth.dtype == np.float32:
        mm = np.where(np.isfinite(depth), np.floor(depth * 1000.0 + 0.5), 0.0)
        out: NDArray[Any] = np.where((mm >= 1) & (mm <= 65535), mm, 0).astype(np.uint16)
        return out
    if encoding == '32FC1' and depth.dtype == np.uint16:
        out = np.where(depth > 0, depth.astype(np.float32) * np.float32(0.001), np.float32(np.nan))
        return out
    return depth


CAMERA_INFO_FIELDS = ('height', 'width', 'distortion_model', 'd', 'k', 'r', 'p', 'binning_x', 'binning_y', 'roi')


def copy_camera_info(dst: Any, src: Any) -> None:
    """Copy the calibration fields (not the header) of one CameraInfo-like object into another."""
    for field in CAMERA_INFO_FIELDS:
        setattr(dst, field, getattr(src, field))


def target_camera_info(dst: Any, rgb_info: Any, target: CameraModel, calibration: str) -> None:
    """
    The camera_info published with registered images: the RGB one, as the registration used it.

    With ``rectified`` calibration the images are undistorted (D empty); when the output size differs from the RGB
    image (target size or scale) K and P are rescaled. Header left to the caller.
    """
    copy_camera_info(dst, rgb_info)
    if calibration == 'rectified':
        dst.d = []
        dst.distortion_model = 'plumb_bob'
    if (int(dst.width), int(dst.height)) != (target.width, target.height):
        scale_camera_info(dst, target.width, target.height)
