# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
TMRP's triangle set-up: the edge and barycentric scratch the lane pass (:mod:`.tmrp`) reads, and row bounds.

Per triangle, or per full cell (four triangles on six shared edges), and the row bounds of a cell's rows.

Mesh and edge conventions: :mod:`._edges`. The constants below lay out the tiles, the lane-pass state and the
scratch slots; their comments say what each holds.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._edges import (
    _bbox,
    _bound,
    _edge_bound,
    _edge_setup,
    _orient,
    _oriented_edges,
    _pads,
    _store_edge,
)
from tmrp_ros.core.kernels._jit import BORROWING

#: TMRP works on tiles of TMRP_ROWS target rows by TMRP_TILE_COLS columns, each owned by one thread, in vector lanes
#: (one lane per target column, all four triangle slots of a source cell per lane, in the reference's order). Step
#: _SUM_ALL sums *every* contribution: Σw, Σw·val per channel, the count, the first source cell and whether a second
#: cell contributed, and, when asked, the heaviest contribution's dominant vertex. Where all contributions come from
#: one cell, all their dominant vertices are corners of that cell, so every one of them lies in the 3x3 window of
#: whichever is the reference: the min/max filter keeps them all and those sums are the result. The rest (pixels
#: covered by more than one cell, about 1 % of the covered pixels at the paper's sizes: silhouettes, folds, edges
#: through pixel centres) and pixels with a single contribution (whose value is that contribution's own, not
#: w·val / w) are marked, and two more steps re-do them exactly, visiting only the cells that reach a marked group:
#: _REFERENCE finds each marked pixel's first min (max) of V and its dominant vertex, _KEEP sums the contributions
#: in that vertex's window. Those two steps run a cell's lanes only between each row's first and last marked pixel
#: (the rest of a cell's box stays as _SUM_ALL left it): at #1 and #2 0.73-0.79x the kernel's time, the same bits.
TMRP_ROWS = 32
TMRP_TILE_COLS = 512


#: The lane pass runs whole vectors of 4 lanes, so a tile row has this many spare columns.
_LANE_PAD = 8
_STRIDE = TMRP_TILE_COLS + _LANE_PAD


#: Lane-pass state: float64 planes of TMRP_ROWS x _STRIDE in one per-thread buffer. One buffer at fixed plane
#: offsets, so the compiler sees that the planes never overlap and vectorizes the lane loops without run-time alias
#: checks (separate arrays defeat it). Planes: Σw, count, first cell (-1 none, -2 a second cell contributed),
#: heaviest weight, its dominant vertex (flat source index), marked (1.0), the reference's V (times the filter's
#: sign), its dominant vertex's column and row, then Σw·val of each channel, then each channel's value of the first
#: kept contribution.
LANE_PLANE = TMRP_ROWS * _STRIDE
_F_SW = 0
_F_N = 1
_F_CELL = 2
_F_BW = 3
_F_BV = 4
_F_MARK = 5
_F_RV = 6
_F_RI = 7
_F_RJ = 8
LANE_FIELDS = 9


#: Steps of the lane pass.
_SUM_ALL = 0
_REFERENCE = 1
_KEEP = 2


#: Per triangle slot of the lane pass' scratch: [0:15] the edges as row bounds (see _store_edge), [15:18] the edge
#: signs, [18:21] dx, [21:24] origin y, [24:27] dy * origin x, [27] 1 / area (the row coefficients of the
#: barycentrics), [28:31] their x coefficients, [31:34] the corners' flat source indices, [34:37] their source
#: rows, [37:40] their source columns, then 3 values (at a, b, c) per channel.
_TSLOT = 40


#: Row scratch of the lane pass: per slot, lo, hi (lane units), and the three barycentric row offsets.
_RB = 5


#: Granularity of the per-tile map of marked pixels (rows, columns): _REFERENCE and _KEEP skip cells outside it.
MARK_ROWS = 8
MARK_COLS = 8


#: A cell's valid corners are named by code (row << VCODE_SHIFT) | column.
VCODE_SHIFT = 32
VCODE_MASK = (1 << VCODE_SHIFT) - 1


