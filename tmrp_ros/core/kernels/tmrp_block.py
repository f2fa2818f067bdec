# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
TMRP's block set-up: the full cells of a run of source cells set up together, one per vector lane, for _SUM_ALL.

:func:`_tmrp_block` does what :func:`.tmrp_setup._tmrp_quad` does for one cell (its six shared edges, four
triangles, their boxes and the union), as selects in flat per-lane scratch so that LLVM vectorizes the lane loop;
:func:`_block_quad_rows` then writes the cells' rows. The lane pass (:mod:`.tmrp`) reads lane c's constants and
rows in place. The tests hold every field the lane pass reads to _tmrp_quad's, bit for bit. Mesh and edge
conventions: :mod:`._edges`; the constants' and scratch layout: :mod:`.tmrp_setup`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels._select import _fmax, _fmin, select
from tmrp_ros.core.kernels.tmrp_setup import _RB, _TSLOT

#: _tmrp_block sets up the full cells of a run of QUAD_LANES cells at once, one per vector lane, for the _SUM_ALL step:
#: the operations of _tmrp_quad, as selects, so bit for bit its lane constants and rows (tested). A cell with fewer
#: than four valid corners, or with more than QUAD_ROWS rows in the tile, is left to _tmrp_quad and _tmrp_setup.
QUAD_ROWS = 12
#: Lanes (cells) _tmrp_block sets up at once: its scratch (about 33 KB for one channel) then stays in L1.
QUAD_LANES = 8


#: Per-lane fields of _tmrp_block's scratch qb (QB_FIELDS * QUAD_LANES,) float64, at field * QUAD_LANES + lane: QB_KIND (0
#: draws nothing, 1 set up here, 2 left to the per-cell path) and the union's x0, x1, ya, yb; from _QB_P the corners'
#: u, v (0 = TL, 1 = TR, 2 = BL, 3 = BR); from _QB_E, per edge 01, 12, 02, 23, 13, 03, its canonical ox, oy, slope,
#: dx and dy * ox; from _QB_T, per triangle the rows it covers (inf, -inf when it draws nothing), its columns, the
#: left and right pads of its three edges, their oriented signs, 1 / area and the barycentrics' x coefficients (0
#: when it draws nothing).
QB_KIND = 0
QB_X0 = 1
QB_X1 = 2
QB_YA = 3
QB_YB = 4
_QB_P = 5
_QB_E = _QB_P + 8
_QB_T = _QB_E + 6 * 5
_QB_TRI = 17
QB_FIELDS = _QB_T + 4 * _QB_TRI


@njit(cache=True, nogil=True, inline='always')
def _lane_edge(ax: float, ay: float, bx: float, by: float) -> tuple[float, float, float, float, float, float, float]:
    """_quad_edge without branches: (ox, oy, dx, dy, direction sign, slope dx/dy (0 when horizontal), dy * ox)."""
    fwd = (ax < bx) | ((ax == bx) & (ay < by))
    ox = ax if fwd else bx
    oy = ay if fwd else by
    dx = (bx - ax) if fwd else (ax - bx)
    dy = (by - ay) if fwd else (ay - by)
    m = dx / dy
    return ox, oy, dx, dy, (1.0 if fwd else -1.0), (m if dy != 0.0 else 0.0), dy * ox


@njit(cache=True, nogil=True, inline='always')
def _lane_bbox(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, xa: float, xb: float, ya: float, yb: float
) -> tuple[bool, float, float, float, float]:
    """
    _bbox as floats: (whether it is non-empty, x0, x1, ya, yb), whole numbers.

    Rounded as floats (see the kernels package); + 0.0 makes a -0.0 (np.ceil of -0.5) the 0.0 the int gave.
    """
    x0 = _fmax(np.ceil(_fmin(_fmin(ax, bx), cx)) + 0.0, xa)
    x1 = _fmin(np.floor(_fmax(_fmax(ax, bx), cx)) + 0.0, xb)
    y0 = _fmax(np.ceil(_fmin(_fmin(ay, by), cy)) + 0.0, ya)
    y1 = _fmin(np.floor(_fmax(_fmax(ay, by), cy)) + 0.0, yb)
    return (x0 <= x1) & (y0 <= y1), x0, x1, y0, y1


