# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The quads of the Azure Kinect SDK's CPU depth -> colour rasterizer (:mod:`.k4a`), float32, the SDK's operations.

Quads of the depth raster in raster order (TL, TR, BR, BL); one invalid corner collapses the quad onto the other three
with midpoint substitutes; ``z_max - z_min > 0.04693441759 * z_min`` skips it; the TL->BR diagonal splits it with edge
rules a1 >= 0 (edge I-TL inclusive) and a2 > 0 (edge BR-I exclusive); Z is interpolated affinely in the image, rounded
with +0.5, and written iff the pixel is empty or strictly nearer; custom channels follow, NEAREST or LINEAR.

A block of QUAD_BLOCK quads is drawn in two passes. The first, a loop over the quads that vectorizes
(_quad_slots), computes each quad's corners, substitutes and box, and for a box of at most 2 x 2 pixels (most quads
at the SDK's sizes) the Z and the edge test of its four pixels. The second goes through the quads in the SDK's order
and applies the four pixels without branches (_k4a_quads_z: the SDK's write rule as a minimum of keys, _nearer). A
larger box is drawn pixel by pixel, and so is every quad of a block that the raster marks each (quads taller than the
first pass's boxes, k4a.EACH_ROWS). The same float32 operations in the same order: the same bits. With custom
channels the same passes carry the slots' weights and values: :mod:`.k4a_channels`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tmrp_ros.core.kernels._jit import BORROWING

F32 = np.float32
_RATIO = np.float32(0.04693441759)
#: Quads per block of a quad row whose target row range is checked against a band at once (as the z-buffer's BLOCK).
QUAD_BLOCK = 16
NEAREST = 0
LINEAR = 1
#: A quad's pixel rows narrower than this are drawn with branches (cheaper for a few pixels), wider ones branch-free.
NARROW = 4


@njit(cache=True, nogil=True, inline='always')
def _area(ax: np.float32, ay: np.float32, bx: np.float32, by: np.float32, cx: np.float32, cy: np.float32) -> np.float32:
    """The SDK's A(a, b, c) = (c_y - a_y)(b_x - a_x) - (c_x - a_x)(b_y - a_y), float32."""
    area: np.float32 = (cy - ay) * (bx - ax) - (cx - ax) * (by - ay)
    return area


@njit(cache=True, nogil=True, inline='always')
def _quad_corners(
    u: np.ndarray, v: np.ndarray, z: np.ndarray, valid: np.ndarray, j: int, i: int
) -> tuple[np.int64, bool, bool, bool, bool, tuple[np.float32, ...]]:
    """
    (valid corners, their flags TL, TR, BR, BL, x y z of the four corners) of quad (j, i), i, j >= 1.

    Corners: TL (i-1, j-1), TR (i, j-1), BR (i, j), BL (i-1, j). With three valid corners they are the SDK's
    midpoint substitutes (_substitute); with fewer the values mean nothing.
    """
    k0 = valid[j - 1, i - 1]
    k1 = valid[j - 1, i]
    k2 = valid[j, i]
    k3 = valid[j, i - 1]
    n_ok = np.int64(k0) + np.int64(k1) + np.int64(k2) + np.int64(k3)
    x0, y0, z0 = u[j - 1, i - 1], v[j - 1, i - 1], z[j - 1, i - 1]
    x1, y1, z1 = u[j - 1, i], v[j - 1, i], z[j - 1, i]
    x2, y2, z2 = u[j, i], v[j, i], z[j, i]
    x3, y3, z3 = u[j, i - 1], v[j, i - 1], z[j, i - 1]
    if n_ok == 3:
        x0, y0, z0, x1, y1, z1, x2, y2, z2, x3, y3, z3 = _substitute(
            k0, k1, k2, x0, y0, z0, x1, y1, z1, x2, y2, z2, x3, y3, z3
        )
    return n_ok, k0, k1, k2, k3, (x0, y0, z0, x1, y1, z1, x2, y2, z2, x3, y3, z3)


@njit(cache=True, nogil=True, inline='always')
def _fmin(a: np.float32, b: np.float32) -> np.float32:
    """min(a, b) as a select (numba's min stays a call)."""
    return b if b < a else a


@njit(cache=True, nogil=True, inline='always')
def _fmax(a: np.float32, b: np.float32) -> np.float32:
    """max(a, b) as a select."""
    return b if b > a else a


@njit(cache=True, nogil=True, inline='always')
def _substitute(
    k0: bool, k1: bool, k2: bool,
    x0: np.float32, y0: np.float32, z0: np.float32, x1: np.float32, y1: np.float32, z1: np.float32,
    x2: np.float32, y2: np.float32, z2: np.float32, x3: np.float32, y3: np.float32, z3: np.float32,
) -> tuple[np.float32, np.float32, np.float32, np.float32, np.float32, np.float32,
           np.float32, np.float32, np.float32, np.float32, np.float32, np.float32]:  # fmt: skip
    """The SDK's midpoint substitutes of a quad with one invalid corner (k0..k2 valid flags; else BL is the one)."""
    half = F32(0.5)
    if not k0:  # TL <- mid(TR, BL)
        x0, y0, z0 = (x1 + x3) * half, (y1 + y3) * half, (z1 + z3) * half
    elif not k2:  # BR <- mid(TR, BL)
        x2, y2, z2 = (x1 + x3) * half, (y1 + y3) * half, (z1 + z3) * half
    elif not k1:  # TR <- BR, then BR <- mid(BR, BL)
        x1, y1, z1 = x2, y2, z2
        x2, y2, z2 = (x2 + x3) * half, (y2 + y3) * half, (z2 + z3) * half
    else:  # BL <- BR, then BR <- mid(TR, BR)
        x3, y3, z3 = x2, y2, z2
        x2, y2, z2 = (x1 + x2) * half, (y1 + y2) * half, (z1 + z2) * half
    return x0, y0, z0, x1, y1, z1, x2, y2, z2, x3, y3, z3


@njit(cache=True, nogil=True, inline='always')
def _quad_box(
    x0: np.float32, y0: np.float32, z0: np.float32, x1: np.float32, y1: np.float32, z1: np.float32,
    x2: np.float32, y2: np.float32, z2: np.float32, x3: np.float32, y3: np.float32, z3: np.float32,
    width: float, row0: float, row1: float,
) -> tuple[bool, float, float, float, float]:  # fmt: skip
    """(drawn, fx0, fx1, fy0, fy1): the SDK's depth-range test and the quad's pixel box clipped to [0, width) x [row0, row1)."""
    zmin = _fmin(_fmin(z0, z1), _fmin(z2, z3))
    zmax = _fmax(_fmax(z0, z1), _fmax(z2, z3))
    fx0 = max(float(np.ceil(_fmin(_fmin(x0, x1), _fmin(x2, x3)))), 0.0)
    fx1 = min(float(np.ceil(_fmax(_fmax(x0, x1), _fmax(x2, x3)))), width)
    fy0 = max(float(np.ceil(_fmin(_fmin(y0, y1), _fmin(y2, y3)))), row0)
    fy1 = min(float(np.ceil(_fmax(_fmax(y0, y1), _fmax(y2, y3)))), row1)
    drawn = not (zmax - zmin > _RATIO * zmin) and fx0 < fx1 and fy0 < fy1
    return drawn, fx0, fx1, fy0, fy1


#: The fields of the slots of _k4a_quads_z, in units of QUAD_BLOCK int32: 4 pixel indices, 4 keys (Z, or _MISS), kind,
#: the box's first column and row; for _k4a_quads_ch also the quad's substitute case (0 none, 1 TL, 2 BR, 3 TR, 4 BL
#: invalid; _quad_slots_w).
SLOT_AT = 0
SLOT_KEY = 4
SLOT_KIND = 8
SLOT_X = 9
SLOT_Y = 10
SLOT_CASE = 11
SLOT_FIELDS = 12
_MISS = 0x10001
_NONE = 0
_SMALL = 1
_LARGE = 2


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _k4a_quads_z(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    valid: np.ndarray,
    j: int,
    i0: int,
    i1: int,
    y0: int,
    y1: int,
    width: int,
    slots: np.ndarray,
    out: np.ndarray,
    flat: np.ndarray,
    each: bool,
) -> None:
    """
    Depth only: the quads i0 <= i < i1 of quad row j into target rows y0 <= y < y1, as _k4a_quads draws them.

    Two passes. The first (_quad_slots, a loop over the quads that vectorizes) computes each quad's corners,
    substitutes and box, and for a box of at most 2 x 2 pixels (most quads at the SDK's sizes) the Z and the edge
    test of its four pixels into slots (SLOT_FIELDS * QUAD_BLOCK,) int32. The second applies them in the SDK's quad
    order without branches (a slot that draws nothing writes back what it read) and draws the other quads with
    _draw_quad_z. flat is out as one row (a view). each: draw the quads one by one with _draw_quad_z instead (quads
    larger than the slots, where the set-up pass is wasted work). The same float32 arithmetic in the same order, so
    the same bits.
    """
    if not each:
        _quad_slots(u, v, z, j, i0, i1, y0, y1, width, slots)
    for k in range(i1 - i0):
        if each or slots[SLOT_KIND * QUAD_BLOCK + k] == _LARGE:  # one call site: inlined once
            _draw_quad_z(u, v, z, valid, j, i0 + k, y0, y1, width, out)
            continue
        for q in range(4):
            kq = np.uint64(k) + np.uint64((SLOT_KEY + q) * QUAD_BLOCK)
            at = np.uint64(slots[kq - np.uint64((SLOT_KEY - SLOT_AT) * QUAD_BLOCK)])
            flat[at] = _nearer(np.int32(flat[at]), slots[kq])


@njit(cache=True, nogil=True, inline='always')
def _nearer(cur: np.int32, key: np.int32) -> np.uint16:
    """
    A pixel's new value, without branches: the SDK's "write Z iff hit and (empty or strictly nearer)".

    It is a minimum of keys: an empty pixel's key is 65536, a hit's its Z, a miss's _MISS (above every pixel's); the
    low 16 bits of the smaller key are the value.
    """
    cur_key = _key_of(cur)
    return np.uint16((key if key < cur_key else cur_key) & np.int32(0xFFFF))


@njit(cache=True, nogil=True, inline='always')
def _key_of(cur: np.int32) -> np.int32:
    """The key of a pixel holding cur (see _nearer): 65536 when empty, else cur."""
    return ((cur + np.int32(0xFFFF)) & np.int32(0xFFFF)) + np.int32(1)


@njit(cache=True, nogil=True, inline='always')
def _weights(
    corners: tuple[np.float32, ...], px: np.float32, py: np.float32
) -> tuple[np.float32, np.float32, np.float32, bool]:
    """
    (s, a1, a2, below) of pixel (px, py) in a quad, as the SDK computes them.

    corners: x, y, z of TL, TR, BR, BL (substituted). s is the area towards the TL->BR diagonal, below whether the
    pixel is in the BL triangle (I = BL, else I = TR), a1 and a2 those towards the edges I-TL and BR-I; all three
    with the sign of s taken off.
    """
    tlx, tly, _, trx, try_, _, brx, bry, _, blx, bly, _ = corners
    zero = F32(0.0)
    s = _area(tlx, tly, brx, bry, px, py)
    below = s >= zero  # the BL triangle on and below the diagonal, else TR
    ix = blx if below else trx
    iy = bly if below else try_
    a1 = _area(ix, iy, tlx, tly, px, py)
    a2 = _area(brx, bry, ix, iy, px, py)
    flip = s < zero  # as the SDK: the sign of s, not "not below" (which a NaN would flip)
    return (-s if flip else s), (-a1 if flip else a1), (-a2 if flip else a2), below


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _slot(
    corners: tuple[np.float32, ...], px: np.float32, py: np.float32, inside: bool
) -> tuple[np.int32, np.float32, np.float32, np.float32, bool]:
    """
    A pixel's key and weights: (Z in mm, or _MISS, then _weights' s, a1, a2, below) of pixel (px, py) of a quad.

    The key is Z as the SDK computes it where inside and the SDK's edge test hold, else _MISS. corners: x, y, z of TL,
    TR, BR, BL (substituted).
    """
    zero = F32(0.0)
    s, a1, a2, below = _weights(corners, px, py)
    tlz, trz, brz, blz = corners[2], corners[5], corners[8], corners[11]
    iz = blz if below else trz
    wsum = a1 + s + a2
    q = (a1 * brz + s * iz + a2 * tlz) / wsum
    zz = q if wsum != zero else zero
    z16 = np.int32(np.uint16(zz + F32(0.5)))
    return (z16 if inside & (a1 >= zero) & (a2 > zero) else np.int32(_MISS)), s, a1, a2, below


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _quad_slots(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i0: int,
    i1: int,
    y0: int,
    y1: int,
    width: int,
    slots: np.ndarray,
) -> int:
    """
    The first pass of _k4a_quads_z, without branches; returns the number of quads i1 - i0 (see _slot_lanes).

    A call, not inlined: compiled once (inlined into its caller, method k4a compiled in 37 s instead of 23 s at the
    time), at the same speed.
    """
    return _slot_lanes(u, v, z, j, i0, i1, y0, y1, width, slots, slots[:0], False)


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _quad_slots_w(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i0: int,
    i1: int,
    y0: int,
    y1: int,
    width: int,
    slots: np.ndarray,
    wts: np.ndarray,
) -> int:
    """
    _quad_slots for _k4a_quads_ch: also each quad's substitute case (SLOT_CASE) and its slots' weights.

    wts (4 * 4 * QUAD_BLOCK,) float32: slot q's s, a1, a2 and below (1 or 0) at (4 * q + field) * QUAD_BLOCK + quad.
    """
    return _slot_lanes(u, v, z, j, i0, i1, y0, y1, width, slots, wts, True)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _slot_lanes(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i0: int,
    i1: int,
    y0: int,
    y1: int,
    width: int,
    slots: np.ndarray,
    wts: np.ndarray,
    with_weights: bool,
) -> int:
    """
    The quads' first pass: corners, substitutes, box, and the Z and edge test of a small box's four pixels (slots).

    Inlined into _quad_slots and _quad_slots_w, so that with_weights is a constant in each (the depth-only loop stores
    no weights). A vertex is valid iff its z > 0 (k4a_vertices writes 0 for the invalid ones and a Z > 0 for the
    valid), so that the loop reads three arrays (each one more stream for the vectorizer's alias checks).
    """
    half = F32(0.5)
    zero = F32(0.0)
    one = F32(1.0)
    two = F32(2.0)
    fw = F32(width)
    fy_lo = F32(y0)
    fy_hi = F32(y1)
    w32 = np.int32(width)
    # pixels of this band that the slots outside a small quad's box read and write back: one per slot, so that
    # their reads need not wait for each other's writes
    row = y0 * width
    parked = (
        np.int32(row),
        np.int32(row + min(1, width - 1)),
        np.int32(row + min(2, width - 1)),
        np.int32(row + min(3, width - 1)),
    )
    ja = np.uint64(j - 1)
    jb = np.uint64(j)
    n = i1 - i0
    for kk in range(n):
        k = np.uint64(kk)  # unsigned indices: no wraparound selects, so that the loop vectorizes
        ib = np.uint64(i0) + k
        ia = ib - np.uint64(1)
        # corners: 0 TL (i-1, j-1), 1 TR (i, j-1), 2 BR (i, j), 3 BL (i-1, j); the invalid ones hold 0
        x0, y0c, z0 = u[ja, ia], v[ja, ia], z[ja, ia]
        x1, y1c, z1 = u[ja, ib], v[ja, ib], z[ja, ib]
        x2, y2c, z2 = u[jb, ib], v[jb, ib], z[jb, ib]
        x3, y3c, z3 = u[jb, ia], v[jb, ia], z[jb, ia]
        k0 = z0 > zero
        k1 = z1 > zero
        k2 = z2 > zero
        k3 = z3 > zero
        n_ok = np.int32(k0) + np.int32(k1) + np.int32(k2) + np.int32(k3)
        # _substitute's cases as selects: TL <- mid(TR, BL); BR <- mid(TR, BL); TR <- BR, BR <- mid(BR, BL);
        # BL <- BR, BR <- mid(TR, BR)
        three = n_ok == 3
        s_tl = three & (not k0)
        s_br = three & k0 & (not k2)
        s_tr = three & k0 & k2 & (not k1)
        s_bl = three & k0 & k1 & k2
        mx, my, mz = (x1 + x3) * half, (y1c + y3c) * half, (z1 + z3) * half
        bx = mx if s_br else ((x2 + x3) * half if s_tr else ((x1 + x2) * half if s_bl else x2))
        by = my if s_br else ((y2c + y3c) * half if s_tr else ((y1c + y2c) * half if s_bl else y2c))
        bz = mz if s_br else ((z2 + z3) * half if s_tr else ((z1 + z2) * half if s_bl else z2))
        x0, y0c, z0 = (mx if s_tl else x0), (my if s_tl else y0c), (mz if s_tl else z0)
        x1, y1c, z1 = (x2 if s_tr else x1), (y2c if s_tr else y1c), (z2 if s_tr else z1)
        x3, y3c, z3 = (x2 if s_bl else x3), (y2c if s_bl else y3c), (z2 if s_bl else z3)
        x2, y2c, z2 = bx, by, bz
        # _quad_box in float32 (the same values: integers, and comparisons of the same floats)
        zmin = _fmin(_fmin(z0, z1), _fmin(z2, z3))
        zmax = _fmax(_fmax(z0, z1), _fmax(z2, z3))
        fx0 = max(np.ceil(_fmin(_fmin(x0, x1), _fmin(x2, x3))), zero)
        fx1 = min(np.ceil(_fmax(_fmax(x0, x1), _fmax(x2, x3))), fw)
        fy0 = max(np.ceil(_fmin(_fmin(y0c, y1c), _fmin(y2c, y3c))), fy_lo)
        fy1 = min(np.ceil(_fmax(_fmax(y0c, y1c), _fmax(y2c, y3c))), fy_hi)
        drawn = (n_ok >= 3) & (not (zmax - zmin > _RATIO * zmin)) & (fx0 < fx1) & (fy0 < fy1)
        wide = fx1 - fx0 > one
        tall = fy1 - fy0 > one
        small = drawn & (not (fx1 - fx0 > two)) & (not (fy1 - fy0 > two))
        xb = fx0 + one if wide else fx0
        yb = fy0 + one if tall else fy0
        slots[SLOT_KIND * QUAD_BLOCK + k] = _SMALL if small else (_LARGE if drawn else _NONE)
        slots[SLOT_X * QUAD_BLOCK + k] = np.int32(fx0) if small else np.int32(0)
        slots[SLOT_Y * QUAD_BLOCK + k] = np.int32(fy0) if small else np.int32(0)
        at = np.int32(fy0) * w32 + np.int32(fx0)
        corners = (x0, y0c, z0, x1, y1c, z1, x2, y2c, z2, x3, y3c, z3)
        slots[SLOT_AT * QUAD_BLOCK + k] = at if small else parked[0]
        slots[(SLOT_AT + 1) * QUAD_BLOCK + k] = at + np.int32(1) if small & wide else parked[1]
        slots[(SLOT_AT + 2) * QUAD_BLOCK + k] = at + w32 if small & tall else parked[2]
        slots[(SLOT_AT + 3) * QUAD_BLOCK + k] = at + w32 + np.int32(1) if small & wide & tall else parked[3]
        w0 = _slot(corners, fx0, fy0, small)
        w1 = _slot(corners, xb, fy0, small & wide)
        w2 = _slot(corners, fx0, yb, small & tall)
        w3 = _slot(corners, xb, yb, small & wide & tall)
        slots[SLOT_KEY * QUAD_BLOCK + k] = w0[0]
        slots[(SLOT_KEY + 1) * QUAD_BLOCK + k] = w1[0]
        slots[(SLOT_KEY + 2) * QUAD_BLOCK + k] = w2[0]
        slots[(SLOT_KEY + 3) * QUAD_BLOCK + k] = w3[0]
        if with_weights:
            slots[SLOT_CASE * QUAD_BLOCK + k] = (
                np.int32(1)
                if s_tl
                else (np.int32(2) if s_br else (np.int32(3) if s_tr else np.int32(4 if s_bl else 0)))
            )
            _store_weights(wts, k, np.uint64(0), w0[1], w0[2], w0[3], w0[4])
            _store_weights(wts, k, np.uint64(1), w1[1], w1[2], w1[3], w1[4])
            _store_weights(wts, k, np.uint64(2), w2[1], w2[2], w2[3], w2[4])
            _store_weights(wts, k, np.uint64(3), w3[1], w3[2], w3[3], w3[4])
    return n


@njit(cache=True, nogil=True, inline='always')
def _store_weights(
    wts: np.ndarray, k: np.uint64, q: np.uint64, s: np.float32, a1: np.float32, a2: np.float32, below: bool
) -> None:
    """Slot q of quad k's weights into wts (see _quad_slots_w)."""
    at = q * np.uint64(4 * QUAD_BLOCK) + k
    wts[at] = s
    wts[at + np.uint64(QUAD_BLOCK)] = a1
    wts[at + np.uint64(2 * QUAD_BLOCK)] = a2
    wts[at + np.uint64(3 * QUAD_BLOCK)] = F32(1.0) if below else F32(0.0)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _draw_quad_z(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    valid: np.ndarray,
    j: int,
    i: int,
    y0: int,
    y1: int,
    width: int,
    out: np.ndarray,
) -> None:
    """
    Depth only: quad (j, i) into target rows y0 <= y < y1, as _k4a_quads draws it.

    The quads of _k4a_quads_z whose box is larger than 2 x 2 pixels. The corners in scalars; a quad at least NARROW
    pixels wide has each pixel row drawn as a branch-free loop (a pixel keeps its value unless the SDK's test writes
    it), so that the row loop vectorizes. (The row loop of _slot and _nearer vectorizes 16 wide, so that the rows of
    #1's and #2's quads, 5-8 pixels, never reached its vector body: k4a at #1 took 1.3x as long.)
    """
    n_ok, _, _, _, _, corners = _quad_corners(u, v, z, valid, j, i)
    if n_ok < 3:
        return
    x0, y0c, z0, x1, y1c, z1, x2, y2c, z2, x3, y3c, z3 = corners
    drawn, fx0, fx1, fy0, fy1 = _quad_box(
        x0, y0c, z0, x1, y1c, z1, x2, y2c, z2, x3, y3c, z3, float(width), float(y0), float(y1)
    )
    if not drawn:
        return
    half = F32(0.5)
    zero = F32(0.0)
    ix0 = np.int64(fx0)
    ix1 = np.int64(fx1)
    if ix1 - ix0 < NARROW:
        for y in range(np.int64(fy0), np.int64(fy1)):
            py = F32(y)
            for x in range(ix0, ix1):
                px = F32(x)
                s = _area(x0, y0c, x2, y2c, px, py)
                below = s >= zero
                ix = x3 if below else x1
                iy = y3c if below else y1c
                iz = z3 if below else z1
                a1 = _area(ix, iy, x0, y0c, px, py)
                a2 = _area(x2, y2c, ix, iy, px, py)
                if s < zero:  # as the SDK: the sign of s, not "not below" (which a NaN would flip)
                    s = -s
                    a1 = -a1
                    a2 = -a2
                if not (a1 >= zero and a2 > zero):
                    continue
                wsum = a1 + s + a2
                zz = (a1 * z2 + s * iz + a2 * z0) / wsum if wsum != zero else zero
                z16 = np.uint16(zz + half)
                cur = out[y, x]
                if cur == 0 or z16 < cur:
                    out[y, x] = z16
        return
    for y in range(np.int64(fy0), np.int64(fy1)):
        py = F32(y)
        uy = np.uint64(y)
        for x in range(ix0, ix1):
            px = F32(np.int32(x))  # through int32: see the kernels package
            s = _area(x0, y0c, x2, y2c, px, py)
            below = s >= zero  # the BL triangle on and below the diagonal, else TR
            ix = x3 if below else x1
            iy = y3c if below else y1c
            iz = z3 if below else z1
            a1 = _area(ix, iy, x0, y0c, px, py)
            a2 = _area(x2, y2c, ix, iy, px, py)
            flip = s < zero
            s = -s if flip else s
            a1 = -a1 if flip else a1
            a2 = -a2 if flip else a2
            wsum = a1 + s + a2
            q = (a1 * z2 + s * iz + a2 * z0) / wsum
            zz = q if wsum != zero else zero
            z16 = np.uint16(zz + half)
            ux = np.uint64(x)
            cur = out[uy, ux]
            hit = (a1 >= zero) & (a2 > zero) & ((cur == 0) | (z16 < cur))
            out[uy, ux] = z16 if hit else cur
