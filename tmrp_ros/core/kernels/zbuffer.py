# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer rasterizer: the source mesh drawn into the target raster, nearest surface per pixel.

Perspective-correct: 1/Z (and channel/Z) are planes in the target image. Depth only, raster_zbuffer sets up the
cells of a block of source cells together, one per vector lane (the block pass, _draw_block), and draws each cell's
triangles together in fixed-width vector passes; a cell the block pass does not take (steep, taller or wider than
it) goes through the cell pass or triangle by triangle (_cell_general), and with channels every cell does (its
per-triangle channel path, which the backend runs for sets with a nearest channel and the tests hold
:mod:`.zbuffer_channels` to); all paths give the same bits. Linear channels go to
:func:`.zbuffer_channels.raster_zbuffer_channels`: the surfaces as here, then each channel once per pixel. Mesh, edge
and band conventions: :mod:`._edges`.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._edges import (
    BLOCK,
    _band_of,
    _bbox,
    _block_ranges,
    _bound,
    _edge_bound,
    _finish_rows,
    _narrow,
    _oriented_edges,
    _pads,
    _store_edge,
)
from tmrp_ros.core.kernels.footprints import _band_footprints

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
) -> None:
    """
    Draw one triangle (vertex flat indices ia, ib, ic) into the band's 1/Z buffer and the channel planes.

    izbuf row 0 is target row y0; chan_out is indexed by target rows. 1/Z is affine in the image
    (perspective-correct depth), and so is c/Z for every channel c, so a linear channel costs one multiply-add per
    written pixel: c = (c/Z) / (1/Z). A nearest channel takes the value of the vertex with the largest
    perspective-correct weight. Strict test on the float32 1/Z (see STEEP_RATIO; nearer wins, first writer wins
    ties), closed edges.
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
        uy = np.uint64(y)
        ur = np.uint64(y - y0)
        if n_ch == 0:
            for x in range(int(lo), int(hi) + 1):
                ux = np.uint64(x)
                iz = np.float32(g0 + gx * x) if steep else gr + (er + gx32 * np.float32(x - x0))
                izbuf[ur, ux] = max(izbuf[ur, ux], iz)
            continue
        for x in range(int(lo), int(hi) + 1):
            ux = np.uint64(x)
            iz = np.float32(g0 + gx * x) if steep else gr + (er + gx32 * np.float32(x - x0))
            if iz > izbuf[ur, ux]:
                izbuf[ur, ux] = iz
                inv = 1.0 / (g0 + gx * x)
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
                    else:
                        chan_out[c, uy, ux] = (coef[c, 0] + coef[c, 1] * fy + coef[c, 2] * fx) * inv


#: The depth-only z-buffer draws a cell's one or two triangles together, CELL_ROWS target rows by CELL_LANES columns
#: at most (a 2x2 source cell covers ~6 x 6 target pixels at the paper's sizes; larger cells take the per-triangle
#: path). The row bounds of all rows are computed at once and each row is one fixed-width, branch-free vector pass.
CELL_LANES = 16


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


@njit(cache=True, nogil=True, error_model='numpy')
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
    zero = np.float32(0.0)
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
            p = max(p1, p2)
            ux = np.uint64(xw + k)
            izbuf[uy, ux] = max(izbuf[uy, ux], p)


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


@njit(cache=True, nogil=True)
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
) -> None:
    """
    Draw source cell (i, j) into the band y0..y1 one cell at a time: the cell pass, or triangle by triangle.

    The path of cells with channels, and of the cells the block pass (_draw_block) leaves: steep triangles, cells
    taller than FAST_ROWS or wider than the cell pass.
    """
    ws = u.shape[1]
    width = izbuf.shape[1]
    n_ch = vals.shape[0]
    drops = _cell_drops(u, v, z, j, i, y0, y1)
    if drops[0] < 0 and drops[1] < 0:
        return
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
        # with channels (or a steep triangle) every triangle takes the per-triangle path; depth only, it is set up
        # for the cell pass (and dropped here when it draws nothing)
        if n_ch > 0 or steep or _setup_z(ax, ay, az, bx, by, bz, cx, cy, cz, width, y0, y1, t, ti, n_tri):
            ti[n_tri, 4] = drop
            n_tri += 1
    if n_tri == 0:
        return
    if n_ch == 0 and width >= CELL_LANES and not any_steep:
        cx0 = min(ti[0, 0], ti[n_tri - 1, 0])
        cx1 = max(ti[0, 1], ti[n_tri - 1, 1])
        cya = min(ti[0, 2], ti[n_tri - 1, 2])
        cyb = max(ti[0, 3], ti[n_tri - 1, 3])
        if cx1 - cx0 < CELL_LANES and cyb - cya < CELL_ROWS:
            _draw_cell_z(t, ti, n_tri, cx0, cya, cyb, y0, izbuf, rb)
            return
    for s in range(n_tri):  # channels, or a cell larger than the cell pass: triangle by triangle
        ja, ia, jb, ib, jc, ic = _triangle_corners(j, i, ti[s, 4])
        _draw_z(
            u[ja, ia], v[ja, ia], z[ja, ia], ja * ws + ia,
            u[jb, ib], v[jb, ib], z[jb, ib], jb * ws + ib,
            u[jc, ic], v[jc, ic], z[jc, ic], jc * ws + ic,
            y0, y1, izbuf, vals, nearest, coef, chan_out,
        )  # fmt: skip


#: The block pass (_draw_block) sets up the cells of a block of BLOCK source cells together, one cell per vector lane,
#: for cells of at most FAST_ROWS target rows (the paper's sizes: 5-7); taller cells take _cell_general.
FAST_ROWS = 8


#: The block pass's scratch is one float64 array of rows of BLOCK lanes (row k at [k * BLOCK : (k + 1) * BLOCK]): one
#: array read and written at constant offsets, so that LLVM vectorizes its loops (with several arrays it must prove
#: they do not overlap, and gives up). Rows: the cells' corners 0..3 as (u, v, z) at _CORNERS + 3 * corner; then each
#: triangle's _TP rows at _TRI_A or _TRI_B: x0, x1, ya, yb (its clipped bounding box; ya > yb when it draws nothing),
#: per edge e [4 + 5e : 9 + 5e] = origin x, origin y, dx/dy, left pad, right pad (as _store_edge), the 1/Z plane
#: g00, gy, gx; then the cell's kind (0 nothing, 1 the block pass, 2 _cell_general), first and last row, window
#: start at _CELL; then per row r < FAST_ROWS the row's lo, hi of a, lo, hi of b, split row planes g, e of a and b at
#: _ROWS + FAST_ROWS * quantity + r.
_CORNERS = 0
_TP = 22
_TRI_A = 12
_TRI_B = _TRI_A + _TP
_CELL = _TRI_B + _TP
_ROWS = _CELL + 4
BLOCK_SCRATCH_ROWS = _ROWS


@njit(cache=True, nogil=True, inline='always')
def _fmin(a: float, b: float) -> float:
    """min(a, b) as Python's (a unless b < a), as a select: numba's min stays a call that blocks vectorization."""
    return b if b < a else a


@njit(cache=True, nogil=True, inline='always')
def _fmax(a: float, b: float) -> float:
    """max(a, b) as Python's (a unless b > a), as a select."""
    return b if b > a else a


