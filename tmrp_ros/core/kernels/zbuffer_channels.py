# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer with channels, deferred: every pixel's surface first, then each channel once per pixel.

raster_zbuffer_channels draws the surfaces as the depth-only kernel does (:mod:`.zbuffer`: the block pass,
_draw_block_ids, or cell by cell, _cell_general_ids), each drawn triangle storing its planes in a per-thread table
and each pixel the id of the triangle that won it (first writer wins ties, as there); _finish_channels then evaluates every channel once per pixel from that
triangle's row. The same operations as drawing each channel with each triangle (raster_zbuffer's per-triangle
channel path, which the tests hold this kernel to, bit for bit), without the overdraw. The zbuffer backend runs it
for sets of linear channels (0.8x the per-triangle path's time at #1); with a nearest channel the per-pixel pick of
the vertex costs as much as it saves, and raster_zbuffer draws those. Conventions: :mod:`._edges`.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._edges import (
    BLOCK,
    _band_of,
    _bbox,
    _block_ranges,
    _edge_bound,
    _finish_rows,
    _narrow,
    _store_edge,
)
from tmrp_ros.core.kernels.footprints import _band_footprints
from tmrp_ros.core.kernels.zbuffer_block import (
    _CELL,
    _EXT,
    _TRI_A,
    _TRI_B,
    BLOCK_SCRATCH_ROWS,
    FAST_ROWS,
    _block_rows,
    _block_setup_ext,
    _fmax,
)
from tmrp_ros.core.kernels.zbuffer_cell import (
    _SLOT,
    CELL_LANES,
    CELL_ROWS,
    _cell_drops,
    _cell_rows,
    _row_start,
    _steep,
    _triangle_corners,
    _z_setup,
)

#: Columns of a triangle's row in the channel table (raster_zbuffer with channels): the 1/Z plane g00, gy, gx;
#: the vertex weights' edge functions times 1/(z * area) (for nearest channels: the largest perspective-correct
#: weight picks the vertex); then per channel c, [_ROW + 3c : _ROW + 3c + 3] = the plane of c/Z (linear) or the
#: three vertex values (nearest).
_ROW = 15


@njit(cache=True, nogil=True, inline='always')
def _channel_row(
    tab: np.ndarray,
    tid: int,
    ia: int,
    ib: int,
    ic: int,
    vals: np.ndarray,
    nearest: np.ndarray,
    iza: float,
    izb: float,
    izc: float,
    e0c: float,
    e1c: float,
    e2c: float,
    e0y: float,
    e1y: float,
    e2y: float,
    e0x: float,
    e1x: float,
    e2x: float,
    g00: float,
    gy: float,
    gx: float,
) -> None:
    """Store what _finish_channels needs to evaluate every channel of triangle ``tid`` at any of its pixels."""
    tab[tid, 0] = g00
    tab[tid, 1] = gy
    tab[tid, 2] = gx
    tab[tid, 3] = e0c
    tab[tid, 4] = e0y
    tab[tid, 5] = e0x
    tab[tid, 6] = e1c
    tab[tid, 7] = e1y
    tab[tid, 8] = e1x
    tab[tid, 9] = e2c
    tab[tid, 10] = e2y
    tab[tid, 11] = e2x
    tab[tid, 12] = iza
    tab[tid, 13] = izb
    tab[tid, 14] = izc
    hs_ws = vals.shape[2]
    ja = ia // hs_ws
    jb = ib // hs_ws
    jc = ic // hs_ws
    iia = ia - ja * hs_ws
    iib = ib - jb * hs_ws
    iic = ic - jc * hs_ws
    for c in range(vals.shape[0]):
        va = vals[c, ja, iia]
        vb = vals[c, jb, iib]
        vc = vals[c, jc, iic]
        k = _ROW + 3 * c
        if nearest[c]:
            tab[tid, k] = va
            tab[tid, k + 1] = vb
            tab[tid, k + 2] = vc
        else:
            tab[tid, k] = e0c * iza * va + e1c * izb * vb + e2c * izc * vc
            tab[tid, k + 1] = e0y * iza * va + e1y * izb * vb + e2y * izc * vc
            tab[tid, k + 2] = e0x * iza * va + e1x * izb * vb + e2x * izc * vc


@njit(cache=True, nogil=True)
def _finish_channels(
    idbuf: np.ndarray, tab: np.ndarray, y0: int, y1: int, nearest: np.ndarray, chan_out: np.ndarray
) -> None:
    """
    Every channel of a band's rows y0..y1 from the triangle that won each pixel (idbuf row 0 = row y0).

    A linear channel is c = (c/Z) / (1/Z), both planes of the winning triangle, a nearest one the value of its vertex
    with the largest perspective-correct weight: the same operations as drawing the channel with the triangle, so
    the same bits. Pixels no triangle won are left for _finish_rows (NaN). idbuf is reset to -1 for the next band.
    """
    width = idbuf.shape[1]
    n_ch = chan_out.shape[0]
    any_nearest = False
    for c in range(n_ch):
        any_nearest |= nearest[c]
    for y in range(y0, y1 + 1):
        uy = np.uint64(y)
        ur = np.uint64(y - y0)
        fy = float(y)
        for x in range(width):
            ux = np.uint64(x)
            tid = idbuf[ur, ux]
            if tid < 0:
                continue
            idbuf[ur, ux] = -1
            fx = float(x)
            g0 = tab[tid, 0] + tab[tid, 1] * fy
            inv = 1.0 / (g0 + tab[tid, 2] * x)
            pick = 0
            if any_nearest:
                pa = (tab[tid, 3] + tab[tid, 4] * fy + tab[tid, 5] * fx) * tab[tid, 12]
                pb = (tab[tid, 6] + tab[tid, 7] * fy + tab[tid, 8] * fx) * tab[tid, 13]
                pc = (tab[tid, 9] + tab[tid, 10] * fy + tab[tid, 11] * fx) * tab[tid, 14]
                pick = 0 if (pa >= pb and pa >= pc) else (1 if pb >= pc else 2)
            for c in range(n_ch):
                k = _ROW + 3 * c
                if nearest[c]:
                    chan_out[c, uy, ux] = tab[tid, k + pick]
                else:
                    chan_out[c, uy, ux] = (tab[tid, k] + tab[tid, k + 1] * fy + tab[tid, k + 2] * fx) * inv


@njit(cache=True, nogil=True, inline='always')
def _setup_zc(
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
    cx: float,
    cy: float,
    cz: float,
    width: int,
    y0: int,
    y1: int,
    t: np.ndarray,
    ti: np.ndarray,
    slot: int,
    tab: np.ndarray,
    tid: int,
    ia: int,
    ib: int,
    ic: int,
    vals: np.ndarray,
    nearest: np.ndarray,
) -> bool:
    """
    Set up one triangle in cell slot ``slot`` for _draw_cell_zc, and its channel row ``tid``.

    The same bounding box, canonical edges and 1/Z plane as _draw_z, so the pixels and values drawn are identical.
    Returns False when the triangle draws nothing (outside the band, degenerate).
    """
    x0, x1, ya, yb = _bbox(ax, ay, bx, by, cx, cy, 0, width - 1, y0, y1)
    if x0 > x1:
        return False
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, iza, izb, izc,
     e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x, g00, gy, gx) = _z_setup(ax, ay, az, bx, by, bz, cx, cy, cz)  # fmt: skip
    if not ok:
        return False
    _channel_row(tab, tid, ia, ib, ic, vals, nearest, iza, izb, izc, e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x,
                 g00, gy, gx)  # fmt: skip
    t[slot, 15] = g00
    t[slot, 16] = gy
    t[slot, 17] = gx
    _store_edge(t, slot, 0, _edge_bound(s0, d0y), o0x, o0y, d0x, d0y)
    _store_edge(t, slot, 5, _edge_bound(s1, d1y), o1x, o1y, d1x, d1y)
    _store_edge(t, slot, 10, _edge_bound(s2, d2y), o2x, o2y, d2x, d2y)
    ti[slot, 0] = x0
    ti[slot, 1] = x1
    ti[slot, 2] = ya
    ti[slot, 3] = yb
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def _draw_cell_zc(
    t: np.ndarray,
    ti: np.ndarray,
    n_tri: int,
    x0: int,
    ya: int,
    yb: int,
    y0: int,
    izbuf: np.ndarray,
    rb: np.ndarray,
    idbuf: np.ndarray,
    id1: int,
    id2: int,
) -> None:
    """
    _draw_cell_z for the z-buffer with channels: also the id of the triangle that wins each pixel into idbuf.

    id1 and id2 are the two slots' ids (equal with one triangle); the first writer wins ties, as in _draw_z, so
    the id is that of the first triangle drawn that reaches the pixel's final 1/Z.
    """
    width = izbuf.shape[1]
    xw, q = _cell_rows(t, ti, n_tri, x0, ya, yb, width, rb)
    gx1 = np.float32(t[0, 17])
    gx2 = np.float32(t[q, 17])
    d1 = np.float32(xw - ti[0, 0])
    d2 = np.float32(xw - ti[q, 0])
    zero = np.float32(0.0)
    i1 = np.int32(id1)
    i2 = np.int32(id2)
    for r in range(yb - ya + 1):
        uy = np.uint64(ya - y0 + r)
        lo1 = rb[r]
        hi1 = rb[CELL_ROWS + r]
        lo2 = rb[2 * CELL_ROWS + r]
        hi2 = rb[3 * CELL_ROWS + r]
        g1 = rb[4 * CELL_ROWS + r]
        e1 = rb[5 * CELL_ROWS + r]
        g2 = rb[6 * CELL_ROWS + r]
        e2 = rb[7 * CELL_ROWS + r]
        for k in range(CELL_LANES):
            fk = np.float32(k)
            p1 = g1 + (e1 + gx1 * (fk + d1)) if (fk >= lo1) & (fk <= hi1) else zero
            p2 = g2 + (e2 + gx2 * (fk + d2)) if (fk >= lo2) & (fk <= hi2) else zero
            ux = np.uint64(xw + k)
            old = izbuf[uy, ux]
            best = max(old, p1)
            who = i1 if p1 > old else idbuf[uy, ux]
            izbuf[uy, ux] = max(best, p2)
            idbuf[uy, ux] = i2 if p2 > best else who


