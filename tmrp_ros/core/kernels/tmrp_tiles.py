# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
TMRP's tile bookkeeping around the lane pass (:mod:`.tmrp`): empty, mark and write out a tile.

Emptying a tile's state, marking the pixels the later steps re-do, and writing the tile into the outputs. The
state's planes and the tile layout: :mod:`.tmrp_setup`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._edges import _convert
from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels._select import select
from tmrp_ros.core.kernels.tmrp_setup import (
    _F_BV,
    _F_BW,
    _F_CELL,
    _F_MARK,
    _F_N,
    _F_RI,
    _F_RJ,
    _F_RV,
    _STRIDE,
    LANE_FIELDS,
    LANE_PLANE,
    MARK_COLS,
    MARK_ROWS,
    TMRP_ROWS,
)


@njit(cache=True, nogil=True, **BORROWING)
def _lane_reset(st: np.ndarray, rows: int, cols: int, n_ch: int, track_best: bool) -> None:
    """
    Empty the planes the _SUM_ALL step adds to, for a tile's rows x cols.

    The others are set by _mark where they are read; the spare columns are never read.
    """
    for f in range(LANE_FIELDS + n_ch):
        if f in (_F_MARK, _F_RV, _F_RI, _F_RJ) or (f in (_F_BW, _F_BV) and not track_best):
            continue
        fill = -1.0 if f in (_F_CELL, _F_BV) else 0.0
        for r in range(rows):
            at = np.uint64(f * LANE_PLANE + r * _STRIDE)
            for k in range(cols):
                st[at + np.uint64(k)] = fill


@njit(cache=True, nogil=True, **BORROWING)
def _mark(
    st: np.ndarray, rows: int, cols: int, n_ch: int, filtered: bool, groups: np.ndarray, marks: np.ndarray
) -> bool:
    """
    Mark the pixels the _REFERENCE and _KEEP steps re-do, and empty their sums.

    Marked: a single contribution (its value is its own, not w·val / w), or (filtered) contributions from more than
    one cell. Fills the marked plane, groups (see MARK_ROWS) and marks: each tile row r's first and last marked
    column at r and TMRP_ROWS + r (cols and -1 where none); returns whether any pixel is marked.
    """
    groups[:] = False
    any_marked = False
    f_n = np.uint64(_F_N * LANE_PLANE)
    f_mark = np.uint64(_F_MARK * LANE_PLANE)
    for r in range(rows):
        at = np.uint64(r * _STRIDE)
        n_marked = 0  # an integer count: a float sum is kept in order, so its loop would not vectorize
        for xl in range(cols):
            p = at + np.uint64(xl)
            m = (st[f_n + p] == 1.0) | (filtered & (st[np.uint64(_F_CELL * LANE_PLANE) + p] == -2.0))
            st[f_mark + p] = select(m, 1.0, 0.0)
            n_marked += int(select(m, 1, 0))
        marks[r] = cols
        marks[TMRP_ROWS + r] = -1
        if n_marked == 0:
            continue
        any_marked = True
        first = cols
        for xl in range(cols):
            p = at + np.uint64(xl)
            if st[f_mark + p] > 0.0:
                first = min(first, xl)
                marks[TMRP_ROWS + r] = xl
                groups[r // MARK_ROWS, xl // MARK_COLS] = True
                st[p] = 0.0
                st[f_n + p] = 0.0
                st[np.uint64(_F_BW * LANE_PLANE) + p] = 0.0
                st[np.uint64(_F_BV * LANE_PLANE) + p] = -1.0
                st[np.uint64(_F_RV * LANE_PLANE) + p] = np.inf
                for c in range(n_ch):
                    st[np.uint64((LANE_FIELDS + c) * LANE_PLANE) + p] = 0.0
        marks[r] = first
    return any_marked


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _finish_lanes(
    st: np.ndarray,
    rows: int,
    cols: int,
    y0: int,
    xt0: int,
    track_best: bool,
    out: np.ndarray,
    best_vertex: np.ndarray,
    plane0: np.ndarray,
    conv: np.ndarray,
) -> None:
    """
    A tile's output: NaN where empty, the kept contribution's own value where one, else Σw·val / Σw.

    Channel 0 goes to plane0 instead of out[0] unless plane0 is (0, 0), converted as _convert says.
    """
    n_ch = out.shape[0]
    direct = plane0.shape[0] > 0
    scale, round_int, lo, hi, fill = conv[0], conv[1] > 0.0, conv[2], conv[3], conv[4]
    for r in range(rows):
        uy = np.uint64(y0 + r)
        at = np.uint64(r * _STRIDE)
        for c in range(n_ch):
            sv_at = np.uint64((LANE_FIELDS + c) * LANE_PLANE) + at
            sg_at = np.uint64((LANE_FIELDS + n_ch + c) * LANE_PLANE) + at
            uc = np.uint64(c)
            if c == 0 and direct:
                for xl in range(cols):
                    p = at + np.uint64(xl)
                    n = st[np.uint64(_F_N * LANE_PLANE) + p]
                    # both loads unconditional, then selects: plain vector loads (the division's extra lanes are
                    # discarded)
                    val = select(n > 1.0, st[sv_at + np.uint64(xl)] / st[p], st[sg_at + np.uint64(xl)])
                    plane0[uy, np.uint64(xt0 + xl)] = _convert(
                        select(n > 0.0, val, math.nan), scale, round_int, lo, hi, fill
                    )
                continue
            for xl in range(cols):
                ux = np.uint64(xt0 + xl)
                p = at + np.uint64(xl)
                n = st[np.uint64(_F_N * LANE_PLANE) + p]
                val = select(n > 1.0, st[sv_at + np.uint64(xl)] / st[p], st[sg_at + np.uint64(xl)])
                out[uc, uy, ux] = select(n > 0.0, val, math.nan)
        if track_best:
            for xl in range(cols):
                p = at + np.uint64(xl)
                best_vertex[uy, np.uint64(xt0 + xl)] = np.int32(st[np.uint64(_F_BV * LANE_PLANE) + p])
