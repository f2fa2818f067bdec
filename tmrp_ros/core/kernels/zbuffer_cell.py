# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer's per-cell and per-triangle paths (:mod:`.zbuffer` has the overview).

A triangle's set-up (canonical edges, the 1/Z plane, the split row planes), the per-triangle path (_draw_z: depth
and channels, the reference of every other path), the cell pass (_draw_cell_z: a cell's triangles together in
fixed-width vector passes) and _cell_general, which sends one cell to either. Mesh, edge and band conventions:
:mod:`._edges`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._edges import (
    _bbox,
    _bound,
    _edge_bound,
    _narrow,
    _oriented_edges,
    _store_edge,
)
from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels._select import opaque

#: 1/Z along a row: 1/Z is evaluated in float64 at the triangle's first column x0 and split into float32 hi + lo;
#: each pixel x then takes hi + (lo + float32(gx) * (x - x0)) in float32, within about one float32 ulp of the float64
#: plane (the old per-pixel float64 evaluation rounded once). That bound needs the step to be small against the
#: value: a triangle whose vertex depths differ by more than STEEP_RATIO * z_min (drawn only when the
#: discontinuity guard is looser than that) evaluates its plane per pixel in float64 instead.
STEEP_RATIO = 0.25


@njit(cache=True, nogil=True, inline='always')
def _steep(za: float, zb: float, zc: float) -> bool:
    """Whether a triangle's vertex depths differ by more than STEEP_RATIO * z_min."""
    zmin = min(za, zb, zc)
    return max(za, zb, zc) - zmin > STEEP_RATIO * zmin


@njit(cache=True, nogil=True, inline='always')
def _row_start(g00: float, gy: float, gx: float, fy: float, x0: float) -> tuple[np.float32, np.float32]:
    """
    The 1/Z plane g00 + gy * y + gx * x at row fy, column x0, as float32 hi + lo (hi the nearest float32).

    The row's float32 steps start from it (see STEEP_RATIO).
    """
    g = g00 + gy * fy + gx * float(x0)
    hi = np.float32(g)
    return hi, np.float32(g - float(hi))


@njit(cache=True, nogil=True, inline='always')
def _lane_p(fk: float, g: float, e: float, gx: float, d: float, lo: float, hi: float) -> float:
    """
    A row pass's float32 1/Z at lane fk of a triangle's row, 0 outside the row's bounds lo..hi.

    The row's split start g + e stepped by gx over fk + d columns (d: the lane window's offset from the triangle's
    first column). All float32 (numba types it by its arguments); scalars only, so that the lane loops calling it stay
    vectorized.
    """
    return g + (e + gx * (fk + d)) if (fk >= lo) & (fk <= hi) else np.float32(0.0)


@njit(cache=True, nogil=True, inline='always')
def _z_setup(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, cx: float, cy: float, cz: float
) -> tuple[
    bool, float, float, float, float, float, float, float, float, float, float, float, float, float, float, float,
    float, float, float, float, float, float, float, float, float, float, float, float, float, float, float,
]:  # fmt: skip
    """
    Triangle setup of the z-buffer: canonical edges, vertex weights and the 1/Z plane.

    Returns (ok, edge 0 (o x, o y, dx, dy, sign), edge 1, edge 2, iza, izb, izc, edge-function coefficients
    (e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x), g00, gy, gx); ok is False for a degenerate triangle. The signs
    are normalised to a positive area. The weight of a is edge b->c, of b edge c->a, of c edge a->b; each edge
    function is affine, w_e(x, y) = e_c + e_y * y + e_x * x, and 1/Z = (wa/za + wb/zb + wc/zc) / area =
    g00 + gy * y + gx * x.
    """
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2,
     area) = _oriented_edges(ax, ay, bx, by, cx, cy)  # fmt: skip
    if not ok:
        area = 1.0
    iza = 1.0 / (az * area)
    izb = 1.0 / (bz * area)
    izc = 1.0 / (cz * area)
    e0c = s0 * (d0y * o0x - d0x * o0y)
    e1c = s1 * (d1y * o1x - d1x * o1y)
    e2c = s2 * (d2y * o2x - d2x * o2y)
    e0y = s0 * d0x
    e1y = s1 * d1x
    e2y = s2 * d2x
    e0x = -s0 * d0y
    e1x = -s1 * d1y
    e2x = -s2 * d2y
    g00 = e0c * iza + e1c * izb + e2c * izc
    gy = e0y * iza + e1y * izb + e2y * izc
    gx = e0x * iza + e1x * izb + e2x * izc
    return (
        ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, iza, izb, izc,
        e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x, g00, gy, gx,
    )  # fmt: skip


