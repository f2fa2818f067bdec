# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer's block pass, depth only: the cells of a block of BLOCK source cells set up together, one per lane.

_draw_block computes, in passes vectorized over the block's cells, what _cell_general computes triangle by triangle
(the triangles' tests and float32 set-up, :mod:`.setup32`, then every row's bounds and split 1/Z row starts), then
draws each cell's rows in CELL_LANES lanes, a narrow cell's rows as 8-lane vectors (:mod:`._rows8`): the same pixels
and values (tested). Written for LLVM's loop vectorizer, which takes innermost loops
without calls or early exits whose memory accesses it can order: so the lane loops read and write one scratch array at
constant offsets or a second array at unsigned ones, call no numba builtin that stays a call (min and max of floats,
int()), and pass no arrays to inlined helpers (their reference counting is a call). Conventions: :mod:`._edges`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._edges import BLOCK
from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels._rows8 import row_max8
from tmrp_ros.core.kernels._select import _fmax, _fmin, opaque, select
from tmrp_ros.core.kernels.setup32 import INF, ONE, ZERO, row_bounds32, row_start32, triangle32
from tmrp_ros.core.kernels.zbuffer_cell import CELL_LANES, _cell_general, _lane_p, _z_setup

#: The block pass (_draw_block) sets up the cells of a block of BLOCK source cells together, one cell per vector lane,
#: for cells of at most FAST_ROWS target rows; taller cells take _cell_general. At #1 5-8 rows, but 12 % of the cells
#: 9-12 (2 % at #2): with 8 these took the per-cell path, and 12 measured 0.92-0.93x the kernel time at #1 and #2
#: (depth, IR and labels alike; one process, one thread), the same bits.
FAST_ROWS = 12

#: A cell of the block pass at most NARROW_LANES columns wide (#1: 83 % of the cells, of 5-9 columns; #2: nearly all,
#: of 4-6) is drawn in rows of NARROW_LANES lanes instead of CELL_LANES: half the lanes, the same pixels and values (a
#: pixel's value depends on its column's offset from the triangle's first column, an integer either way). Each row is
#: one 8-lane vector (:mod:`._rows8`; as a lane loop of constant count LLVM left it scalar, 1.5x slower). Depth only:
#: the kernel 0.93x the time at #1 and 0.91-0.93x at #2 on one thread and two (one process, alternating). With linear
#: channels (no nearest one): in row passes of a runtime lane count an IR channel had measured 0.88-0.91x the time of
#: 16 lanes; as vectors, against those, IR 0.88-0.94x at #1 and 0.89x at #2, two linear channels 0.81-0.89x, and a
#: single linear channel's rows with the cell's slopes loaded once (not per row) IR 0.94x at #1 and 0.84x at #2 again
#: (one core busy). Sets with a nearest channel keep CELL_LANES (labels 0.92-0.96x on one thread, 1.03-1.08x on two),
#: but a set of one nearest channel: its cells of one label draw narrow rows as vectors (see _block_channels).
NARROW_LANES = 8


#: The block pass's scratch is one float32 array of rows of BLOCK lanes (row k at [k * BLOCK : (k + 1) * BLOCK]): one
#: array read and written at constant offsets, so that LLVM vectorizes its loops (with several arrays it must prove
#: they do not overlap, and gives up). Rows: the cells' corners 0..3 as (u, v, z) at _CORNERS + 3 * corner; then each
#: triangle's _TP rows at _TRI_A or _TRI_B: x0, x1, ya, yb (its clipped bounding box; ya > yb when it draws nothing),
#: per edge e [4 + 5e : 9 + 5e] = origin x, origin y, dx/dy, left pad, right pad (:mod:`.setup32`), the 1/Z plane
#: 1/z_a, gy, gx and its vertex x_a, y_a; then the cell's kind (0 nothing, 1 the block pass, 3 the block pass in NARROW_LANES lanes, 2
#: _cell_general), first and last row, window start at _CELL; then the cell's split at _PLAN: triangle a's dropped
#: corner, used, steep, then triangle b's (_setup_lanes). (Each row r < FAST_ROWS of a cell: lo, hi of a, lo, hi
#: of b, split row planes g, e of a and b, goes to a second array, see _block_rows.)
_CORNERS = 0
_TP = 24
_TRI_A = 12
_TRI_B = _TRI_A + _TP
_CELL = _TRI_B + _TP
_PLAN = _CELL + 4
_ROWS = _PLAN + 6
BLOCK_SCRATCH_ROWS = _ROWS