@njit(cache=True, nogil=True, inline='always')
def _draw_zi(
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
    cx: float,
    cy: float,
    cz: float,
    y0: int,
    y1: int,
    izbuf: np.ndarray,
    idbuf: np.ndarray,
    tid: int,
) -> None:
    """
    _draw_z for the z-buffer with channels: also the triangle's id ``tid`` into idbuf where it wins.

    izbuf and idbuf row 0 is target row y0. 1/Z is affine in the image (perspective-correct depth). Strict test on
    the float32 1/Z (see STEEP_RATIO; nearer wins, first writer wins ties, so the id is that of the first triangle
    drawn that reaches the pixel's final 1/Z), closed edges.
    """
    width = izbuf.shape[1]
    x0, x1, ya, yb = _bbox(ax, ay, bx, by, cx, cy, 0, width - 1, y0, y1)
    if x0 > x1:
        return
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, _iza, _izb, _izc,
     _e0c, _e1c, _e2c, _e0y, _e1y, _e2y, _e0x, _e1x, _e2x, g00, gy, gx) = _z_setup(ax, ay, az, bx, by, bz, cx, cy, cz)  # fmt: skip
    if not ok:
        return
    # Row spans: each edge's crossing with row y is computed from the edge's canonical origin and slope only, so
    # the two triangles sharing an edge get the identical crossing; one takes its floor, the other its ceil, and a
    # pixel exactly on the edge goes to both (closed edges): no cracks whatever the rounding. Horizontal edges bound
    # no row interval, they lie on the first or last row of the triangle's own row range.
    k0 = _edge_bound(s0, d0y)
    k1 = _edge_bound(s1, d1y)
    k2 = _edge_bound(s2, d2y)
    m0 = d0x / d0y if k0 != 0 else 0.0
    m1 = d1x / d1y if k1 != 0 else 0.0
    m2 = d2x / d2y if k2 != 0 else 0.0
    flo = float(x0)
    fhi = float(x1)
    gx32 = np.float32(gx)
    steep = _steep(az, bz, cz)
    for y in range(ya, yb + 1):
        fy = float(y)
        lo, hi = _narrow(k0, o0x + m0 * (fy - o0y), flo, fhi)
        lo, hi = _narrow(k1, o1x + m1 * (fy - o1y), lo, hi)
        lo, hi = _narrow(k2, o2x + m2 * (fy - o2y), lo, hi)
        if lo > hi:
            continue
        g0 = g00 + gy * fy
        gr, er = _row_start(g00, gy, gx, fy, x0)
        # unsigned indices: no negative-index wrap-around test, so the span loop vectorizes
        ur = np.uint64(y - y0)
        for x in range(int(lo), int(hi) + 1):
            ux = np.uint64(x)
            iz = np.float32(g0 + gx * x) if steep else gr + (er + gx32 * np.float32(x - x0))
            if iz > izbuf[ur, ux]:
                izbuf[ur, ux] = iz
                idbuf[ur, ux] = tid


