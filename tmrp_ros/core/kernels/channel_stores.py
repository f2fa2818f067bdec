# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The z-buffer's channel outputs: a band's channels divided and stored in their own dtypes while the band is in cache.

:func:`.zbuffer_channels.raster_zbuffer_channels` calls _divide_store at the end of each band: a linear channel's
c/Z divided by 1/Z, a nearest channel's value as it is, then float32 as it is, uint16 or uint8 rounded half up in
float32 steps with the bits of float64 rounding (_round_half_up), 0 where empty or out of range. Conventions:
:mod:`._edges`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._jit import BORROWING

#: Where raster_zbuffer_channels stores a channel (column 0 of its out_slot row; column 1 is the plane's index in
#: that stack): float32 as it is, uint16 or uint8 rounded half up (0 where empty or out of range, as
#: _edges.finish_plane). Any other dtype takes a float32 plane and is converted by the caller.
OUT_FLOAT32 = 0
OUT_UINT16 = 1
OUT_UINT8 = 2


@njit(cache=True, nogil=True, inline='always')
def _round_half_up(x: np.float32) -> np.float32:
    """
    floor(x + 0.5) of a float32 x, exactly, in float32 steps: the float64 floor(float64(x) + 0.5), the same bits.

    x - floor(x) is exact for x >= 0 (Sterbenz), so the result is floor(x) + 1 where that fraction is at least 0.5;
    float32 x + 0.5 would not be exact (0.49999997 + 0.5 rounds to 1.0). For x < 0 the result is <= 0, which is all
    the integer stores read of it; NaN stays NaN and inf inf. Float32 lanes are twice as wide as float64 ones.
    """
    r = np.floor(x)
    return r + np.float32(1.0) if x - r >= np.float32(0.5) else r


@njit(cache=True, nogil=True, inline='always')
def _stored(value: np.float32, iz: np.float32, top: np.float32) -> np.int32:
    """An integer output's value: value rounded half up, 0 where the pixel is empty (iz 0) or it is outside [0, top]."""
    r = _round_half_up(value)
    zero = np.float32(0.0)
    return np.int32(r if (iz > zero) & (r >= zero) & (r <= top) else zero)


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _divide_store(
    izbuf: np.ndarray,
    y0: int,
    y1: int,
    nearest: np.ndarray,
    chan: np.ndarray,
    out_slot: np.ndarray,
    out_f32: np.ndarray,
    out_u16: np.ndarray,
    out_u8: np.ndarray,
) -> None:
    """
    A band's channels into their outputs: c = (c/Z) / (1/Z) for linear ones, as divide_linear, then each in its dtype.

    chan (C, rows, W) float32 holds c/Z (c for nearest channels, and where a footprint wrote: there izbuf is 1.0),
    row 0 = target row y0, as izbuf's; NaN where izbuf is 0. Integers are rounded half up (_round_half_up: float32
    steps with the bits of float64 ones), 0 where empty or out of range (the bits of _edges.finish_plane). One
    branch-free, vectorized pass per row and channel (a nearest channel's own: no division by 1); then izbuf's rows
    are cleared for the thread's next band.
    """
    width = chan.shape[2]
    nan = np.float32(math.nan)
    zero = np.float32(0.0)
    for c in range(chan.shape[0]):
        uc = np.uint64(c)
        kind = out_slot[c, 0]
        uk = np.uint64(out_slot[c, 1])
        linear = not nearest[c]
        top = np.float32(65535.0 if kind == OUT_UINT16 else 255.0)
        for y in range(y0, y1 + 1):
            uy = np.uint64(y)
            ur = np.uint64(y - y0)
            if kind == OUT_FLOAT32:
                if linear:
                    for x in range(width):
                        ux = np.uint64(x)
                        iz = izbuf[ur, ux]
                        out_f32[uk, uy, ux] = chan[uc, ur, ux] / iz if iz > zero else nan
                else:
                    for x in range(width):
                        ux = np.uint64(x)
                        out_f32[uk, uy, ux] = chan[uc, ur, ux] if izbuf[ur, ux] > zero else nan
                continue
            if kind == OUT_UINT16:
                if linear:
                    for x in range(width):
                        ux = np.uint64(x)
                        iz = izbuf[ur, ux]
                        out_u16[uk, uy, ux] = np.uint16(_stored(chan[uc, ur, ux] / iz, iz, top))
                else:
                    for x in range(width):
                        ux = np.uint64(x)
                        out_u16[uk, uy, ux] = np.uint16(_stored(chan[uc, ur, ux], izbuf[ur, ux], top))
                continue
            if linear:
                for x in range(width):
                    ux = np.uint64(x)
                    iz = izbuf[ur, ux]
                    out_u8[uk, uy, ux] = np.uint8(_stored(chan[uc, ur, ux] / iz, iz, top))
            else:
                for x in range(width):
                    ux = np.uint64(x)
                    out_u8[uk, uy, ux] = np.uint8(_stored(chan[uc, ur, ux], izbuf[ur, ux], top))
    for y in range(y1 - y0 + 1):
        for x in range(width):
            izbuf[np.uint64(y), np.uint64(x)] = 0.0
