# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""image_transport's compressedDepth (PNG, RVL) and compressed (PNG, JPEG) payloads, and malformed ones."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from typing import TYPE_CHECKING

import cv2
import numpy as np
import pytest

from tmrp_ros.core import EncodingError
from tmrp_ros.core.synthetic import camera_pair, render_frame
from tmrp_ros.ros.compressed import (
    CompressedDepthConfig,
    decode_compressed,
    decode_compressed_depth,
    encode_compressed,
    encode_compressed_depth,
)
from tmrp_ros.ros.rvl import rvl_decode, rvl_encode

if TYPE_CHECKING:
    from pathlib import Path


def _depth_mm() -> np.ndarray:
    source, _, _ = camera_pair((80, 72), (160, 90))
    return render_frame(source, t=0.0).depth_mm


# ------------------------------------------------------------------------------------------------------------ RVL
def test_rvl_stream_is_the_papers_layout() -> None:
    # [0, 0, 5, 7]: 2 zeros, 2 non-zeros, zig-zag(5) = 10 = nibbles A 1, zig-zag(7 - 5) = 4;
    # nibbles 2 2 A 1 4 packed from the top of one word: 0x22A14000, little-endian
    assert rvl_encode(np.array([0, 0, 5, 7], np.uint16)) == bytes.fromhex('0040a122')
    assert rvl_decode(bytes.fromhex('0040a122'), 1, 4).tolist() == [[0, 0, 5, 7]]


@pytest.mark.parametrize('case', ['random', 'zeros', 'full', 'extremes'])
def test_rvl_round_trip(case: str) -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(1, 65536, (37, 53)).astype(np.uint16)
    if case == 'random':
        img[rng.random(img.shape) < 0.3] = 0
    elif case == 'zeros':
        img[:] = 0
    elif case == 'extremes':
        img[::2] = 65535
        img[1::2] = 1
        img[:, -1] = 0
    assert np.array_equal(rvl_decode(rvl_encode(img), 37, 53), img)


def test_rvl_truncated_and_overlong_streams_raise() -> None:
    img = _depth_mm()
    stream = rvl_encode(img)
    with pytest.raises(EncodingError, match='truncated'):
        rvl_decode(stream[: len(stream) // 2], *img.shape)
    with pytest.raises(EncodingError, match='longer than'):
        rvl_decode(stream, 10, 10)
    with pytest.raises(EncodingError):
        rvl_decode(b'\xff' * 64, 100, 100)  # endless continuation bits: a code too long


def test_rvl_warm_up_covers_message_and_bag_payloads(tmp_path: Path) -> None:
    """
    After warm_up_rvl the decoder is compiled for a message's payload (rclpy's array.array: writable) and a bag's
    (bytes: read-only), which numba types apart: a live node compiles nothing at its first compressed frame. In a
    fresh process and cache, so that no earlier decode here has compiled either.
    """
    code = (
        'import array, numpy as np\n'
        'from tmrp_ros.ros import rvl\n'
        'rvl.warm_up_rvl()\n'
        'n = len(rvl._decode.signatures)\n'
        'img = np.array([[0, 3, 0, 7, 9, 0]], np.uint16)\n'
        "msg = np.frombuffer(array.array('B', rvl.rvl_encode(img)), np.uint8)\n"
        'assert (rvl.rvl_decode(msg, 1, 6) == img).all() and (rvl.rvl_decode(rvl.rvl_encode(img), 1, 6) == img).all()\n'
        'print(n, len(rvl._decode.signatures))\n'
    )
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path)}
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True, check=True, timeout=300)
    n_warm, n_after = out.stdout.split()
    assert n_warm == n_after == '2', out.stdout


# ------------------------------------------------------------------------------------------------ compressedDepth
@pytest.mark.parametrize('codec', ['png', 'rvl'])
def test_16uc1_is_lossless(codec: str) -> None:
    depth = _depth_mm()
    fmt, data = encode_compressed_depth(depth, CompressedDepthConfig(format=codec))  # type: ignore[arg-type]
    assert fmt == f'16UC1; compressedDepth {codec}'
    assert struct.unpack('<i', data[:4]) == (0,)
    out, enc = decode_compressed_depth(fmt, data)
    assert enc == '16UC1'
    assert out.dtype == np.uint16
    assert np.array_equal(out, depth)