@njit(cache=True, nogil=True, inline='always')
def _lane_triangle(
    qb: np.ndarray, k: int, c: int, g0: float, g1: float, g2: float, dy0: float, dy1: float, dy2: float,
    area: float, box: tuple[bool, float, float, float, float],
) -> bool:  # fmt: skip
    """Triangle k of lane c's cell as _quad_triangle and _bbox: its fields into qb; whether it draws something."""
    neg = area < 0.0
    ok = (area != 0.0) & (abs(area) < np.inf) & box[0]
    s0 = -g0 if neg else g0
    s1 = -g1 if neg else g1
    s2 = -g2 if neg else g2
    inva = 1.0 / (-area if neg else area)
    inv = inva if ok else 0.0
    at = (_QB_T + _QB_TRI * k) * QUAD_LANES + c
    qb[at] = box[3] if ok else np.inf
    qb[at + QUAD_LANES] = box[4] if ok else -np.inf
    qb[at + 2 * QUAD_LANES] = box[1]
    qb[at + 3 * QUAD_LANES] = box[2]
    qb[at + 4 * QUAD_LANES], qb[at + 5 * QUAD_LANES] = _lane_pads(s0, dy0)
    qb[at + 6 * QUAD_LANES], qb[at + 7 * QUAD_LANES] = _lane_pads(s1, dy1)
    qb[at + 8 * QUAD_LANES], qb[at + 9 * QUAD_LANES] = _lane_pads(s2, dy2)
    qb[at + 10 * QUAD_LANES] = s0
    qb[at + 11 * QUAD_LANES] = s1
    qb[at + 12 * QUAD_LANES] = s2
    qb[at + 13 * QUAD_LANES] = inv
    qb[at + 14 * QUAD_LANES] = -s0 * dy0 * inv if ok else 0.0
    qb[at + 15 * QUAD_LANES] = -s1 * dy1 * inv if ok else 0.0
    qb[at + 16 * QUAD_LANES] = -s2 * dy2 * inv if ok else 0.0
    return ok


@njit(cache=True, nogil=True, inline='always')
def _lane_pads(g: float, dy: float) -> tuple[float, float]:
    """_pads(_edge_bound(g, dy)) as selects: (left, right) pads of an edge with oriented sign g."""
    right = g * dy > 0.0
    on = dy != 0.0
    return (0.0 if on & (not right) else -np.inf), (0.0 if on & right else np.inf)


@njit(cache=True, nogil=True, inline='always')
def _lane_union(
    ok: bool, box: tuple[bool, float, float, float, float], x0: float, x1: float, ya: float, yb: float
) -> tuple[float, float, float, float]:
    """The union's box grown by a triangle's box where the triangle draws."""
    return (
        (_fmin(x0, box[1]) if ok else x0),
        (_fmax(x1, box[2]) if ok else x1),
        (_fmin(ya, box[3]) if ok else ya),
        (_fmax(yb, box[4]) if ok else yb),
    )


