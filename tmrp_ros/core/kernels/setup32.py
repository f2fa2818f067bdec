# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer's triangle set-up in float32: its box, canonical edges, row bounds and 1/Z plane.

**Geometry.** The z-buffer draws the mesh of the vertices rounded to float32 (u, v in target pixels, z in metres):
1.2e-4 pixel at 2048 columns, far below any calibration's error. Every path of :mod:`.zbuffer` and
:mod:`.zbuffer_channels` (the block pass's lanes, the per-triangle path) sets a triangle up with these functions on
those float32 values, so they all draw the same pixels and values; in float32 the block pass's lane loops run eight
lanes a vector instead of four.

**The 1/Z plane** is taken at the triangle's first vertex a: 1/Z(x, y) = 1/z_a + gy (y - y_a) + gx (x - x_a), its
slopes from the vertices' differences, gx = ((1/z_b - 1/z_a)(y_c - y_a) - (1/z_c - 1/z_a)(y_b - y_a)) / A and gy
likewise (A: twice the signed area of (b - a, c - a)). A row starts at g = 1/z_a, e = gy (y - y_a) + gx (x0 - x_a),
and each pixel x takes g + (e + gx (x - x0)) in float32, so the large term is rounded once. On the bench's frames it
is within 0.5 float32 ulp of the float64 plane of the same vertices for 99.99 % of the pixels (measured; a plane at
the image origin, as the float64 set-up had it, cancels digits in float32). The channels' c/Z planes and the
nearest channels' vertex weights stay float64 (:func:`.zbuffer_cell._z_setup` on the float32 vertices).

Functions here take and return float32 values (numba types them by their arguments; their constants are float32, so
nothing is promoted) and are branch-free, so that the lane loops calling them vectorize. Mesh and edge conventions:
:mod:`._edges`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._select import _fmax, _fmin, select

ZERO = np.float32(0.0)
ONE = np.float32(1.0)
INF = np.float32(np.inf)

#: A triangle whose vertex depths differ by more than STEEP_RATIO * z_min is steep: its 1/Z offsets from vertex a are
#: no longer small against the value, so it is drawn with a float64 plane per pixel (:func:`.zbuffer_cell._draw_z`;
#: only when the discontinuity guard is looser than this).
STEEP_RATIO = 0.25

#: STEEP_RATIO in float32: the test is float32 on every path.
STEEP_RATIO32 = np.float32(STEEP_RATIO)


@njit(cache=True, nogil=True, inline='always')
def _edge32(ax: float, ay: float, bx: float, by: float) -> tuple[float, float, float, float, float]:
    """Edge a->b as (origin x, origin y, dx, dy, sign) from its lexicographically smaller end (see _edges)."""
    first = (ax < bx) | ((ax == bx) & (ay < by))
    return (
        select(first, ax, bx),
        select(first, ay, by),
        select(first, bx - ax, ax - bx),
        select(first, by - ay, ay - by),
        select(first, ONE, -ONE),
    )


@njit(cache=True, nogil=True, inline='always')
def _bound_edge32(s: float, ox: float, oy: float, dx: float, dy: float) -> tuple[float, float, float, float, float]:
    """
    An edge as a branch-free row bound: (origin x, origin y, dx/dy, left pad, right pad).

    The pads are 0 where the crossing bounds that end of the row interval and -inf / inf where it does not: an edge
    going down (s * dy > 0, positive area) bounds the right end, one going up the left; a horizontal one neither.
    """
    horizontal = dy == ZERO
    right = s * dy > ZERO
    lpad = select(horizontal | right, -INF, ZERO)
    rpad = select(horizontal | (not right), INF, ZERO)
    return (
        select(horizontal, ZERO, ox),
        select(horizontal, ZERO, oy),
        select(horizontal, ZERO, dx / select(horizontal, ONE, dy)),
        lpad,
        rpad,
    )


@njit(cache=True, nogil=True, inline='always')
def bound32(
    ox: float, oy: float, m: float, lpad: float, rpad: float, fy: float, lo: float, hi: float
) -> tuple[float, float]:
    """Narrow [lo, hi] by one edge's crossing with row fy (closed: its ceil and floor are the row's pixel range)."""
    xc = ox + m * (fy - oy)
    return _fmax(lo, xc + lpad), _fmin(hi, xc + rpad)


@njit(cache=True, nogil=True, inline='always')
def row_start32(iza: float, gy: float, gx: float, ax: float, ay: float, fy: float, x0: float) -> tuple[float, float]:
    """A row's split 1/Z start at row fy, column x0: (1/z_a, gy (fy - y_a) + gx (x0 - x_a)); see the module."""
    return iza, gy * (fy - ay) + gx * (x0 - ax)


@njit(cache=True, nogil=True, inline='always')
def triangle32(
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
    cx: float,
    cy: float,
    cz: float,
    ratio: float,
    fx_last: float,
    fy0: float,
    fy1: float,
) -> tuple[
    bool, bool, bool, float, float, float, float, float, float, float, float, float, float, float, float, float,
    float, float, float, float, float, float, float, float, float,
]:  # fmt: skip
    """
    A triangle's float32 set-up: (guard, steep, ok, x0, x1, ya, yb, 3 edges as _bound_edge32, 1/z_a, gy, gx).

    guard: it passes the discontinuity guard (vertex depths within ratio * z_min); steep: they differ by more than
    STEEP_RATIO32 * z_min; ok: it has an area (both the canonical edges' and the plane's) and its plane is finite.
    x0 .. yb: its bounding box clipped to columns 0..fx_last and rows fy0..fy1, as floats (ya > yb: no rows).
    Edges b->c, c->a, a->b canonical (see _edges), signs normalised to a positive area.
    """
    zmin = _fmin(_fmin(az, bz), cz)
    zmax = _fmax(_fmax(az, bz), cz)
    guard = not (zmax - zmin > ratio * zmin)
    steep = zmax - zmin > STEEP_RATIO32 * zmin
    x0 = _fmax(np.ceil(_fmin(_fmin(ax, bx), cx)), ZERO)
    x1 = _fmin(np.floor(_fmax(_fmax(ax, bx), cx)), fx_last)
    ya = _fmax(np.ceil(_fmin(_fmin(ay, by), cy)), fy0)
    yb = _fmin(np.floor(_fmax(_fmax(ay, by), cy)), fy1)
    o0x, o0y, d0x, d0y, s0 = _edge32(bx, by, cx, cy)
    o1x, o1y, d1x, d1y, s1 = _edge32(cx, cy, ax, ay)
    o2x, o2y, d2x, d2y, s2 = _edge32(ax, ay, bx, by)
    area = s2 * (d2x * (cy - o2y) - d2y * (cx - o2x))
    neg = area < ZERO
    s0 = select(neg, -s0, s0)
    s1 = select(neg, -s1, s1)
    s2 = select(neg, -s2, s2)
    dbx = bx - ax
    dby = by - ay
    dcx = cx - ax
    dcy = cy - ay
    a2 = dbx * dcy - dby * dcx
    inv = ONE / select(a2 != ZERO, a2, ONE)
    iza = ONE / az
    dib = ONE / bz - iza
    dic = ONE / cz - iza
    gx = (dib * dcy - dic * dby) * inv
    gy = (dic * dbx - dib * dcx) * inv
    ok = (area != ZERO) & (np.abs(area) < INF) & (a2 != ZERO) & (np.abs(gx) < INF) & (np.abs(gy) < INF)
    e00, e01, e02, e03, e04 = _bound_edge32(s0, o0x, o0y, d0x, d0y)
    e10, e11, e12, e13, e14 = _bound_edge32(s1, o1x, o1y, d1x, d1y)
    e20, e21, e22, e23, e24 = _bound_edge32(s2, o2x, o2y, d2x, d2y)
    return (
        guard, steep, ok, x0, x1, ya, yb, e00, e01, e02, e03, e04, e10, e11, e12, e13, e14, e20, e21, e22, e23,
        e24, iza, gy, gx,
    )  # fmt: skip


@njit(cache=True, nogil=True, inline='always')
def row_bounds32(
    fy: float,
    x0: float, x1: float, ya: float, yb: float,
    e00: float, e01: float, e02: float, e03: float, e04: float,
    e10: float, e11: float, e12: float, e13: float, e14: float,
    e20: float, e21: float, e22: float, e23: float, e24: float,
) -> tuple[float, float]:  # fmt: skip
    """Row fy's [lo, hi] of a triangle set up by triangle32 (hi = -inf outside its rows ya..yb)."""
    hi = select((fy >= ya) & (fy <= yb), x1, -INF)
    lo, hi = bound32(e00, e01, e02, e03, e04, fy, x0, hi)
    lo, hi = bound32(e10, e11, e12, e13, e14, fy, lo, hi)
    return bound32(e20, e21, e22, e23, e24, fy, lo, hi)