@njit(cache=True, nogil=True, inline='always')
def _lane_bound(
    ox: float, oy: float, m: float, lpad: float, rpad: float, fy: float, lo: float, hi: float
) -> tuple[float, float]:
    """_bound with selects (the same values)."""
    xc = ox + m * (fy - oy)
    return _fmax(lo, xc + lpad), _fmin(hi, xc + rpad)


@njit(cache=True, nogil=True, inline='always')
def _lane_edge(s: float, ox: float, oy: float, dx: float, dy: float) -> tuple[float, float, float, float, float]:
    """One edge as _store_edge stores it: (origin x, origin y, dx/dy, left pad, right pad), a horizontal one zero."""
    kind = _edge_bound(s, dy)
    bounds = kind != 0
    lpad, rpad = _pads(kind)
    return ox if bounds else 0.0, oy if bounds else 0.0, dx / dy if bounds else 0.0, lpad, rpad


@njit(cache=True, nogil=True, inline='always')
def _pick(drop: int, a: float, b: float, c: float, d: float) -> tuple[float, float, float]:
    """The three of four corner values a triangle "cell minus corner drop" keeps, in index order."""
    return b if drop == 0 else a, b if drop >= 2 else c, c if drop == 3 else d


@njit(cache=True, nogil=True, inline='always')
def _lane_triangle(
    drop: int,
    use: bool,
    q0x: float, q0y: float, q0z: float,
    q1x: float, q1y: float, q1z: float,
    q2x: float, q2y: float, q2z: float,
    q3x: float, q3y: float, q3z: float,
    ratio: float,
    fx_last: float,
    fy0: float,
    fy1: float,
) -> tuple[
    bool, bool, float, float, float, float, float, float, float, float, float, float, float, float, float, float,
    float, float, float, float, float, float, float, float,
]:  # fmt: skip
    """
    A block lane's triangle "cell minus corner drop": the tests and set-up of _cell_general's, branch-free.

    Returns (drawn, steep, x0, x1, ya, yb, three edges as _lane_edge, g00, gy, gx). drawn: it is used, passes the
    guard, is not steep, reaches into the band (rows fy0..fy1, columns 0..fx_last) and is not degenerate; steep: it is
    used, passes the guard and is steep (the cell then takes _cell_general). x0 .. yb is _bbox's box (floats).
    """
    ax, bx, cx = _pick(drop, q0x, q1x, q2x, q3x)
    ay, by, cy = _pick(drop, q0y, q1y, q2y, q3y)
    az, bz, cz = _pick(drop, q0z, q1z, q2z, q3z)
    zmin = _fmin(_fmin(az, bz), cz)
    zmax = _fmax(_fmax(az, bz), cz)
    use = use and not (zmax - zmin > ratio * zmin)
    steep = zmax - zmin > STEEP_RATIO * zmin
    x0 = _fmax(np.ceil(_fmin(_fmin(ax, bx), cx)), 0.0)  # _bbox, in floats
    x1 = _fmin(np.floor(_fmax(_fmax(ax, bx), cx)), fx_last)
    ya = _fmax(np.ceil(_fmin(_fmin(ay, by), cy)), fy0)
    yb = _fmin(np.floor(_fmax(_fmax(ay, by), cy)), fy1)
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, _iza, _izb, _izc,
     _e0c, _e1c, _e2c, _e0y, _e1y, _e2y, _e0x, _e1x, _e2x, g00, gy, gx) = _z_setup(ax, ay, az, bx, by, bz, cx, cy, cz)  # fmt: skip
    drawn = use and not steep and x0 <= x1 and ya <= yb and ok
    e00, e01, e02, e03, e04 = _lane_edge(s0, o0x, o0y, d0x, d0y)
    e10, e11, e12, e13, e14 = _lane_edge(s1, o1x, o1y, d1x, d1y)
    e20, e21, e22, e23, e24 = _lane_edge(s2, o2x, o2y, d2x, d2y)
    return (
        drawn, use and steep, x0, x1, ya, yb, e00, e01, e02, e03, e04, e10, e11, e12, e13, e14, e20, e21, e22, e23,
        e24, g00, gy, gx,
    )  # fmt: skip


