# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer with channels in the block pass: each channel drawn beside 1/Z, in vector lanes.

A linear channel c is perspective-correct as c = (c/Z) / (1/Z), and c/Z is a plane in the image as 1/Z is. So
raster_zbuffer_channels draws, with the depth-only kernel's block pass (:mod:`.zbuffer_block`: a block's cells set
up together, one per lane, each cell's rows in CELL_LANES-wide passes), every channel's c/Z plane too: set up per
triangle (_block_qplanes), split per row as 1/Z (_block_qrows; these passes are :mod:`.channel_rows`), and kept per pixel where the pixel's 1/Z test
passes (a select, no branch), in a per-thread band of rows; _divide_store (:mod:`.channel_stores`) then divides
once per pixel and writes each channel in its own dtype while the band is in cache. A nearest channel (labels) takes
the value of the vertex with the largest perspective-correct weight, the weights evaluated in float64 lanes
(_block_wrows), or where a cell's corners agree their one value. The cells the block pass does not take go through _cell_linear (_draw_z per triangle, which
computes c/Z with the same float32 operations); the tests hold this kernel to raster_zbuffer's per-triangle
channel path bit for bit. Conventions: :mod:`._edges`.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._claim import claim_band
from tmrp_ros.core.kernels._edges import BLOCK, _block_ranges, _finish_rows
from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels._rows8 import channel_row8, value_row8
from tmrp_ros.core.kernels._select import _fmax, opaque, select
from tmrp_ros.core.kernels.channel_rows import (
    _EXT_ROWS,
    _QROWS,
    _block_base,
    _block_corners,
    _block_one_value,
    _block_qplanes,
    _block_qrows,
    _block_qvalues,
    _block_wrows,
)
from tmrp_ros.core.kernels.channel_stores import _divide_store
from tmrp_ros.core.kernels.footprints import _band_footprints
from tmrp_ros.core.kernels.zbuffer_block import (
    _CELL,
    _EXT,
    _TRI_A,
    _TRI_B,
    BLOCK_SCRATCH_ROWS,
    FAST_ROWS,
    _block_rows,
    _block_setup,
    _block_setup_ext,
    _cell_row,
)
from tmrp_ros.core.kernels.zbuffer_cell import CELL_LANES, _cell_slots, _draw_slots, _lane_p


@njit(cache=True, nogil=True, inline='always')
def _value_lanes(
    izbuf: np.ndarray,
    cbuf: np.ndarray,
    uch: np.uint64,
    uy: np.uint64,
    xw: int,
    g1: float, e1: float, gx1: float, d1: float, lo1: float, hi1: float,
    g2: float, e2: float, gx2: float, d2: float, lo2: float, hi2: float,
    v1: float,
    v2: float,
    last: bool,
) -> None:  # fmt: skip
    """
    A cell row of a nearest channel, one value per triangle (v1, v2), in CELL_LANES lanes: kept where 1/Z wins.

    Whichever vertex weighs most, the pick is the triangle's one value. With last the row's 1/Z is updated too
    (a select: the loop stays vectorized; a constant True folds it away).
    """
    for k in range(CELL_LANES):
        fk = np.float32(np.int32(k))  # int32: see the kernels package
        p1 = _lane_p(fk, g1, e1, gx1, d1, lo1, hi1)
        p2 = _lane_p(fk, g2, e2, gx2, d2, lo2, hi2)
        ux = np.uint64(xw + k)
        old = opaque(izbuf[uy, ux])  # opaque: plain stores, see _select
        best = _fmax(old, p1)
        cur = select(p1 > old, v1, opaque(cbuf[uch, uy, ux]))
        cbuf[uch, uy, ux] = select(p2 > best, v2, cur)
        izbuf[uy, ux] = select(last, _fmax(best, p2), old)


