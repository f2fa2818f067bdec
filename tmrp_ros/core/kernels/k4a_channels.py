# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The Azure Kinect SDK's quads with custom channels (:mod:`.k4a_quads` has the quads, their first pass and Z).

A block of QUAD_BLOCK quads takes three passes. The first two vectorize over the quads: _quad_slots_w (the depth-only
first pass, also storing each small box's pixel weights and the quad's substitute case), then per channel
_quad_values (each such pixel's NEAREST or LINEAR value, the corner channels substituted as the SDK does). The third
goes through the quads in the SDK's order: a small box's four pixels take Z as _k4a_quads_z and, where Z is written,
their precomputed values, without branches; a larger box is drawn pixel by pixel with its corner channels
(_draw_quad_ch), as is every quad of a block that the raster marks each. The same float32 operations in the same
order as the SDK: the same bits (tested against the one-by-one path).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels.k4a_quads import (
    _LARGE,
    _NONE,
    F32,
    LINEAR,
    NEAREST,
    QUAD_BLOCK,
    SLOT_AT,
    SLOT_CASE,
    SLOT_KEY,
    SLOT_KIND,
    _key_of,
    _quad_box,
    _quad_corners,
    _quad_slots_w,
    _slot,
)

#: A large quad whose box has at most this many pixels computes the channels of every pixel of it and stores back
#: those it does not write; a larger one returns after a pixel's Z when it is not written. At the Azure Kinect size
#: (large boxes of 6 pixels on average) the write test's mispredicts cost more than the work; at #1 (boxes of about
#: 40) computing every pixel measured 1.08-1.09x the kernel's time.
BRANCH_FREE_BOX = 16.0


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _k4a_quads_ch(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    valid: np.ndarray,
    custom: np.ndarray,
    modes: np.ndarray,
    j: int,
    i0: int,
    i1: int,
    y0: int,
    y1: int,
    width: int,
    n_ch: int,
    qc: np.ndarray,
    slots: np.ndarray,
    wts: np.ndarray,
    vals: np.ndarray,
    flat: np.ndarray,
    custom_flat: np.ndarray,
    each: bool,
) -> None:
    """
    With channels: the quads i0 <= i < i1 of quad row j, in the SDK's order, drawn into target rows y0 <= y < y1.

    The first passes vectorize over the quads: _quad_slots_w (_k4a_quads_z's first pass, with each slot's weights
    into wts), then per channel _quad_values (each slot's value into vals (C * 4 * QUAD_BLOCK,) float32). The last
    applies the slots in the SDK's order: Z as _k4a_quads_z, and a written pixel takes its slot's values. A larger
    box is drawn pixel by pixel with its corner channels (_quad_channels into qc (max(C, 1), 4) float32,
    _draw_quad_ch). flat is the depth out (H * W,) uint16 and custom_flat custom_out (C, H * W), both views. each:
    draw the quads one by one with _draw_quad_ch, without the first passes.
    """
    if not each:
        _quad_slots_w(u, v, z, j, i0, i1, y0, y1, width, slots, wts)
        for c in range(n_ch):
            _quad_values(custom, modes[c] == LINEAR, c, j, i0, i1 - i0, slots, wts, vals)
    for k in range(i1 - i0):
        kind = _LARGE if each else slots[SLOT_KIND * QUAD_BLOCK + k]
        if kind == _NONE:
            continue
        if kind == _LARGE:
            i = i0 + k
            n_ok, k0, k1, k2, k3, corners = _quad_corners(u, v, z, valid, j, i)
            if n_ok < 3:
                continue
            _quad_channels(custom, modes, j, i, n_ch, n_ok, k0, k1, k2, k3, qc)
            _draw_quad_ch(corners, y0, y1, width, qc, modes, n_ch, flat, custom_flat)
            continue
        for q in range(4):
            # a slot outside the box has key _MISS: the pixel it computes (beyond the box) is never written
            kq = np.uint64(k) + np.uint64((SLOT_KEY + q) * QUAD_BLOCK)
            at = np.uint64(slots[kq - np.uint64((SLOT_KEY - SLOT_AT) * QUAD_BLOCK)])
            key = slots[kq]
            cur_key = _key_of(np.int32(flat[at]))
            write = key < cur_key
            flat[at] = np.uint16((key if write else cur_key) & np.int32(0xFFFF))
            for c in range(n_ch):  # without a branch: a pixel not written gets back what it held
                cu = np.uint64(c)
                old = custom_flat[cu, at]
                custom_flat[cu, at] = vals[np.uint64((4 * c + q) * QUAD_BLOCK + k)] if write else old


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _quad_values(
    custom: np.ndarray,
    linear: bool,
    c: int,
    j: int,
    i0: int,
    n: int,
    slots: np.ndarray,
    wts: np.ndarray,
    vals: np.ndarray,
) -> None:
    """
    Channel c's value at each slot of the quads i0 <= i < i0 + n of quad row j, as _draw_pixel computes it.

    The corner channels with the SDK's substitutes (_quad_channels, by the case _quad_slots_w stored) and the slot's
    weights (wts) give the NEAREST or (linear) the LINEAR value, into vals at (4 * c + slot) * QUAD_BLOCK + quad.
    Branch-free over the quads, so that the loop vectorizes; a slot that draws nothing gets a value nobody reads.
    """
    cu = np.uint64(c)
    ja = np.uint64(j - 1)
    jb = np.uint64(j)
    zero = F32(0.0)
    for kk in range(n):
        k = np.uint64(kk)
        ib = np.uint64(i0) + k
        ia = ib - np.uint64(1)
        q0, q1, q2, q3 = custom[cu, ja, ia], custom[cu, ja, ib], custom[cu, jb, ib], custom[cu, jb, ia]
        case = slots[np.uint64(SLOT_CASE * QUAD_BLOCK) + k]
        # the substitutes (_quad_channels): 1 TL <- mid(TR, BL); 2 BR <- mid(TR, BL); 3 TR <- BR, BR <- mid(BR, BL);
        # 4 BL <- BR, BR <- mid(TR, BR) (NEAREST: the corner _quad_channels copies)
        h13 = _half_floor(q1, q3)
        n0 = (h13 if linear else q2) if case == 1 else q0
        n2 = (
            (h13 if linear else q0)
            if case == 2
            else (
                (_half_floor(q2, q3) if linear else q3)
                if case == 3
                else ((_half_floor(q1, q2) if linear else q1) if case == 4 else q2)
            )
        )
        n1 = q2 if case == 3 else q1
        n3 = q2 if case == 4 else q3
        for q in range(4):
            at = np.uint64(4 * q * QUAD_BLOCK) + k
            s = wts[at]
            a1 = wts[at + np.uint64(QUAD_BLOCK)]
            a2 = wts[at + np.uint64(2 * QUAD_BLOCK)]
            qi = n3 if wts[at + np.uint64(3 * QUAD_BLOCK)] != zero else n1
            lin = _linear_value(s, a1, a2, n0, n2, qi)
            vals[np.uint64((4 * c + q) * QUAD_BLOCK) + k] = lin if linear else _nearest_value(s, a1, a2, n0, n2, qi)


@njit(cache=True, nogil=True, inline='always')
def _half_floor(a: np.float32, b: np.float32) -> np.float32:
    """float32(math.floor((a + b) / 2)), the SDK's LINEAR midpoint as _quad_channels computes it (a + b in float32)."""
    fl = np.floor(np.float64(a + b) / 2.0)
    ok = (fl >= -9.223372036854775808e18) & (fl < 9.223372036854775808e18)
    return np.float32(fl) if ok else np.float32(-9.223372036854775808e18)


@njit(cache=True, nogil=True, inline='always')
def _draw_quad_ch(
    corners: tuple[np.float32, ...],
    y0: int,
    y1: int,
    width: int,
    qc: np.ndarray,
    modes: np.ndarray,
    n_ch: int,
    flat: np.ndarray,
    custom_flat: np.ndarray,
) -> None:
    """Every pixel of a quad's box (corners substituted, its channels in qc) clipped to rows y0 <= y < y1, if drawn."""
    x0, y0c, z0, x1, y1c, z1, x2, y2c, z2, x3, y3c, z3 = corners
    drawn, fx0, fx1, fy0, fy1 = _quad_box(
        x0, y0c, z0, x1, y1c, z1, x2, y2c, z2, x3, y3c, z3, float(width), float(y0), float(y1)
    )
    if not drawn:
        return
    branch_free = (fx1 - fx0) * (fy1 - fy0) <= BRANCH_FREE_BOX
    for y in range(np.int64(fy0), np.int64(fy1)):
        py = F32(y)
        for x in range(np.int64(fx0), np.int64(fx1)):
            px = F32(x)
            at = np.uint64(y * width + x)
            _draw_pixel(_slot(corners, px, py, True), at, qc, modes, n_ch, flat, custom_flat, branch_free)


@njit(cache=True, nogil=True, inline='always')
def _draw_pixel(
    slot: tuple[np.int32, np.float32, np.float32, np.float32, bool],
    at: np.uint64,
    qc: np.ndarray,
    modes: np.ndarray,
    n_ch: int,
    flat: np.ndarray,
    custom_flat: np.ndarray,
    branch_free: bool,
) -> None:
    """
    Pixel at (flat index) of a large quad: Z and the channels, as the SDK; slot is the pixel's _slot (key, weights).

    The quad's corner channels are in qc. branch_free: compute the channels of a pixel that is not written too, and
    store back what it held (see BRANCH_FREE_BOX); else return after its Z.
    """
    key, s, a1, a2, below = slot
    cur = np.int32(flat[at])
    cur_key = _key_of(cur)
    write = key < cur_key
    flat[at] = np.uint16((key if write else cur_key) & np.int32(0xFFFF))
    if not (write or branch_free):
        return
    for c in range(n_ch):  # a pixel not written gets back what it held
        cu = np.uint64(c)
        q0 = qc[cu, 0]
        q2 = qc[cu, 2]
        qi = qc[cu, 3] if below else qc[cu, 1]
        near = modes[cu] == NEAREST
        val = _nearest_value(s, a1, a2, q0, q2, qi) if near else _linear_value(s, a1, a2, q0, q2, qi)
        if branch_free:
            old = custom_flat[cu, at]
            custom_flat[cu, at] = val if write else old
        else:
            custom_flat[cu, at] = val


@njit(cache=True, nogil=True, inline='always')
def _nearest_value(
    s: np.float32, a1: np.float32, a2: np.float32, q0: np.float32, q2: np.float32, qi: np.float32
) -> np.float32:
    """A NEAREST channel at a pixel of weights s, a1, a2 (_weights), corner values TL q0, BR q2, I qi: the SDK's test."""
    return (q2 if a1 > a2 else q0) if a1 > s else (qi if s > a2 else q0)


@njit(cache=True, nogil=True, inline='always')
def _linear_value(
    s: np.float32, a1: np.float32, a2: np.float32, q0: np.float32, q2: np.float32, qi: np.float32
) -> np.float32:
    """A LINEAR channel at that pixel (see _nearest_value): the weighted mean + 0.5, floored as the SDK's cast."""
    wsum = a1 + s + a2
    zero = F32(0.0)
    lin = (a1 * q2 + s * qi + a2 * q0) / wsum
    return _floor_as_int64((lin if wsum != zero else zero) + F32(0.5))


@njit(cache=True, nogil=True, inline='always')
def _floor_as_int64(x: np.float32) -> np.float32:
    """
    float32(int64(floor(x))) as x86 computes it (math.floor's value, as the SDK's cast), without the conversions.

    The conversion of NaN, an infinity or a value beyond the int64 range gives int64's minimum there.
    """
    fl = np.floor(x)
    return fl if (fl >= F32(-9.223372e18)) & (fl < F32(9.223372e18)) else F32(-9.223372e18)


@njit(cache=True, nogil=True, inline='always')
def _quad_channels(
    custom: np.ndarray,
    modes: np.ndarray,
    j: int,
    i: int,
    n_ch: int,
    n_ok: np.int64,
    k0: bool,
    k1: bool,
    k2: bool,
    k3: bool,
    qc: np.ndarray,
) -> None:
    """
    The channel values of quad (j, i)'s corners TL, TR, BR, BL into qc (max(C, 1), 4), with the SDK's substitutes.

    An invalid corner's entry keeps a stale value that the substitutions never read.
    """
    for c in range(n_ch):
        if k0:
            qc[c, 0] = custom[c, j - 1, i - 1]
        if k1:
            qc[c, 1] = custom[c, j - 1, i]
        if k2:
            qc[c, 2] = custom[c, j, i]
        if k3:
            qc[c, 3] = custom[c, j, i - 1]
    if n_ok != 3:
        return
    if not k0:  # TL <- mid(TR, BL)
        for c in range(n_ch):
            qc[c, 0] = qc[c, 2] if modes[c] == NEAREST else math.floor((qc[c, 1] + qc[c, 3]) / 2)
    elif not k2:  # BR <- mid(TR, BL)
        for c in range(n_ch):
            qc[c, 2] = qc[c, 0] if modes[c] == NEAREST else math.floor((qc[c, 1] + qc[c, 3]) / 2)
    elif not k1:  # TR <- BR, then BR <- mid(BR, BL)
        for c in range(n_ch):
            qc[c, 1] = qc[c, 2]
            if modes[c] == NEAREST:
                qc[c, 2] = qc[c, 3]
            else:
                qc[c, 2] = math.floor((qc[c, 2] + qc[c, 3]) / 2)
    else:  # BL <- BR, then BR <- mid(TR, BR)
        for c in range(n_ch):
            qc[c, 3] = qc[c, 2]
            if modes[c] == NEAREST:
                qc[c, 2] = qc[c, 1]
            else:
                qc[c, 2] = math.floor((qc[c, 1] + qc[c, 2]) / 2)