@njit(cache=True, nogil=True, inline='always')
def _lane_rows(
    fy: float,
    fxw: float,
    x0: float, x1: float, ya: float, yb: float,
    e00: float, e01: float, e02: float, e03: float, e04: float,
    e10: float, e11: float, e12: float, e13: float, e14: float,
    e20: float, e21: float, e22: float, e23: float, e24: float,
    g00: float, gy: float, gx: float,
) -> tuple[float, float, np.float32, np.float32]:  # fmt: skip
    """Row fy of a block lane's triangle: (lo, hi) relative to the window start fxw (as _cell_rows), split plane."""
    hi = x1 if (fy >= ya) & (fy <= yb) else -np.inf
    lo, hi = _lane_bound(e00, e01, e02, e03, e04, fy, x0, hi)
    lo, hi = _lane_bound(e10, e11, e12, e13, e14, fy, lo, hi)
    lo, hi = _lane_bound(e20, e21, e22, e23, e24, fy, lo, hi)
    g, e = _row_start(g00, gy, gx, fy, x0)
    return np.ceil(lo - fxw), np.floor(hi - fxw), g, e


@njit(cache=True, nogil=True, error_model='numpy')
def _block_rows(bs: np.ndarray, n_rows: int, n: int, rows: np.ndarray) -> None:
    """
    Rows 0..n_rows-1 of every block lane's cell (see _draw_block): both triangles' bounds and split row planes.

    Into rows (8 * FAST_ROWS * BLOCK,) float32 at (FAST_ROWS * quantity + r) * BLOCK + lane: lo, hi of a, lo, hi of
    b, the split row planes g, e of a and b (the bounds are integers or -inf, exact in float32). A function of its own,
    writing an array it does not read at unsigned offsets, so that LLVM vectorizes its lane loop (writing rows of bs
    at a runtime offset it did not).
    """
    for r in range(n_rows):
        for c in range(n):  # the two triangles written out: a loop over them kept LLVM from vectorizing this one
            at = np.uint64(r * BLOCK) + np.uint64(c)  # unsigned: no negative-index select, so the stores stay affine
            fy = bs[(_CELL + 1) * BLOCK + c] + float(r)
            fxw = bs[(_CELL + 3) * BLOCK + c]
            lo, hi, g, ge = _lane_rows(
                fy, fxw,
                bs[(_TRI_A + 0) * BLOCK + c], bs[(_TRI_A + 1) * BLOCK + c], bs[(_TRI_A + 2) * BLOCK + c],
                bs[(_TRI_A + 3) * BLOCK + c], bs[(_TRI_A + 4) * BLOCK + c], bs[(_TRI_A + 5) * BLOCK + c],
                bs[(_TRI_A + 6) * BLOCK + c], bs[(_TRI_A + 7) * BLOCK + c], bs[(_TRI_A + 8) * BLOCK + c],
                bs[(_TRI_A + 9) * BLOCK + c], bs[(_TRI_A + 10) * BLOCK + c], bs[(_TRI_A + 11) * BLOCK + c],
                bs[(_TRI_A + 12) * BLOCK + c], bs[(_TRI_A + 13) * BLOCK + c], bs[(_TRI_A + 14) * BLOCK + c],
                bs[(_TRI_A + 15) * BLOCK + c], bs[(_TRI_A + 16) * BLOCK + c], bs[(_TRI_A + 17) * BLOCK + c],
                bs[(_TRI_A + 18) * BLOCK + c], bs[(_TRI_A + 19) * BLOCK + c], bs[(_TRI_A + 20) * BLOCK + c],
                bs[(_TRI_A + 21) * BLOCK + c],
            )  # fmt: skip
            rows[at + np.uint64(0 * FAST_ROWS * BLOCK)] = np.float32(lo)
            rows[at + np.uint64(1 * FAST_ROWS * BLOCK)] = np.float32(hi)
            rows[at + np.uint64(4 * FAST_ROWS * BLOCK)] = g
            rows[at + np.uint64(5 * FAST_ROWS * BLOCK)] = ge
            lo, hi, g, ge = _lane_rows(
                fy, fxw,
                bs[(_TRI_B + 0) * BLOCK + c], bs[(_TRI_B + 1) * BLOCK + c], bs[(_TRI_B + 2) * BLOCK + c],
                bs[(_TRI_B + 3) * BLOCK + c], bs[(_TRI_B + 4) * BLOCK + c], bs[(_TRI_B + 5) * BLOCK + c],
                bs[(_TRI_B + 6) * BLOCK + c], bs[(_TRI_B + 7) * BLOCK + c], bs[(_TRI_B + 8) * BLOCK + c],
                bs[(_TRI_B + 9) * BLOCK + c], bs[(_TRI_B + 10) * BLOCK + c], bs[(_TRI_B + 11) * BLOCK + c],
                bs[(_TRI_B + 12) * BLOCK + c], bs[(_TRI_B + 13) * BLOCK + c], bs[(_TRI_B + 14) * BLOCK + c],
                bs[(_TRI_B + 15) * BLOCK + c], bs[(_TRI_B + 16) * BLOCK + c], bs[(_TRI_B + 17) * BLOCK + c],
                bs[(_TRI_B + 18) * BLOCK + c], bs[(_TRI_B + 19) * BLOCK + c], bs[(_TRI_B + 20) * BLOCK + c],
                bs[(_TRI_B + 21) * BLOCK + c],
            )  # fmt: skip
            rows[at + np.uint64(2 * FAST_ROWS * BLOCK)] = np.float32(lo)
            rows[at + np.uint64(3 * FAST_ROWS * BLOCK)] = np.float32(hi)
            rows[at + np.uint64(6 * FAST_ROWS * BLOCK)] = g
            rows[at + np.uint64(7 * FAST_ROWS * BLOCK)] = ge


