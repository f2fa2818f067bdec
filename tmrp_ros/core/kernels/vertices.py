# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The vertex pass: one vertex per source pixel, from its ray, its depth, the extrinsic and the target lens.

(u, v) in target pixels and z = Z in the target frame (metres); u = NaN marks an invalid vertex. Pixel centres at
integer coordinates, (H, W) row-major (see :mod:`tmrp_ros.core.camera`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from tmrp_ros.core._lens import MODEL_EQUIDISTANT, MODEL_NONE, distort, distort_rational

#: Vertices closer than this to a pixel centre are moved onto it (pixels).
SNAP_PX = 1e-9


# ---------------------------------------------------------------------------------------------------------- vertices
@njit(cache=True, nogil=True, inline='always')
def _normalized(
    d: float, rx: float, ry: float, rt: tuple[float, ...], depth_min: float, depth_max: float, max_r2: float
) -> tuple[float, float, float, bool]:
    """
    One source pixel (depth d metres, ray (rx, ry)) -> (x/z, y/z, z) in the target frame and whether it is valid.

    rt = (r00, r01, r02, r10, r11, r12, r20, r21, r22, t0, t1, t2) is T_target_source.
    """
    xs = rx * d
    ys = ry * d
    xt = rt[0] * xs + rt[1] * ys + rt[2] * d + rt[9]
    yt = rt[3] * xs + rt[4] * ys + rt[5] * d + rt[10]
    zt = rt[6] * xs + rt[7] * ys + rt[8] * d + rt[11]
    xn = xt / zt
    yn = yt / zt
    ok = (d > depth_min) & (d < depth_max) & (not math.isnan(rx)) & (zt > 1e-9) & (xn * xn + yn * yn <= max_r2)
    return xn, yn, zt, ok


@njit(cache=True, nogil=True, inline='always')
def _rigid(rot: np.ndarray, trans: np.ndarray) -> tuple[float, ...]:
    """T_target_source as the tuple _normalized takes: (r00, r01, r02, r10, r11, r12, r20, r21, r22, t0, t1, t2)."""
    return (rot[0, 0], rot[0, 1], rot[0, 2], rot[1, 0], rot[1, 1], rot[1, 2], rot[2, 0], rot[2, 1], rot[2, 2],
            trans[0], trans[1], trans[2])  # fmt: skip


@njit(cache=True, nogil=True, inline='always')
def _pixel(xd: float, yd: float, intr: tuple[float, ...], ok: bool) -> tuple[float, float]:
    """
    Distorted normalized (xd, yd) -> target pixel (u, v), NaN when not ok; intr = (fx, fy, cx, cy, skew).

    Rounding noise (< SNAP_PX) is moved onto the pixel centre: a vertex that should sit on a centre (identity
    calibration, the image border) must not miss it by 1e-15 px.
    """
    uu = intr[0] * xd + intr[4] * yd + intr[2]
    vv = intr[1] * yd + intr[3]
    ru = np.floor(uu + 0.5)  # a float, not math.floor's int64: see the kernels package
    rv = np.floor(vv + 0.5)
    if not ok:
        return math.nan, math.nan
    return (ru if abs(uu - ru) < SNAP_PX else uu), (rv if abs(vv - rv) < SNAP_PX else vv)


@njit(cache=True, nogil=True, parallel=True, error_model='numpy')
def compute_vertices(
    depth: np.ndarray,
    depth_scale: float,
    rays: np.ndarray,
    rot: np.ndarray,
    trans: np.ndarray,
    intr: np.ndarray,
    model: int,
    k: np.ndarray,
    max_r2: float,
    depth_min: float,
    depth_max: float,
    u_out: np.ndarray,
    v_out: np.ndarray,
    z_out: np.ndarray,
    out32: np.ndarray,
) -> int:
    """
    Source depth (Hs, Ws) -> target-image vertices.

    depth * depth_scale is metres along the source Z; rays (2, Hs, Ws) float64 are the source pixels' normalized
    ray x and y planes (NaN: not converged). A pixel is valid when depth_min < d < depth_max (so 0, NaN and inf are
    invalid), its ray converged, its target-frame Z > 0 and it lies within the target lens' domain.
    Writes (Hs, Ws) float64 u, v (target pixels) and z (target Z, metres), NaN where invalid, and where out32 is
    (3, Hs, Ws) float32 (not (0, 0, 0)) the same rounded to float32: the z-buffer's geometry (:mod:`.setup32`).
    Returns the number of valid vertices.

    Branch-free per pixel (every pixel computed, invalid ones masked at the end). The rational model (and no
    distortion: zero coefficients are the identity, exactly) has a row loop of its own that vectorizes; the ray
    planes are separate because interleaved (x, y) loads measured 4x slower.
    """
    hs, ws = depth.shape
    it = (intr[0], intr[1], intr[2], intr[3], intr[4])
    rt = _rigid(rot, trans)
    kt = (k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7])
    if model == MODEL_NONE:
        kt = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    rational = model != MODEL_EQUIDISTANT
    counts = np.zeros(hs, np.int64)
    with32 = out32.shape[0] == 3
    for j in prange(hs):
        n = 0
        if rational:
            for i in range(ws):
                xn, yn, zt, ok = _normalized(
                    float(depth[j, i]) * depth_scale, rays[0, j, i], rays[1, j, i], rt, depth_min, depth_max, max_r2
                )
                xd, yd = distort_rational(xn, yn, kt)
                u_out[j, i], v_out[j, i] = _pixel(xd, yd, it, ok)
                z_out[j, i] = zt if ok else math.nan
                n += ok
        else:
            for i in range(ws):
                xn, yn, zt, ok = _normalized(
                    float(depth[j, i]) * depth_scale, rays[0, j, i], rays[1, j, i], rt, depth_min, depth_max, max_r2
                )
                xd, yd = distort(xn, yn, model, k)
                u_out[j, i], v_out[j, i] = _pixel(xd, yd, it, ok)
                z_out[j, i] = zt if ok else math.nan
                n += ok
        if with32:
            for i in range(ws):
                out32[0, j, i] = u_out[j, i]
                out32[1, j, i] = v_out[j, i]
                out32[2, j, i] = z_out[j, i]
        counts[j] = n
    return int(counts.sum())
