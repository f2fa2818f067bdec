# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer's per-cell and per-triangle paths (:mod:`.zbuffer` has the overview).

The per-triangle path (_draw_z: depth and channels, the reference of every other path), _cell_general, which
sends a cell's triangles to it, and what the paths share: the float64 channel planes (_z_setup) and the row pass's
lanes. Triangles are set up in float32 (:mod:`.setup32`, the mesh's float32 vertices). Mesh, edge and band
conventions: :mod:`._edges`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._edges import _oriented_edges
from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels._select import opaque
from tmrp_ros.core.kernels.setup32 import INF, row_bounds32, row_start32, triangle32

# 1/Z along a row: a row starts at g = 1/z_a and e = the plane's offset from it at the row's first column x0; each
# pixel x then takes g + (e + gx * (x - x0)) in float32 (setup32). That needs the offsets to be small against the
# value: a triangle whose vertex depths differ by more than setup32.STEEP_RATIO * z_min (drawn only when the
# discontinuity guard is looser than that) evaluates its plane per pixel in float64 instead (_z_setup's, on the same
# float32 vertices).


@njit(cache=True, nogil=True, inline='always')
def _row_start(g00: float, gy: float, gx: float, fy: float, x0: float) -> tuple[np.float32, np.float32]:
    """
    The 1/Z plane g00 + gy * y + gx * x at row fy, column x0, as float32 hi + lo (hi the nearest float32).

    The row's float32 steps start from it (see setup32.STEEP_RATIO).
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
    the float64 plane of _z_setup split per row (float32 steps; float64 per pixel for a steep triangle), and divide_linear turns
    it into c = (c/Z) / (1/Z) once the pixel's surface is final. coef (C, 6) float64 is scratch. A nearest channel
    takes the value of the vertex with the largest perspective-correct weight. Strict test on the float32 1/Z (see
    setup32.STEEP_RATIO; nearer wins, first writer wins ties), closed edges.
    """
    width = izbuf.shape[1]
    (_guard, steep, ok, fx0, fx1, fya, fyb, e00, e01, e02, e03, e04, e10, e11, e12, e13, e14, e20, e21, e22, e23,
     e24, iza32, gy32, gx32) = triangle32(
        ax, ay, az, bx, by, bz, cx, cy, cz, INF, np.float32(width - 1), np.float32(y0), np.float32(y1)
    )  # fmt: skip
    if not ok or fx0 > fx1 or fya > fyb:
        return
    x0 = int(fx0)
    ya = int(fya)
    yb = int(fyb)
    # float64 on the same float32 vertices: the channels' c/Z planes, the nearest weights, a steep triangle's 1/Z
    (_ok, _o0x, _o0y, _d0x, _d0y, _s0, _o1x, _o1y, _d1x, _d1y, _s1, _o2x, _o2y, _d2x, _d2y, _s2, iza, izb, izc,
     e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x, g00, gy, gx) = _z_setup(
        np.float64(ax), np.float64(ay), np.float64(az), np.float64(bx), np.float64(by), np.float64(bz), np.float64(cx), np.float64(cy),
        np.float64(cz),
    )  # fmt: skip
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
    # no row interval, they lie on the first or last row of the triangle's own row range. All float32, as the block
    # pass's lanes (setup32).
    for y in range(ya, yb + 1):
        fy32 = np.float32(np.int32(y))
        flo, fhi = row_bounds32(
            fy32, fx0, fx1, fya, fyb, e00, e01, e02, e03, e04, e10, e11, e12, e13, e14, e20, e21, e22, e23, e24
        )
        lo = np.ceil(flo)
        hi = np.floor(fhi)
        if lo > hi:
            continue
        fy = float(y)
        g0 = g00 + gy * fy
        gr, er = row_start32(iza32, gy32, gx32, ax, ay, fy32, fx0)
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


#: The block pass draws a cell's rows in passes of CELL_LANES columns (a 2x2 source cell covers ~6 x 6 target pixels
#: at the paper's sizes; wider cells take the per-triangle path): one fixed-width, branch-free vector pass a row.
CELL_LANES = 16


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
    ti: np.ndarray,
) -> int:
    """
    The triangles of source cell (i, j) that pass the guard, into the cell slots; returns their count.

    Each slot's ti[s, 4] is the corner its triangle drops (_draw_z tests whether it reaches into the band). The
    guard is float32, as the block pass's (triangle32): the ratio is given as float32.
    """
    drops = _cell_drops(u, v, z, j, i, y0, y1)
    n_tri = 0
    for drop in drops:
        if drop < 0:
            continue
        ja, ia, jb, ib, jc, ic = _triangle_corners(j, i, drop)
        az, bz, cz = z[ja, ia], z[jb, ib], z[jc, ic]
        zmin = min(az, bz, cz)
        zmax = max(az, bz, cz)
        if zmax - zmin > discontinuity_ratio * zmin:
            continue
        ti[n_tri, 4] = drop
        n_tri += 1
    return n_tri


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
    ti: np.ndarray,
    izbuf: np.ndarray,
    chan_out: np.ndarray,
    chan_row0: int,
) -> None:
    """
    Draw source cell (i, j) into the band y0..y1 triangle by triangle (_draw_z).

    The path of the cells the block pass (_draw_block) leaves: steep triangles, cells taller than FAST_ROWS or wider
    than CELL_LANES, and every cell of a target narrower than CELL_LANES. u, v, z are the float32 vertices, the
    ratio float32 (see _cell_slots).
    """
    n_tri = _cell_slots(u, v, z, j, i, y0, y1, discontinuity_ratio, ti)
    if n_tri > 0:
        _draw_slots(u, v, z, j, i, n_tri, ti, y0, y1, izbuf, vals, nearest, coef, chan_out, chan_row0)