@njit(cache=True, nogil=True, error_model='numpy')
def _draw_block(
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
    rows: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    coef: np.ndarray,
    t: np.ndarray,
    ti: np.ndarray,
    rb: np.ndarray,
    izbuf: np.ndarray,
    chan_out: np.ndarray,
) -> None:
    """
    Depth only: draw the n cells (i0 + c, j), c < n <= BLOCK, of a source row into the band y0..y1, set up together.

    Passes over the cells with one cell per vector lane: their triangles (the tests and set-up of _cell_general,
    branch-free), then the row bounds and split row planes of every row of every cell; then each cell's rows in
    CELL_LANES-wide passes as _draw_cell_z. bs (BLOCK_SCRATCH_ROWS * BLOCK,) float64 is the scratch (see
    _CORNERS). The same pixels and values as _cell_general, which draws the cells this pass does not take: a steep
    triangle, a cell taller than FAST_ROWS or wider than CELL_LANES.
    """
    width = izbuf.shape[1]
    for k in range(4):  # the corners, into the scratch
        uj = np.uint64(j + (k >> 1))
        di = k & 1
        o = _CORNERS + 3 * k
        for c in range(n):
            ui = np.uint64(i0 + c + di)
            bs[o * BLOCK + c] = u[uj, ui]
            bs[(o + 1) * BLOCK + c] = v[uj, ui]
            bs[(o + 2) * BLOCK + c] = z[uj, ui]
    fy0 = float(y0)
    fy1 = float(y1)
    fx_last = float(width - 1)
    fx_window = float(width - CELL_LANES)
    n_rows = 0
    for c in range(n):
        q0x = bs[_CORNERS * BLOCK + c]
        q0y = bs[(_CORNERS + 1) * BLOCK + c]
        q0z = bs[(_CORNERS + 2) * BLOCK + c]
        q1x = bs[(_CORNERS + 3) * BLOCK + c]
        q1y = bs[(_CORNERS + 4) * BLOCK + c]
        q1z = bs[(_CORNERS + 5) * BLOCK + c]
        q2x = bs[(_CORNERS + 6) * BLOCK + c]
        q2y = bs[(_CORNERS + 7) * BLOCK + c]
        q2z = bs[(_CORNERS + 8) * BLOCK + c]
        q3x = bs[(_CORNERS + 9) * BLOCK + c]
        q3y = bs[(_CORNERS + 10) * BLOCK + c]
        q3z = bs[(_CORNERS + 11) * BLOCK + c]
        k0 = not math.isnan(q0x)
        k1 = not math.isnan(q1x)
        k2 = not math.isnan(q2x)
        k3 = not math.isnan(q3x)
        n_valid = np.int64(k0) + np.int64(k1) + np.int64(k2) + np.int64(k3)
        missing = 0 if not k0 else (1 if not k1 else (2 if not k2 else 3))
        vmin = _fmin(
            _fmin(q0y if k0 else np.inf, q1y if k1 else np.inf), _fmin(q2y if k2 else np.inf, q3y if k3 else np.inf)
        )
        vmax = _fmax(
            _fmax(q0y if k0 else -np.inf, q1y if k1 else -np.inf), _fmax(q2y if k2 else -np.inf, q3y if k3 else -np.inf)
        )
        live = (n_valid >= 3) & (vmax >= fy0) & (vmin <= fy1)
        diag = abs(q0z - q3z) <= abs(q1z - q2z)
        ta = _lane_triangle(
            missing if n_valid == 3 else (2 if diag else 3), live,
            q0x, q0y, q0z, q1x, q1y, q1z, q2x, q2y, q2z, q3x, q3y, q3z, discontinuity_ratio, fx_last, fy0, fy1,
        )  # fmt: skip
        tb = _lane_triangle(
            1 if diag else 0, live & (n_valid == 4),
            q0x, q0y, q0z, q1x, q1y, q1z, q2x, q2y, q2z, q3x, q3y, q3z, discontinuity_ratio, fx_last, fy0, fy1,
        )  # fmt: skip
        wa, wb = ta[0], tb[0]
        bs[(_TRI_A + 0) * BLOCK + c] = ta[2]
        bs[(_TRI_A + 1) * BLOCK + c] = ta[3]
        bs[(_TRI_A + 2) * BLOCK + c] = ta[4]
        bs[(_TRI_A + 3) * BLOCK + c] = ta[5]
        bs[(_TRI_A + 4) * BLOCK + c] = ta[6]
        bs[(_TRI_A + 5) * BLOCK + c] = ta[7]
        bs[(_TRI_A + 6) * BLOCK + c] = ta[8]
        bs[(_TRI_A + 7) * BLOCK + c] = ta[9]
        bs[(_TRI_A + 8) * BLOCK + c] = ta[10]
        bs[(_TRI_A + 9) * BLOCK + c] = ta[11]
        bs[(_TRI_A + 10) * BLOCK + c] = ta[12]
        bs[(_TRI_A + 11) * BLOCK + c] = ta[13]
        bs[(_TRI_A + 12) * BLOCK + c] = ta[14]
        bs[(_TRI_A + 13) * BLOCK + c] = ta[15]
        bs[(_TRI_A + 14) * BLOCK + c] = ta[16]
        bs[(_TRI_A + 15) * BLOCK + c] = ta[17]
        bs[(_TRI_A + 16) * BLOCK + c] = ta[18]
        bs[(_TRI_A + 17) * BLOCK + c] = ta[19]
        bs[(_TRI_A + 18) * BLOCK + c] = ta[20]
        bs[(_TRI_A + 19) * BLOCK + c] = ta[21]
        bs[(_TRI_A + 20) * BLOCK + c] = ta[22]
        bs[(_TRI_A + 21) * BLOCK + c] = ta[23]
        bs[(_TRI_B + 0) * BLOCK + c] = tb[2]
        bs[(_TRI_B + 1) * BLOCK + c] = tb[3]
        bs[(_TRI_B + 2) * BLOCK + c] = tb[4]
        bs[(_TRI_B + 3) * BLOCK + c] = tb[5]
        bs[(_TRI_B + 4) * BLOCK + c] = tb[6]
        bs[(_TRI_B + 5) * BLOCK + c] = tb[7]
        bs[(_TRI_B + 6) * BLOCK + c] = tb[8]
        bs[(_TRI_B + 7) * BLOCK + c] = tb[9]
        bs[(_TRI_B + 8) * BLOCK + c] = tb[10]
        bs[(_TRI_B + 9) * BLOCK + c] = tb[11]
        bs[(_TRI_B + 10) * BLOCK + c] = tb[12]
        bs[(_TRI_B + 11) * BLOCK + c] = tb[13]
        bs[(_TRI_B + 12) * BLOCK + c] = tb[14]
        bs[(_TRI_B + 13) * BLOCK + c] = tb[15]
        bs[(_TRI_B + 14) * BLOCK + c] = tb[16]
        bs[(_TRI_B + 15) * BLOCK + c] = tb[17]
        bs[(_TRI_B + 16) * BLOCK + c] = tb[18]
        bs[(_TRI_B + 17) * BLOCK + c] = tb[19]
        bs[(_TRI_B + 18) * BLOCK + c] = tb[20]
        bs[(_TRI_B + 19) * BLOCK + c] = tb[21]
        bs[(_TRI_B + 20) * BLOCK + c] = tb[22]
        bs[(_TRI_B + 21) * BLOCK + c] = tb[23]
        bs[(_TRI_A + 2) * BLOCK + c] = ta[4] if wa else 1.0  # a triangle that draws nothing has no rows
        bs[(_TRI_A + 3) * BLOCK + c] = ta[5] if wa else 0.0
        bs[(_TRI_B + 2) * BLOCK + c] = tb[4] if wb else 1.0
        bs[(_TRI_B + 3) * BLOCK + c] = tb[5] if wb else 0.0
        cx0 = _fmin(ta[2] if wa else np.inf, tb[2] if wb else np.inf)
        cx1 = _fmax(ta[3] if wa else -np.inf, tb[3] if wb else -np.inf)
        cya = _fmin(ta[4] if wa else np.inf, tb[4] if wb else np.inf)
        cyb = _fmax(ta[5] if wa else -np.inf, tb[5] if wb else -np.inf)
        any_drawn = wa | wb
        any_steep = ta[1] | tb[1]
        fits = any_drawn & (not any_steep) & (cx1 - cx0 < CELL_LANES) & (cyb - cya < FAST_ROWS)
        bs[_CELL * BLOCK + c] = 1.0 if fits else (2.0 if (any_drawn | any_steep) else 0.0)
        bs[(_CELL + 1) * BLOCK + c] = cya if fits else 0.0
        bs[(_CELL + 2) * BLOCK + c] = cyb if fits else 0.0
        bs[(_CELL + 3) * BLOCK + c] = _fmin(cx0, fx_window) if fits else 0.0
        cell_rows = np.int64(cyb - cya) + 1 if fits else 0
        n_rows = cell_rows if cell_rows > n_rows else n_rows
    _block_rows(bs, n_rows, n, rows)
    zero = np.float32(0.0)
    for c in range(n):
        kind = bs[_CELL * BLOCK + c]
        if kind == 0.0:
            continue
        if kind == 2.0:
            _cell_general(
                u, v, z, j, i0 + c, y0, y1, discontinuity_ratio, vals, nearest, coef, t, ti, rb, izbuf, chan_out
            )
            continue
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
            lo1 = rows[at + np.uint64(0 * FAST_ROWS * BLOCK)]
            hi1 = rows[at + np.uint64(1 * FAST_ROWS * BLOCK)]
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
                izbuf[uy, ux] = _fmax(izbuf[uy, ux], _fmax(p1, p2))


