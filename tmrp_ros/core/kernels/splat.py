# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The splat: one point per source pixel into the target with a z-buffer, as depth_image_proc's register node.

Each valid vertex is rounded to its nearest target pixel and kept where it is the nearest; bands as in
:mod:`._edges`.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._claim import claim_band
from tmrp_ros.core.kernels._edges import BLOCK, _block_ranges, _finish_rows


# ---------------------------------------------------------------------------------------------------------- splat
@njit(cache=True, nogil=True, parallel=True)
def raster_splat(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    vals: np.ndarray,
    band_rows: int,
    n_threads: int,
    band_izbuf: np.ndarray,
    chan_out: np.ndarray,
    out_mm: np.ndarray,
    out_m: np.ndarray,
) -> None:
    """
    One point per source pixel, rounded to the nearest target pixel, strict z-test (depth_image_proc's register).

    Channels (C, Hs, Ws) float32 are copied from the winning source pixel into chan_out (C, H, W). band_izbuf as
    for raster_zbuffer.
    """
    hs, ws = u.shape
    height, width = chan_out.shape[1], chan_out.shape[2]
    n_ch = vals.shape[0]
    lo, hi = _block_ranges(v, 1)
    n_bands = (height + band_rows - 1) // band_rows
    band_izbuf[:] = 0.0  # then _finish_rows clears each band's rows after use
    counter = np.zeros(1, np.int64)
    for _ in prange(n_threads):  # each thread draws the bands it claims (see _claim)
        izbuf = band_izbuf[numba.get_thread_id()]  # type: ignore[attr-defined]
        while True:
            y0, y1 = claim_band(counter, n_bands, band_rows, height)
            if y0 < 0:
                break
            for j in range(hs):
                for blk in range(lo.shape[1]):
                    if hi[j, blk] < y0 - 0.5 or lo[j, blk] >= y1 + 0.5:
                        continue
                    for i in range(blk * BLOCK, min(ws, (blk + 1) * BLOCK)):
                        uu = u[j, i]
                        if math.isnan(uu):
                            continue
                        fx = math.floor(uu + 0.5)
                        fy = math.floor(v[j, i] + 0.5)
                        if fx < 0.0 or fx > width - 1.0 or fy < y0 or fy > y1:
                            continue
                        x = int(fx)
                        y = int(fy)
                        iz = np.float32(1.0 / z[j, i])
                        if iz > izbuf[y - y0, x]:
                            izbuf[y - y0, x] = iz
                            for c in range(n_ch):
                                chan_out[c, y, x] = vals[c, j, i]
            _finish_rows(izbuf, y0, y1, out_mm, out_m, chan_out, True)