@njit(cache=True, nogil=True, inline='always')
def _draw_z(
    ax: float,
    ay: float,
    az: float,
    ia: int,
    bx: float,
    by: float,
    bz: float,
    ib: int,
    cx: float,
    cy: float,
    cz: float,
    ic: int,
    y0: int,
    y1: int,
    izbuf: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    coef: np.ndarray,
    chan_out: np.ndarray,
    chan_row0: int,
) -> None:
    """
    Draw one triangle (vertex flat indices ia, ib, ic) into the band's 1/Z buffer and the channel planes.

    izbuf row 0 is target row y0, chan_out row 0 target row chan_row0 (0: a whole plane; y0: a band's). 1/Z is affine in the image
    (perspective-correct depth), and so is c/Z for every channel c: a linear channel's plane gets c/Z, evaluated as
    1/Z is (float32 steps from a split row start, float64 per pixel for a steep triangle), and divide_linear turns
    it into c = (c/Z) / (1/Z) once the pixel's surface is final. coef (C, 6) float64 is scratch. A nearest channel
    takes the value of the vertex with the largest perspective-correct weight. Strict test on the float32 1/Z (see
    STEEP_RATIO; nearer wins, first writer wins ties), closed edges.
    """
    width = izbuf.shape[1]
    x0, x1, ya, yb = _bbox(ax, ay, bx, by, cx, cy, 0, width - 1, y0, y1)
    if x0 > x1:
        return
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, iza, izb, izc,
     e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x, g00, gy, gx) = _z_setup(ax, ay, az, bx, by, bz, cx, cy, cz)  # fmt: skip
    if not ok:
        return
    n_ch = vals.shape[0]
    hs_ws = vals.shape[2]
    ja = ia // hs_ws
    jb = ib // hs_ws
    jc = ic // hs_ws
    iia = ia - ja * hs_ws
    iib = ib - jb * hs_ws
    iic = ic - jc * hs_ws
    any_nearest = False
    for c in range(n_ch):
        va = vals[c, ja, iia]
        vb = vals[c, jb, iib]
        vc = vals[c, jc, iic]
        if nearest[c]:
            any_nearest = True
            coef[c, 0] = va
            coef[c, 1] = vb
            coef[c, 2] = vc
        else:
            coef[c, 0] = e0c * iza * va + e1c * izb * vb + e2c * izc * vc
            coef[c, 1] = e0y * iza * va + e1y * izb * vb + e2y * izc * vc
            coef[c, 2] = e0x * iza * va + e1x * izb * vb + e2x * izc * vc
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
        uy = np.uint64(y - chan_row0)
        ur = np.uint64(y - y0)
        if n_ch == 0:
            for x in range(int(lo), int(hi) + 1):
                ux = np.uint64(x)
                fx = float(np.int32(x))  # int32: see the kernels package
                iz = np.float32(g0 + gx * fx) if steep else gr + (er + gx32 * np.float32(np.int32(x - x0)))
                izbuf[ur, ux] = max(opaque(izbuf[ur, ux]), iz)  # opaque: a plain store, see _select
            continue
        for c in range(n_ch):  # the row's start of each linear channel's c/Z plane, as of the 1/Z plane
            if not nearest[c]:
                qr, qe = _row_start(coef[c, 0], coef[c, 1], coef[c, 2], fy, x0)
                coef[c, 3] = coef[c, 0] + coef[c, 1] * fy
                coef[c, 4] = qr
                coef[c, 5] = qe
        for x in range(int(lo), int(hi) + 1):
            ux = np.uint64(x)
            iz = np.float32(g0 + gx * x) if steep else gr + (er + gx32 * np.float32(x - x0))
            if iz > izbuf[ur, ux]:
                izbuf[ur, ux] = iz
                fx = float(x)
                pick = 0
                if any_nearest:
                    pa = (e0c + e0y * fy + e0x * fx) * iza
                    pb = (e1c + e1y * fy + e1x * fx) * izb
                    pc = (e2c + e2y * fy + e2x * fx) * izc
                    pick = 0 if (pa >= pb and pa >= pc) else (1 if pb >= pc else 2)
                for c in range(n_ch):
                    if nearest[c]:
                        chan_out[c, uy, ux] = coef[c, pick]
                    else:  # c/Z, as 1/Z: divide_linear makes it c once the pixel's surface is known
                        q = coef[c, 3] + coef[c, 2] * x
                        step = np.float32(coef[c, 2]) * np.float32(x - x0)
                        chan_out[c, uy, ux] = (
                            np.float32(q) if steep else np.float32(coef[c, 4]) + (np.float32(coef[c, 5]) + step)
                        )


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def divide_linear(izbuf: np.ndarray, y0: int, y1: int, nearest: np.ndarray, chan: np.ndarray, chan_row0: int) -> None:
    """
    A band's linear channels from c/Z to c, in place: c = (c/Z) / (1/Z) of the surface that won each pixel, float32.

    The z-buffer's paths write every linear channel as its c/Z plane (affine in the image, as 1/Z, with the same
    float32 row steps), so the drawing passes carry one more plane and the division happens once per pixel, here,
    while the band's 1/Z rows (izbuf row 0 = target row y0) are in cache. chan (C, rows, W) float32 holds the c/Z
    planes, its row 0 being target row chan_row0 (the whole channel planes with 0, a band's scratch with y0); it gets
    c, NaN where no surface was drawn. Nearest channels hold their values: NaN where empty. Call before _finish_rows,
    which clears izbuf.
    """
    width = izbuf.shape[1]
    nan = np.float32(math.nan)
    for c in range(chan.shape[0]):
        uc = np.uint64(c)
        for y in range(y0, y1 + 1):
            us = np.uint64(y - chan_row0)
            ur = np.uint64(y - y0)
            if nearest[c]:
                for x in range(width):
                    ux = np.uint64(x)
                    chan[uc, us, ux] = chan[uc, us, ux] if izbuf[ur, ux] > 0.0 else nan
                continue
            for x in range(width):
                ux = np.uint64(x)
                iz = izbuf[ur, ux]
                chan[uc, us, ux] = chan[uc, us, ux] / iz if iz > 0.0 else nan


