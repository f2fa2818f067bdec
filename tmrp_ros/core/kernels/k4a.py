# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
numba kernels of the Azure Kinect SDK's CPU depth -> colour registration, float32 throughout.

From the description in shared/docs/azure-kinect.md §4 (the SDK's rgbz.c, MIT, not copied): vertices carry the
colour-frame Z in mm; quads of the depth raster in raster order (TL, TR, BR, BL), one invalid corner collapses the
quad onto the other three with midpoint substitutes, ``z_max - z_min > 0.04693441759 * z_min`` skips the quad, the
TL->BR diagonal splits it with edge rules a1 >= 0 (edge I-TL inclusive) and a2 > 0 (edge BR-I exclusive), Z is
interpolated affinely in the image, rounded with +0.5, and written iff the pixel is empty or strictly nearer.
Custom channels (8/16 bit) follow with NEAREST or LINEAR. Rows of the colour image are cut into bands, one thread
each; within a band quads keep the SDK's order, so ties resolve as the SDK resolves them.

intr layout (float32): [cx, cy, fx, fy, k1..k6, codx, cody, p1, p2, metric_radius, rational_6kt].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

F32 = np.float32
_RATIO = np.float32(0.04693441759)
#: Quads per block of a quad row whose target row range is checked against a band at once (as the z-buffer's BLOCK).
QUAD_BLOCK = 16
NEAREST = 0
LINEAR = 1


@njit(cache=True, nogil=True)
def _project32(intr: np.ndarray, x: np.float32, y: np.float32) -> tuple[np.float32, np.float32, bool]:
    """SDK projection of a normalized point, float32."""
    one = F32(1.0)
    two = F32(2.0)
    xp = x - intr[10]
    yp = y - intr[11]
    xp2 = xp * xp
    yp2 = yp * yp
    xyp = xp * yp
    rs = xp2 + yp2
    mr = intr[14]
    if rs > mr * mr:
        return F32(0.0), F32(0.0), False
    rss = rs * rs
    rsc = rss * rs
    a = one + intr[4] * rs + intr[5] * rss + intr[6] * rsc
    b = one + intr[7] * rs + intr[8] * rss + intr[9] * rsc
    d = a / b if b != F32(0.0) else a
    cross = xyp if intr[15] != F32(0.0) else two * xyp
    p1 = intr[12]
    p2 = intr[13]
    xd = xp * d + p2 * (rs + two * xp2) + p1 * cross
    yd = yp * d + p1 * (rs + two * yp2) + p2 * cross
    u = intr[2] * (xd + intr[10]) + intr[0]
    v = intr[3] * (yd + intr[11]) + intr[1]
    return u, v, True


@njit(cache=True, nogil=True, parallel=True)
def k4a_vertices(
    depth_mm: np.ndarray,
    xy: np.ndarray,
    rot: np.ndarray,
    trans_mm: np.ndarray,
    intr: np.ndarray,
    u_out: np.ndarray,
    v_out: np.ndarray,
    z_out: np.ndarray,
    valid_out: np.ndarray,
) -> None:
    """Depth (H, W) uint16 mm -> colour-image vertices (float32 u, v, colour-frame Z in mm) and validity."""
    hs, ws = depth_mm.shape
    for j in prange(hs):
        for i in range(ws):
            d = F32(depth_mm[j, i])
            x = xy[j, i, 0]
            ok = depth_mm[j, i] != 0 and not math.isnan(x)
            if ok:
                px = x * d
                py = xy[j, i, 1] * d
                pz = d
                xc = rot[0, 0] * px + rot[0, 1] * py + rot[0, 2] * pz + trans_mm[0]
                yc = rot[1, 0] * px + rot[1, 1] * py + rot[1, 2] * pz + trans_mm[1]
                zc = rot[2, 0] * px + rot[2, 1] * py + rot[2, 2] * pz + trans_mm[2]
                ok = zc > F32(0.0)
                if ok:
                    u, v, ok = _project32(intr, xc / zc, yc / zc)
                    if ok:
                        u_out[j, i] = u
                        v_out[j, i] = v
                        z_out[j, i] = zc
            valid_out[j, i] = ok
            if not ok:
                u_out[j, i] = F32(0.0)
                v_out[j, i] = F32(0.0)
                z_out[j, i] = F32(0.0)


@njit(cache=True, nogil=True, inline='always')
def _area(ax: np.float32, ay: np.float32, bx: np.float32, by: np.float32, cx: np.float32, cy: np.float32) -> np.float32:
    """The SDK's A(a, b, c) = (c_y - a_y)(b_x - a_x) - (c_x - a_x)(b_y - a_y), float32."""
    area: np.float32 = (cy - ay) * (bx - ax) - (cx - ax) * (by - ay)
    return area


@njit(cache=True, nogil=True, parallel=True)
def k4a_raster(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    valid: np.ndarray,
    custom: np.ndarray,
    modes: np.ndarray,
    band_rows: int,
    n_threads: int,
    out: np.ndarray,
    custom_out: np.ndarray,
    invalid_custom: np.ndarray,
) -> None:
    """
    The SDK's quad rasterizer into out (H, W) uint16 mm and custom_out (C, H, W) float32 (values before the cast).

    custom (C, Hs, Ws) float32 holds 8/16-bit custom channels, modes (C,) NEAREST or LINEAR, invalid_custom (C,)
    their prefill values.
    """
    hs, ws = u.shape
    height, width = out.shape
    n_ch = custom.shape[0]
    # target row range of each block of QUAD_BLOCK quads of each quad row (from its valid vertices)
    lo, hi = _quad_block_ranges(v, valid)
    n_bands = (height + band_rows - 1) // band_rows
    per = n_bands // n_threads
    for bb in prange(n_bands):
        b = np.int64(bb)
        band = (b % per) * n_threads + b // per if per * n_threads == n_bands else b
        y0 = np.int64(band * band_rows)
        y1 = np.int64(min(height, y0 + band_rows))  # exclusive
        for y in range(y0, y1):
            out[y, :] = 0
            for c in range(n_ch):
                custom_out[c, y, :] = invalid_custom[c]
        qx = np.empty(4, np.float32)
        qy = np.empty(4, np.float32)
        qz = np.empty(4, np.float32)
        qc = np.empty((max(n_ch, 1), 4), np.float32)
        for j in range(1, hs):
            # the midpoint substitutes stay inside the hull of the original vertices, so a block whose valid
            # vertices miss the band draws nothing in it (quads keep the SDK's order: the culling changes no bit)
            for blk in range(lo.shape[1]):
                if hi[j, blk] < y0 - 1 or lo[j, blk] > y1:
                    continue
                _k4a_quads(u, v, z, valid, custom, modes, j, 1 + blk * QUAD_BLOCK, min(ws, 1 + (blk + 1) * QUAD_BLOCK),
                           y0, y1, width, n_ch, qx, qy, qz, qc, out, custom_out)  # fmt: skip


@njit(cache=True, nogil=True)
def _quad_block_ranges(v: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    lo, hi (Hs, n_blocks): min and max target row of the valid vertices of each block of QUAD_BLOCK quads.

    Quad (j, i) has corners in source rows j - 1, j and columns i - 1, i (i, j >= 1); block blk holds the quads
    i = 1 + blk * QUAD_BLOCK ... Row 0 (no quads) and blocks without a valid vertex get inf / -inf.
    """
    hs, ws = v.shape
    n_blocks = (ws - 1 + QUAD_BLOCK - 1) // QUAD_BLOCK
    lo = np.full((hs, max(n_blocks, 0)), np.inf)
    hi = np.full((hs, max(n_blocks, 0)), -np.inf)
    for j in range(1, hs):
        for blk in range(n_blocks):
            a = np.inf
            b = -np.inf
            for jj in (j - 1, j):
                for i in range(blk * QUAD_BLOCK, min(ws, (blk + 1) * QUAD_BLOCK + 1)):
                    if valid[jj, i]:
                        a = min(a, float(v[jj, i]))
                        b = max(b, float(v[jj, i]))
            lo[j, blk] = a
            hi[j, blk] = b
    return lo, hi


@njit(cache=True, nogil=True)
def _k4a_quads(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    valid: np.ndarray,
    custom: np.ndarray,
    modes: np.ndarray,
    j: int,
    i0: int,
    i1: int,
    y0: int,
    y1: int,
    width: int,
    n_ch: int,
    qx: np.ndarray,
    qy: np.ndarray,
    qz: np.ndarray,
    qc: np.ndarray,
    out: np.ndarray,
    custom_out: np.ndarray,
) -> None:
    """The quads i0 <= i < i1 of quad row j, in the SDK's order, drawn into target rows y0 <= y < y1."""
    for i in range(i0, i1):
        # corner order: 0 TL (i-1, j-1), 1 TR (i, j-1), 2 BR (i, j), 3 BL (i-1, j)
        n_bad = 0
        bad = -1
        for k in range(4):
            jj = j - 1 if k < 2 else j
            ii = i - 1 if k in (0, 3) else i
            if valid[jj, ii]:
                qx[k] = u[jj, ii]
                qy[k] = v[jj, ii]
                qz[k] = z[jj, ii]
                for c in range(n_ch):
                    qc[c, k] = custom[c, jj, ii]
            else:
                n_bad += 1
                bad = k
        if n_bad >= 2:
            continue
        half = F32(0.5)
        if n_bad == 1:
            if bad == 0:  # TL <- mid(TR, BL)
                qx[0] = (qx[1] + qx[3]) * half
                qy[0] = (qy[1] + qy[3]) * half
                qz[0] = (qz[1] + qz[3]) * half
                for c in range(n_ch):
                    qc[c, 0] = qc[c, 2] if modes[c] == NEAREST else math.floor((qc[c, 1] + qc[c, 3]) / 2)
            elif bad == 2:  # BR <- mid(TR, BL)
                qx[2] = (qx[1] + qx[3]) * half
                qy[2] = (qy[1] + qy[3]) * half
                qz[2] = (qz[1] + qz[3]) * half
                for c in range(n_ch):
                    qc[c, 2] = qc[c, 0] if modes[c] == NEAREST else math.floor((qc[c, 1] + qc[c, 3]) / 2)
            elif bad == 1:  # TR <- BR, then BR <- mid(BR, BL)
                qx[1] = qx[2]
                qy[1] = qy[2]
                qz[1] = qz[2]
                qx[2] = (qx[2] + qx[3]) * half
                qy[2] = (qy[2] + qy[3]) * half
                qz[2] = (qz[2] + qz[3]) * half
                for c in range(n_ch):
                    if modes[c] == NEAREST:
                        qc[c, 1] = qc[c, 2]
                        qc[c, 2] = qc[c, 3]
                    else:
                        qc[c, 1] = qc[c, 2]
                        qc[c, 2] = math.floor((qc[c, 2] + qc[c, 3]) / 2)
            else:  # BL <- BR, then BR <- mid(TR, BR)
                qx[3] = qx[2]
                qy[3] = qy[2]
                qz[3] = qz[2]
                qx[2] = (qx[1] + qx[2]) * half
                qy[2] = (qy[1] + qy[2]) * half
                qz[2] = (qz[1] + qz[2]) * half
                for c in range(n_ch):
                    if modes[c] == NEAREST:
                        qc[c, 3] = qc[c, 2]
                        qc[c, 2] = qc[c, 1]
                    else:
                        qc[c, 3] = qc[c, 2]
                        qc[c, 2] = math.floor((qc[c, 1] + qc[c, 2]) / 2)
        zmin = min(qz[0], qz[1], qz[2], qz[3])
        zmax = max(qz[0], qz[1], qz[2], qz[3])
        if zmax - zmin > _RATIO * zmin:
            continue
        fx0 = max(math.ceil(min(qx[0], qx[1], qx[2], qx[3])), 0.0)
        fx1 = min(math.ceil(max(qx[0], qx[1], qx[2], qx[3])), float(width))
        fy0 = max(math.ceil(min(qy[0], qy[1], qy[2], qy[3])), float(y0))
        fy1 = min(math.ceil(max(qy[0], qy[1], qy[2], qy[3])), float(y1))
        if fx0 >= fx1 or fy0 >= fy1:
            continue
        tlx, tly, tlz = qx[0], qy[0], qz[0]
        brx, bry, brz = qx[2], qy[2], qz[2]
        for y in range(int(fy0), int(fy1)):
            py = F32(y)
            for x in range(int(fx0), int(fx1)):
                px = F32(x)
                s = _area(tlx, tly, brx, bry, px, py)
                ci = 3 if s >= F32(0.0) else 1  # the BL triangle on and below the diagonal, else TR
                ix, iy, iz = qx[ci], qy[ci], qz[ci]
                a1 = _area(ix, iy, tlx, tly, px, py)
                a2 = _area(brx, bry, ix, iy, px, py)
                if s < F32(0.0):
                    s = -s
                    a1 = -a1
                    a2 = -a2
                if not (a1 >= F32(0.0) and a2 > F32(0.0)):
                    continue
                wsum = a1 + s + a2
                zz = (a1 * brz + s * iz + a2 * tlz) / wsum if wsum != F32(0.0) else F32(0.0)
                z16 = np.uint16(zz + F32(0.5))
                cur = out[y, x]
                if cur == 0 or z16 < cur:
                    out[y, x] = z16
                    for c in range(n_ch):
                        if modes[c] == NEAREST:
                            if a1 > s:  # noqa: SIM108 - the SDK's two-level test, kept as it reads there
                                val = qc[c, 2] if a1 > a2 else qc[c, 0]
                            else:
                                val = qc[c, ci] if s > a2 else qc[c, 0]
                        else:
                            val = (a1 * qc[c, 2] + s * qc[c, ci] + a2 * qc[c, 0]) / wsum if wsum != 0 else F32(0.0)
                            val = math.floor(val + F32(0.5))
                        custom_out[c, y, x] = val