@njit(cache=True, nogil=True)
def _cell_general_ids(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i: int,
    y0: int,
    y1: int,
    discontinuity_ratio: float,
    vals: np.ndarray,
    nearest: np.ndarray,
    t: np.ndarray,
    ti: np.ndarray,
    rb: np.ndarray,
    izbuf: np.ndarray,
    idbuf: np.ndarray,
    tab: np.ndarray,
    n_tab: int,
    tids: np.ndarray,
) -> int:
    """
    Source cell (i, j) into the band y0..y1 with triangle ids, one cell at a time: the cell pass or one by one.

    Each triangle set up gets channel row n_tab, n_tab + 1 (in drawing order); returns the next free row. The path
    of the cells the block pass (_draw_block_ids) leaves, and of every cell of a target narrower than CELL_LANES.
    """
    ws = u.shape[1]
    width = izbuf.shape[1]
    drops = _cell_drops(u, v, z, j, i, y0, y1)
    if drops[0] < 0 and drops[1] < 0:
        return n_tab
    n_tri = 0
    any_steep = False
    for drop in drops:
        if drop < 0:
            continue
        ja, ia, jb, ib, jc, ic = _triangle_corners(j, i, drop)
        ax, ay, az = u[ja, ia], v[ja, ia], z[ja, ia]
        bx, by, bz = u[jb, ib], v[jb, ib], z[jb, ib]
        cx, cy, cz = u[jc, ic], v[jc, ic], z[jc, ic]
        zmin = min(az, bz, cz)
        zmax = max(az, bz, cz)
        if zmax - zmin > discontinuity_ratio * zmin:
            continue
        steep = _steep(az, bz, cz)
        any_steep |= steep
        # set up for the cell pass (a steep triangle's slot goes unused: its cell takes the
        # per-triangle path) with its row n_tab in tab; dropped here when it draws nothing
        fa, fb, fc = ja * ws + ia, jb * ws + ib, jc * ws + ic
        drawn = _setup_zc(ax, ay, az, bx, by, bz, cx, cy, cz, width, y0, y1, t, ti, n_tri, tab, n_tab,
                          fa, fb, fc, vals, nearest)  # fmt: skip
        if drawn:
            ti[n_tri, 4] = drop
            tids[n_tri] = n_tab
            n_tri += 1
            n_tab += 1
    if n_tri == 0:
        return n_tab
    if width >= CELL_LANES and not any_steep:
        cx0 = min(ti[0, 0], ti[n_tri - 1, 0])
        cx1 = max(ti[0, 1], ti[n_tri - 1, 1])
        cya = min(ti[0, 2], ti[n_tri - 1, 2])
        cyb = max(ti[0, 3], ti[n_tri - 1, 3])
        if cx1 - cx0 < CELL_LANES and cyb - cya < CELL_ROWS:
            _draw_cell_zc(t, ti, n_tri, cx0, cya, cyb, y0, izbuf, rb, idbuf, tids[0], tids[n_tri - 1])
            return n_tab
    for s in range(n_tri):  # a steep triangle, or a cell larger than the cell pass: one by one
        ja, ia, jb, ib, jc, ic = _triangle_corners(j, i, ti[s, 4])
        _draw_zi(
            u[ja, ia],
            v[ja, ia],
            z[ja, ia],
            u[jb, ib],
            v[jb, ib],
            z[jb, ib],
            u[jc, ic],
            v[jc, ic],
            z[jc, ic],
            y0,
            y1,
            izbuf,
            idbuf,
            tids[s],
        )
    return n_tab


