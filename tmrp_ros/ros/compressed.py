# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
sensor_msgs/CompressedImage <-> numpy, as image_transport_plugins writes them. ROS-free (numpy, OpenCV, numba).

``compressedDepth`` (compressed_depth_image_transport): ``format`` is ``"<encoding>; compressedDepth png"`` or
``"... rvl"`` (older publishers wrote ``"<encoding>; compressedDepth"``, meaning png); ``data`` is a 12-byte
little-endian header (int32 format, 0 = inverse depth; float32 depthQuantA, depthQuantB), then the payload: a
16-bit PNG, or ``uint32 cols, uint32 rows`` and an RVL stream (:mod:`.rvl`).

- ``16UC1`` (mm): the payload holds the millimetres, lossless; the publisher zeroes values above
  ``depth_max * 1000`` first; the header's quantisation floats are not used (the plugin leaves them unset).
- ``32FC1`` (m): quantised inverse depth. With z0 = depth_quantization, A = z0 (z0 + 1), B = 1 - A / depth_max (all
  float32), a depth d < depth_max is stored as the uint16 ``trunc(A / d + B)`` and read back as ``A / (q - B)``;
  q = 0 is invalid (NaN). Lossy: the step grows with d^2 (about 1 mm at 1 m, 10 mm at 3 m with the defaults).
  Where the plugin's cast would wrap (d < A / 65535, about 0.15 m with the defaults) or divide by zero, this
  encoder writes 0 (invalid) instead; every depth the plugin represents is encoded to the same uint16 as the plugin.

``compressed`` (compressed_image_transport): ``"<encoding>; jpeg compressed bgr8"`` (colour), ``"...; jpeg
compressed mono8"``, ``"<encoding>; png compressed bgr8"`` or ``"...; png compressed "`` (mono); ``data`` is the
JPEG or PNG file. Colour is stored as BGR and turned back into the message's encoding; 16-bit JPEG is scaled by 256
as the plugin's subscriber does. A format with no ``;`` (old publishers) means mono8 or bgr8 by channel count.

Every malformed payload (a header too short, a wrong format string, a PNG that does not decode, an image of the
wrong type or size, a truncated RVL stream) raises :class:`~tmrp_ros.core.errors.EncodingError` with the reason.
"""

from __future__ import annotations

import dataclasses
import struct
from typing import TYPE_CHECKING, Any, Literal

import cv2
import numpy as np

from tmrp_ros.core.errors import EncodingError
from tmrp_ros.ros.msgconv import DEPTH_ENCODINGS, ENCODINGS, image_to_array
from tmrp_ros.ros.rvl import rvl_decode, rvl_encode

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = [
    'COMPRESSED_DEPTH',
    'CompressedDepthConfig',
    'decode_compressed',
    'decode_compressed_depth',
    'encode_compressed',
    'encode_compressed_depth',
    'is_compressed_depth',
    'message_to_array',
]

#: The CompressedImage message type name.
COMPRESSED_DEPTH = 'compressedDepth'
_HEADER = struct.Struct('<iff')  # compressionFormat (0 = INV_DEPTH), depthParam[2]
_INV_DEPTH = 0
_DEFAULT_MAX_PIXELS = 50_000_000


@dataclasses.dataclass(frozen=True)
class CompressedDepthConfig:
    """The publisher's settings (compressed_depth_image_transport's parameters and defaults, our ``compressed_depth.*``)."""

    format: Literal['png', 'rvl'] = 'png'
    #: metres; 16UC1 values above it are zeroed, 32FC1 values at or above it are invalid
    depth_max: float = 10.0
    #: depth (m) at which the 32FC1 quantisation step is 1 m
    depth_quantization: float = 100.0
    png_level: int = 3

    def __post_init__(self) -> None:
        """Check the domains the plugin declares."""
        if self.format not in ('png', 'rvl'):
            msg = f"compressed_depth.format must be 'png' or 'rvl', got {self.format!r}"
            raise EncodingError(msg)
        if not 1.0 <= self.depth_max <= 100.0:
            msg = f'compressed_depth.depth_max must be in [1, 100] m, got {self.depth_max}'
            raise EncodingError(msg)
        if not 1.0 <= self.depth_quantization <= 150.0:
            msg = f'compressed_depth.depth_quantization must be in [1, 150], got {self.depth_quantization}'
            raise EncodingError(msg)
        if not 0 <= self.png_level <= 9:
            msg = f'compressed_depth.png_level must be in [0, 9], got {self.png_level}'
            raise EncodingError(msg)


def is_compressed_depth(fmt: str) -> bool:
    """Whether a CompressedImage format string is compressed_depth_image_transport's."""
    return COMPRESSED_DEPTH in fmt