#: The depth-only z-buffer draws a cell's one or two triangles together, CELL_ROWS target rows by CELL_LANES columns
#: at most (a 2x2 source cell covers ~6 x 6 target pixels at the paper's sizes; larger cells take the per-triangle
#: path). The row bounds of all rows are computed at once and each row is one fixed-width, branch-free vector pass.
CELL_LANES = 16
CELL_ROWS = 16


#: Per triangle slot of the cell scratch: for each edge e, [5e:5e+5] = origin x, origin y, dx/dy, left pad, right pad
#: (the pads, 0 or -inf / +inf, make the crossing bound the left or the right end of the row interval); [15:18] =
#: the 1/Z plane g00, gy, gx. The integer slot (ti) holds x0, x1, ya, yb (the clipped bounding box) and the corner
#: the triangle drops from its cell.
_SLOT = 18


@njit(cache=True, nogil=True, inline='always')
def _setup_z(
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
) -> bool:
    """
    Set up one depth-only triangle in cell slot ``slot`` for _draw_cell_z.

    The same bounding box, canonical edges and 1/Z plane as _draw_z, so the pixels and values drawn are identical.
    Returns False when the triangle draws nothing (outside the band, degenerate).
    """
    x0, x1, ya, yb = _bbox(ax, ay, bx, by, cx, cy, 0, width - 1, y0, y1)
    if x0 > x1:
        return False
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, _iza, _izb, _izc,
     _e0c, _e1c, _e2c, _e0y, _e1y, _e2y, _e0x, _e1x, _e2x, g00, gy, gx) = _z_setup(ax, ay, az, bx, by, bz, cx, cy, cz)  # fmt: skip
    if not ok:
        return False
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