#: The channel kernel's extra rows per triangle (at 0 and _EXT), float64: the corner it drops, then _z_setup's iza,
#: izb, izc, e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x on the float32 vertices (what the channel rows need).
_EXT = 13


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
    tuple[
        bool, bool, float, float, float, float, float, float, float, float, float, float, float, float, float, float,
        float, float, float, float, float, float, float, float, float, float,
    ],
    tuple[float, float, float, float, float, float, float, float, float, float, float, float],
]:  # fmt: skip
    """
    A block lane's triangle "cell minus corner drop": the tests and set-up of the per-triangle path, branch-free.

    Returns (drawn, steep, x0, x1, ya, yb, three edges, 1/z_a, gy, gx, x_a, y_a), float32 (:func:`.setup32.triangle32`),
    and (_z_setup's vertex weights iza, izb, izc and edge functions e0c .. e2x in float64 on the same vertices, for
    the channel rows). drawn: it is used, passes the guard, is not steep, reaches into the band (rows fy0..fy1,
    columns 0..fx_last) and is not degenerate; steep: it is used, passes the guard and is steep (the cell then takes
    _cell_general).
    """
    ax, bx, cx = _pick(drop, q0x, q1x, q2x, q3x)
    ay, by, cy = _pick(drop, q0y, q1y, q2y, q3y)
    az, bz, cz = _pick(drop, q0z, q1z, q2z, q3z)
    (guard, steep, ok, x0, x1, ya, yb, e00, e01, e02, e03, e04, e10, e11, e12, e13, e14, e20, e21, e22, e23, e24,
     iza, gy, gx) = triangle32(ax, ay, az, bx, by, bz, cx, cy, cz, ratio, fx_last, fy0, fy1)  # fmt: skip
    use = use & guard
    drawn = use & (not steep) & (x0 <= x1) & (ya <= yb) & ok
    (_ok, _o0x, _o0y, _d0x, _d0y, _s0, _o1x, _o1y, _d1x, _d1y, _s1, _o2x, _o2y, _d2x, _d2y, _s2, wa, wb, wc,
     e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x, _g00, _gy, _gx) = _z_setup(
        np.float64(ax), np.float64(ay), np.float64(az), np.float64(bx), np.float64(by), np.float64(bz), np.float64(cx), np.float64(cy),
        np.float64(cz),
    )  # fmt: skip
    return (
        drawn, use & steep, x0, x1, ya, yb, e00, e01, e02, e03, e04, e10, e11, e12, e13, e14, e20, e21, e22, e23,
        e24, iza, gy, gx, ax, ay,
    ), (wa, wb, wc, e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x)  # fmt: skip


@njit(cache=True, nogil=True, inline='always')
def _lane_rows(
    fy: float,
    fxw: float,
    x0: float, x1: float, ya: float, yb: float,
    e00: float, e01: float, e02: float, e03: float, e04: float,
    e10: float, e11: float, e12: float, e13: float, e14: float,
    e20: float, e21: float, e22: float, e23: float, e24: float,
    iza: float, gy: float, gx: float, ax: float, ay: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """Row fy of a block lane's triangle: (lo, hi) relative to the window start fxw, split row start (float32)."""
    lo, hi = row_bounds32(fy, x0, x1, ya, yb, e00, e01, e02, e03, e04, e10, e11, e12, e13, e14, e20, e21, e22, e23, e24)
    g, e = row_start32(iza, gy, gx, ax, ay, fy, x0)
    return np.ceil(lo - fxw), np.floor(hi - fxw), g, e


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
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
            fy = bs[(_CELL + 1) * BLOCK + c] + np.float32(np.int32(r))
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
                bs[(_TRI_A + 21) * BLOCK + c], bs[(_TRI_A + 22) * BLOCK + c], bs[(_TRI_A + 23) * BLOCK + c],
            )  # fmt: skip
            rows[at + np.uint64(0 * FAST_ROWS * BLOCK)] = lo
            rows[at + np.uint64(1 * FAST_ROWS * BLOCK)] = hi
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
                bs[(_TRI_B + 21) * BLOCK + c], bs[(_TRI_B + 22) * BLOCK + c], bs[(_TRI_B + 23) * BLOCK + c],
            )  # fmt: skip
            rows[at + np.uint64(2 * FAST_ROWS * BLOCK)] = lo
            rows[at + np.uint64(3 * FAST_ROWS * BLOCK)] = hi
            rows[at + np.uint64(6 * FAST_ROWS * BLOCK)] = g
            rows[at + np.uint64(7 * FAST_ROWS * BLOCK)] = ge


