# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer rasterizer: the source mesh drawn into the target raster, nearest surface per pixel.

Perspective-correct: 1/Z (and channel/Z) are planes in the target image. Depth only, raster_zbuffer sets up the
cells of a block of source cells together, one per vector lane (the block pass, :mod:`.zbuffer_block`), and draws
each cell's triangles together in fixed-width vector passes; a cell the block pass does not take (steep, taller or
wider than it) goes triangle by triangle (:func:`.zbuffer_cell._cell_general`), and with channels every cell does
(its per-triangle channel path, the reference the tests hold :mod:`.zbuffer_channels` to); all paths give the same
bits. Every path sets its triangles up in float32 on the vertices rounded to float32 (:mod:`.setup32`). A linear channel is drawn as its c/Z plane and divided by 1/Z per band
(:func:`.zbuffer_cell.divide_linear` here, :func:`.channel_stores._divide_store` there). The backend sends every set
of channels to :func:`.zbuffer_channels.raster_zbuffer_channels`, which draws them in the block pass's lanes and writes
each in its own dtype per band. Mesh, edge and band conventions: :mod:`._edges`.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._claim import claim_band
from tmrp_ros.core.kernels._edges import BLOCK, _block_ranges, _finish_rows
from tmrp_ros.core.kernels.footprints import _band_footprints
from tmrp_ros.core.kernels.zbuffer_block import BLOCK_SCRATCH_ROWS, FAST_ROWS, _draw_block
from tmrp_ros.core.kernels.zbuffer_cell import CELL_LANES, _cell_general, divide_linear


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

    u, v, z (Hs, Ws) float32 are the vertices rounded to float32 (target pixels, target Z in metres, NaN invalid;
    compute_vertices' out32), the mesh every path draws (:mod:`.setup32`). A full cell is split along the diagonal whose end depths differ least (it follows creases and silhouettes); a
    cell with one invalid corner gives one triangle. A triangle whose vertex depths differ by more than
    ``discontinuity_ratio * z_min`` is not drawn (occlusion shadows stay empty). vals (C, Hs, Ws) float32 are the
    channels, nearest (C,) bool their interpolation. Without channels the cells of a block of BLOCK are set up
    together, one per vector lane, and each cell's triangles drawn together (_draw_block; the same pixels and values
    as _draw_z, in vector passes); with channels every cell goes through _cell_general. Writes chan_out (C, H, W)
    float32 (NaN = empty) and the depth into out_mm (H, W) uint16 mm or out_m (H, W) float32 m, whichever is not
    (0, 0): two arrays, not one of either dtype, so that the kernel is compiled once (the second dtype cost 23 s).
    band_izbuf (threads, >= band_rows, W) float32 is per-thread scratch for one band's 1/Z (0 = empty): it stays in
    the core's cache instead of making a trip through memory. n_threads threads draw the bands, each the next one in
    turn (_claim): the output does not depend on which thread draws a band.
    """
    hs, ws = u.shape
    height, width = chan_out.shape[1], chan_out.shape[2]
    n_ch = vals.shape[0]
    lo, hi = _block_ranges(v, 2)
    ratio = np.float32(discontinuity_ratio)  # the guard is float32 on every path (setup32)
    n_bands = (height + band_rows - 1) // band_rows
    band_izbuf[:] = 0.0  # then _finish_rows clears each band's rows after use
    counter = np.zeros(1, np.int64)
    for _ in prange(n_threads):  # each thread draws the bands it claims (see _claim)
        izbuf = band_izbuf[numba.get_thread_id()]  # type: ignore[attr-defined]
        coef = np.empty((n_ch, 6))
        ti = np.empty((2, 5), np.int64)
        bs = np.empty(BLOCK_SCRATCH_ROWS * BLOCK, np.float32)
        rows = np.empty(8 * FAST_ROWS * BLOCK, np.float32)
        no_mark = np.empty((0, 0), np.float32)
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
                    if n_ch == 0 and width >= CELL_LANES:
                        _draw_block(
                            u, v, z, j, i0, i1 - i0, y0, y1, ratio, bs, rows, vals, nearest, coef, ti, izbuf,
                            chan_out,
                        )  # fmt: skip
                        continue
                    for i in range(i0, i1):
                        _cell_general(
                            u, v, z, j, i, y0, y1, ratio, vals, nearest, coef, ti, izbuf, chan_out, 0
                        )  # fmt: skip
            divide_linear(izbuf, y0, y1, nearest, chan_out, 0)
            _finish_rows(izbuf, y0, y1, out_mm, out_m, chan_out, True)
            _band_footprints(
                samples, quads, chunk_lo, chunk_hi, vals, discontinuity_ratio, y0, y1, chan_out, 0, no_mark, out_mm,
                out_m,
            )  # fmt: skip