@njit(cache=True, nogil=True, parallel=True)
def raster_zbuffer(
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
    Rasterize the source mesh with a z-buffer: every target pixel takes the nearest surface, channels included.

    A full cell is split along the diagonal whose end depths differ least (it follows creases and silhouettes); a
    cell with one invalid corner gives one triangle. A triangle whose vertex depths differ by more than
    ``discontinuity_ratio * z_min`` is not drawn (occlusion shadows stay empty). vals (C, Hs, Ws) float32 are the
    channels, nearest (C,) bool their interpolation. Without channels the cells of a block of BLOCK are set up
    together, one per vector lane, and each cell's triangles drawn together (_draw_block; the same pixels and values
    as _draw_z, in vector passes); with channels every cell goes through _cell_general. Writes chan_out (C, H, W)
    float32 (NaN = empty) and the depth into out_mm (H, W) uint16 mm or out_m (H, W) float32 m, whichever is not
    (0, 0): two arrays, not one of either dtype, so that the kernel is compiled once (the second dtype cost 23 s).
    band_izbuf (threads, >= band_rows, W) float32 is per-thread scratch for one band's 1/Z (0 = empty): it stays in
    the core's cache instead of making a trip through memory.
    """
    hs, ws = u.shape
    height, width = chan_out.shape[1], chan_out.shape[2]
    n_ch = vals.shape[0]
    lo, hi = _block_ranges(v, 2)
    n_bands = (height + band_rows - 1) // band_rows
    band_izbuf[:] = 0.0  # then _finish_rows clears each band's rows after use
    for b in prange(n_bands):
        band = _band_of(np.int64(b), n_bands, n_threads)
        y0 = np.int64(band * band_rows)
        y1 = np.int64(min(height, y0 + band_rows) - 1)
        izbuf = band_izbuf[numba.get_thread_id()]  # type: ignore[attr-defined]
        coef = np.empty((n_ch, 3))
        t = np.empty((2, _SLOT))
        ti = np.empty((2, 5), np.int64)
        rb = np.empty(8 * CELL_ROWS, np.float32)
        bs = np.empty(BLOCK_SCRATCH_ROWS * BLOCK)
        rows = np.empty(8 * FAST_ROWS * BLOCK, np.float32)
        for j in range(hs - 1):
            for blk in range(lo.shape[1]):
                if hi[j, blk] < y0 or lo[j, blk] > y1:
                    continue
                i0 = blk * BLOCK
                i1 = min(ws - 1, (blk + 1) * BLOCK)
                if n_ch == 0 and width >= CELL_LANES:
                    _draw_block(
                        u, v, z, j, i0, i1 - i0, y0, y1, discontinuity_ratio, bs, rows, vals, nearest, coef, t, ti,
                        rb, izbuf, chan_out,
                    )  # fmt: skip
                    continue
                for i in range(i0, i1):
                    _cell_general(
                        u, v, z, j, i, y0, y1, discontinuity_ratio, vals, nearest, coef, t, ti, rb, izbuf, chan_out
                    )
        _finish_rows(izbuf, y0, y1, out_mm, out_m, chan_out)
        _band_footprints(samples, quads, chunk_lo, chunk_hi, vals, discontinuity_ratio, y0, y1, chan_out, out_mm, out_m)
