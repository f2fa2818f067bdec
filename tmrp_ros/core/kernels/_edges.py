# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
What the rasterizers share: the mesh, edge functions, row bounds of source blocks, bands, finished planes.

**Mesh.** The 2x2 cell whose top-left source pixel is (i, j) has corners 0 = TL (i, j), 1 = TR (i+1, j),
2 = BL (i, j+1), 3 = BR (i+1, j+1). Every triangle of a cell is "the cell minus one corner" and keeps its three
corners in index order.

**Edge functions.** Each edge is evaluated from its lexicographically smaller end point, so the two triangles
sharing an edge get exactly opposite values: a pixel on a shared edge is never lost to rounding (no cracks). Both
windings are accepted (the sign of the area is normalised per triangle, never guessed from one triangle).
Degenerate (zero-area) triangles are skipped. Inside tests are closed (edges and vertices count as inside): the
z-buffer resolves double coverage with a strict test, first writer wins, and the TMRP blend wants it (paper).

**Parallelism.** The target rows are cut into bands (TMRP: tiles of a band's rows and TMRP_TILE_COLS columns); each
thread owns whole bands and draws every triangle that reaches into its band, so writes never race and the result
does not depend on the thread count. Within a band, triangles are drawn in raster order of the source cells, which
is also the TMRP reference's insertion order. A band's scratch (the z-buffer's 1/Z, TMRP's lane-pass state) is per
thread, indexed by numba's thread id, so callers size it for numba's current thread count
(:class:`~tmrp_ros.core.registration.Registration` re-sizes it when that changes).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._select import _fmax, _fmin

FILTER_NONE = 0
FILTER_MIN = 1
FILTER_MAX = 2


#: Source cells per block of a source row whose target row range is checked against a band at once. Lens
#: distortion bends a source row across ~100 target rows, so whole-row ranges would send every cell to several bands.
BLOCK = 16


@njit(cache=True, nogil=True, parallel=True)
def _block_ranges(v: np.ndarray, span: int) -> tuple[np.ndarray, np.ndarray]:
    """
    Target row range of each block of BLOCK cells (span = 2) or pixels (span = 1) of each source row.

    Returns lo, hi of shape (Hs - span + 1, n_blocks): min and max of the valid v over the block's vertices
    (inf / -inf when none is valid). Each vertex row is read once: its blocks' extents (_row_ranges), then a cell row's
    are those of its two vertex rows.
    """
    hs, ws = v.shape
    n_rows = max(hs - span + 1, 0)
    n_cells = ws - span + 1
    n_blocks = (n_cells + BLOCK - 1) // BLOCK
    lo = np.empty((n_rows, n_blocks))
    hi = np.empty((n_rows, n_blocks))
    if span == 1 or n_rows == 0:
        for j in prange(n_rows):
            _row_ranges(v, j, span, lo[j], hi[j])
        return lo, hi
    row_lo = np.empty((hs, n_blocks))
    row_hi = np.empty((hs, n_blocks))
    for j in prange(hs):
        _row_ranges(v, j, span, row_lo[j], row_hi[j])
    for j in prange(n_rows):
        for blk in range(n_blocks):
            lo[j, blk] = _fmin(row_lo[j, blk], row_lo[j + 1, blk])
            hi[j, blk] = _fmax(row_hi[j, blk], row_hi[j + 1, blk])
    return lo, hi


@njit(cache=True, nogil=True)
def _row_ranges(v: np.ndarray, j: int, span: int, lo: np.ndarray, hi: np.ndarray) -> None:
    """
    Min and max of the valid v of vertex row j over each block's span - 1 + BLOCK vertices into lo, hi (n_blocks,).

    Four running extents a block, four columns apart (their chains overlap), as selects (numba's min and max of
    floats are calls).
    """
    ws = v.shape[1]
    for blk in range(lo.shape[0]):
        i = blk * BLOCK
        i_end = min(ws, (blk + 1) * BLOCK + span - 1)
        a0, a1, a2, a3 = np.inf, np.inf, np.inf, np.inf
        b0, b1, b2, b3 = -np.inf, -np.inf, -np.inf, -np.inf
        while i + 4 <= i_end:
            y0, y1, y2, y3 = v[j, i], v[j, i + 1], v[j, i + 2], v[j, i + 3]
            a0, a1, a2, a3 = _fmin(a0, y0), _fmin(a1, y1), _fmin(a2, y2), _fmin(a3, y3)
            b0, b1, b2, b3 = _fmax(b0, y0), _fmax(b1, y1), _fmax(b2, y2), _fmax(b3, y3)
            i += 4
        while i < i_end:
            y = v[j, i]
            a0, b0 = _fmin(a0, y), _fmax(b0, y)
            i += 1
        lo[blk] = _fmin(_fmin(a0, a1), _fmin(a2, a3))
        hi[blk] = _fmax(_fmax(b0, b1), _fmax(b2, b3))


@njit(cache=True, nogil=True)
def _band_of(b: int, n_bands: int, n_threads: int) -> int:
    """Interleave bands over threads so that a static schedule still spreads dense image regions."""
    per = n_bands // n_threads
    if per * n_threads != n_bands:
        return b
    return (b % per) * n_threads + b // per


@njit(cache=True, nogil=True, inline='always')
def _edge_setup(ax: float, ay: float, bx: float, by: float) -> tuple[float, float, float, float, float]:
    """Edge a->b as (origin x, origin y, dx, dy, sign) evaluated from its lexicographically smaller end."""
    if ax < bx or (ax == bx and ay < by):
        return ax, ay, bx - ax, by - ay, 1.0
    return bx, by, ax - bx, ay - by, -1.0


@njit(cache=True, nogil=True, inline='always')
def _bbox(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, xa: int, xb: int, y0: int, y1: int
) -> tuple[int, int, int, int]:
    """
    Integer pixel range [x0, x1] x [ya, yb] of a triangle clipped to the columns xa..xb and the rows y0..y1.

    Rounded as floats (np.ceil, not math.ceil's int64, which a coordinate beyond 2**63 overflows), as the block
    set-ups' _lane_bbox does.
    """
    fx0 = max(np.ceil(min(ax, bx, cx)), float(xa))
    fx1 = min(np.floor(max(ax, bx, cx)), float(xb))
    fy0 = max(np.ceil(min(ay, by, cy)), float(y0))
    fy1 = min(np.floor(max(ay, by, cy)), float(y1))
    if fx0 > fx1 or fy0 > fy1:
        return 0, -1, 0, -1
    return int(fx0), int(fx1), int(fy0), int(fy1)


@njit(cache=True, nogil=True, inline='always')
def _edge_bound(s: float, dy: float) -> int:
    """Which end of a row interval an edge bounds: 1 the right end, -1 the left end, 0 none (horizontal)."""
    if dy == 0.0:
        return 0
    return 1 if s * dy > 0.0 else -1


@njit(cache=True, nogil=True, inline='always')
def _orient(s0: float, s1: float, s2: float, area: float) -> tuple[bool, float, float, float, float]:
    """(ok, s0, s1, s2, area): edge signs and area normalised to a positive area; ok False when degenerate."""
    ok = area != 0.0 and math.isfinite(area)
    if area < 0.0:
        s0, s1, s2, area = -s0, -s1, -s2, -area
    return ok, s0, s1, s2, area


@njit(cache=True, nogil=True, inline='always')
def _oriented_edges(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float
) -> tuple[
    bool, float, float, float, float, float, float, float, float, float, float, float, float, float, float, float,
    float,
]:  # fmt: skip
    """
    Canonical edges b->c, c->a, a->b of a triangle (see _edge_setup), signs normalised to a positive area.

    Returns (ok, o0x, o0y, d0x, d0y, s0, o1x, ..., s2, area); ok is False for a degenerate triangle.
    """
    o0x, o0y, d0x, d0y, s0 = _edge_setup(bx, by, cx, cy)
    o1x, o1y, d1x, d1y, s1 = _edge_setup(cx, cy, ax, ay)
    o2x, o2y, d2x, d2y, s2 = _edge_setup(ax, ay, bx, by)
    ok, s0, s1, s2, area = _orient(s0, s1, s2, s2 * (d2x * (cy - o2y) - d2y * (cx - o2x)))
    return ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, area


@njit(cache=True, nogil=True, inline='always')
def _pads(kind: int) -> tuple[float, float]:
    """(left, right) pads of an edge crossing (see _store_edge): 0 where it bounds that end, else -inf / inf."""
    if kind == 0:
        return -np.inf, np.inf
    return (0.0, np.inf) if kind < 0 else (-np.inf, 0.0)


@njit(cache=True, nogil=True, inline='always')
def _store_edge(t: np.ndarray, slot: int, at: int, kind: int, ox: float, oy: float, dx: float, dy: float) -> None:
    """Edge ``kind`` (see _edge_bound) as a branch-free row bound; a horizontal edge bounds nothing."""
    if kind == 0:
        t[slot, at] = 0.0
        t[slot, at + 1] = 0.0
        t[slot, at + 2] = 0.0
    else:
        t[slot, at] = ox
        t[slot, at + 1] = oy
        t[slot, at + 2] = dx / dy
    t[slot, at + 3], t[slot, at + 4] = _pads(kind)


@njit(cache=True, nogil=True, inline='always')
def _bound(
    ox: float, oy: float, m: float, lpad: float, rpad: float, fy: float, lo: float, hi: float
) -> tuple[float, float]:
    """Narrow [lo, hi] by one edge's crossing with row fy (closed: ceil for a left end, floor for a right end; branch-free by the pads)."""
    xc = ox + m * (fy - oy)
    return max(lo, xc + lpad), min(hi, xc + rpad)


@njit(cache=True, nogil=True, error_model='numpy')
def _finish_rows(
    izbuf: np.ndarray, y0: int, y1: int, out_mm: np.ndarray, out_m: np.ndarray, chan_out: np.ndarray, clear: bool
) -> None:
    """
    A band's 1/Z rows to output depth rows y0..y1: out_mm uint16 mm, or out_m float32 m when out_mm is (0, 0).

    uint16: 0 and > 65535 mm invalid; float32: NaN invalid.

    izbuf row 0 is target row y0. The conversion is float32 (izbuf's precision) and branch-free, so it vectorizes;
    1/0 = inf falls out of range. Channel planes get NaN where no surface was drawn. With clear, the rows are left
    cleared (0) for the next band: the kernels clear each thread's buffer once and then only here (or, without
    clear, in channel_stores._divide_store).
    """
    width = izbuf.shape[1]
    n_ch = chan_out.shape[0]
    thousand = np.float32(1000.0)
    half = np.float32(0.5)
    one = np.float32(1.0)
    top = np.float32(65536.0)
    for y in range(y0, y1 + 1):
        uy = np.uint64(y)
        ur = np.uint64(y - y0)
        if out_mm.shape[0] > 0:
            for x in range(width):
                ux = np.uint64(x)
                mm = thousand / izbuf[ur, ux] + half
                out_mm[uy, ux] = np.uint16(np.int32(mm if (mm >= one) & (mm < top) else np.float32(0.0)))
        else:
            for x in range(width):
                ux = np.uint64(x)
                iz = izbuf[ur, ux]
                out_m[uy, ux] = one / iz if iz > 0.0 else np.float32(math.nan)
        for c in range(n_ch):  # a plane at a time, as selects: the loop vectorizes
            uc = np.uint64(c)
            for x in range(width):
                ux = np.uint64(x)
                chan_out[uc, uy, ux] = np.float32(math.nan) if izbuf[ur, ux] <= 0.0 else chan_out[uc, uy, ux]
        if clear:
            for x in range(width):  # cleared for the thread's next band while the row is in cache
                izbuf[ur, np.uint64(x)] = 0.0


@njit(cache=True, nogil=True, parallel=True)
def gather_vertex_channel(vertex_id: np.ndarray, chan: np.ndarray, fill: float, out: np.ndarray) -> None:
    """out[y, x] = chan.flat[vertex_id[y, x]], or fill where vertex_id < 0."""
    height, width = vertex_id.shape
    ws = chan.shape[1]
    for y in prange(height):
        for x in range(width):
            t = vertex_id[y, x]
            if t < 0:
                out[y, x] = fill
            else:
                j = t // ws
                out[y, x] = chan[j, t - j * ws]


@njit(cache=True, nogil=True, inline='always')
def _convert(val: float, scale: float, round_int: bool, lo: float, hi: float, fill: float) -> float:
    """Scale val; NaN -> fill; when round_int rounded half up, and outside [lo, hi] -> fill."""
    scaled = val * scale
    if round_int:
        r = np.floor(scaled + 0.5)  # a float (math.floor's int64 keeps loops over pixels from vectorizing)
        return r if (r >= lo) & (r <= hi) else fill
    return fill if math.isnan(scaled) else scaled


@njit(cache=True, nogil=True, parallel=True)
def finish_plane(
    src: np.ndarray, scale: float, round_int: bool, lo: float, hi: float, fill: float, out: np.ndarray
) -> None:
    """
    Out = src * scale, NaN -> fill; for integer outputs rounded half up and values outside [lo, hi] -> fill.

    src (H, W) float64 (a plane of the TMRP output), out (H, W) of any numeric dtype.
    """
    height, width = src.shape
    for y in prange(height):
        for x in range(width):
            out[y, x] = _convert(src[y, x], scale, round_int, lo, hi, fill)