@njit(cache=True, nogil=True, error_model='numpy')
def _draw_block_ids(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i0: int,
    n: int,
    y0: int,
    y1: int,
    discontinuity_ratio: float,
    bs: np.ndarray,
    ext: np.ndarray,
    rows: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    t: np.ndarray,
    ti: np.ndarray,
    rb: np.ndarray,
    izbuf: np.ndarray,
    idbuf: np.ndarray,
    tab: np.ndarray,
    n_tab: int,
    tids: np.ndarray,
) -> int:
    """
    :func:`.zbuffer_block._draw_block` with triangle ids: the block's cells set up together, drawn as _draw_cell_zc.

    Each drawn triangle gets its channel row (_channel_row) n_tab, n_tab + 1, ... in the order the per-cell path
    gives (cells in raster order, a cell's triangles in _cell_drops' order), so the ids, the rows and the bits are
    _cell_general_ids'; the cells the block pass does not take go through it. Returns the next free row.
    """
    width = izbuf.shape[1]
    ws = u.shape[1]
    n_rows = _block_setup_ext(u, v, z, j, i0, n, y0, y1, discontinuity_ratio, width, bs, ext)
    _block_rows(bs, n_rows, n, rows)
    zero = np.float32(0.0)
    for c in range(n):
        kind = bs[_CELL * BLOCK + c]
        if kind == 0.0:
            continue
        if kind == 2.0:
            n_tab = _cell_general_ids(
                u, v, z, j, i0 + c, y0, y1, discontinuity_ratio, vals, nearest, t, ti, rb, izbuf, idbuf, tab, n_tab,
                tids,
            )  # fmt: skip
            continue
        id1 = -1
        id2 = -1
        for tri in range(2):
            o = _TRI_A if tri == 0 else _TRI_B
            if bs[(o + 2) * BLOCK + c] > bs[(o + 3) * BLOCK + c]:
                continue  # draws nothing
            x = tri * _EXT
            ja, ia, jb, ib, jc, ic = _triangle_corners(j, i0 + c, np.int64(ext[x * BLOCK + c]))
            _channel_row(
                tab, n_tab, ja * ws + ia, jb * ws + ib, jc * ws + ic, vals, nearest,
                ext[(x + 1) * BLOCK + c], ext[(x + 2) * BLOCK + c], ext[(x + 3) * BLOCK + c],
                ext[(x + 4) * BLOCK + c], ext[(x + 5) * BLOCK + c], ext[(x + 6) * BLOCK + c],
                ext[(x + 7) * BLOCK + c], ext[(x + 8) * BLOCK + c], ext[(x + 9) * BLOCK + c],
                ext[(x + 10) * BLOCK + c], ext[(x + 11) * BLOCK + c], ext[(x + 12) * BLOCK + c],
                bs[(o + 19) * BLOCK + c], bs[(o + 20) * BLOCK + c], bs[(o + 21) * BLOCK + c],
            )  # fmt: skip
            if tri == 0:
                id1 = n_tab
            id2 = n_tab
            n_tab += 1
        i1 = np.int32(id1 if id1 >= 0 else id2)  # the first drawn, as the per-cell path's slot 0
        i2 = np.int32(id2)
        fxw = bs[(_CELL + 3) * BLOCK + c]
        xw = np.int64(fxw)
        gx1 = np.float32(bs[(_TRI_A + 21) * BLOCK + c])
        gx2 = np.float32(bs[(_TRI_B + 21) * BLOCK + c])
        d1 = np.float32(fxw - bs[_TRI_A * BLOCK + c])
        d2 = np.float32(fxw - bs[_TRI_B * BLOCK + c])
        ya = np.int64(bs[(_CELL + 1) * BLOCK + c])
        yb = np.int64(bs[(_CELL + 2) * BLOCK + c])
        for r in range(yb - ya + 1):
            uy = np.uint64(ya - y0 + r)
            at = np.uint64(r * BLOCK) + np.uint64(c)  # unsigned: no negative-index fix-ups
            lo1 = rows[at]
            hi1 = rows[at + np.uint64(FAST_ROWS * BLOCK)]
            lo2 = rows[at + np.uint64(2 * FAST_ROWS * BLOCK)]
            hi2 = rows[at + np.uint64(3 * FAST_ROWS * BLOCK)]
            g1 = rows[at + np.uint64(4 * FAST_ROWS * BLOCK)]
            e1 = rows[at + np.uint64(5 * FAST_ROWS * BLOCK)]
            g2 = rows[at + np.uint64(6 * FAST_ROWS * BLOCK)]
            e2 = rows[at + np.uint64(7 * FAST_ROWS * BLOCK)]
            for k in range(CELL_LANES):
                fk = np.float32(k)
                p1 = g1 + (e1 + gx1 * (fk + d1)) if (fk >= lo1) & (fk <= hi1) else zero
                p2 = g2 + (e2 + gx2 * (fk + d2)) if (fk >= lo2) & (fk <= hi2) else zero
                ux = np.uint64(xw + k)
                old = izbuf[uy, ux]
                best = _fmax(old, p1)
                who = i1 if p1 > old else idbuf[uy, ux]
                izbuf[uy, ux] = _fmax(best, p2)
                idbuf[uy, ux] = i2 if p2 > best else who
    return n_tab