@njit(cache=True, nogil=True, inline='always')
def _lane_store_edge(qb: np.ndarray, e: int, c: int, ox: float, oy: float, m: float, dx: float, q: float) -> None:
    """Edge e's fields of lane c (see _QB_E)."""
    at = (_QB_E + 5 * e) * QUAD_LANES + c
    qb[at] = ox
    qb[at + QUAD_LANES] = oy
    qb[at + 2 * QUAD_LANES] = m
    qb[at + 3 * QUAD_LANES] = dx
    qb[at + 4 * QUAD_LANES] = q


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _tmrp_block(
    u: np.ndarray,
    v: np.ndarray,
    vals: np.ndarray,
    j: int,
    i0: int,
    n: int,
    xt0: int,
    xt1: int,
    y0: int,
    y1: int,
    track_best: bool,
    qb: np.ndarray,
    tb: np.ndarray,
    rbb: np.ndarray,
) -> None:
    """
    _tmrp_quad for cells i0 .. i0 + n - 1 of source row j at once (n <= QUAD_LANES), one per lane c = i - i0.

    Fills qb (see QB_FIELDS), the lane constants tb (4 * (_TSLOT + 3 C) * QUAD_LANES,) at (slot * (_TSLOT + 3 C) + field)
    * QUAD_LANES + lane (fields 28 on: _tmrp_quad's t) and the rows rbb (QUAD_ROWS * 4 * _RB * QUAD_LANES,) at (r * 4 * _RB +
    field) * QUAD_LANES + lane (_tmrp_quad's rb) of every lane of kind 1; flat, so that the lane loops vectorize.
    """
    for k in range(4):  # the corners, into the scratch
        uj = np.uint64(j + (k >> 1))
        for c in range(n):
            ui = np.uint64(i0 + c + (k & 1))
            qb[(_QB_P + 2 * k) * QUAD_LANES + c] = u[uj, ui]
            qb[(_QB_P + 2 * k + 1) * QUAD_LANES + c] = v[uj, ui]
    fxa = float(xt0)
    fxb = float(xt1)
    fya = float(y0)
    fyb = float(y1)
    for c in range(n):
        p0x, p0y = qb[_QB_P * QUAD_LANES + c], qb[(_QB_P + 1) * QUAD_LANES + c]
        p1x, p1y = qb[(_QB_P + 2) * QUAD_LANES + c], qb[(_QB_P + 3) * QUAD_LANES + c]
        p2x, p2y = qb[(_QB_P + 4) * QUAD_LANES + c], qb[(_QB_P + 5) * QUAD_LANES + c]
        p3x, p3y = qb[(_QB_P + 6) * QUAD_LANES + c], qb[(_QB_P + 7) * QUAD_LANES + c]
        o01x, o01y, d01x, d01y, g01, m01, q01 = _lane_edge(p0x, p0y, p1x, p1y)
        o12x, o12y, d12x, d12y, g12, m12, q12 = _lane_edge(p1x, p1y, p2x, p2y)
        o02x, o02y, d02x, d02y, g02, m02, q02 = _lane_edge(p0x, p0y, p2x, p2y)
        o23x, o23y, d23x, d23y, g23, m23, q23 = _lane_edge(p2x, p2y, p3x, p3y)
        o13x, o13y, d13x, d13y, g13, m13, q13 = _lane_edge(p1x, p1y, p3x, p3y)
        o03x, o03y, d03x, d03y, g03, m03, q03 = _lane_edge(p0x, p0y, p3x, p3y)
        _lane_store_edge(qb, 0, c, o01x, o01y, m01, d01x, q01)
        _lane_store_edge(qb, 1, c, o12x, o12y, m12, d12x, q12)
        _lane_store_edge(qb, 2, c, o02x, o02y, m02, d02x, q02)
        _lane_store_edge(qb, 3, c, o23x, o23y, m23, d23x, q23)
        _lane_store_edge(qb, 4, c, o13x, o13y, m13, d13x, q13)
        _lane_store_edge(qb, 5, c, o03x, o03y, m03, d03x, q03)
        box0 = _lane_bbox(p0x, p0y, p1x, p1y, p2x, p2y, fxa, fxb, fya, fyb)
        box1 = _lane_bbox(p1x, p1y, p2x, p2y, p3x, p3y, fxa, fxb, fya, fyb)
        box2 = _lane_bbox(p2x, p2y, p3x, p3y, p0x, p0y, fxa, fxb, fya, fyb)
        box3 = _lane_bbox(p3x, p3y, p0x, p0y, p1x, p1y, fxa, fxb, fya, fyb)
        ok0 = _lane_triangle(
            qb, 0, c, g12, -g02, g01, d12y, d02y, d01y, g01 * (d01x * (p2y - o01y) - d01y * (p2x - o01x)), box0
        )
        ok1 = _lane_triangle(
            qb, 1, c, g23, -g13, g12, d23y, d13y, d12y, g12 * (d12x * (p3y - o12y) - d12y * (p3x - o12x)), box1
        )
        ok2 = _lane_triangle(
            qb, 2, c, -g03, g02, g23, d03y, d02y, d23y, g23 * (d23x * (p0y - o23y) - d23y * (p0x - o23x)), box2
        )
        ok3 = _lane_triangle(
            qb, 3, c, g01, g13, -g03, d01y, d13y, d03y, -g03 * (d03x * (p1y - o03y) - d03y * (p1x - o03x)), box3
        )
        x0, x1, ya, yb = _lane_union(ok0, box0, fxb + 1.0, fxa, fyb + 1.0, fya)
        x0, x1, ya, yb = _lane_union(ok1, box1, x0, x1, ya, yb)
        x0, x1, ya, yb = _lane_union(ok2, box2, x0, x1, ya, yb)
        x0, x1, ya, yb = _lane_union(ok3, box3, x0, x1, ya, yb)
        full = not (math.isnan(p0x) | math.isnan(p1x) | math.isnan(p2x) | math.isnan(p3x))  # _valid_corners' test
        drawn = x0 <= x1
        qb[QB_KIND * QUAD_LANES + c] = (1.0 if yb - ya < QUAD_ROWS else 2.0) if drawn & full else (0.0 if full else 2.0)
        qb[QB_X0 * QUAD_LANES + c] = x0
        qb[QB_X1 * QUAD_LANES + c] = x1
        qb[QB_YA * QUAD_LANES + c] = ya
        qb[QB_YB * QUAD_LANES + c] = yb
    _block_lane_fields(qb, vals, j, i0, n, track_best, tb)


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_lane_fields(
    qb: np.ndarray, vals: np.ndarray, j: int, i0: int, n: int, track_best: bool, tb: np.ndarray
) -> None:
    """
    The fields of tb (see _tmrp_block) that _tmrp_block's lane loop leaves, for _SUM_ALL.

    The barycentrics' x coefficients from qb, the channel values and, with track_best, the corners' flat indices (a
    function of its own: these stores at runtime offsets kept the set-up's lane loop from vectorizing). The corners'
    rows and columns (fields 34-39) are left as they are: only the _REFERENCE and _KEEP steps, which do not use the
    block set-up, read them (tb starts zeroed).
    """
    tw = tb.shape[0] // (4 * QUAD_LANES)
    ws = vals.shape[2]
    order = ((0, 1, 2), (1, 2, 3), (2, 3, 0), (3, 0, 1))  # each slot's corners
    for k in range(4):
        for f in range(3):
            at_b = np.uint64(((k * tw) + 28 + f) * QUAD_LANES)
            at_q = (_QB_T + _QB_TRI * k + 14 + f) * QUAD_LANES
            for c in range(n):
                tb[at_b + np.uint64(c)] = qb[at_q + c]
        for p in range(3):
            corner = order[k][p]
            dj = corner >> 1
            di = corner & 1
            if track_best:
                at_f = np.uint64(((k * tw) + 31 + p) * QUAD_LANES)
                for c in range(n):
                    tb[at_f + np.uint64(c)] = float((j + dj) * ws + i0 + c + di)
            for ch in range(vals.shape[0]):
                at_v = np.uint64(((k * tw) + _TSLOT + 3 * ch + p) * QUAD_LANES)
                uj = np.uint64(j + dj)
                for c in range(n):
                    tb[at_v + np.uint64(c)] = vals[np.uint64(ch), uj, np.uint64(i0 + c + di)]


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_quad_rows(qb: np.ndarray, n: int, rbb: np.ndarray) -> None:
    """
    Rows 0 .. n_rows - 1 of every lane's cell of kind 1 (from its ya) into rbb, as _tmrp_quad's row loop.

    n_rows is the most rows such a cell spans; lanes past their own yb (and of other kinds) get rows nobody reads.
    """
    n_rows = 0
    for c in range(n):
        rows = (
            int(qb[QB_YB * QUAD_LANES + c] - qb[QB_YA * QUAD_LANES + c]) + 1
            if qb[QB_KIND * QUAD_LANES + c] == 1.0
            else 0
        )
        n_rows = max(n_rows, rows)
    for r in range(n_rows):
        g = r * 4 * _RB
        for c in range(n):
            fy = qb[QB_YA * QUAD_LANES + c] + float(r)
            fx0 = qb[QB_X0 * QUAD_LANES + c]
            xc01, ev01 = _lane_crossing(qb, 0, c, fy)
            xc12, ev12 = _lane_crossing(qb, 1, c, fy)
            xc02, ev02 = _lane_crossing(qb, 2, c, fy)
            xc23, ev23 = _lane_crossing(qb, 3, c, fy)
            xc13, ev13 = _lane_crossing(qb, 4, c, fy)
            xc03, ev03 = _lane_crossing(qb, 5, c, fy)
            _lane_row(qb, 0, c, fy, fx0, xc12, xc02, xc01, ev12, ev02, ev01, rbb, g)
            _lane_row(qb, 1, c, fy, fx0, xc23, xc13, xc12, ev23, ev13, ev12, rbb, g + 5)
            _lane_row(qb, 2, c, fy, fx0, xc03, xc02, xc23, ev03, ev02, ev23, rbb, g + 10)
            _lane_row(qb, 3, c, fy, fx0, xc01, xc13, xc03, ev01, ev13, ev03, rbb, g + 15)