@njit(cache=True, nogil=True, inline='always')
def _block_channels(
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
    qrows: np.ndarray,
    wrows: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    coef: np.ndarray,
    ti: np.ndarray,
    izbuf: np.ndarray,
    cbuf: np.ndarray,
    mixed: bool,
) -> None:
    """
    :func:`.zbuffer_block._draw_block` with channels: a channel's c/Z or vertex value kept where 1/Z wins.

    Per row of a cell, a pass per channel (before the row's 1/Z is updated: a triangle's c/Z is kept where its
    1/Z beats the pixel's, a at the old value, b at the better of old and a's, so the first writer wins ties as
    in _draw_z); the last channel's pass also updates the row's 1/Z as _draw_block does. In CELL_LANES lanes or,
    without a nearest channel for a cell of at most NARROW_LANES columns, one 8-lane vector a row (channel_row8, the
    same values). A nearest channel (only with mixed, a constant where _draw_block_channels inlines this) takes the value of the vertex with
    the largest perspective-correct weight, _draw_z's pick in float64 lanes; where the cell's corners agree it takes
    their one value without the weights. A set of one nearest channel (labels) compares a cell's vertex values once,
    not per row: a cell of one value a triangle draws its rows as the lane loop or, narrow, value_row8 (labels 0.67-0.71x
    the time of the per-row test, #1 and #2); a narrow cell needing the weights near the right border (its window is
    clamped for 8 lanes) goes through _cell_linear, and a block of one label takes the depth-only set-up. qrows (C *
    _QROWS * BLOCK,) float32, wrows (6 * FAST_ROWS * BLOCK,) and ext (_EXT_ROWS * BLOCK,) float64 are scratch.
    """
    width = izbuf.shape[1]
    n_ch = vals.shape[0]
    one_nearest = mixed & (n_ch == 1)  # the set is one nearest channel (labels)
    one_label = False
    if one_nearest:
        _block_corners(ext, vals, 0, j, i0, n)
        one_label = _block_one_value(ext, n, qrows)
    if one_label:  # every cell of the block one label: the depth-only set-up, without the vertex weights
        n_rows = _block_setup(u, v, z, j, i0, n, y0, y1, discontinuity_ratio, width, bs)
        _block_rows(bs, n_rows, n, rows)
    else:
        n_rows = _block_setup_ext(
            u, v, z, j, i0, n, y0, y1, discontinuity_ratio, width, bs, ext, one_nearest | (not mixed)
        )
        _block_rows(bs, n_rows, n, rows)
        _block_base(ext, bs, n)
        need_weights = False
        for ch in range(n_ch):
            _block_corners(ext, vals, ch, j, i0, n)
            chan_rows = qrows[ch * _QROWS * BLOCK : (ch + 1) * _QROWS * BLOCK]
            if mixed and nearest[ch]:
                need_weights |= _block_qvalues(ext, n, chan_rows)
            else:
                _block_qplanes(ext, n)
                _block_qrows(ext, n_rows, n, chan_rows)
        if need_weights:
            _block_wrows(ext, n_rows, n, wrows)
    for c in range(n):
        kind = bs[_CELL * BLOCK + c]
        if kind == 0.0:
            continue
        if kind == 2.0:
            _cell_linear(u, v, z, j, i0 + c, y0, y1, discontinuity_ratio, vals, nearest, coef, ti, izbuf, cbuf)
            continue
        fxw = bs[(_CELL + 3) * BLOCK + c]
        xw = np.int64(fxw)
        narrow = (not mixed) & (kind == 3.0)  # one 8-lane vector a row (see NARROW_LANES; mixed: a constant)
        gx1 = np.float32(bs[(_TRI_A + 21) * BLOCK + c])
        gx2 = np.float32(bs[(_TRI_B + 21) * BLOCK + c])
        d1 = np.float32(fxw - bs[_TRI_A * BLOCK + c])
        d2 = np.float32(fxw - bs[_TRI_B * BLOCK + c])
        ya = np.int64(bs[(_CELL + 1) * BLOCK + c])
        yb = np.int64(bs[(_CELL + 2) * BLOCK + c])
        if one_nearest:  # its cell's vertex values compared once, not per row
            v1a, v1b, v1c = qrows[c], qrows[BLOCK + c], qrows[2 * BLOCK + c]
            v2a, v2b, v2c = qrows[3 * BLOCK + c], qrows[4 * BLOCK + c], qrows[5 * BLOCK + c]
            if (v1a == v1b) & (v1a == v1c) & (v2a == v2b) & (v2a == v2c):  # one value per triangle
                for r in range(yb - ya + 1):
                    uy = np.uint64(ya - y0 + r)
                    at = np.uint64(r * BLOCK) + np.uint64(c)
                    lo1, hi1, lo2, hi2, g1, e1, g2, e2 = _cell_row(rows, at)
                    if kind == 3.0:
                        value_row8(
                            izbuf, cbuf, np.uint64(0), uy, np.uint64(xw), g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2,
                            lo2, hi2, v1a, v2a,
                        )  # fmt: skip
                        continue
                    _value_lanes(
                        izbuf, cbuf, np.uint64(0), uy, xw, g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2,
                        v1a, v2a, True,
                    )  # fmt: skip
                continue
            if (kind == 3.0) & (xw > width - CELL_LANES):  # a window for 8 lanes, not for the weights' 16
                _cell_linear(u, v, z, j, i0 + c, y0, y1, discontinuity_ratio, vals, nearest, coef, ti, izbuf, cbuf)
                continue
        if narrow & (n_ch == 1):  # one linear channel (IR): its per-cell slopes loaded once, not per row
            qx1 = qrows[np.uint64(4 * FAST_ROWS * BLOCK) + np.uint64(c)]
            qx2 = qrows[np.uint64((4 * FAST_ROWS + 1) * BLOCK) + np.uint64(c)]
            ux8 = np.uint64(xw)
            for r in range(yb - ya + 1):
                uy = np.uint64(ya - y0 + r)
                at = np.uint64(r * BLOCK) + np.uint64(c)
                channel_row8(
                    izbuf, cbuf, np.uint64(0), uy, ux8,
                    rows[at + np.uint64(4 * FAST_ROWS * BLOCK)], rows[at + np.uint64(5 * FAST_ROWS * BLOCK)], gx1, d1,
                    rows[at], rows[at + np.uint64(FAST_ROWS * BLOCK)],
                    rows[at + np.uint64(6 * FAST_ROWS * BLOCK)], rows[at + np.uint64(7 * FAST_ROWS * BLOCK)], gx2, d2,
                    rows[at + np.uint64(2 * FAST_ROWS * BLOCK)], rows[at + np.uint64(3 * FAST_ROWS * BLOCK)],
                    qrows[at], qrows[at + np.uint64(FAST_ROWS * BLOCK)], qx1,
                    qrows[at + np.uint64(2 * FAST_ROWS * BLOCK)], qrows[at + np.uint64(3 * FAST_ROWS * BLOCK)], qx2, True,
                )  # fmt: skip
            continue
        for r in range(yb - ya + 1):
            uy = np.uint64(ya - y0 + r)
            at = np.uint64(r * BLOCK) + np.uint64(c)  # unsigned: no negative-index fix-ups
            lo1, hi1, lo2, hi2, g1, e1, g2, e2 = _cell_row(rows, at)
            for ch in range(n_ch):
                uch = np.uint64(ch)
                if mixed and nearest[ch]:
                    last = ch == n_ch - 1  # the row's 1/Z in this pass too (a select: the loop stays vectorized)
                    qv = np.uint64(ch * _QROWS * BLOCK + c)
                    v1a, v1b, v1c = qrows[qv], qrows[qv + np.uint64(BLOCK)], qrows[qv + np.uint64(2 * BLOCK)]
                    v2a = qrows[qv + np.uint64(3 * BLOCK)]
                    v2b = qrows[qv + np.uint64(4 * BLOCK)]
                    v2c = qrows[qv + np.uint64(5 * BLOCK)]
                    if (v1a == v1b) & (v1a == v1c) & (v2a == v2b) & (v2a == v2c):
                        _value_lanes(  # one value per triangle (a label's inside)
                            izbuf, cbuf, uch, uy, xw, g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2,
                            v1a, v2a, last,
                        )  # fmt: skip
                        continue
                    # each triangle's weights' x terms and vertex factors (_draw_z's pa, pb, pc)
                    wx1a, wx1b, wx1c = ext[10 * BLOCK + c], ext[11 * BLOCK + c], ext[12 * BLOCK + c]
                    iz1a, iz1b, iz1c = ext[BLOCK + c], ext[2 * BLOCK + c], ext[3 * BLOCK + c]
                    wx2a, wx2b = ext[(_EXT + 10) * BLOCK + c], ext[(_EXT + 11) * BLOCK + c]
                    wx2c = ext[(_EXT + 12) * BLOCK + c]
                    iz2a, iz2b, iz2c = (
                        ext[(_EXT + 1) * BLOCK + c],
                        ext[(_EXT + 2) * BLOCK + c],
                        ext[(_EXT + 3) * BLOCK + c],
                    )
                    r1a = wrows[at]
                    r1b = wrows[at + np.uint64(FAST_ROWS * BLOCK)]
                    r1c = wrows[at + np.uint64(2 * FAST_ROWS * BLOCK)]
                    r2a = wrows[at + np.uint64(3 * FAST_ROWS * BLOCK)]
                    r2b = wrows[at + np.uint64(4 * FAST_ROWS * BLOCK)]
                    r2c = wrows[at + np.uint64(5 * FAST_ROWS * BLOCK)]
                    for k in range(CELL_LANES):
                        fk = np.float32(np.int32(k))
                        p1 = _lane_p(fk, g1, e1, gx1, d1, lo1, hi1)
                        p2 = _lane_p(fk, g2, e2, gx2, d2, lo2, hi2)
                        ux = np.uint64(xw + k)
                        fx = fxw + float(np.int32(k))
                        pa = (r1a + wx1a * fx) * iz1a
                        pb = (r1b + wx1b * fx) * iz1b
                        pc = (r1c + wx1c * fx) * iz1c
                        n1 = v1a if (pa >= pb) & (pa >= pc) else (v1b if pb >= pc else v1c)
                        pa = (r2a + wx2a * fx) * iz2a
                        pb = (r2b + wx2b * fx) * iz2b
                        pc = (r2c + wx2c * fx) * iz2c
                        n2 = v2a if (pa >= pb) & (pa >= pc) else (v2b if pb >= pc else v2c)
                        old = opaque(izbuf[uy, ux])
                        best = _fmax(old, p1)
                        cur = select(p1 > old, n1, opaque(cbuf[uch, uy, ux]))
                        cbuf[uch, uy, ux] = select(p2 > best, n2, cur)
                        izbuf[uy, ux] = select(last, _fmax(best, p2), old)
                    continue
                qa = np.uint64(ch * _QROWS * BLOCK) + at
                qg1 = qrows[qa]
                qe1 = qrows[qa + np.uint64(FAST_ROWS * BLOCK)]
                qg2 = qrows[qa + np.uint64(2 * FAST_ROWS * BLOCK)]
                qe2 = qrows[qa + np.uint64(3 * FAST_ROWS * BLOCK)]
                qs = np.uint64((ch * _QROWS + 4 * FAST_ROWS) * BLOCK + c)
                qx1 = qrows[qs]
                qx2 = qrows[qs + np.uint64(BLOCK)]
                if narrow:
                    ux8 = np.uint64(xw)
                    if ch < n_ch - 1:
                        channel_row8(
                            izbuf, cbuf, uch, uy, ux8, g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2,
                            qg1, qe1, qx1, qg2, qe2, qx2, False,
                        )  # fmt: skip
                    else:
                        channel_row8(
                            izbuf, cbuf, uch, uy, ux8, g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2,
                            qg1, qe1, qx1, qg2, qe2, qx2, True,
                        )  # fmt: skip
                    continue
                if ch < n_ch - 1:
                    for k in range(CELL_LANES):
                        fk = np.float32(np.int32(k))
                        p1 = _lane_p(fk, g1, e1, gx1, d1, lo1, hi1)
                        p2 = _lane_p(fk, g2, e2, gx2, d2, lo2, hi2)
                        ux = np.uint64(xw + k)
                        old = izbuf[uy, ux]
                        cur = select(p1 > old, qg1 + (qe1 + qx1 * (fk + d1)), opaque(cbuf[uch, uy, ux]))
                        cbuf[uch, uy, ux] = select(p2 > _fmax(old, p1), qg2 + (qe2 + qx2 * (fk + d2)), cur)
                    continue
                for k in range(CELL_LANES):  # the last channel, and the row's 1/Z
                    fk = np.float32(np.int32(k))
                    p1 = _lane_p(fk, g1, e1, gx1, d1, lo1, hi1)
                    p2 = _lane_p(fk, g2, e2, gx2, d2, lo2, hi2)
                    ux = np.uint64(xw + k)
                    old = opaque(izbuf[uy, ux])
                    best = _fmax(old, p1)
                    cur = select(p1 > old, qg1 + (qe1 + qx1 * (fk + d1)), opaque(cbuf[uch, uy, ux]))
                    cbuf[uch, uy, ux] = select(p2 > best, qg2 + (qe2 + qx2 * (fk + d2)), cur)
                    izbuf[uy, ux] = _fmax(best, p2)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _draw_block_channels(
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
    qrows: np.ndarray,
    wrows: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    coef: np.ndarray,
    ti: np.ndarray,
    izbuf: np.ndarray,
    cbuf: np.ndarray,
    mixed: bool,
) -> None:
    """
    _block_channels, inlined twice: with mixed (a nearest channel in the set) and without.

    Each copy has the test a constant: with the nearest pass present, if unused, a linear set's lanes took 15 % longer.
    """
    if mixed:
        _block_channels(u, v, z, j, i0, n, y0, y1, discontinuity_ratio, bs, ext, rows, qrows, wrows, vals, nearest, coef, ti, izbuf, cbuf, True)  # fmt: skip
    else:
        _block_channels(u, v, z, j, i0, n, y0, y1, discontinuity_ratio, bs, ext, rows, qrows, wrows, vals, nearest, coef, ti, izbuf, cbuf, False)  # fmt: skip