@njit(cache=True, nogil=True, parallel=True)
def raster_zbuffer_channels(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    discontinuity_ratio: float,
    band_rows: int,
    n_threads: int,
    band_izbuf: np.ndarray,
    chan_out: np.ndarray,
    out_mm: np.ndarray,
    out_m: np.ndarray,
    samples: np.ndarray,
    quads: np.ndarray,
    chunk_lo: np.ndarray,
    chunk_hi: np.ndarray,
) -> None:
    """
    raster_zbuffer for one or more channels (C >= 1), deferred: every pixel's surface first, then its channels once.

    The same mesh, triangles, tests and arguments as raster_zbuffer, and the same bits as its per-triangle channel
    path (tested): the cells go through the cell pass (_draw_cell_zc) or triangle by triangle (_draw_zi) for the
    surfaces only, each drawn triangle storing its planes in a per-thread table (_channel_row) and each pixel the id
    of the triangle that won it; _finish_channels then evaluates every channel once per pixel from that triangle's
    row, instead of at every write of every overlapping triangle.
    """
    hs, ws = u.shape
    height, width = chan_out.shape[1], chan_out.shape[2]
    n_ch = vals.shape[0]
    lo, hi = _block_ranges(v, 2)
    n_bands = (height + band_rows - 1) // band_rows
    band_izbuf[:] = 0.0  # then _finish_rows clears each band's rows after use
    # per thread: the id of the triangle that wins each pixel of the band (-1: none; reset by _finish_channels) and
    # a row per triangle set up in the band (ids count from 0 in each band)
    n_thr = band_izbuf.shape[0]
    band_ids = np.full((n_thr, band_izbuf.shape[1], width), -1, np.int32)
    tabs = np.empty((n_thr, 2 * max(1, (hs - 1) * (ws - 1)), _ROW + 3 * n_ch))
    for b in prange(n_bands):
        band = _band_of(np.int64(b), n_bands, n_threads)
        y0 = np.int64(band * band_rows)
        y1 = np.int64(min(height, y0 + band_rows) - 1)
        thread = numba.get_thread_id()  # type: ignore[attr-defined]
        izbuf = band_izbuf[thread]
        idbuf = band_ids[thread]
        tab = tabs[thread]
        n_tab = 0
        tids = np.full(2, -1, np.int64)
        t = np.empty((2, _SLOT))
        ti = np.empty((2, 5), np.int64)
        rb = np.empty(8 * CELL_ROWS, np.float32)
        bs = np.empty(BLOCK_SCRATCH_ROWS * BLOCK)
        ext = np.empty(2 * _EXT * BLOCK)
        rows = np.empty(8 * FAST_ROWS * BLOCK, np.float32)
        for j in range(hs - 1):
            for blk in range(lo.shape[1]):
                if hi[j, blk] < y0 or lo[j, blk] > y1:
                    continue
                i0 = blk * BLOCK
                i1 = min(ws - 1, (blk + 1) * BLOCK)
                if width >= CELL_LANES:
                    n_tab = _draw_block_ids(
                        u, v, z, j, i0, i1 - i0, y0, y1, discontinuity_ratio, bs, ext, rows, vals, nearest, t, ti,
                        rb, izbuf, idbuf, tab, n_tab, tids,
                    )  # fmt: skip
                    continue
                for i in range(i0, i1):
                    n_tab = _cell_general_ids(
                        u, v, z, j, i, y0, y1, discontinuity_ratio, vals, nearest, t, ti, rb, izbuf, idbuf, tab, n_tab,
                        tids,
                    )  # fmt: skip
        _finish_channels(idbuf, tab, y0, y1, nearest, chan_out)
        _finish_rows(izbuf, y0, y1, out_mm, out_m, chan_out)
        _band_footprints(samples, quads, chunk_lo, chunk_hi, vals, discontinuity_ratio, y0, y1, chan_out, out_mm, out_m)
