# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
RVL, the lossless depth codec of image_transport's ``compressedDepth rvl``. ROS-free, numba.

After Wilson, "Fast Lossless Depth Image Compression" (ISS 2017).

The stream, as compressed_depth_image_transport writes it: pixels in row-major order as alternating runs (a count of
zeros, a count of non-zeros, then each non-zero as the zig-zag coded difference to the previous non-zero, starting
from 0), every number a variable-length code of 3-bit groups (least significant first, the 4th bit of a nibble set
while more follow), nibbles packed most significant first into 32-bit words stored little-endian; a last partial
word is shifted to the top. The decoder here checks every read against the payload's end and every run against the
image size, so a truncated or corrupted payload is an error, never a read past the buffer.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import numba
import numpy as np

from tmrp_ros.core.errors import EncodingError

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = ['rvl_decode', 'rvl_encode', 'warm_up_rvl']

_LITTLE = sys.byteorder == 'little'


@numba.njit(cache=True, nogil=True)
def _put(value: int, word: int, nibbles: int, pos: int, words: NDArray[np.uint32]) -> tuple[int, int, int]:
    while True:
        nibble = value & 0x7
        value >>= 3
        if value:
            nibble |= 0x8
        word = ((word << 4) | nibble) & 0xFFFFFFFF
        nibbles += 1
        if nibbles == 8:
            words[pos] = word
            pos += 1
            nibbles = 0
            word = 0
        if not value:
            return word, nibbles, pos


@numba.njit(cache=True, nogil=True)
def _encode(src: NDArray[np.uint16], words: NDArray[np.uint32]) -> int:
    n = src.size
    word = 0
    nibbles = 0
    pos = 0
    i = 0
    previous = 0
    while i < n:
        zeros = 0
        while i < n and src[i] == 0:
            zeros += 1
            i += 1
        word, nibbles, pos = _put(zeros, word, nibbles, pos, words)
        nonzeros = 0
        j = i
        while j < n and src[j] != 0:
            nonzeros += 1
            j += 1
        word, nibbles, pos = _put(nonzeros, word, nibbles, pos, words)
        for _ in range(nonzeros):
            current = np.int64(src[i])
            i += 1
            delta = current - previous
            positive = (delta << 1) ^ (delta >> 31)
            word, nibbles, pos = _put(positive, word, nibbles, pos, words)
            previous = current
    if nibbles:
        words[pos] = (word << (4 * (8 - nibbles))) & 0xFFFFFFFF
        pos += 1
    return pos


@numba.njit(cache=True, nogil=True)
def _get(words: NDArray[np.uint32], word: int, nibbles: int, pos: int) -> tuple[int, int, int, int]:
    """One number: (value, word, nibbles, pos); value -1 when the payload ends or the code is too long."""
    value = 0
    bits = 29
    while True:
        if nibbles == 0:
            if pos >= words.size:
                return -1, word, nibbles, pos
            word = np.int64(words[pos])
            pos += 1
            nibbles = 8
        nibble = word & 0xF0000000
        value |= ((nibble << 1) & 0xFFFFFFFF) >> bits
        word = (word << 4) & 0xFFFFFFFF
        nibbles -= 1
        if not nibble & 0x80000000:
            return value, word, nibbles, pos
        bits -= 3
        if bits < 0:
            return -1, word, nibbles, pos


@numba.njit(cache=True, nogil=True)
def _decode(words: NDArray[np.uint32], out: NDArray[np.uint16]) -> int:
    """0 on success; 1: the payload ends early; 2: a run overflows the image."""
    n = out.size
    i = 0
    word = 0
    nibbles = 0
    pos = 0
    previous = 0
    while i < n:
        zeros, word, nibbles, pos = _get(words, word, nibbles, pos)
        if zeros < 0:
            return 1
        if zeros > n - i:
            return 2
        for _ in range(zeros):
            out[i] = 0
            i += 1
        nonzeros, word, nibbles, pos = _get(words, word, nibbles, pos)
        if nonzeros < 0:
            if i == n:  # the image is complete; only the closing count is missing
                return 0
            return 1
        if nonzeros > n - i:
            return 2
        for _ in range(nonzeros):
            positive, word, nibbles, pos = _get(words, word, nibbles, pos)
            if positive < 0:
                return 1
            delta = (positive >> 1) ^ -(positive & 1)
            current = (previous + delta) & 0xFFFF
            out[i] = current
            i += 1
            previous = current
    return 0


def rvl_encode(values: NDArray[np.uint16]) -> bytes:
    """
    RVL-encode uint16 values (row-major order for an image).

    Args:
        values: any-shape uint16 array (0 is the run-length coded "invalid").

    Returns:
        The stream's bytes (a multiple of 4), without the width/height prefix image_transport puts in front.
    """
    src = np.ascontiguousarray(values, dtype=np.uint16).reshape(-1)
    words = np.empty(max(1, (src.size * 3 + 11) // 4 + 2), dtype=np.uint32)  # the worst case is 1.5 x + a little
    count = _encode(src, words)
    out = words[:count]
    return (out if _LITTLE else out.byteswap()).tobytes()


def rvl_decode(payload: bytes | memoryview | NDArray[np.uint8], height: int, width: int) -> NDArray[np.uint16]:
    """
    Decode an RVL stream into a (height, width) uint16 image.

    Raises:
        EncodingError: the stream ends before the image is complete, or a run does not fit the image.
    """
    raw = np.frombuffer(payload, dtype=np.uint8)
    pad = (-raw.size) % 4
    if pad:
        raw = np.concatenate([raw, np.zeros(pad, np.uint8)])
    words = raw.view('<u4')
    if not _LITTLE:
        words = words.astype(np.uint32)
    out = np.empty((height, width), dtype=np.uint16)
    status = _decode(np.ascontiguousarray(words, dtype=np.uint32), out.reshape(-1))
    if status == 1:
        msg = f'RVL payload of {raw.size - pad} bytes ends before the {width}x{height} image is complete (truncated)'
        raise EncodingError(msg)
    if status == 2:
        msg = f'RVL payload holds a run longer than the {width}x{height} image (corrupted)'
        raise EncodingError(msg)
    return out


def warm_up_rvl() -> None:
    """
    Compile (or load from numba's cache) the encoder and decoder, so the first compressed frame is not slow.

    The decoder twice: numba compiles a kernel apart for a read-only array, and a payload in bytes (a bag's) is
    read-only where a message's (rclpy's array.array) is writable; warming only the first left a live node to compile
    the second at its first frame (seconds on a slow host, while the frames behind it were superseded).
    """
    sample = np.array([[0, 3, 0, 7]], np.uint16)
    payload = rvl_encode(sample)
    rvl_decode(payload, 1, 4)
    rvl_decode(np.frombuffer(bytearray(payload), np.uint8), 1, 4)