@njit(cache=True, nogil=True, inline='always')
def _cell_rows(
    t: np.ndarray, ti: np.ndarray, n_tri: int, x0: int, ya: int, yb: int, width: int, rb: np.ndarray
) -> tuple[int, int]:
    """
    The cell pass's row bounds and split row planes of all rows into rb (see _draw_cell_z); returns (xw, q).

    xw is the window's first column, q the slot of the second triangle (0 when there is one).
    """
    q = 1 if n_tri == 2 else 0
    xw = min(x0, width - CELL_LANES)
    fxw = float(xw)
    # the second slot repeats the first, drawn nowhere, when there is one triangle
    bya = ti[q, 2] if n_tri == 2 else np.int64(1)
    byb = ti[q, 3] if n_tri == 2 else np.int64(0)
    n_rows = CELL_ROWS // 2 if yb - ya < CELL_ROWS // 2 else CELL_ROWS
    for r in range(n_rows):
        y = ya + r
        fy = float(y)
        lo1 = float(ti[0, 0])
        hi1 = float(ti[0, 1]) if (y >= ti[0, 2]) & (y <= ti[0, 3]) else -np.inf
        lo1, hi1 = _bound(t[0, 0], t[0, 1], t[0, 2], t[0, 3], t[0, 4], fy, lo1, hi1)
        lo1, hi1 = _bound(t[0, 5], t[0, 6], t[0, 7], t[0, 8], t[0, 9], fy, lo1, hi1)
        lo1, hi1 = _bound(t[0, 10], t[0, 11], t[0, 12], t[0, 13], t[0, 14], fy, lo1, hi1)
        lo2 = float(ti[q, 0])
        hi2 = float(ti[q, 1]) if (y >= bya) & (y <= byb) else -np.inf
        lo2, hi2 = _bound(t[q, 0], t[q, 1], t[q, 2], t[q, 3], t[q, 4], fy, lo2, hi2)
        lo2, hi2 = _bound(t[q, 5], t[q, 6], t[q, 7], t[q, 8], t[q, 9], fy, lo2, hi2)
        lo2, hi2 = _bound(t[q, 10], t[q, 11], t[q, 12], t[q, 13], t[q, 14], fy, lo2, hi2)
        # bounds relative to the window start (exact: an integer off a double of the same sign and larger size)
        rb[r] = math.ceil(lo1 - fxw)
        rb[CELL_ROWS + r] = math.floor(hi1 - fxw)
        rb[2 * CELL_ROWS + r] = math.ceil(lo2 - fxw)
        rb[3 * CELL_ROWS + r] = math.floor(hi2 - fxw)
        rb[4 * CELL_ROWS + r], rb[5 * CELL_ROWS + r] = _row_start(t[0, 15], t[0, 16], t[0, 17], fy, ti[0, 0])
        rb[6 * CELL_ROWS + r], rb[7 * CELL_ROWS + r] = _row_start(t[q, 15], t[q, 16], t[q, 17], fy, ti[q, 0])
    return xw, q


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _draw_cell_z(
    t: np.ndarray, ti: np.ndarray, n_tri: int, x0: int, ya: int, yb: int, y0: int, izbuf: np.ndarray, rb: np.ndarray
) -> None:
    """
    Draw the n_tri (1 or 2) depth-only, not steep triangles set up in t, ti, whose union fits CELL_ROWS x CELL_LANES.

    x0 is the union's first column and ya..yb its rows (the caller has them from its fit test). izbuf is the band's
    1/Z buffer, row 0 = target row y0. Row y of a triangle covers the integer x with lo <= x <= hi, lo and hi the
    max and min of its edges' crossings (the closed, crack-free test of _draw_z: x >= crossing is
    x >= ceil(crossing) for integer x), and takes max(izbuf, its float32 1/Z step from the row's first column, see
    STEEP_RATIO): bit-identical to _draw_z. rb is (8 * CELL_ROWS,) float32 scratch. The bounds (as integers, exact
    in float32) and split row planes of all rows are computed in one vectorized float64 pass (half of CELL_ROWS when
    the cell is that low); each row is then one float32 pass of CELL_LANES lanes (a narrower pass measured slower:
    LLVM unrolls it instead of vectorizing it).
    """
    width = izbuf.shape[1]
    xw, q = _cell_rows(t, ti, n_tri, x0, ya, yb, width, rb)
    gx1 = np.float32(t[0, 17])
    gx2 = np.float32(t[q, 17])
    d1 = np.float32(xw - ti[0, 0])
    d2 = np.float32(xw - ti[q, 0])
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
            p1 = _lane_p(fk, g1, e1, gx1, d1, lo1, hi1)
            p2 = _lane_p(fk, g2, e2, gx2, d2, lo2, hi2)
            p = max(p1, p2)
            ux = np.uint64(xw + k)
            izbuf[uy, ux] = max(opaque(izbuf[uy, ux]), p)