def _depth_codec(fmt: str) -> tuple[str, str]:
    encoding, sep, rest = fmt.partition(';')
    encoding = encoding.strip()
    if not sep:
        msg = f'format {fmt!r} is not a compressedDepth format ("16UC1; compressedDepth png")'
        raise EncodingError(msg)
    rest = rest.strip()
    if rest in ('compressedDepth', 'compressedDepth png'):
        codec = 'png'
    elif rest == 'compressedDepth rvl':
        codec = 'rvl'
    else:
        msg = f'unsupported compressedDepth format {fmt!r} (png or rvl)'
        raise EncodingError(msg)
    if encoding not in ('16UC1', '32FC1', 'mono16'):
        msg = f'compressedDepth of encoding {encoding!r} (format {fmt!r}): only 16UC1 and 32FC1 are depth'
        raise EncodingError(msg)
    return encoding, codec


def _as_bytes(data: Any) -> NDArray[np.uint8]:
    return np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data.view(np.uint8).ravel()


def _imdecode(buf: NDArray[np.uint8], what: str) -> NDArray[Any]:
    """OpenCV's decoder (unchanged depth and channels); ``what`` names the payload in the error."""
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error as err:
        msg = f'{what} does not decode: {err}'
        raise EncodingError(msg) from None
    if img is None:
        msg = f'{what} does not decode (truncated or corrupted)'
        raise EncodingError(msg)
    return img


def _png_decode(buf: NDArray[np.uint8], what: str) -> NDArray[Any]:
    if buf.size < 8 or bytes(buf[:8]) != b'\x89PNG\r\n\x1a\n':
        msg = f'{what}: payload is not a PNG file'
        raise EncodingError(msg)
    return _imdecode(buf, f'{what}: the PNG')


def decode_compressed_depth(fmt: str, data: Any, *, max_pixels: int = _DEFAULT_MAX_PIXELS) -> tuple[NDArray[Any], str]:
    """
    Decode a ``compressedDepth`` CompressedImage.

    Args:
        fmt: the message's ``format``.
        data: the message's ``data`` (bytes, array('B'), a uint8 array).
        max_pixels: refuse payloads that claim more pixels than this.

    Returns:
        (depth, encoding): (H, W) uint16 mm with 0 invalid for ``16UC1`` (``mono16`` too), float32 m with NaN invalid
        for ``32FC1``; the encoding is the one the format names.

    Raises:
        EncodingError: the format, the header or the payload is malformed.
    """
    encoding, codec = _depth_codec(str(fmt))
    buf = _as_bytes(data)
    if buf.size <= _HEADER.size:
        msg = f'compressedDepth payload of {buf.size} bytes holds no image after its {_HEADER.size}-byte header'
        raise EncodingError(msg)
    kind, quant_a, quant_b = _HEADER.unpack_from(buf[: _HEADER.size].tobytes())
    if kind != _INV_DEPTH:
        msg = f'compressedDepth header names compression format {kind} (only 0, inverse depth, exists): not such a payload'
        raise EncodingError(msg)
    body = buf[_HEADER.size :]
    if codec == 'png':
        img = _png_decode(body, f'compressedDepth ({fmt})')
        if img.dtype != np.uint16 or img.ndim != 2:
            msg = f'compressedDepth PNG holds {img.dtype} with shape {img.shape}, not one 16-bit channel'
            raise EncodingError(msg)
    else:
        if body.size < 8:
            msg = f'compressedDepth RVL payload of {body.size} bytes has no size prefix'
            raise EncodingError(msg)
        cols, rows = struct.unpack_from('<II', body[:8].tobytes())
        if rows == 0 or cols == 0 or rows * cols > max_pixels or rows * cols > body.size * 5:
            msg = f'compressedDepth RVL payload of {body.size} bytes claims a {cols}x{rows} image (malformed)'
            raise EncodingError(msg)
        img = rvl_decode(body[8:], int(rows), int(cols))
    if img.shape[0] * img.shape[1] > max_pixels:
        msg = f'compressedDepth image of {img.shape[1]}x{img.shape[0]} exceeds {max_pixels} pixels'
        raise EncodingError(msg)
    if encoding == '32FC1':
        q = img.astype(np.float32)
        with np.errstate(divide='ignore', invalid='ignore'):
            depth = np.float32(quant_a) / (q - np.float32(quant_b))
        depth[img == 0] = np.nan
        return depth.astype(np.float32, copy=False), encoding
    return img, ('16UC1' if encoding == 'mono16' else encoding)


