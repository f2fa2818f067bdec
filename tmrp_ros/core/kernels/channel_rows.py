# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
A channel's rows in the block pass's lanes: corner values, c/Z planes and rows, vertex values and weights.

The passes of :mod:`.zbuffer_channels` over a block's lanes (one cell per lane, as :mod:`.zbuffer_block`'s set-up)
that turn a channel's values at the cells' corners into what its rows draw: a linear channel's c/Z plane per
triangle (_block_qplanes) split per row as 1/Z is (_block_qrows); a nearest channel's vertex values
(_block_qvalues, _block_one_value) and, where a cell's corners differ, its vertex weights' rows (_block_wrows).
Each writes scratch arrays at constant offsets, in lane loops that LLVM vectorizes. Conventions: :mod:`._edges`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._edges import BLOCK
from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels.zbuffer_block import _CELL, _EXT, _TRI_A, _TRI_B, FAST_ROWS, _pick
from tmrp_ros.core.kernels.zbuffer_cell import _row_start

#: A channel's rows in the q scratch (_block_qrows), per lane: FAST_ROWS rows each of the split row starts g, e of
#: triangle a, then of b (float32), then the two triangles' float32 c/Z slopes along x.
_QROWS = 4 * FAST_ROWS + 2
#: The channel's rows after _setup_lanes' 2 * _EXT in the ext scratch (so that the plane pass reads and writes one
#: array): the cell's four corner values, the c/Z planes q00, qy, qx of a then b, the cell's first row, a's and b's
#: first column.
_Q = 2 * _EXT
_EXT_ROWS = _Q + 13


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_base(ext: np.ndarray, bs: np.ndarray, n: int) -> None:
    """The cells' first rows and the triangles' first columns into ext (_Q + 10 ..), beside the channel rows."""
    for c in range(n):
        ext[(_Q + 10) * BLOCK + c] = bs[(_CELL + 1) * BLOCK + c]
        ext[(_Q + 11) * BLOCK + c] = bs[_TRI_A * BLOCK + c]
        ext[(_Q + 12) * BLOCK + c] = bs[_TRI_B * BLOCK + c]


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_corners(ext: np.ndarray, vals: np.ndarray, ch: int, j: int, i0: int, n: int) -> None:
    """Channel ch's values at the four corners of every block lane's cell into ext (_Q .. _Q + 3)."""
    uj = np.uint64(j)
    uj1 = np.uint64(j + 1)
    for c in range(n):
        ui = np.uint64(i0 + c)
        ext[_Q * BLOCK + c] = vals[ch, uj, ui]
        ext[(_Q + 1) * BLOCK + c] = vals[ch, uj, ui + np.uint64(1)]
        ext[(_Q + 2) * BLOCK + c] = vals[ch, uj1, ui]
        ext[(_Q + 3) * BLOCK + c] = vals[ch, uj1, ui + np.uint64(1)]


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_qvalues(ext: np.ndarray, n: int, qrows: np.ndarray) -> bool:
    """
    A nearest channel: both triangles' three vertex values (of _block_corners, in index order) into qrows 0..5.

    Returns whether some lane's corners differ (only such cells need the vertex weights, _block_wrows).
    """
    differ = False
    for c in range(n):
        differ |= not (
            (ext[_Q * BLOCK + c] == ext[(_Q + 1) * BLOCK + c])
            & (ext[_Q * BLOCK + c] == ext[(_Q + 2) * BLOCK + c])
            & (ext[_Q * BLOCK + c] == ext[(_Q + 3) * BLOCK + c])
        )
        v0 = ext[_Q * BLOCK + c]
        v1 = ext[(_Q + 1) * BLOCK + c]
        v2 = ext[(_Q + 2) * BLOCK + c]
        v3 = ext[(_Q + 3) * BLOCK + c]
        va, vb, vc = _pick(np.int64(ext[c]), v0, v1, v2, v3)
        qrows[c] = np.float32(va)
        qrows[BLOCK + c] = np.float32(vb)
        qrows[2 * BLOCK + c] = np.float32(vc)
        va, vb, vc = _pick(np.int64(ext[_EXT * BLOCK + c]), v0, v1, v2, v3)
        qrows[3 * BLOCK + c] = np.float32(va)
        qrows[4 * BLOCK + c] = np.float32(vb)
        qrows[5 * BLOCK + c] = np.float32(vc)
    return differ


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_one_value(ext: np.ndarray, n: int, qrows: np.ndarray) -> bool:
    """A nearest channel: whether every lane's four corners agree; each lane's first one into qrows 0..5 (as _block_qvalues)."""
    one = True
    for c in range(n):
        v0 = ext[_Q * BLOCK + c]
        one &= (v0 == ext[(_Q + 1) * BLOCK + c]) & (v0 == ext[(_Q + 2) * BLOCK + c]) & (v0 == ext[(_Q + 3) * BLOCK + c])
        value = np.float32(v0)
        for k in range(6):
            qrows[k * BLOCK + c] = value
    return one


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_wrows(ext: np.ndarray, n_rows: int, n: int, wrows: np.ndarray) -> None:
    """
    For nearest channels: rows 0..n_rows-1 of both triangles' vertex weights' edge functions at x = 0.

    Into wrows (6 * FAST_ROWS * BLOCK,) float64 at (FAST_ROWS * k + r) * BLOCK + lane: e0c + e0y * y, e1c + ..,
    e2c + .. of a (k = 0, 1, 2), then of b: what _draw_z's weights add e_x * x to (the same order, so the same bits).
    """
    for r in range(n_rows):
        for c in range(n):
            at = np.uint64(r * BLOCK) + np.uint64(c)
            fy = ext[(_Q + 10) * BLOCK + c] + float(r)
            wrows[at] = ext[4 * BLOCK + c] + ext[7 * BLOCK + c] * fy
            wrows[at + np.uint64(FAST_ROWS * BLOCK)] = ext[5 * BLOCK + c] + ext[8 * BLOCK + c] * fy
            wrows[at + np.uint64(2 * FAST_ROWS * BLOCK)] = ext[6 * BLOCK + c] + ext[9 * BLOCK + c] * fy
            wrows[at + np.uint64(3 * FAST_ROWS * BLOCK)] = (
                ext[(_EXT + 4) * BLOCK + c] + ext[(_EXT + 7) * BLOCK + c] * fy
            )
            wrows[at + np.uint64(4 * FAST_ROWS * BLOCK)] = (
                ext[(_EXT + 5) * BLOCK + c] + ext[(_EXT + 8) * BLOCK + c] * fy
            )
            wrows[at + np.uint64(5 * FAST_ROWS * BLOCK)] = (
                ext[(_EXT + 6) * BLOCK + c] + ext[(_EXT + 9) * BLOCK + c] * fy
            )


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_qplanes(ext: np.ndarray, n: int) -> None:
    """
    A linear channel's c/Z plane (q00, qy, qx) of both triangles of every block lane into ext (see _Q).

    From the corner values (_block_corners) and _setup_lanes' extra rows (each triangle's drop and _z_setup's vertex
    weights and edge functions), as _draw_z's coef: the same expression, so the same bits. A triangle that draws
    nothing gets a plane nobody reads. Lane loops of one or two arrays each, so that they vectorize.
    """
    for c in range(n):  # the two triangles written out (a loop over them keeps LLVM from vectorizing this one)
        v0 = ext[_Q * BLOCK + c]
        v1 = ext[(_Q + 1) * BLOCK + c]
        v2 = ext[(_Q + 2) * BLOCK + c]
        v3 = ext[(_Q + 3) * BLOCK + c]
        va, vb, vc = _pick(np.int64(ext[c]), v0, v1, v2, v3)
        iza = ext[BLOCK + c]
        izb = ext[2 * BLOCK + c]
        izc = ext[3 * BLOCK + c]
        ext[(_Q + 4) * BLOCK + c] = (
            ext[4 * BLOCK + c] * iza * va + ext[5 * BLOCK + c] * izb * vb + ext[6 * BLOCK + c] * izc * vc
        )
        ext[(_Q + 5) * BLOCK + c] = (
            ext[7 * BLOCK + c] * iza * va + ext[8 * BLOCK + c] * izb * vb + ext[9 * BLOCK + c] * izc * vc
        )
        ext[(_Q + 6) * BLOCK + c] = (
            ext[10 * BLOCK + c] * iza * va + ext[11 * BLOCK + c] * izb * vb + ext[12 * BLOCK + c] * izc * vc
        )
        x = _EXT
        va, vb, vc = _pick(np.int64(ext[x * BLOCK + c]), v0, v1, v2, v3)
        iza = ext[(x + 1) * BLOCK + c]
        izb = ext[(x + 2) * BLOCK + c]
        izc = ext[(x + 3) * BLOCK + c]
        ext[(_Q + 7) * BLOCK + c] = (
            ext[(x + 4) * BLOCK + c] * iza * va
            + ext[(x + 5) * BLOCK + c] * izb * vb
            + ext[(x + 6) * BLOCK + c] * izc * vc
        )
        ext[(_Q + 8) * BLOCK + c] = (
            ext[(x + 7) * BLOCK + c] * iza * va
            + ext[(x + 8) * BLOCK + c] * izb * vb
            + ext[(x + 9) * BLOCK + c] * izc * vc
        )
        ext[(_Q + 9) * BLOCK + c] = (
            ext[(x + 10) * BLOCK + c] * iza * va
            + ext[(x + 11) * BLOCK + c] * izb * vb
            + ext[(x + 12) * BLOCK + c] * izc * vc
        )


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _block_qrows(ext: np.ndarray, n_rows: int, n: int, qrows: np.ndarray) -> None:
    """
    Rows 0..n_rows-1 of every block lane's cell: both triangles' split c/Z row starts, and their slopes.

    Into qrows (_QROWS * BLOCK,) float32 (see _QROWS), from the planes and first columns in ext (_Q), as _block_rows
    splits 1/Z (and _draw_z each linear channel).
    """
    for c in range(n):
        qrows[(4 * FAST_ROWS) * BLOCK + c] = np.float32(ext[(_Q + 6) * BLOCK + c])
        qrows[(4 * FAST_ROWS + 1) * BLOCK + c] = np.float32(ext[(_Q + 9) * BLOCK + c])
    for r in range(n_rows):
        for c in range(n):
            at = np.uint64(r * BLOCK) + np.uint64(c)
            fy = ext[(_Q + 10) * BLOCK + c] + float(r)
            g, e = _row_start(
                ext[(_Q + 4) * BLOCK + c], ext[(_Q + 5) * BLOCK + c], ext[(_Q + 6) * BLOCK + c], fy,
                ext[(_Q + 11) * BLOCK + c],
            )  # fmt: skip
            qrows[at] = g
            qrows[at + np.uint64(FAST_ROWS * BLOCK)] = e
            g, e = _row_start(
                ext[(_Q + 7) * BLOCK + c], ext[(_Q + 8) * BLOCK + c], ext[(_Q + 9) * BLOCK + c], fy,
                ext[(_Q + 12) * BLOCK + c],
            )  # fmt: skip
            qrows[at + np.uint64(2 * FAST_ROWS * BLOCK)] = g
            qrows[at + np.uint64(3 * FAST_ROWS * BLOCK)] = e