@njit(cache=True, nogil=True, inline='always')
def _cell_drops(u: np.ndarray, v: np.ndarray, z: np.ndarray, j: int, i: int, y0: int, y1: int) -> tuple[int, int]:
    """
    The triangles of source cell (i, j) as the corners they drop: (-1, -1) when it draws nothing in rows y0..y1.

    A full cell is split along the diagonal whose end depths differ least, (2, 1) or (3, 0); a cell with one invalid
    corner gives that one triangle, (missing, -1); fewer than three valid corners, none.
    """
    u0 = u[j, i]
    u1 = u[j, i + 1]
    u2 = u[j + 1, i]
    u3 = u[j + 1, i + 1]
    v0 = v[j, i]
    v1 = v[j, i + 1]
    v2 = v[j + 1, i]
    v3 = v[j + 1, i + 1]
    n_valid = 0
    missing = -1
    vmin = np.inf
    vmax = -np.inf
    if not math.isnan(u0):
        n_valid += 1
        vmin = min(vmin, v0)
        vmax = max(vmax, v0)
    else:
        missing = 0
    if not math.isnan(u1):
        n_valid += 1
        vmin = min(vmin, v1)
        vmax = max(vmax, v1)
    else:
        missing = 1
    if not math.isnan(u2):
        n_valid += 1
        vmin = min(vmin, v2)
        vmax = max(vmax, v2)
    else:
        missing = 2
    if not math.isnan(u3):
        n_valid += 1
        vmin = min(vmin, v3)
        vmax = max(vmax, v3)
    else:
        missing = 3
    if n_valid < 3 or vmax < y0 or vmin > y1:
        return -1, -1
    if n_valid == 3:
        return missing, -1
    if abs(z[j, i] - z[j + 1, i + 1]) <= abs(z[j, i + 1] - z[j + 1, i]):
        return 2, 1
    return 3, 0


@njit(cache=True, nogil=True, inline='always')
def _triangle_corners(j: int, i: int, drop: int) -> tuple[int, int, int, int, int, int]:
    """(ja, ia, jb, ib, jc, ic): the triangle "cell (i, j) minus corner drop", its corners in index order."""
    ca = 1 if drop == 0 else 0
    cb = 2 if drop <= 1 else 1
    cc = 3 if drop <= 2 else 2
    return j + (ca >> 1), i + (ca & 1), j + (cb >> 1), i + (cb & 1), j + (cc >> 1), i + (cc & 1)