def encode_compressed_depth(depth: NDArray[Any], config: CompressedDepthConfig | None = None) -> tuple[str, bytes]:
    """
    Encode depth as compressed_depth_image_transport publishes it.

    Args:
        depth: (H, W) uint16 mm (0 invalid) or float32 m (NaN invalid).
        config: the publisher's settings (defaults: png, depth_max 10 m, quantisation 100, png_level 3).

    Returns:
        (format, data) of the CompressedImage.

    Raises:
        EncodingError: another dtype or shape, or an encoder failure.
    """
    cfg = config or CompressedDepthConfig()
    if depth.ndim != 2 or depth.dtype not in (np.uint16, np.float32):
        msg = f'compressedDepth takes (H, W) uint16 or float32 depth, got {depth.dtype} {depth.shape}'
        raise EncodingError(msg)
    if depth.dtype == np.float32:
        z0 = np.float32(cfg.depth_quantization)
        d_max = np.float32(cfg.depth_max)
        quant_a = np.float32(z0 * (z0 + np.float32(1.0)))
        quant_b = np.float32(np.float32(1.0) - quant_a / d_max)
        with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
            inv = quant_a / depth + quant_b  # float32 throughout, as the plugin computes it
            ok = (depth < d_max) & (depth > 0) & (inv < 65536.0)
            plane = np.where(ok, inv, np.float32(0)).astype(np.uint16)  # truncation, as the plugin's cast
        encoding = '32FC1'
        header = _HEADER.pack(_INV_DEPTH, float(quant_a), float(quant_b))
    else:
        limit = min(65535, int(np.float32(cfg.depth_max) * np.float32(1000.0)))
        plane = np.where(depth > limit, np.uint16(0), depth)
        encoding = '16UC1'
        header = _HEADER.pack(_INV_DEPTH, 0.0, 0.0)
    plane = np.ascontiguousarray(plane, dtype=np.uint16)
    if cfg.format == 'png':
        ok_png, png = cv2.imencode('.png', plane, [cv2.IMWRITE_PNG_COMPRESSION, int(cfg.png_level)])
        if not ok_png:
            msg = 'cv2.imencode (png) failed on the depth image'
            raise EncodingError(msg)
        payload = png.tobytes()
    else:
        payload = struct.pack('<II', plane.shape[1], plane.shape[0]) + rvl_encode(plane)
    return f'{encoding}; {COMPRESSED_DEPTH} {cfg.format}', header + payload


_COLOUR = ('rgb8', 'bgr8', 'rgba8', 'bgra8')


def decode_compressed(fmt: str, data: Any, *, max_pixels: int = _DEFAULT_MAX_PIXELS) -> tuple[NDArray[Any], str]:
    """
    Decode a ``compressed`` CompressedImage (JPEG or PNG).

    Returns:
        (image, encoding): (H, W) or (H, W, C) in the message's encoding (colour channel order restored).

    Raises:
        EncodingError: a compressedDepth format, an undecodable payload, an image that does not fit the encoding.
    """
    fmt = str(fmt)
    if is_compressed_depth(fmt):
        msg = f'format {fmt!r} is compressedDepth: subscribe it as depth (compressedDepth), not compressed'
        raise EncodingError(msg)
    buf = _as_bytes(data)
    encoding, sep, rest = fmt.partition(';')
    encoding = encoding.strip()
    jpeg = 'jpeg' in rest or 'jpg' in rest or (not sep and fmt.strip() in ('jpeg', 'jpg'))
    if buf.size == 0:
        msg = f'compressed image ({fmt}) has no data'
        raise EncodingError(msg)
    img = _imdecode(buf, f'compressed image ({fmt})')
    if img.shape[0] * img.shape[1] > max_pixels:
        msg = f'compressed image of {img.shape[1]}x{img.shape[0]} exceeds {max_pixels} pixels'
        raise EncodingError(msg)
    channels = 1 if img.ndim == 2 else img.shape[2]
    if not sep:  # old publishers: no encoding in the format
        encoding = {1: 'mono8', 3: 'bgr8'}.get(channels, '')
        if not encoding or img.dtype != np.uint8:
            msg = f'compressed image ({fmt!r}) of {channels} channels {img.dtype}: cannot tell its encoding'
            raise EncodingError(msg)
    if encoding not in ENCODINGS:
        msg = f'compressed image encoding {encoding!r} (format {fmt!r}) is not supported'
        raise EncodingError(msg)
    if encoding in _COLOUR:
        if channels not in {3, 4}:
            msg = f'compressed {encoding} image decodes to {channels} channel(s)'
            raise EncodingError(msg)
        bgr = 'compressed bgr' in rest or not sep
        base = img[:, :, :3]
        if encoding.startswith('rgb') == bgr:  # stored in the other order: swap R and B
            base = base[:, :, ::-1]
        if encoding in ('rgba8', 'bgra8'):
            alpha = img[:, :, 3:4] if channels == 4 else np.full((*img.shape[:2], 1), 255, np.uint8)
            img = np.concatenate([base, alpha], axis=2)
        else:
            img = base
        img = np.ascontiguousarray(img)
    if jpeg and ENCODINGS[encoding][0] == np.uint16 and img.dtype == np.uint8:
        img = img.astype(np.uint16) * np.uint16(256)
    dtype, want = ENCODINGS[encoding]
    got = 1 if img.ndim == 2 else img.shape[2]
    if img.dtype != dtype or got != want:
        msg = f'compressed image decodes to {img.dtype} x {got} channel(s), not {encoding} ({fmt!r})'
        raise EncodingError(msg)
    return img, encoding