def test_16uc1_beyond_depth_max_is_zeroed_like_the_plugin() -> None:
    depth = np.array([[1000, 9999, 10000, 10001, 65535]], np.uint16)
    out, _ = decode_compressed_depth(*encode_compressed_depth(depth))  # depth_max 10 m
    assert out.tolist() == [[1000, 9999, 10000, 0, 0]]


def test_the_png_payload_is_a_plain_16_bit_png_after_the_header() -> None:
    depth = _depth_mm()
    _, data = encode_compressed_depth(depth)
    png = cv2.imdecode(np.frombuffer(data[12:], np.uint8), cv2.IMREAD_UNCHANGED)
    assert png is not None
    assert np.array_equal(png, depth)


@pytest.mark.parametrize('codec', ['png', 'rvl'])
def test_32fc1_is_quantised_inverse_depth(codec: str) -> None:
    depth = np.array([[0.2, 0.5, 1.0, 2.0, 3.0, 9.99, 10.0, np.nan, 0.0, 0.1]], np.float32)
    cfg = CompressedDepthConfig(format=codec)  # type: ignore[arg-type]
    fmt, data = encode_compressed_depth(depth, cfg)
    assert fmt == f'32FC1; compressedDepth {codec}'
    kind, qa, qb = struct.unpack('<iff', data[:12])
    assert kind == 0
    assert qa == pytest.approx(100 * 101)
    assert qb == pytest.approx(1 - 10100 / 10.0)
    out, enc = decode_compressed_depth(fmt, data)
    assert enc == '32FC1'
    assert out.dtype == np.float32
    # the inverse-depth step: dq = A / d^2 per metre, so the error is below d^2 / A
    valid = depth[0, :6]
    assert np.all(np.abs(out[0, :6] - valid) <= valid**2 / 10100 + 1e-6)
    # at/after depth_max, NaN, 0 and the depths the plugin's cast would wrap (< A / 65535) are invalid
    assert np.isnan(out[0, 6:]).all()
    # the stored uint16 equals the plugin's float32 truncation
    q = cv2.imdecode(np.frombuffer(data[12:], np.uint8), cv2.IMREAD_UNCHANGED) if codec == 'png' else None
    if q is not None:
        expect = (np.float32(qa) / depth[0, :6] + np.float32(qb)).astype(np.uint16)
        assert q[0, :6].tolist() == expect.tolist()


def test_old_publishers_format_without_codec_means_png() -> None:
    depth = _depth_mm()
    _, data = encode_compressed_depth(depth)
    out, _ = decode_compressed_depth('16UC1; compressedDepth', data)
    assert np.array_equal(out, depth)