@njit(cache=True, nogil=True, inline='always')
def _cell_slots(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i: int,
    y0: int,
    y1: int,
    discontinuity_ratio: float,
    width: int,
    t: np.ndarray,
    ti: np.ndarray,
    keep_all: bool,
) -> tuple[int, bool]:
    """
    The triangles of source cell (i, j) that pass the guard, into the cell slots: (their count, any steep).

    Each slot's ti[s, 4] is the corner its triangle drops. A triangle that is not steep is set up for the cell pass
    (_setup_z) and left out when it draws nothing in the band y0..y1, unless keep_all (then every triangle takes
    _draw_z, which tests that itself).
    """
    drops = _cell_drops(u, v, z, j, i, y0, y1)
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
        if keep_all or steep or _setup_z(ax, ay, az, bx, by, bz, cx, cy, cz, width, y0, y1, t, ti, n_tri):
            ti[n_tri, 4] = drop
            n_tri += 1
    return n_tri, any_steep


@njit(cache=True, nogil=True, inline='always')
def _cell_pass_box(ti: np.ndarray, n_tri: int) -> tuple[bool, int, int, int]:
    """Whether the set-up slots' union fits the cell pass (CELL_ROWS x CELL_LANES), its first column and rows."""
    cx0 = min(ti[0, 0], ti[n_tri - 1, 0])
    cx1 = max(ti[0, 1], ti[n_tri - 1, 1])
    cya = min(ti[0, 2], ti[n_tri - 1, 2])
    cyb = max(ti[0, 3], ti[n_tri - 1, 3])
    return cx1 - cx0 < CELL_LANES and cyb - cya < CELL_ROWS, cx0, cya, cyb


@njit(cache=True, nogil=True, inline='always')
def _draw_slots(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i: int,
    n_tri: int,
    ti: np.ndarray,
    y0: int,
    y1: int,
    izbuf: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    coef: np.ndarray,
    chan_out: np.ndarray,
    chan_row0: int,
) -> None:
    """Draw the slots' triangles of cell (i, j) one by one with _draw_z (depth and channels)."""
    ws = u.shape[1]
    for s in range(n_tri):
        ja, ia, jb, ib, jc, ic = _triangle_corners(j, i, ti[s, 4])
        _draw_z(
            u[ja, ia], v[ja, ia], z[ja, ia], ja * ws + ia,
            u[jb, ib], v[jb, ib], z[jb, ib], jb * ws + ib,
            u[jc, ic], v[jc, ic], z[jc, ic], jc * ws + ic,
            y0, y1, izbuf, vals, nearest, coef, chan_out, chan_row0,
        )  # fmt: skip


@njit(cache=True, nogil=True, **BORROWING)
def _cell_general(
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
    coef: np.ndarray,
    t: np.ndarray,
    ti: np.ndarray,
    rb: np.ndarray,
    izbuf: np.ndarray,
    chan_out: np.ndarray,
    chan_row0: int,
) -> None:
    """
    Draw source cell (i, j) into the band y0..y1 one cell at a time: the cell pass, or triangle by triangle.

    The path of cells with channels, and of the cells the block pass (_draw_block) leaves: steep triangles, cells
    taller than FAST_ROWS or wider than the cell pass.
    """
    width = izbuf.shape[1]
    n_ch = vals.shape[0]
    # with channels (or a steep triangle) every triangle takes the per-triangle path; depth only, it is set up for
    # the cell pass
    n_tri, any_steep = _cell_slots(u, v, z, j, i, y0, y1, discontinuity_ratio, width, t, ti, n_ch > 0)
    if n_tri == 0:
        return
    if n_ch == 0 and width >= CELL_LANES and not any_steep:
        fits, cx0, cya, cyb = _cell_pass_box(ti, n_tri)
        if fits:
            _draw_cell_z(t, ti, n_tri, cx0, cya, cyb, y0, izbuf, rb)
            return
    # channels, or a cell larger than the cell pass: triangle by triangle
    _draw_slots(u, v, z, j, i, n_tri, ti, y0, y1, izbuf, vals, nearest, coef, chan_out, chan_row0)