@njit(cache=True, nogil=True, inline='always')
def _tmrp_setup(
    ax: float,
    ay: float,
    ja: int,
    ia: int,
    bx: float,
    by: float,
    jb: int,
    ib: int,
    cx: float,
    cy: float,
    jc: int,
    ic: int,
    vals: np.ndarray,
    xa: int,
    xb: int,
    y0: int,
    y1: int,
    t: np.ndarray,
    ti: np.ndarray,
    slot: int,
) -> bool:
    """
    Set up one triangle (corners at source (row, column) (ja, ia), ...) in lane-pass slot ``slot``.

    Returns False when it draws nothing in columns xa..xb, rows y0..y1 (outside, or degenerate).
    """
    x0, x1, ya, yb = _bbox(ax, ay, bx, by, cx, cy, xa, xb, y0, y1)
    if x0 > x1:
        return False
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2,
     area) = _oriented_edges(ax, ay, bx, by, cx, cy)  # fmt: skip
    if not ok:
        return False  # degenerate: the reference would poison its pixels with 0/0
    inv = 1.0 / area
    _store_edge(t, slot, 0, _edge_bound(s0, d0y), o0x, o0y, d0x, d0y)
    _store_edge(t, slot, 5, _edge_bound(s1, d1y), o1x, o1y, d1x, d1y)
    _store_edge(t, slot, 10, _edge_bound(s2, d2y), o2x, o2y, d2x, d2y)
    t[slot, 15] = s0
    t[slot, 16] = s1
    t[slot, 17] = s2
    t[slot, 18] = d0x
    t[slot, 19] = d1x
    t[slot, 20] = d2x
    t[slot, 21] = o0y
    t[slot, 22] = o1y
    t[slot, 23] = o2y
    t[slot, 24] = d0y * o0x
    t[slot, 25] = d1y * o1x
    t[slot, 26] = d2y * o2x
    t[slot, 27] = inv
    t[slot, 28] = -s0 * d0y * inv
    t[slot, 29] = -s1 * d1y * inv
    t[slot, 30] = -s2 * d2y * inv
    ws = vals.shape[2]
    t[slot, 31] = float(ja * ws + ia)
    t[slot, 32] = float(jb * ws + ib)
    t[slot, 33] = float(jc * ws + ic)
    t[slot, 34], t[slot, 35], t[slot, 36] = float(ja), float(jb), float(jc)
    t[slot, 37], t[slot, 38], t[slot, 39] = float(ia), float(ib), float(ic)
    for c in range(vals.shape[0]):
        t[slot, _TSLOT + 3 * c] = vals[c, ja, ia]
        t[slot, _TSLOT + 3 * c + 1] = vals[c, jb, ib]
        t[slot, _TSLOT + 3 * c + 2] = vals[c, jc, ic]
    ti[slot, 0] = x0
    ti[slot, 1] = x1
    ti[slot, 2] = ya
    ti[slot, 3] = yb
    return True


@njit(cache=True, nogil=True, inline='always')
def _quad_triangle(
    g0: float, g1: float, g2: float, dy0: float, dy1: float, dy2: float, area: float
) -> tuple[bool, float, float, float, float, float, float, float, float, float, float, float, float, float]:
    """
    One triangle of a full cell from its edges' direction signs, dy and signed area.

    g is +1 where the edge runs from its canonical origin, the area as _oriented_edges computes it. Returns (ok, s0, s1, s2, inv, the edges' left and right pads (see _store_edge), ba, bb, bc): the signs
    normalised to a positive area, as _oriented_edges and _tmrp_setup have them.
    """
    ok, g0, g1, g2, area = _orient(g0, g1, g2, area)
    inv = 1.0 / area if ok else 0.0
    lp0, rp0 = _pads(_edge_bound(g0, dy0))
    lp1, rp1 = _pads(_edge_bound(g1, dy1))
    lp2, rp2 = _pads(_edge_bound(g2, dy2))
    return ok, g0, g1, g2, inv, lp0, rp0, lp1, rp1, lp2, rp2, -g0 * dy0 * inv, -g1 * dy1 * inv, -g2 * dy2 * inv


@njit(cache=True, nogil=True, inline='always')
def _quad_edge(ax: float, ay: float, bx: float, by: float) -> tuple[float, float, float, float, float, float, float]:
    """Canonical edge a-b (see _edge_setup) as (ox, oy, dx, dy, direction sign of a->b, slope dx/dy, dy * ox)."""
    ox, oy, dx, dy, g = _edge_setup(ax, ay, bx, by)
    return ox, oy, dx, dy, g, (dx / dy if dy != 0.0 else 0.0), dy * ox


