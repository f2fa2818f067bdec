# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Points from a registered depth image: pixel (u, v) with depth Z -> Z * (x, y, 1) along the target camera's ray.

Written straight into 8-word (32-byte) records, PCL's ``PointXYZRGB`` layout: words 0-2 x, y, z (float32, metres),
word 4 the packed colour 0x00RRGGBB (uint32), the others 0. ``out_f`` and ``out_u`` are float32 and uint32 views of one
buffer; each word is written through one of them only. Organized: one record per pixel, NaN x, y, z where the depth
is invalid. Dense: the valid pixels only, in row-major order (``row_start`` from :func:`count_valid_rows`).
Pixel centres at integer coordinates, (H, W) row-major (see :mod:`tmrp_ros.core.camera`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True, inline='always')
def _metres(depth: np.ndarray, v: int, u: int, scale: np.float32) -> float:
    """
    Depth in float32 metres, NaN where invalid.

    uint16 mm with scale 0.001 (as numpy's ``mm.astype(float32) * float32(0.001)``), float32 m with scale 1.
    """
    d = np.float32(depth[v, u])
    if d > 0 and math.isfinite(d):
        return d * scale
    return np.float32(np.nan)


@njit(cache=True, nogil=True, parallel=True)
def count_valid_rows(depth: np.ndarray, scale: np.float32, ray_x: np.ndarray, row_start: np.ndarray) -> int:
    """row_start[v] = the number of valid points before row v (exclusive prefix sum); returns the total."""
    h, w = depth.shape
    counts = np.zeros(h, np.int64)
    for v in prange(h):
        n = 0
        for u in range(w):
            if not math.isnan(_metres(depth, v, u, scale)) and not math.isnan(ray_x[v, u]):
                n += 1
        counts[v] = n
    total = 0
    for v in range(h):
        row_start[v] = total
        total += counts[v]
    return total


@njit(cache=True, nogil=True, parallel=True)
def write_points(
    depth: np.ndarray,
    scale: np.float32,
    ray_x: np.ndarray,
    ray_y: np.ndarray,
    rgb: np.ndarray,
    has_rgb: bool,
    organized: bool,
    row_start: np.ndarray,
    out_f: np.ndarray,
    out_u: np.ndarray,
) -> None:
    """
    Fill the records.

    Args:
        depth: (H, W) uint16 mm (0 invalid) or float32 m (NaN, 0 invalid), the target raster.
        scale: float32 metres per depth unit: 0.001 for uint16, 1 for float32.
        ray_x: (H, W) float32, x of the target camera's undistorted ray (x, y, 1) per pixel (NaN: none).
        ray_y: (H, W) float32, its y.
        rgb: (H, W, 3) uint8 R, G, B.
        has_rgb: use rgb; otherwise every point is white.
        organized: one record per pixel (NaN where invalid), or the valid pixels only.
        row_start: (H,) int64, the first record of each row when not organized.
        out_f: (N, 8) float32 view of the output buffer (x, y, z).
        out_u: (N, 8) uint32 view of the same buffer (colour and zero words).
    """
    h, w = depth.shape
    nan = np.float32(np.nan)
    for v in prange(h):
        k = v * w if organized else row_start[v]
        for u in range(w):
            z = _metres(depth, v, u, scale)
            rx = ray_x[v, u]
            valid = not math.isnan(z) and not math.isnan(rx)
            if not valid and not organized:
                continue
            if valid:
                out_f[k, 0] = rx * z
                out_f[k, 1] = ray_y[v, u] * z
                out_f[k, 2] = z
            else:
                out_f[k, 0] = nan
                out_f[k, 1] = nan
                out_f[k, 2] = nan
            out_u[k, 3] = 0
            if has_rgb:
                out_u[k, 4] = (np.uint32(rgb[v, u, 0]) << 16) | (np.uint32(rgb[v, u, 1]) << 8) | np.uint32(rgb[v, u, 2])
            else:
                out_u[k, 4] = 0x00FFFFFF
            out_u[k, 5] = 0
            out_u[k, 6] = 0
            out_u[k, 7] = 0
            k += 1