@njit(cache=True, nogil=True, inline='always')
def _triangle_lanes(
    bs: np.ndarray,
    ext: np.ndarray,
    n: int,
    tri: int,
    plan: int,
    ext_row: int,
    discontinuity_ratio: float,
    fx_last: float,
    fy0: float,
    fy1: float,
    with_ext: bool,
) -> None:
    """
    One triangle of every block lane's cell into the scratch (_TRI_A or _TRI_B at tri), its plan rows at plan.

    The plan rows hold the corner it drops and whether it is used; its steep flag goes to plan + 2, and with with_ext
    its drop and channel-row values to ext rows ext_row.. (see _EXT). A pass of its own (inlined twice, tri, plan
    and ext_row constants there): the two triangles in one loop kept about a third of its instructions spilling
    and reloading registers.
    """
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
        drop = np.int64(bs[plan * BLOCK + c])
        use = bs[(plan + 1) * BLOCK + c] != ZERO
        ta, xa = _lane_triangle(
            drop, use,
            q0x, q0y, q0z, q1x, q1y, q1z, q2x, q2y, q2z, q3x, q3y, q3z, discontinuity_ratio, fx_last, fy0, fy1,
        )  # fmt: skip
        drawn = ta[0]
        bs[(tri + 0) * BLOCK + c] = ta[2]
        bs[(tri + 1) * BLOCK + c] = ta[3]
        bs[(tri + 2) * BLOCK + c] = select(drawn, ta[4], ONE)  # a triangle that draws nothing has no rows
        bs[(tri + 3) * BLOCK + c] = select(drawn, ta[5], ZERO)
        bs[(tri + 4) * BLOCK + c] = ta[6]
        bs[(tri + 5) * BLOCK + c] = ta[7]
        bs[(tri + 6) * BLOCK + c] = ta[8]
        bs[(tri + 7) * BLOCK + c] = ta[9]
        bs[(tri + 8) * BLOCK + c] = ta[10]
        bs[(tri + 9) * BLOCK + c] = ta[11]
        bs[(tri + 10) * BLOCK + c] = ta[12]
        bs[(tri + 11) * BLOCK + c] = ta[13]
        bs[(tri + 12) * BLOCK + c] = ta[14]
        bs[(tri + 13) * BLOCK + c] = ta[15]
        bs[(tri + 14) * BLOCK + c] = ta[16]
        bs[(tri + 15) * BLOCK + c] = ta[17]
        bs[(tri + 16) * BLOCK + c] = ta[18]
        bs[(tri + 17) * BLOCK + c] = ta[19]
        bs[(tri + 18) * BLOCK + c] = ta[20]
        bs[(tri + 19) * BLOCK + c] = ta[21]
        bs[(tri + 20) * BLOCK + c] = ta[22]
        bs[(tri + 21) * BLOCK + c] = ta[23]
        bs[(tri + 22) * BLOCK + c] = ta[24]
        bs[(tri + 23) * BLOCK + c] = ta[25]
        bs[(plan + 2) * BLOCK + c] = select(ta[1], ONE, ZERO)
        if with_ext:  # the channel kernel's extra rows (see _EXT)
            ext[ext_row * BLOCK + c] = float(drop)
            ext[(ext_row + 1) * BLOCK + c] = xa[0]
            ext[(ext_row + 2) * BLOCK + c] = xa[1]
            ext[(ext_row + 3) * BLOCK + c] = xa[2]
            ext[(ext_row + 4) * BLOCK + c] = xa[3]
            ext[(ext_row + 5) * BLOCK + c] = xa[4]
            ext[(ext_row + 6) * BLOCK + c] = xa[5]
            ext[(ext_row + 7) * BLOCK + c] = xa[6]
            ext[(ext_row + 8) * BLOCK + c] = xa[7]
            ext[(ext_row + 9) * BLOCK + c] = xa[8]
            ext[(ext_row + 10) * BLOCK + c] = xa[9]
            ext[(ext_row + 11) * BLOCK + c] = xa[10]
            ext[(ext_row + 12) * BLOCK + c] = xa[11]


