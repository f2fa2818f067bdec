# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
numba kernels of the Azure Kinect SDK's CPU depth -> colour registration, float32 throughout.

From the description in shared/docs/azure-kinect.md §4 (the SDK's rgbz.c, MIT, not copied): vertices carry the
colour-frame Z in mm; quads of the depth raster in raster order (TL, TR, BR, BL), one invalid corner collapses the
quad onto the other three with midpoint substitutes, ``z_max - z_min > 0.04693441759 * z_min`` skips the quad, the
TL->BR diagonal splits it with edge rules a1 >= 0 (edge I-TL inclusive) and a2 > 0 (edge BR-I exclusive), Z is
interpolated affinely in the image, rounded with +0.5, and written iff the pixel is empty or strictly nearer.
Custom channels (8/16 bit) follow with NEAREST or LINEAR. Rows of the colour image are cut into bands, one thread
each; within a band quads keep the SDK's order, so ties resolve as the SDK resolves them. Without custom channels a
block of quads is set up in a vectorized pass (corners, substitutes, box, and the Z and edge test of the four pixels
of a box of at most 2 x 2, which most quads have), then drawn in order without branches (_k4a_quads_z); with channels
the corners are scalars and the pixels keep the SDK's branches; the vertices are computed branch-free. All do the
SDK's float32 operations in its order: the same bits.

intr layout (float32): [cx, cy, fx, fy, k1..k6, codx, cody, p1, p2, metric_radius, rational_6kt].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._jit import BORROWING

F32 = np.float32
_RATIO = np.float32(0.04693441759)
#: Quads per block of a quad row whose target row range is checked against a band at once (as the z-buffer's BLOCK).
QUAD_BLOCK = 16
NEAREST = 0
LINEAR = 1


@njit(cache=True, nogil=True, inline='always')
def _project32s(
    cx: np.float32, cy: np.float32, fx: np.float32, fy: np.float32,
    k1: np.float32, k2: np.float32, k3: np.float32, k4: np.float32, k5: np.float32, k6: np.float32,
    codx: np.float32, cody: np.float32, p1: np.float32, p2: np.float32, mr2: np.float32, rational: bool,
    x: np.float32, y: np.float32,
) -> tuple[np.float32, np.float32, bool]:  # fmt: skip
    """
    SDK projection of a normalized point, float32, from scalars and without branches (so that a loop over it vectorizes).

    mr2 is the squared metric radius; beyond it the point is refused (False, u and v then undefined).
    """
    one = F32(1.0)
    two = F32(2.0)
    xp = x - codx
    yp = y - cody
    xp2 = xp * xp
    yp2 = yp * yp
    xyp = xp * yp
    rs = xp2 + yp2
    rss = rs * rs
    rsc = rss * rs
    a = one + k1 * rs + k2 * rss + k3 * rsc
    b = one + k4 * rs + k5 * rss + k6 * rsc
    q = a / b
    d = q if b != F32(0.0) else a
    cross = xyp if rational else two * xyp
    xd = xp * d + p2 * (rs + two * xp2) + p1 * cross
    yd = yp * d + p1 * (rs + two * yp2) + p2 * cross
    u = fx * (xd + codx) + cx
    v = fy * (yd + cody) + cy
    return u, v, not (rs > mr2)


@njit(cache=True, nogil=True, parallel=True, error_model='numpy')
def k4a_vertices(
    depth_mm: np.ndarray,
    xy_planes: np.ndarray,
    rot: np.ndarray,
    trans_mm: np.ndarray,
    intr: np.ndarray,
    u_out: np.ndarray,
    v_out: np.ndarray,
    z_out: np.ndarray,
    valid_out: np.ndarray,
    extents_out: np.ndarray,
) -> None:
    """
    Depth (H, W) uint16 mm -> colour-image vertices (float32 u, v, colour-frame Z in mm) and validity.

    extents_out (2, H, n_blocks + 1) float32 gets the extents of each row's v (as quad_extents computes them).
    xy_planes (2, H, W) float32: the depth camera's normalized rays (x = NaN: none), as two planes (an interleaved
    (H, W, 2) table makes the vectorized loop gather, ~6x slower).

    Every pixel is computed and the invalid ones (depth 0, no ray, Z <= 0, beyond the metric radius) get 0, with
    selects instead of branches: the row loop vectorizes, and the valid values are the SDK's float32 bits.
    """
    hs, ws = depth_mm.shape
    cx, cy, fx, fy = intr[0], intr[1], intr[2], intr[3]
    k1, k2, k3, k4, k5, k6 = intr[4], intr[5], intr[6], intr[7], intr[8], intr[9]
    codx, cody, p1, p2 = intr[10], intr[11], intr[12], intr[13]
    mr2 = intr[14] * intr[14]
    rational = intr[15] != F32(0.0)
    r00, r01, r02 = rot[0, 0], rot[0, 1], rot[0, 2]
    r10, r11, r12 = rot[1, 0], rot[1, 1], rot[1, 2]
    r20, r21, r22 = rot[2, 0], rot[2, 1], rot[2, 2]
    t0, t1, t2 = trans_mm[0], trans_mm[1], trans_mm[2]
    zero = F32(0.0)
    for j in prange(hs):
        for i in range(ws):
            raw = depth_mm[j, i]
            d = F32(raw)
            x = xy_planes[0, j, i]
            px = x * d
            py = xy_planes[1, j, i] * d
            pz = d
            xc = r00 * px + r01 * py + r02 * pz + t0
            yc = r10 * px + r11 * py + r12 * pz + t1
            zc = r20 * px + r21 * py + r22 * pz + t2
            u, v, inside = _project32s(
                cx, cy, fx, fy, k1, k2, k3, k4, k5, k6, codx, cody, p1, p2, mr2, rational, xc / zc, yc / zc
            )
            has_ray = x == x  # noqa: PLR0124 - not NaN, as a compare (math.isnan is a call)
            ok = (raw != 0) & has_ray & (zc > zero) & inside
            u_out[j, i] = u if ok else zero
            v_out[j, i] = v if ok else zero
            z_out[j, i] = zc if ok else zero
            valid_out[j, i] = ok
        _row_extents(v_out, valid_out, j, extents_out)


@njit(cache=True, nogil=True, inline='always')
def _area(ax: np.float32, ay: np.float32, bx: np.float32, by: np.float32, cx: np.float32, cy: np.float32) -> np.float32:
    """The SDK's A(a, b, c) = (c_y - a_y)(b_x - a_x) - (c_x - a_x)(b_y - a_y), float32."""
    area: np.float32 = (cy - ay) * (bx - ax) - (cx - ax) * (by - ay)
    return area


@njit(cache=True, nogil=True, parallel=True)
def k4a_raster(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    valid: np.ndarray,
    custom: np.ndarray,
    modes: np.ndarray,
    band_rows: int,
    n_threads: int,
    out: np.ndarray,
    custom_out: np.ndarray,
    invalid_custom: np.ndarray,
    extents: np.ndarray,
) -> None:
    """
    The SDK's quad rasterizer into out (H, W) uint16 mm and custom_out (C, H, W) float32 (values before the cast).

    custom (C, Hs, Ws) float32 holds 8/16-bit custom channels, modes (C,) NEAREST or LINEAR, invalid_custom (C,)
    their prefill values; extents (2, Hs, n_blocks + 1) float32 the vertex rows' extents (quad_extents).
    """
    hs, ws = u.shape
    height, width = out.shape
    n_ch = custom.shape[0]
    flat = out.reshape(height * width)
    n_blocks = extents.shape[2] - 1
    n_bands = (height + band_rows - 1) // band_rows
    per = n_bands // n_threads
    for bb in prange(n_bands):
        b = np.int64(bb)
        band = (b % per) * n_threads + b // per if per * n_threads == n_bands else b
        y0 = np.int64(band * band_rows)
        y1 = np.int64(min(height, y0 + band_rows))  # exclusive
        for y in range(y0, y1):
            out[y, :] = 0
            for c in range(n_ch):
                custom_out[c, y, :] = invalid_custom[c]
        qc = np.empty((max(n_ch, 1), 4), np.float32)
        slots = np.empty(SLOT_FIELDS * QUAD_BLOCK, np.int32)
        for j in range(1, hs):
            # the midpoint substitutes stay inside the hull of the original vertices, so a block whose valid
            # vertices miss the band draws nothing in it (quads keep the SDK's order: the culling changes no bit)
            if _extent_misses(extents, j, n_blocks, y0, y1):
                continue
            for blk in range(n_blocks):
                if _extent_misses(extents, j, blk, y0, y1):
                    continue
                i0 = 1 + blk * QUAD_BLOCK
                i1 = min(ws, 1 + (blk + 1) * QUAD_BLOCK)
                if n_ch == 0:
                    _k4a_quads_z(u, v, z, valid, j, i0, i1, y0, y1, width, slots, out, flat)
                else:
                    _k4a_quads(u, v, z, valid, custom, modes, j, i0, i1, y0, y1, width, n_ch, qc, out, custom_out)


def n_quad_blocks(ws: int) -> int:
    """The number of blocks of QUAD_BLOCK quads in a quad row of a source ws pixels wide."""
    return max((ws - 1 + QUAD_BLOCK - 1) // QUAD_BLOCK, 0)


@njit(cache=True, nogil=True, parallel=True)
def quad_extents(v: np.ndarray, valid: np.ndarray, extents_out: np.ndarray) -> None:
    """
    The extents of the target rows of the valid vertices: per vertex row, block of quads, and the whole row.

    extents_out (2, Hs, n_blocks + 1) float32: min and max of the valid v of each vertex row over the vertex columns
    of each block of QUAD_BLOCK quads, and (column n_blocks) over the whole row; inf / -inf where none is valid.

    Block blk holds the quads i = 1 + blk * QUAD_BLOCK ..., whose corners lie in columns blk * QUAD_BLOCK ...
    (blk + 1) * QUAD_BLOCK. k4a_vertices computes the same with the vertices; this is it alone.
    """
    for j in prange(v.shape[0]):
        _row_extents(v, valid, j, extents_out)


@njit(cache=True, nogil=True, inline='always')
def _row_extents(v: np.ndarray, valid: np.ndarray, j: int, extents_out: np.ndarray) -> None:
    """Row j of quad_extents (four running extents a block, four columns apart: their chains overlap)."""
    ws = v.shape[1]
    n_blocks = extents_out.shape[2] - 1
    inf = F32(np.inf)
    row_lo = inf
    row_hi = -inf
    for blk in range(n_blocks):
        c0 = blk * QUAD_BLOCK
        c1 = min(ws, c0 + QUAD_BLOCK + 1)
        lo0, lo1, lo2, lo3 = inf, inf, inf, inf
        hi0, hi1, hi2, hi3 = -inf, -inf, -inf, -inf
        i = c0
        while i + 4 <= c1:
            lo0, hi0 = _extend(v, valid, j, i, lo0, hi0)
            lo1, hi1 = _extend(v, valid, j, i + 1, lo1, hi1)
            lo2, hi2 = _extend(v, valid, j, i + 2, lo2, hi2)
            lo3, hi3 = _extend(v, valid, j, i + 3, lo3, hi3)
            i += 4
        while i < c1:
            lo0, hi0 = _extend(v, valid, j, i, lo0, hi0)
            i += 1
        lo = _fmin(_fmin(lo0, lo1), _fmin(lo2, lo3))
        hi = _fmax(_fmax(hi0, hi1), _fmax(hi2, hi3))
        extents_out[0, j, blk] = lo
        extents_out[1, j, blk] = hi
        row_lo = _fmin(row_lo, lo)
        row_hi = _fmax(row_hi, hi)
    extents_out[0, j, n_blocks] = row_lo
    extents_out[1, j, n_blocks] = row_hi


@njit(cache=True, nogil=True, inline='always')
def _extend(
    v: np.ndarray, valid: np.ndarray, j: int, i: int, lo: np.float32, hi: np.float32
) -> tuple[np.float32, np.float32]:
    """(lo, hi) extended by vertex (j, i) if it is valid (a NaN v extends neither)."""
    vv = v[j, i]
    ok = valid[j, i]
    return (vv if ok & (vv < lo) else lo), (vv if ok & (vv > hi) else hi)


@njit(cache=True, nogil=True, inline='always')
def _extent_misses(extents: np.ndarray, j: int, col: int, y0: int, y1: int) -> bool:
    """Whether the valid vertices of block col (n_blocks: the whole row) of quad row j miss target rows y0 ... y1."""
    lo = _fmin(extents[0, j - 1, col], extents[0, j, col])
    hi = _fmax(extents[1, j - 1, col], extents[1, j, col])
    return bool(hi < y0 - 1 or lo > y1)


@njit(cache=True, nogil=True)
def _k4a_quads(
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
    out: np.ndarray,
    custom_out: np.ndarray,
) -> None:
    """
    The quads i0 <= i < i1 of quad row j, in the SDK's order, drawn into target rows y0 <= y < y1, with channels.

    qc (max(C, 1), 4) float32 is the scratch of the quad's channel values.
    """
    for i in range(i0, i1):
        # corners 0 TL, 1 TR, 2 BR, 3 BL (_quad_corners): x, y, z in scalars, substituted; the channels in qc (an
        # invalid corner's entry keeps a stale value that the substitutions below never read)
        n_ok, k0, k1, k2, k3, corners = _quad_corners(u, v, z, valid, j, i)
        if n_ok < 3:
            continue
        x0, y0c, z0, x1, y1c, z1, x2, y2c, z2, x3, y3c, z3 = corners
        for c in range(n_ch):
            if k0:
                qc[c, 0] = custom[c, j - 1, i - 1]
            if k1:
                qc[c, 1] = custom[c, j - 1, i]
            if k2:
                qc[c, 2] = custom[c, j, i]
            if k3:
                qc[c, 3] = custom[c, j, i - 1]
        if n_ok == 3:
            if not k0:  # TL <- mid(TR, BL)
                for c in range(n_ch):
                    qc[c, 0] = qc[c, 2] if modes[c] == NEAREST else math.floor((qc[c, 1] + qc[c, 3]) / 2)
            elif not k2:  # BR <- mid(TR, BL)
                for c in range(n_ch):
                    qc[c, 2] = qc[c, 0] if modes[c] == NEAREST else math.floor((qc[c, 1] + qc[c, 3]) / 2)
            elif not k1:  # TR <- BR, then BR <- mid(BR, BL)
                for c in range(n_ch):
                    if modes[c] == NEAREST:
                        qc[c, 1] = qc[c, 2]
                        qc[c, 2] = qc[c, 3]
                    else:
                        qc[c, 1] = qc[c, 2]
                        qc[c, 2] = math.floor((qc[c, 2] + qc[c, 3]) / 2)
            else:  # BL <- BR, then BR <- mid(TR, BR)
                for c in range(n_ch):
                    if modes[c] == NEAREST:
                        qc[c, 3] = qc[c, 2]
                        qc[c, 2] = qc[c, 1]
                    else:
                        qc[c, 3] = qc[c, 2]
                        qc[c, 2] = math.floor((qc[c, 1] + qc[c, 2]) / 2)
        drawn, fx0, fx1, fy0, fy1 = _quad_box(
            x0, y0c, z0, x1, y1c, z1, x2, y2c, z2, x3, y3c, z3, float(width), float(y0), float(y1)
        )
        if not drawn:
            continue
        for y in range(np.int64(fy0), np.int64(fy1)):
            py = F32(y)
            for x in range(np.int64(fx0), np.int64(fx1)):
                px = F32(x)
                s = _area(x0, y0c, x2, y2c, px, py)
                below = s >= F32(0.0)  # the BL triangle on and below the diagonal, else TR
                ci = 3 if below else 1
                ix = x3 if below else x1
                iy = y3c if below else y1c
                iz = z3 if below else z1
                a1 = _area(ix, iy, x0, y0c, px, py)
                a2 = _area(x2, y2c, ix, iy, px, py)
                if s < F32(0.0):
                    s = -s
                    a1 = -a1
                    a2 = -a2
                if not (a1 >= F32(0.0) and a2 > F32(0.0)):
                    continue
                wsum = a1 + s + a2
                zz = (a1 * z2 + s * iz + a2 * z0) / wsum if wsum != F32(0.0) else F32(0.0)
                z16 = np.uint16(zz + F32(0.5))
                cur = out[y, x]
                if cur == 0 or z16 < cur:
                    out[y, x] = z16
                    for c in range(n_ch):
                        if modes[c] == NEAREST:
                            if a1 > s:  # noqa: SIM108 - the SDK's two-level test, kept as it reads there
                                val = qc[c, 2] if a1 > a2 else qc[c, 0]
                            else:
                                val = qc[c, ci] if s > a2 else qc[c, 0]
                        else:
                            val = (a1 * qc[c, 2] + s * qc[c, ci] + a2 * qc[c, 0]) / wsum if wsum != 0 else F32(0.0)
                            val = math.floor(val + F32(0.5))
                        custom_out[c, y, x] = val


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


#: The fields of the slots of _k4a_quads_z, in units of QUAD_BLOCK int32: 4 pixel indices, 4 keys (Z, or _MISS), kind.
SLOT_AT = 0
SLOT_KEY = 4
SLOT_KIND = 8
SLOT_FIELDS = 9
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
) -> None:
    """
    Depth only: the quads i0 <= i < i1 of quad row j into target rows y0 <= y < y1, as _k4a_quads draws them.

    Two passes. The first (_quad_slots, a loop over the quads that vectorizes) computes each quad's corners,
    substitutes and box, and for a box of at most 2 x 2 pixels (most quads at the SDK's sizes) the Z and the edge
    test of its four pixels into slots (SLOT_FIELDS * QUAD_BLOCK,) int32. The second applies them in the SDK's quad
    order without branches (a slot that draws nothing writes back what it read) and draws the other quads with
    _draw_quad_z. flat is out as one row (a view). The same float32 arithmetic in the same order, so the same bits.
    """
    n = _quad_slots(u, v, z, j, i0, i1, y0, y1, width, slots)
    for k in range(n):
        if slots[SLOT_KIND * QUAD_BLOCK + k] == _LARGE:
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
    cur_key = ((cur + np.int32(0xFFFF)) & np.int32(0xFFFF)) + np.int32(1)
    return np.uint16((key if key < cur_key else cur_key) & np.int32(0xFFFF))


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _slot(corners: tuple[np.float32, ...], px: np.float32, py: np.float32, inside: bool) -> np.int32:
    """
    Z in mm of pixel (px, py) of a quad where inside and the SDK's edge test hold, else _MISS, as the SDK computes Z.

    corners: x, y, z of TL, TR, BR, BL (substituted).
    """
    tlx, tly, tlz, trx, try_, trz, brx, bry, brz, blx, bly, blz = corners
    zero = F32(0.0)
    s = _area(tlx, tly, brx, bry, px, py)
    below = s >= zero  # the BL triangle on and below the diagonal, else TR
    ix = blx if below else trx
    iy = bly if below else try_
    iz = blz if below else trz
    a1 = _area(ix, iy, tlx, tly, px, py)
    a2 = _area(brx, bry, ix, iy, px, py)
    flip = s < zero  # as the SDK: the sign of s, not "not below" (which a NaN would flip)
    s = -s if flip else s
    a1 = -a1 if flip else a1
    a2 = -a2 if flip else a2
    wsum = a1 + s + a2
    q = (a1 * brz + s * iz + a2 * tlz) / wsum
    zz = q if wsum != zero else zero
    z16 = np.int32(np.uint16(zz + F32(0.5)))
    return z16 if inside & (a1 >= zero) & (a2 > zero) else np.int32(_MISS)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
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
    The first pass of _k4a_quads_z, without branches; returns the number of quads i1 - i0.

    A vertex is valid iff its z > 0 (k4a_vertices writes 0 for the invalid ones and a Z > 0 for the valid), so that
    the loop reads three arrays (each one more stream for the vectorizer's alias checks).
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
        at = np.int32(fy0) * w32 + np.int32(fx0)
        corners = (x0, y0c, z0, x1, y1c, z1, x2, y2c, z2, x3, y3c, z3)
        slots[SLOT_AT * QUAD_BLOCK + k] = at if small else parked[0]
        slots[(SLOT_AT + 1) * QUAD_BLOCK + k] = at + np.int32(1) if small & wide else parked[1]
        slots[(SLOT_AT + 2) * QUAD_BLOCK + k] = at + w32 if small & tall else parked[2]
        slots[(SLOT_AT + 3) * QUAD_BLOCK + k] = at + w32 + np.int32(1) if small & wide & tall else parked[3]
        slots[SLOT_KEY * QUAD_BLOCK + k] = _slot(corners, fx0, fy0, small)
        slots[(SLOT_KEY + 1) * QUAD_BLOCK + k] = _slot(corners, xb, fy0, small & wide)
        slots[(SLOT_KEY + 2) * QUAD_BLOCK + k] = _slot(corners, fx0, yb, small & tall)
        slots[(SLOT_KEY + 3) * QUAD_BLOCK + k] = _slot(corners, xb, yb, small & wide & tall)
    return n


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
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

    The quads of _k4a_quads_z whose box is larger than 2 x 2 pixels. The corners in scalars; each pixel row is a
    branch-free loop (_slot and _nearer: a pixel keeps its value unless the SDK's test writes it).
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
    for y in range(np.int64(fy0), np.int64(fy1)):
        py = F32(y)
        uy = np.uint64(y)
        for x in range(np.int64(fx0), np.int64(fx1)):
            px = F32(x)
            ux = np.uint64(x)
            out[uy, ux] = _nearer(np.int32(out[uy, ux]), _slot(corners, px, py, True))