@njit(cache=True, nogil=True, inline='always')
def _quad_row(
    on: bool,
    fx0: float,
    fx1: float,
    xc0: float,
    xc1: float,
    xc2: float,
    lp0: float,
    rp0: float,
    lp1: float,
    rp1: float,
    lp2: float,
    rp2: float,
    ev0: float,
    ev1: float,
    ev2: float,
    s0: float,
    s1: float,
    s2: float,
    inv: float,
) -> tuple[float, float, float, float, float]:
    """One triangle's row (lo, hi, ca, cb, cc) from its edges' crossings xc and values ev (lo > hi when off)."""
    if not on:
        return np.inf, -np.inf, 0.0, 0.0, 0.0
    lo = max(fx0, xc0 + lp0, xc1 + lp1, xc2 + lp2)
    hi = min(fx1, xc0 + rp0, xc1 + rp1, xc2 + rp2)
    return lo, hi, s0 * ev0 * inv, s1 * ev1 * inv, s2 * ev2 * inv


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _tmrp_quad(
    u: np.ndarray,
    v: np.ndarray,
    vals: np.ndarray,
    j: int,
    i: int,
    xt0: int,
    xt1: int,
    y0: int,
    y1: int,
    t: np.ndarray,
    rb: np.ndarray,
) -> tuple[int, int, int, int]:
    """
    Set up a full cell's four triangles for _tmrp_lanes at once, sharing their six edges (each is in two).

    Writes the lane constants into t and the rows into rb, with the operations of _tmrp_setup and _tmrp_rows (so
    bit for bit their values) on the cell's corners 0 = TL, 1 = TR, 2 = BL, 3 = BR, triangles (0,1,2) (1,2,3)
    (2,3,0) (3,0,1). Returns the union's x0, x1, ya, yb in columns xt0..xt1, rows y0..y1 (x0 > x1: nothing drawn).
    """
    p0x, p0y = u[j, i], v[j, i]
    p1x, p1y = u[j, i + 1], v[j, i + 1]
    p2x, p2y = u[j + 1, i], v[j + 1, i]
    p3x, p3y = u[j + 1, i + 1], v[j + 1, i + 1]
    o01x, o01y, d01x, d01y, g01, m01, q01 = _quad_edge(p0x, p0y, p1x, p1y)
    o12x, o12y, d12x, d12y, g12, m12, q12 = _quad_edge(p1x, p1y, p2x, p2y)
    o02x, o02y, d02x, d02y, g02, m02, q02 = _quad_edge(p0x, p0y, p2x, p2y)
    o23x, o23y, d23x, d23y, g23, m23, q23 = _quad_edge(p2x, p2y, p3x, p3y)
    o13x, o13y, d13x, d13y, g13, m13, q13 = _quad_edge(p1x, p1y, p3x, p3y)
    o03x, o03y, d03x, d03y, g03, m03, q03 = _quad_edge(p0x, p0y, p3x, p3y)
    # direction signs of each triangle's edges b->c, c->a, a->b (-g: the edge runs the other way; coincident
    # corners, where that differs from _edge_setup, make the triangle degenerate and skipped either way)
    ok0, s00, s01, s02, inv0, lp00, rp00, lp01, rp01, lp02, rp02, ba0, bb0, bc0 = _quad_triangle(
        g12, -g02, g01, d12y, d02y, d01y, g01 * (d01x * (p2y - o01y) - d01y * (p2x - o01x))
    )
    ok1, s10, s11, s12, inv1, lp10, rp10, lp11, rp11, lp12, rp12, ba1, bb1, bc1 = _quad_triangle(
        g23, -g13, g12, d23y, d13y, d12y, g12 * (d12x * (p3y - o12y) - d12y * (p3x - o12x))
    )
    ok2, s20, s21, s22, inv2, lp20, rp20, lp21, rp21, lp22, rp22, ba2, bb2, bc2 = _quad_triangle(
        -g03, g02, g23, d03y, d02y, d23y, g23 * (d23x * (p0y - o23y) - d23y * (p0x - o23x))
    )
    ok3, s30, s31, s32, inv3, lp30, rp30, lp31, rp31, lp32, rp32, ba3, bb3, bc3 = _quad_triangle(
        g01, g13, -g03, d01y, d13y, d03y, -g03 * (d03x * (p1y - o03y) - d03y * (p1x - o03x))
    )
    ax0, ax1, aya, ayb = _bbox(p0x, p0y, p1x, p1y, p2x, p2y, xt0, xt1, y0, y1)
    bx0, bx1, bya, byb = _bbox(p1x, p1y, p2x, p2y, p3x, p3y, xt0, xt1, y0, y1)
    cx0, cx1, cya, cyb = _bbox(p2x, p2y, p3x, p3y, p0x, p0y, xt0, xt1, y0, y1)
    dx0, dx1, dya, dyb = _bbox(p3x, p3y, p0x, p0y, p1x, p1y, xt0, xt1, y0, y1)
    ok0 = ok0 and ax0 <= ax1
    ok1 = ok1 and bx0 <= bx1
    ok2 = ok2 and cx0 <= cx1
    ok3 = ok3 and dx0 <= dx1
    x0 = xt1 + 1
    x1 = xt0
    ya = y1 + 1
    yb = y0
    if ok0:
        x0, x1, ya, yb = min(x0, ax0), max(x1, ax1), min(ya, aya), max(yb, ayb)
    if ok1:
        x0, x1, ya, yb = min(x0, bx0), max(x1, bx1), min(ya, bya), max(yb, byb)
    if ok2:
        x0, x1, ya, yb = min(x0, cx0), max(x1, cx1), min(ya, cya), max(yb, cyb)
    if ok3:
        x0, x1, ya, yb = min(x0, dx0), max(x1, dx1), min(ya, dya), max(yb, dyb)
    if x0 > x1:
        return x0, x1, ya, yb
    fx0 = float(x0)
    for r in range(yb - ya + 1):
        y = ya + r
        fy = float(y)
        xc01 = o01x + m01 * (fy - o01y)
        xc12 = o12x + m12 * (fy - o12y)
        xc02 = o02x + m02 * (fy - o02y)
        xc23 = o23x + m23 * (fy - o23y)
        xc13 = o13x + m13 * (fy - o13y)
        xc03 = o03x + m03 * (fy - o03y)
        ev01 = d01x * (fy - o01y) + q01
        ev12 = d12x * (fy - o12y) + q12
        ev02 = d02x * (fy - o02y) + q02
        ev23 = d23x * (fy - o23y) + q23
        ev13 = d13x * (fy - o13y) + q13
        ev03 = d03x * (fy - o03y) + q03
        g = r * 4 * _RB
        rb[g], rb[g + 1], rb[g + 2], rb[g + 3], rb[g + 4] = _quad_row(
            ok0 and aya <= y <= ayb, float(ax0), float(ax1), xc12, xc02, xc01, lp00, rp00, lp01, rp01, lp02, rp02,
            ev12, ev02, ev01, s00, s01, s02, inv0,
        )  # fmt: skip
        rb[g + 5], rb[g + 6], rb[g + 7], rb[g + 8], rb[g + 9] = _quad_row(
            ok1 and bya <= y <= byb, float(bx0), float(bx1), xc23, xc13, xc12, lp10, rp10, lp11, rp11, lp12, rp12,
            ev23, ev13, ev12, s10, s11, s12, inv1,
        )  # fmt: skip
        rb[g + 10], rb[g + 11], rb[g + 12], rb[g + 13], rb[g + 14] = _quad_row(
            ok2 and cya <= y <= cyb, float(cx0), float(cx1), xc03, xc02, xc23, lp20, rp20, lp21, rp21, lp22, rp22,
            ev03, ev02, ev23, s20, s21, s22, inv2,
        )  # fmt: skip
        rb[g + 15], rb[g + 16], rb[g + 17], rb[g + 18], rb[g + 19] = _quad_row(
            ok3 and dya <= y <= dyb, float(dx0), float(dx1), xc01, xc13, xc03, lp30, rp30, lp31, rp31, lp32, rp32,
            ev01, ev13, ev03, s30, s31, s32, inv3,
        )  # fmt: skip
        for q in range(4):
            rb[g + 5 * q] -= fx0
            rb[g + 5 * q + 1] -= fx0
    # lane constants; a triangle that draws nothing covers no lane, its constants only have to be finite
    t[0, 28], t[0, 29], t[0, 30] = (ba0, bb0, bc0) if ok0 else (0.0, 0.0, 0.0)
    t[1, 28], t[1, 29], t[1, 30] = (ba1, bb1, bc1) if ok1 else (0.0, 0.0, 0.0)
    t[2, 28], t[2, 29], t[2, 30] = (ba2, bb2, bc2) if ok2 else (0.0, 0.0, 0.0)
    t[3, 28], t[3, 29], t[3, 30] = (ba3, bb3, bc3) if ok3 else (0.0, 0.0, 0.0)
    ws = u.shape[1]
    f0 = float(j * ws + i)
    f1 = f0 + 1.0
    f2 = f0 + ws
    f3 = f2 + 1.0
    t[0, 31], t[0, 32], t[0, 33] = f0, f1, f2
    t[1, 31], t[1, 32], t[1, 33] = f1, f2, f3
    t[2, 31], t[2, 32], t[2, 33] = f2, f3, f0
    t[3, 31], t[3, 32], t[3, 33] = f3, f0, f1
    r0, r1, c0, c1 = float(j), float(j + 1), float(i), float(i + 1)
    t[0, 34], t[0, 35], t[0, 36], t[0, 37], t[0, 38], t[0, 39] = r0, r0, r1, c0, c1, c0
    t[1, 34], t[1, 35], t[1, 36], t[1, 37], t[1, 38], t[1, 39] = r0, r1, r1, c1, c0, c1
    t[2, 34], t[2, 35], t[2, 36], t[2, 37], t[2, 38], t[2, 39] = r1, r1, r0, c0, c1, c0
    t[3, 34], t[3, 35], t[3, 36], t[3, 37], t[3, 38], t[3, 39] = r1, r0, r0, c1, c0, c1
    for c in range(vals.shape[0]):
        q = _TSLOT + 3 * c
        w0 = vals[c, j, i]
        w1 = vals[c, j, i + 1]
        w2 = vals[c, j + 1, i]
        w3 = vals[c, j + 1, i + 1]
        t[0, q], t[0, q + 1], t[0, q + 2] = w0, w1, w2
        t[1, q], t[1, q + 1], t[1, q + 2] = w1, w2, w3
        t[2, q], t[2, q + 1], t[2, q + 2] = w2, w3, w0
        t[3, q], t[3, q + 1], t[3, q + 2] = w3, w0, w1
    return x0, x1, ya, yb


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _tmrp_rows(t: np.ndarray, ti: np.ndarray, n_tri: int, x0: int, ya: int, yb: int, n_ch: int, rb: np.ndarray) -> None:
    """
    Row scratch rb of the lane pass for the n_tri (1-4) triangles set up in t, ti (see _tmrp_setup), rows ya..yb.

    Per row and slot: lo, hi relative to column x0, and the barycentrics' row offsets ca, cb, cc; a slot that does
    not reach the row (or is unused) gets lo = inf, hi = -inf. Unused slots' lane constants are zeroed.
    """
    fx0 = float(x0)
    for r in range(yb - ya + 1):
        fy = float(ya + r)
        for s in range(4):
            q = (r * 4 + s) * _RB
            if s >= n_tri or fy < ti[s, 2] or fy > ti[s, 3]:
                rb[q] = np.inf
                rb[q + 1] = -np.inf
                rb[q + 2] = 0.0
                rb[q + 3] = 0.0
                rb[q + 4] = 0.0
                continue
            lo, hi = _bound(t[s, 0], t[s, 1], t[s, 2], t[s, 3], t[s, 4], fy, float(ti[s, 0]), float(ti[s, 1]))
            lo, hi = _bound(t[s, 5], t[s, 6], t[s, 7], t[s, 8], t[s, 9], fy, lo, hi)
            lo, hi = _bound(t[s, 10], t[s, 11], t[s, 12], t[s, 13], t[s, 14], fy, lo, hi)
            inv = t[s, 27]
            rb[q] = lo - fx0
            rb[q + 1] = hi - fx0
            rb[q + 2] = t[s, 15] * (t[s, 18] * (fy - t[s, 21]) + t[s, 24]) * inv
            rb[q + 3] = t[s, 16] * (t[s, 19] * (fy - t[s, 22]) + t[s, 25]) * inv
            rb[q + 4] = t[s, 17] * (t[s, 20] * (fy - t[s, 23]) + t[s, 26]) * inv
    for s in range(n_tri, 4):
        for k in range(_TSLOT + 3 * n_ch):
            t[s, k] = 0.0


@njit(cache=True, nogil=True, inline='always')
def _valid_corners(u: np.ndarray, j: int, i: int, idx: np.ndarray) -> tuple[int, float, float]:
    """Codes of cell (i, j)'s valid corners in corner order into idx; returns (how many, their min u, max u)."""
    n = 0
    cu0 = np.inf
    cu1 = -np.inf
    for c in range(4):
        jj = j + (c >> 1)
        ii = i + (c & 1)
        uu = u[jj, ii]
        if not math.isnan(uu):
            idx[n] = (jj << VCODE_SHIFT) | ii
            n += 1
            cu0 = min(cu0, uu)
            cu1 = max(cu1, uu)
    return n, cu0, cu1


@njit(cache=True, nogil=True, inline='always')
def _tmrp_corners(idx: np.ndarray, n: int, t: int) -> tuple[int, int, int]:
    """
    Corner codes of a cell's triangle t: the reference's triangles and corner order.

    3 valid corners: the one triangle of them in order; 4: (TL,TR,BL) (TR,BL,BR) (BL,BR,TL) (BR,TL,TR).
    """
    if n == 4:
        return idx[t], idx[(t + 1) % 4], idx[(t + 2) % 4]
    return idx[0], idx[1], idx[2]