@pytest.mark.parametrize(
    ('fmt', 'mutate', 'match'),
    [
        ('16UC1; compressedDepth png', lambda d: d[:40], 'PNG does not decode'),
        ('16UC1; compressedDepth png', lambda d: d[:12], 'no image after'),
        ('16UC1; compressedDepth png', lambda d: b'\x05\0\0\0' + d[4:], 'compression format 5'),
        ('16UC1; compressedDepth png', lambda d: d[:12] + b'GIF89a' + d[18:], 'not a PNG'),
        ('16UC1; compressedDepth zstd', lambda d: d, 'unsupported compressedDepth format'),
        ('rgb8; compressedDepth png', lambda d: d, 'only 16UC1 and 32FC1'),
        ('16UC1', lambda d: d, 'not a compressedDepth format'),
        ('16UC1; compressedDepth rvl', lambda d: d[:12] + struct.pack('<II', 0, 5) + d[20:], 'claims a 0x5'),
        ('16UC1; compressedDepth rvl', lambda d: d[:12] + struct.pack('<II', 99999, 99999) + d[20:], 'claims'),
        ('16UC1; compressedDepth rvl', lambda d: d[: len(d) // 2], 'truncated'),
    ],
)
def test_malformed_compressed_depth_raises(fmt: str, mutate: object, match: str) -> None:
    depth = _depth_mm()
    codec = 'rvl' if 'rvl' in fmt else 'png'
    _, data = encode_compressed_depth(depth, CompressedDepthConfig(format=codec))  # type: ignore[arg-type]
    with pytest.raises(EncodingError, match=match):
        decode_compressed_depth(fmt, mutate(data))  # type: ignore[operator]


# ----------------------------------------------------------------------------------------------------- compressed
@pytest.mark.parametrize('encoding', ['rgb8', 'bgr8', 'mono8', 'mono16'])
def test_png_compressed_round_trip(encoding: str) -> None:
    rng = np.random.default_rng(1)
    shape = (20, 30, 3) if encoding in ('rgb8', 'bgr8') else (20, 30)
    dtype = np.uint16 if encoding == 'mono16' else np.uint8
    img = rng.integers(0, np.iinfo(dtype).max, shape).astype(dtype)
    fmt, data = encode_compressed(img, encoding, 'png')
    assert fmt == (f'{encoding}; png compressed bgr8' if img.ndim == 3 else f'{encoding}; png compressed ')
    out, enc = decode_compressed(fmt, data)
    assert enc == encoding
    assert np.array_equal(out, img)
    if encoding == 'rgb8':  # stored as BGR, as the plugin stores it
        raw = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        assert raw is not None
        assert np.array_equal(raw, img[:, :, ::-1])


def test_jpeg_compressed_colour_order_is_restored() -> None:
    img = np.zeros((16, 16, 3), np.uint8)
    img[..., 0] = 250  # red in rgb8
    fmt, data = encode_compressed(img, 'rgb8', 'jpeg')
    assert fmt == 'rgb8; jpeg compressed bgr8'
    out, _ = decode_compressed(fmt, data)
    assert out[..., 0].min() > 230
    assert out[..., 2].max() < 20


@pytest.mark.parametrize(
    ('fmt', 'data', 'match'),
    [
        ('rgb8; jpeg compressed bgr8', b'', 'no data'),
        ('rgb8; jpeg compressed bgr8', b'\xff\xd8\xff' + b'\0' * 20, 'does not decode'),
        ('16UC1; compressedDepth png', b'\0' * 30, 'is compressedDepth'),
        ('yuv422; png compressed ', None, 'not supported'),
        ('mono16; png compressed ', None, 'not mono16'),
    ],
)
def test_malformed_compressed_raises(fmt: str, data: bytes | None, match: str) -> None:
    if data is None:
        _, data = encode_compressed(np.zeros((4, 4), np.uint8), 'mono8', 'png')
    with pytest.raises(EncodingError, match=match):
        decode_compressed(fmt, data)


def test_mutated_payloads_raise_only_encoding_errors() -> None:
    """500 random corruptions of valid PNG and RVL payloads (bytes flipped, cut, extended): decoded or EncodingError."""
    rng = np.random.default_rng(20261216)
    depth = _depth_mm()
    payloads = [encode_compressed_depth(depth, CompressedDepthConfig(format=c)) for c in ('png', 'rvl')]
    outcomes = {'decoded': 0, 'refused': 0}
    for k in range(500):
        fmt, data = payloads[k % 2]
        buf = bytearray(data)
        kind = k % 5
        if kind == 0:
            buf = buf[: int(rng.integers(0, len(buf)))]
        elif kind in (1, 2):
            for pos in rng.integers(0, len(buf), size=int(rng.integers(1, 8))):
                buf[pos] = int(rng.integers(0, 256))
        elif kind == 3:
            buf += rng.integers(0, 256, size=int(rng.integers(1, 64)), dtype=np.uint8).tobytes()
        else:
            pos = int(rng.integers(12, 20))
            buf[pos : pos + 4] = rng.integers(0, 256, size=4, dtype=np.uint8).tobytes()  # RVL size / PNG signature
        try:
            out, _ = decode_compressed_depth(fmt, bytes(buf))
        except EncodingError:
            outcomes['refused'] += 1
        else:
            assert out.ndim == 2
            outcomes['decoded'] += 1
    assert outcomes['refused'] > 100
