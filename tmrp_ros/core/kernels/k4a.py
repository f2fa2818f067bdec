# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
numba kernels of the Azure Kinect SDK's CPU depth -> colour registration, float32 throughout.

From the description in shared/docs/azure-kinect.md §4 (the SDK's rgbz.c, MIT, not copied): vertices carry the
colour-frame Z in mm and are computed branch-free (k4a_vertices); the quads of the depth raster are drawn as the SDK
draws them (:mod:`.k4a_quads`), with custom channels (8/16 bit, NEAREST or LINEAR). Rows of the colour image are cut
into bands, one thread each; within a band quads keep the SDK's order, so ties resolve as the SDK resolves them, and a
block of quads whose valid vertices miss the band is skipped (quad_extents). All do the SDK's float32 operations in
its order: the same bits.

intr layout (float32): [cx, cy, fx, fy, k1..k6, codx, cody, p1, p2, metric_radius, rational_6kt].
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._claim import claim
from tmrp_ros.core.kernels.k4a_channels import _k4a_quads_ch
from tmrp_ros.core.kernels.k4a_quads import (
    LINEAR,
    NEAREST,
    QUAD_BLOCK,
    SLOT_FIELDS,
    _fmax,
    _fmin,
    _k4a_quads_z,
)

__all__ = ['LINEAR', 'NEAREST', 'QUAD_BLOCK', 'k4a_raster', 'k4a_vertices', 'n_quad_blocks', 'quad_extents']

F32 = np.float32
#: A block of quads whose vertex rows' first target rows lie further apart than this draws its quads one by one: quads
#: taller than the set-up pass's 2 x 2 pixels, where the pass is wasted (it made k4a at #1 and #2, quads 5 rows tall,
#: 1.2-1.3x slower; at NFOV_UNBINNED -> 720P they are 1.2 rows tall). Either way the same bits.
EACH_ROWS = 2.5


@njit(cache=True, nogil=True, inline='always')
def _project32s(
    cx: np.float32, cy: np.float32, fx: np.float32, fy: np.float32,
    k1: np.float32, k2: np.float32, k3: np.float32, k4: np.float32, k5: np.float32, k6: np.float32,
    codx: np.float32, cody: np.float32, p1: np.float32, p2: np.float32, mr2: np.float32, rational: bool,
    x: np.float32, y: np.float32,
) -> tuple[np.float32, np.float32, bool]:  # fmt: skip
    """
    SDK projection of a normalized point, float32, from scalars and without branches (so that a loop over it vectorizes).

    mr2 is the squared metric radius; beyond it the point is refused (False, u and v then undefined).
    """
    one = F32(1.0)
    two = F32(2.0)
    xp = x - codx
    yp = y - cody
    xp2 = xp * xp
    yp2 = yp * yp
    xyp = xp * yp
    rs = xp2 + yp2
    rss = rs * rs
    rsc = rss * rs
    a = one + k1 * rs + k2 * rss + k3 * rsc
    b = one + k4 * rs + k5 * rss + k6 * rsc
    q = a / b
    d = q if b != F32(0.0) else a
    cross = xyp if rational else two * xyp
    xd = xp * d + p2 * (rs + two * xp2) + p1 * cross
    yd = yp * d + p1 * (rs + two * yp2) + p2 * cross
    u = fx * (xd + codx) + cx
    v = fy * (yd + cody) + cy
    return u, v, not (rs > mr2)


@njit(cache=True, nogil=True, parallel=True, error_model='numpy')
def k4a_vertices(
    depth_mm: np.ndarray,
    xy_planes: np.ndarray,
    rot: np.ndarray,
    trans_mm: np.ndarray,
    intr: np.ndarray,
    u_out: np.ndarray,
    v_out: np.ndarray,
    z_out: np.ndarray,
    valid_out: np.ndarray,
    extents_out: np.ndarray,
) -> None:
    """
    Depth (H, W) uint16 mm -> colour-image vertices (float32 u, v, colour-frame Z in mm) and validity.

    extents_out (2, H, n_blocks + 1) float32 gets the extents of each row's v (as quad_extents computes them).
    xy_planes (2, H, W) float32: the depth camera's normalized rays (x = NaN: none), as two planes (an interleaved
    (H, W, 2) table makes the vectorized loop gather, ~6x slower).

    Every pixel is computed and the invalid ones (depth 0, no ray, Z <= 0, beyond the metric radius) get 0, with
    selects instead of branches: the row loop vectorizes, and the valid values are the SDK's float32 bits.
    """
    hs, ws = depth_mm.shape
    cx, cy, fx, fy = intr[0], intr[1], intr[2], intr[3]
    k1, k2, k3, k4, k5, k6 = intr[4], intr[5], intr[6], intr[7], intr[8], intr[9]
    codx, cody, p1, p2 = intr[10], intr[11], intr[12], intr[13]
    mr2 = intr[14] * intr[14]
    rational = intr[15] != F32(0.0)
    r00, r01, r02 = rot[0, 0], rot[0, 1], rot[0, 2]
    r10, r11, r12 = rot[1, 0], rot[1, 1], rot[1, 2]
    r20, r21, r22 = rot[2, 0], rot[2, 1], rot[2, 2]
    t0, t1, t2 = trans_mm[0], trans_mm[1], trans_mm[2]
    zero = F32(0.0)
    for j in prange(hs):
        for i in range(ws):
            raw = depth_mm[j, i]
            d = F32(raw)
            x = xy_planes[0, j, i]
            px = x * d
            py = xy_planes[1, j, i] * d
            pz = d
            xc = r00 * px + r01 * py + r02 * pz + t0
            yc = r10 * px + r11 * py + r12 * pz + t1
            zc = r20 * px + r21 * py + r22 * pz + t2
            u, v, inside = _project32s(
                cx, cy, fx, fy, k1, k2, k3, k4, k5, k6, codx, cody, p1, p2, mr2, rational, xc / zc, yc / zc
            )
            has_ray = x == x  # noqa: PLR0124 - not NaN, as a compare (math.isnan is a call)
            ok = (raw != 0) & has_ray & (zc > zero) & inside
            u_out[j, i] = u if ok else zero
            v_out[j, i] = v if ok else zero
            z_out[j, i] = zc if ok else zero
            valid_out[j, i] = ok
        _row_extents(v_out, valid_out, j, extents_out)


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
    extents: np.ndarray,
) -> None:
    """
    The SDK's quad rasterizer into out (H, W) uint16 mm and custom_out (C, H, W) float32 (values before the cast).

    custom (C, Hs, Ws) float32 holds 8/16-bit custom channels, modes (C,) NEAREST or LINEAR, invalid_custom (C,)
    their prefill values; extents (2, Hs, n_blocks + 1) float32 the vertex rows' extents (quad_extents).
    """
    hs, ws = u.shape
    height, width = out.shape
    n_ch = custom.shape[0]
    flat = out.reshape(height * width)
    custom_flat = custom_out.reshape(n_ch, height * width)
    n_blocks = extents.shape[2] - 1
    n_bands = (height + band_rows - 1) // band_rows
    counter = np.zeros(1, np.int64)
    for _ in prange(n_threads):  # each thread draws the bands it claims (see _claim)
        qc = np.empty((max(n_ch, 1), 4), np.float32)
        slots = np.empty(SLOT_FIELDS * QUAD_BLOCK, np.int32)
        wts = np.empty(16 * QUAD_BLOCK, np.float32)
        slot_vals = np.empty(4 * max(n_ch, 1) * QUAD_BLOCK, np.float32)
        while True:
            band = claim(counter)
            if band >= n_bands:
                break
            y0 = np.int64(band * band_rows)
            y1 = np.int64(min(height, y0 + band_rows))  # exclusive
            for y in range(y0, y1):
                out[y, :] = 0
                for c in range(n_ch):
                    custom_out[c, y, :] = invalid_custom[c]
            for j in range(1, hs):
                # the midpoint substitutes stay inside the hull of the original vertices, so a block whose valid
                # vertices miss the band draws nothing in it (quads keep the SDK's order: the culling changes no bit)
                lo, hi = _block_rows(extents, j, n_blocks)
                if hi < y0 - 1 or lo > y1:
                    continue
                for blk in range(n_blocks):
                    lo, hi = _block_rows(extents, j, blk)
                    if hi < y0 - 1 or lo > y1:
                        continue
                    each = extents[0, j, blk] - extents[0, j - 1, blk] > EACH_ROWS  # about the quads' height
                    i0 = 1 + blk * QUAD_BLOCK
                    i1 = min(ws, 1 + (blk + 1) * QUAD_BLOCK)
                    if n_ch == 0:
                        _k4a_quads_z(u, v, z, valid, j, i0, i1, y0, y1, width, slots, out, flat, each)
                    else:
                        _k4a_quads_ch(
                            u,
                            v,
                            z,
                            valid,
                            custom,
                            modes,
                            j,
                            i0,
                            i1,
                            y0,
                            y1,
                            width,
                            n_ch,
                            qc,
                            slots,
                            wts,
                            slot_vals,
                            flat,
                            custom_flat,
                            each,
                        )