@njit(cache=True, nogil=True, inline='always')
def _lane_crossing(qb: np.ndarray, e: int, c: int, fy: float) -> tuple[float, float]:
    """Edge e of lane c at row fy: its crossing x and its value, as _tmrp_quad's xc and ev."""
    at = (_QB_E + 5 * e) * QUAD_LANES + c
    oy = qb[at + QUAD_LANES]
    return qb[at] + qb[at + 2 * QUAD_LANES] * (fy - oy), qb[at + 3 * QUAD_LANES] * (fy - oy) + qb[at + 4 * QUAD_LANES]


@njit(cache=True, nogil=True, inline='always')
def _lane_row(
    qb: np.ndarray, k: int, c: int, fy: float, fx0: float, xca: float, xcb: float, xcc: float, eva: float,
    evb: float, evc: float, rbb: np.ndarray, g: int,
) -> None:  # fmt: skip
    """Triangle k's row of lane c, as _quad_row (then less the union's x0) into rbb rows g .. g + 4."""
    at = (_QB_T + _QB_TRI * k) * QUAD_LANES + c
    on = (fy >= qb[at]) & (fy <= qb[at + QUAD_LANES])
    lo = _fmax(
        _fmax(_fmax(qb[at + 2 * QUAD_LANES], xca + qb[at + 4 * QUAD_LANES]), xcb + qb[at + 6 * QUAD_LANES]),
        xcc + qb[at + 8 * QUAD_LANES],
    )
    hi = _fmin(
        _fmin(_fmin(qb[at + 3 * QUAD_LANES], xca + qb[at + 5 * QUAD_LANES]), xcb + qb[at + 7 * QUAD_LANES]),
        xcc + qb[at + 9 * QUAD_LANES],
    )
    inv = qb[at + 13 * QUAD_LANES]
    out = np.uint64(g * QUAD_LANES + c)
    rbb[out] = select(on, lo, np.inf) - fx0
    rbb[out + np.uint64(QUAD_LANES)] = select(on, hi, -np.inf) - fx0
    rbb[out + np.uint64(2 * QUAD_LANES)] = select(on, qb[at + 10 * QUAD_LANES] * eva * inv, 0.0)
    rbb[out + np.uint64(3 * QUAD_LANES)] = select(on, qb[at + 11 * QUAD_LANES] * evb * inv, 0.0)
    rbb[out + np.uint64(4 * QUAD_LANES)] = select(on, qb[at + 12 * QUAD_LANES] * evc * inv, 0.0)