def encode_compressed(
    image: NDArray[Any],
    encoding: str,
    fmt: Literal['png', 'jpeg'] = 'png',
    *,
    png_level: int = 3,
    jpeg_quality: int = 95,
) -> tuple[str, bytes]:
    """
    Encode an image as compressed_image_transport publishes it (colour stored as BGR).

    Returns:
        (format, data) of the CompressedImage.

    Raises:
        EncodingError: an encoding the format cannot hold (JPEG of 16-bit or float data, any float image).
    """
    if encoding not in ENCODINGS:
        msg = f'unsupported encoding {encoding!r}'
        raise EncodingError(msg)
    dtype, _ = ENCODINGS[encoding]
    if dtype not in (np.uint8, np.uint16) or (fmt == 'jpeg' and dtype != np.uint8):
        msg = f'{fmt} cannot hold {encoding} images'
        raise EncodingError(msg)
    img = image
    if encoding in _COLOUR:
        img = image[:, :, :3]
        if encoding.startswith('rgb'):
            img = img[:, :, ::-1]
        target = ' compressed bgr8'
    else:
        target = ' compressed mono8' if fmt == 'jpeg' else ' compressed '
    params = (
        [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
        if fmt == 'jpeg'
        else [cv2.IMWRITE_PNG_COMPRESSION, int(png_level)]
    )
    ok, out = cv2.imencode('.jpg' if fmt == 'jpeg' else '.png', np.ascontiguousarray(img), params)
    if not ok:
        msg = f'cv2.imencode ({fmt}) failed'
        raise EncodingError(msg)
    return f'{encoding}; {fmt}{target}', out.tobytes()


def message_to_array(
    msg: Any, *, depth: bool, allowed: tuple[str, ...] | None = None, max_pixels: int = _DEFAULT_MAX_PIXELS
) -> tuple[NDArray[Any], str]:
    """
    The pixels and encoding of a sensor_msgs/Image or CompressedImage (told apart by the ``format`` field).

    Args:
        msg: the message (rclpy or rosbags).
        depth: a depth input: Images must be 16UC1 or 32FC1 (or ``allowed``), CompressedImages compressedDepth.
        allowed: the raw encodings accepted (default: depth encodings for depth, all for others).
        max_pixels: refuse compressed payloads that decode to more pixels than this.

    Returns:
        (array, encoding): a zero-copy view for raw Images, a fresh array for compressed ones.

    Raises:
        EncodingError: as :func:`~tmrp_ros.ros.msgconv.image_to_array`, :func:`decode_compressed_depth` and
            :func:`decode_compressed`.
    """
    fmt = getattr(msg, 'format', None)
    if fmt is None:
        arr = image_to_array(msg, allowed=allowed or (DEPTH_ENCODINGS if depth else None))
        return arr, str(msg.encoding)
    if depth or is_compressed_depth(str(fmt)):
        return decode_compressed_depth(str(fmt), msg.data, max_pixels=max_pixels)
    return decode_compressed(str(fmt), msg.data, max_pixels=max_pixels)