def n_quad_blocks(ws: int) -> int:
    """The number of blocks of QUAD_BLOCK quads in a quad row of a source ws pixels wide."""
    return max((ws - 1 + QUAD_BLOCK - 1) // QUAD_BLOCK, 0)


@njit(cache=True, nogil=True, parallel=True)
def quad_extents(v: np.ndarray, valid: np.ndarray, extents_out: np.ndarray) -> None:
    """
    The extents of the target rows of the valid vertices: per vertex row, block of quads, and the whole row.

    extents_out (2, Hs, n_blocks + 1) float32: min and max of the valid v of each vertex row over the vertex columns
    of each block of QUAD_BLOCK quads, and (column n_blocks) over the whole row; inf / -inf where none is valid.

    Block blk holds the quads i = 1 + blk * QUAD_BLOCK ..., whose corners lie in columns blk * QUAD_BLOCK ...
    (blk + 1) * QUAD_BLOCK. k4a_vertices computes the same with the vertices; this is it alone.
    """
    for j in prange(v.shape[0]):
        _row_extents(v, valid, j, extents_out)


@njit(cache=True, nogil=True, inline='always')
def _row_extents(v: np.ndarray, valid: np.ndarray, j: int, extents_out: np.ndarray) -> None:
    """Row j of quad_extents (four running extents a block, four columns apart: their chains overlap)."""
    ws = v.shape[1]
    n_blocks = extents_out.shape[2] - 1
    inf = F32(np.inf)
    row_lo = inf
    row_hi = -inf
    for blk in range(n_blocks):
        c0 = blk * QUAD_BLOCK
        c1 = min(ws, c0 + QUAD_BLOCK + 1)
        lo0, lo1, lo2, lo3 = inf, inf, inf, inf
        hi0, hi1, hi2, hi3 = -inf, -inf, -inf, -inf
        i = c0
        while i + 4 <= c1:
            lo0, hi0 = _extend(v, valid, j, i, lo0, hi0)
            lo1, hi1 = _extend(v, valid, j, i + 1, lo1, hi1)
            lo2, hi2 = _extend(v, valid, j, i + 2, lo2, hi2)
            lo3, hi3 = _extend(v, valid, j, i + 3, lo3, hi3)
            i += 4
        while i < c1:
            lo0, hi0 = _extend(v, valid, j, i, lo0, hi0)
            i += 1
        lo = _fmin(_fmin(lo0, lo1), _fmin(lo2, lo3))
        hi = _fmax(_fmax(hi0, hi1), _fmax(hi2, hi3))
        extents_out[0, j, blk] = lo
        extents_out[1, j, blk] = hi
        row_lo = _fmin(row_lo, lo)
        row_hi = _fmax(row_hi, hi)
    extents_out[0, j, n_blocks] = row_lo
    extents_out[1, j, n_blocks] = row_hi


@njit(cache=True, nogil=True, inline='always')
def _extend(
    v: np.ndarray, valid: np.ndarray, j: int, i: int, lo: np.float32, hi: np.float32
) -> tuple[np.float32, np.float32]:
    """(lo, hi) extended by vertex (j, i) if it is valid (a NaN v extends neither)."""
    vv = v[j, i]
    ok = valid[j, i]
    return (vv if ok & (vv < lo) else lo), (vv if ok & (vv > hi) else hi)


@njit(cache=True, nogil=True, inline='always')
def _block_rows(extents: np.ndarray, j: int, col: int) -> tuple[np.float32, np.float32]:
    """(lo, hi): the target rows of the valid vertices of block col (n_blocks: the whole row) of quad row j."""
    return _fmin(extents[0, j - 1, col], extents[0, j, col]), _fmax(extents[1, j - 1, col], extents[1, j, col])