@njit(cache=True, nogil=True, inline='always')
def _cell_row(rows: np.ndarray, at: np.uint64) -> tuple[float, float, float, float, float, float, float, float]:
    """A cell's row from _block_rows' array at offset at (row r, lane c: r * BLOCK + c): lo1, hi1, lo2, hi2, g1, e1, g2, e2."""
    return (
        rows[at],
        rows[at + np.uint64(FAST_ROWS * BLOCK)],
        rows[at + np.uint64(2 * FAST_ROWS * BLOCK)],
        rows[at + np.uint64(3 * FAST_ROWS * BLOCK)],
        rows[at + np.uint64(4 * FAST_ROWS * BLOCK)],
        rows[at + np.uint64(5 * FAST_ROWS * BLOCK)],
        rows[at + np.uint64(6 * FAST_ROWS * BLOCK)],
        rows[at + np.uint64(7 * FAST_ROWS * BLOCK)],
    )


@njit(cache=True, nogil=True, inline='always')
def _setup_lanes(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i0: int,
    n: int,
    y0: int,
    y1: int,
    discontinuity_ratio: float,
    width: int,
    bs: np.ndarray,
    ext: np.ndarray,
    with_ext: bool,
    narrow_ok: bool,
) -> int:
    """
    The block pass's first passes (see _draw_block): the cells' corners and triangles into the scratch bs.

    Passes over the lanes: the corners; each cell's split (the corners its triangles drop, whether they are used, at
    _PLAN); triangle a; triangle b (_triangle_lanes); the cell's kind, rows and window (_CELL). With with_ext also
    each triangle's drop and channel-row values into ext (2 * _EXT * BLOCK,) float64 (_EXT); with narrow_ok a cell
    of at most NARROW_LANES columns is kind 3, its window clamped at width - NARROW_LANES. Returns the most rows a
    cell of the block the pass takes spans. Inlined into _block_setup and _block_setup_ext, so that with_ext is a
    constant there (as a runtime test in the lane loop it cost the depth-only pass its vectorization: 0.65x -> 0.89x
    the per-cell kernel's time).
    """
    for k in range(4):  # the corners, into the scratch
        uj = np.uint64(j + (k >> 1))
        di = k & 1
        o = _CORNERS + 3 * k
        for c in range(n):
            ui = np.uint64(i0 + c + di)
            bs[o * BLOCK + c] = u[uj, ui]
            bs[(o + 1) * BLOCK + c] = v[uj, ui]
            bs[(o + 2) * BLOCK + c] = z[uj, ui]
    fy0 = np.float32(y0)
    fy1 = np.float32(y1)
    fx_last = np.float32(width - 1)
    fx_window = np.float32(width - CELL_LANES)
    fx_narrow = np.float32(width - NARROW_LANES)
    for c in range(n):  # the split: which corners the triangles drop, and whether they are used
        q0y = bs[(_CORNERS + 1) * BLOCK + c]
        q1y = bs[(_CORNERS + 4) * BLOCK + c]
        q2y = bs[(_CORNERS + 7) * BLOCK + c]
        q3y = bs[(_CORNERS + 10) * BLOCK + c]
        k0 = not np.isnan(bs[_CORNERS * BLOCK + c])
        k1 = not np.isnan(bs[(_CORNERS + 3) * BLOCK + c])
        k2 = not np.isnan(bs[(_CORNERS + 6) * BLOCK + c])
        k3 = not np.isnan(bs[(_CORNERS + 9) * BLOCK + c])
        n_valid = np.int64(k0) + np.int64(k1) + np.int64(k2) + np.int64(k3)
        missing = 0 if not k0 else (1 if not k1 else (2 if not k2 else 3))
        vmin = _fmin(
            _fmin(select(k0, q0y, INF), select(k1, q1y, INF)), _fmin(select(k2, q2y, INF), select(k3, q3y, INF))
        )
        vmax = _fmax(
            _fmax(select(k0, q0y, -INF), select(k1, q1y, -INF)), _fmax(select(k2, q2y, -INF), select(k3, q3y, -INF))
        )
        live = (n_valid >= 3) & (vmax >= fy0) & (vmin <= fy1)
        diag = abs(bs[(_CORNERS + 2) * BLOCK + c] - bs[(_CORNERS + 11) * BLOCK + c]) <= abs(
            bs[(_CORNERS + 5) * BLOCK + c] - bs[(_CORNERS + 8) * BLOCK + c]
        )
        bs[_PLAN * BLOCK + c] = np.float32(np.int32(missing if n_valid == 3 else (2 if diag else 3)))
        bs[(_PLAN + 1) * BLOCK + c] = select(live, ONE, ZERO)
        bs[(_PLAN + 3) * BLOCK + c] = select(diag, ONE, ZERO)
        bs[(_PLAN + 4) * BLOCK + c] = select(live & (n_valid == 4), ONE, ZERO)
    _triangle_lanes(bs, ext, n, _TRI_A, _PLAN, 0, discontinuity_ratio, fx_last, fy0, fy1, with_ext)
    _triangle_lanes(bs, ext, n, _TRI_B, _PLAN + 3, _EXT, discontinuity_ratio, fx_last, fy0, fy1, with_ext)
    n_rows = 0
    for c in range(n):  # the cell: the union of its drawn triangles, its kind and window
        ax0 = bs[_TRI_A * BLOCK + c]
        ax1 = bs[(_TRI_A + 1) * BLOCK + c]
        aya = bs[(_TRI_A + 2) * BLOCK + c]
        ayb = bs[(_TRI_A + 3) * BLOCK + c]
        bx0 = bs[_TRI_B * BLOCK + c]
        bx1 = bs[(_TRI_B + 1) * BLOCK + c]
        bya = bs[(_TRI_B + 2) * BLOCK + c]
        byb = bs[(_TRI_B + 3) * BLOCK + c]
        wa = aya <= ayb  # drawn: a triangle that draws nothing was given ya > yb
        wb = bya <= byb
        cx0 = _fmin(select(wa, ax0, INF), select(wb, bx0, INF))
        cx1 = _fmax(select(wa, ax1, -INF), select(wb, bx1, -INF))
        cya = _fmin(select(wa, aya, INF), select(wb, bya, INF))
        cyb = _fmax(select(wa, ayb, -INF), select(wb, byb, -INF))
        any_drawn = wa | wb
        any_steep = (bs[(_PLAN + 2) * BLOCK + c] != ZERO) | (bs[(_PLAN + 5) * BLOCK + c] != ZERO)
        fits = any_drawn & (not any_steep) & (cx1 - cx0 < CELL_LANES) & (cyb - cya < FAST_ROWS)
        narrow = narrow_ok & (cx1 - cx0 < NARROW_LANES)  # see NARROW_LANES
        kind = select(fits, select(narrow, np.float32(3.0), ONE), select(any_drawn | any_steep, np.float32(2.0), ZERO))
        bs[_CELL * BLOCK + c] = kind
        bs[(_CELL + 1) * BLOCK + c] = select(fits, cya, ZERO)
        bs[(_CELL + 2) * BLOCK + c] = select(fits, cyb, ZERO)
        bs[(_CELL + 3) * BLOCK + c] = select(fits, _fmin(cx0, select(narrow, fx_narrow, fx_window)), ZERO)
        cell_rows = np.int64(cyb - cya) + 1 if fits else 0
        n_rows = cell_rows if cell_rows > n_rows else n_rows
    return n_rows


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_setup(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i0: int,
    n: int,
    y0: int,
    y1: int,
    discontinuity_ratio: float,
    width: int,
    bs: np.ndarray,
) -> int:
    """_setup_lanes without the channel kernel's extra rows; a cell of at most NARROW_LANES columns is kind 3."""
    return _setup_lanes(u, v, z, j, i0, n, y0, y1, discontinuity_ratio, width, bs, bs[:0], False, True)


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_setup_ext(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i0: int,
    n: int,
    y0: int,
    y1: int,
    discontinuity_ratio: float,
    width: int,
    bs: np.ndarray,
    ext: np.ndarray,
    narrow_ok: bool,
) -> int:
    """_setup_lanes with the channel kernel's extra rows in ext; narrow_ok: cells may take kind 3 (NARROW_LANES)."""
    return _setup_lanes(u, v, z, j, i0, n, y0, y1, discontinuity_ratio, width, bs, ext, True, narrow_ok)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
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
    ti: np.ndarray,
    izbuf: np.ndarray,
    chan_out: np.ndarray,
) -> None:
    """
    Depth only: draw the n cells (i0 + c, j), c < n <= BLOCK, of a source row into the band y0..y1, set up together.

    Passes over the cells with one cell per vector lane: their triangles (the tests and set-up of _cell_general,
    branch-free), then the row bounds and split row planes of every row of every cell; then each cell's rows in
    CELL_LANES-wide passes, or for a cell of at most NARROW_LANES columns as one 8-lane vector each. u, v, z are the
    float32 vertices (:mod:`.setup32`), discontinuity_ratio float32; bs (BLOCK_SCRATCH_ROWS * BLOCK,) float32 is the
    scratch (see _CORNERS). The same pixels and values as _cell_general, which draws the cells this pass does not
    take: a steep triangle, a cell taller than FAST_ROWS or wider than CELL_LANES. Inlined into raster_zbuffer's band loop: as a
    call, passing its arrays cost about 85 ns a block, 2.1 of 15.8 ms at 848x480 -> 1280x720 (measured, one thread).
    """
    width = izbuf.shape[1]
    n_rows = _block_setup(u, v, z, j, i0, n, y0, y1, discontinuity_ratio, width, bs)
    _block_rows(bs, n_rows, n, rows)
    for c in range(n):
        kind = bs[_CELL * BLOCK + c]
        if kind == 0.0:
            continue
        if kind == 2.0:
            _cell_general(u, v, z, j, i0 + c, y0, y1, discontinuity_ratio, vals, nearest, coef, ti, izbuf, chan_out, 0)
            continue
        fxw = bs[(_CELL + 3) * BLOCK + c]
        xw = np.int64(fxw)
        gx1 = np.float32(bs[(_TRI_A + 21) * BLOCK + c])
        gx2 = np.float32(bs[(_TRI_B + 21) * BLOCK + c])
        d1 = np.float32(fxw - bs[_TRI_A * BLOCK + c])
        d2 = np.float32(fxw - bs[_TRI_B * BLOCK + c])
        ya = np.int64(bs[(_CELL + 1) * BLOCK + c])
        yb = np.int64(bs[(_CELL + 2) * BLOCK + c])
        narrow = kind == 3.0
        for r in range(yb - ya + 1):
            uy = np.uint64(ya - y0 + r)
            at = np.uint64(r * BLOCK) + np.uint64(c)  # unsigned: no negative-index fix-ups
            lo1, hi1, lo2, hi2, g1, e1, g2, e2 = _cell_row(rows, at)
            if narrow:  # one 8-lane vector (see NARROW_LANES)
                row_max8(izbuf, uy, np.uint64(xw), g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2)
                continue
            for k in range(CELL_LANES):
                fk = np.float32(k)
                p1 = _lane_p(fk, g1, e1, gx1, d1, lo1, hi1)
                p2 = _lane_p(fk, g2, e2, gx2, d2, lo2, hi2)
                ux = np.uint64(xw + k)
                izbuf[uy, ux] = _fmax(opaque(izbuf[uy, ux]), _fmax(p1, p2))  # opaque: see _select