@njit(cache=True, nogil=True, **BORROWING)
def _cell_linear(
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
    cbuf: np.ndarray,
) -> None:
    """
    :func:`.zbuffer_cell._cell_general` with channels into the band's c/Z rows cbuf (row 0 = target row y0).

    Triangle by triangle through _draw_z: the cells the block pass leaves, and every cell of a target narrower than
    CELL_LANES.
    """
    n_tri = _cell_slots(u, v, z, j, i, y0, y1, discontinuity_ratio, ti)
    if n_tri > 0:
        _draw_slots(u, v, z, j, i, n_tri, ti, y0, y1, izbuf, vals, nearest, coef, cbuf, y0)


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
    band_q: np.ndarray,
    out_slot: np.ndarray,
    out_f32: np.ndarray,
    out_u16: np.ndarray,
    out_u8: np.ndarray,
    out_mm: np.ndarray,
    out_m: np.ndarray,
    samples: np.ndarray,
    quads: np.ndarray,
    chunk_lo: np.ndarray,
    chunk_hi: np.ndarray,
) -> None:
    """
    raster_zbuffer for one or more channels (C >= 1, linear and nearest): the block pass draws them too.

    The same mesh, triangles, tests and arguments as raster_zbuffer, and the same bits as its per-triangle channel
    path (tested): targets at least CELL_LANES wide go through _draw_block_channels, narrower ones cell by cell
    through _cell_linear; then, per band, _finish_rows, the footprints and _divide_store. The channels
    live in band_q (threads, C, band_rows, Wt) float32, each thread's band of them, until _divide_store writes them to
    their outputs: out_slot (C, 2) int64 (OUT_* kind, index) into out_f32 (n, Ht, Wt) float32, out_u16 uint16 or
    out_u8 uint8 (the unused ones (0, 0, 0)).
    """
    hs, ws = u.shape
    height = max(out_mm.shape[0], out_m.shape[0])
    width = band_q.shape[3]
    n_ch = vals.shape[0]
    lo, hi = _block_ranges(v, 2)
    ratio = np.float32(discontinuity_ratio)  # the guard is float32 on every path (setup32)
    n_bands = (height + band_rows - 1) // band_rows
    mixed = False
    for c in range(n_ch):
        mixed |= nearest[c]
    band_izbuf[:] = 0.0  # then _finish_rows clears each band's rows after use
    counter = np.zeros(1, np.int64)
    for _ in prange(n_threads):  # each thread draws the bands it claims (see _claim)
        thread = numba.get_thread_id()  # type: ignore[attr-defined]
        izbuf = band_izbuf[thread]
        # the band's c/Z rows of every channel (no clearing: a pixel's winner writes it, _divide_store reads only
        # pixels some surface won)
        cbuf = band_q[thread]
        coef = np.empty((n_ch, 6))
        ti = np.empty((2, 5), np.int64)
        bs = np.empty(BLOCK_SCRATCH_ROWS * BLOCK, np.float32)
        ext = np.empty(_EXT_ROWS * BLOCK)
        rows = np.empty(8 * FAST_ROWS * BLOCK, np.float32)
        qrows = np.empty(n_ch * _QROWS * BLOCK, np.float32)
        wrows = np.empty(6 * FAST_ROWS * BLOCK)
        while True:
            y0, y1 = claim_band(counter, n_bands, band_rows, height)
            if y0 < 0:
                break
            for j in range(hs - 1):
                for blk in range(lo.shape[1]):
                    if hi[j, blk] < y0 or lo[j, blk] > y1:
                        continue
                    i0 = blk * BLOCK
                    i1 = min(ws - 1, (blk + 1) * BLOCK)
                    if width >= CELL_LANES:
                        _draw_block_channels(
                            u, v, z, j, i0, i1 - i0, y0, y1, ratio, bs, ext, rows, qrows, wrows, vals, nearest, coef,
                            ti, izbuf, cbuf, mixed,
                        )  # fmt: skip
                        continue
                    for i in range(i0, i1):
                        _cell_linear(u, v, z, j, i, y0, y1, ratio, vals, nearest, coef, ti, izbuf, cbuf)
            # the depth rows, then the footprints (their channel values are c: they set izbuf to 1), then the division
            _finish_rows(izbuf, y0, y1, out_mm, out_m, cbuf[:0], False)
            _band_footprints(
                samples, quads, chunk_lo, chunk_hi, vals, discontinuity_ratio, y0, y1, cbuf, y0, izbuf, out_mm, out_m
            )
            _divide_store(izbuf, y0, y1, nearest, cbuf, out_slot, out_f32, out_u16, out_u8)
