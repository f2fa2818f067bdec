# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
numba kernels: vertices, and the source-raster triangle mesh rasterized into the target raster.

Kernels take contiguous arrays and scalars, allocate nothing of image size, and raise nothing; the wrappers in
:mod:`.registration` and :mod:`.tmrp` validate and allocate. Conventions (see :mod:`.camera`): pixel centres at
integer coordinates, (H, W) row-major.

**Vertices.** One per source pixel: (u, v) in target pixels and z = Z in the target frame (metres); u = NaN marks
an invalid vertex.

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
(:class:`.registration.Registration` re-sizes it when that changes).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from tmrp_ros.core._lens import MODEL_EQUIDISTANT, MODEL_NONE, distort, distort_rational

#: Vertices closer than this to a pixel centre are moved onto it (pixels).
SNAP_PX = 1e-9

FILTER_NONE = 0
FILTER_MIN = 1
FILTER_MAX = 2


# ---------------------------------------------------------------------------------------------------------- vertices
@njit(cache=True, nogil=True, inline='always')
def _normalized(
    d: float, rx: float, ry: float, rt: tuple[float, ...], depth_min: float, depth_max: float, max_r2: float
) -> tuple[float, float, float, bool]:
    """
    One source pixel (depth d metres, ray (rx, ry)) -> (x/z, y/z, z) in the target frame and whether it is valid.

    rt = (r00, r01, r02, r10, r11, r12, r20, r21, r22, t0, t1, t2) is T_target_source.
    """
    xs = rx * d
    ys = ry * d
    xt = rt[0] * xs + rt[1] * ys + rt[2] * d + rt[9]
    yt = rt[3] * xs + rt[4] * ys + rt[5] * d + rt[10]
    zt = rt[6] * xs + rt[7] * ys + rt[8] * d + rt[11]
    xn = xt / zt
    yn = yt / zt
    ok = (d > depth_min) & (d < depth_max) & (not math.isnan(rx)) & (zt > 1e-9) & (xn * xn + yn * yn <= max_r2)
    return xn, yn, zt, ok


@njit(cache=True, nogil=True, inline='always')
def _pixel(xd: float, yd: float, intr: tuple[float, ...], ok: bool) -> tuple[float, float]:
    """
    Distorted normalized (xd, yd) -> target pixel (u, v), NaN when not ok; intr = (fx, fy, cx, cy, skew).

    Rounding noise (< SNAP_PX) is moved onto the pixel centre: a vertex that should sit on a centre (identity
    calibration, the image border) must not miss it by 1e-15 px.
    """
    uu = intr[0] * xd + intr[4] * yd + intr[2]
    vv = intr[1] * yd + intr[3]
    ru = math.floor(uu + 0.5)
    rv = math.floor(vv + 0.5)
    if not ok:
        return math.nan, math.nan
    return (ru if abs(uu - ru) < SNAP_PX else uu), (rv if abs(vv - rv) < SNAP_PX else vv)


@njit(cache=True, nogil=True, parallel=True, error_model='numpy')
def compute_vertices(
    depth: np.ndarray,
    depth_scale: float,
    rays: np.ndarray,
    rot: np.ndarray,
    trans: np.ndarray,
    intr: np.ndarray,
    model: int,
    k: np.ndarray,
    max_r2: float,
    depth_min: float,
    depth_max: float,
    u_out: np.ndarray,
    v_out: np.ndarray,
    z_out: np.ndarray,
) -> int:
    """
    Source depth (Hs, Ws) -> target-image vertices.

    depth * depth_scale is metres along the source Z; rays (2, Hs, Ws) float64 are the source pixels' normalized
    ray x and y planes (NaN: not converged). A pixel is valid when depth_min < d < depth_max (so 0, NaN and inf are
    invalid), its ray converged, its target-frame Z > 0 and it lies within the target lens' domain.
    Writes (Hs, Ws) float64 u, v (target pixels) and z (target Z, metres), NaN where invalid.
    Returns the number of valid vertices.

    Branch-free per pixel (every pixel computed, invalid ones masked at the end). The rational model (and no
    distortion: zero coefficients are the identity, exactly) has a row loop of its own that vectorizes; the ray
    planes are separate because interleaved (x, y) loads measured 4x slower.
    """
    hs, ws = depth.shape
    it = (intr[0], intr[1], intr[2], intr[3], intr[4])
    rt = (rot[0, 0], rot[0, 1], rot[0, 2], rot[1, 0], rot[1, 1], rot[1, 2], rot[2, 0], rot[2, 1], rot[2, 2],
          trans[0], trans[1], trans[2])  # fmt: skip
    kt = (k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7])
    if model == MODEL_NONE:
        kt = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    rational = model != MODEL_EQUIDISTANT
    counts = np.zeros(hs, np.int64)
    for j in prange(hs):
        n = 0
        if rational:
            for i in range(ws):
                xn, yn, zt, ok = _normalized(
                    float(depth[j, i]) * depth_scale, rays[0, j, i], rays[1, j, i], rt, depth_min, depth_max, max_r2
                )
                xd, yd = distort_rational(xn, yn, kt)
                u_out[j, i], v_out[j, i] = _pixel(xd, yd, it, ok)
                z_out[j, i] = zt if ok else math.nan
                n += ok
        else:
            for i in range(ws):
                xn, yn, zt, ok = _normalized(
                    float(depth[j, i]) * depth_scale, rays[0, j, i], rays[1, j, i], rt, depth_min, depth_max, max_r2
                )
                xd, yd = distort(xn, yn, model, k)
                u_out[j, i], v_out[j, i] = _pixel(xd, yd, it, ok)
                z_out[j, i] = zt if ok else math.nan
                n += ok
        counts[j] = n
    return int(counts.sum())


#: Source cells per block of a source row whose target row range is checked against a band at once. Lens
#: distortion bends a source row across ~100 target rows, so whole-row ranges would send every cell to several bands.
BLOCK = 16


@njit(cache=True, nogil=True, parallel=True)
def _block_ranges(v: np.ndarray, span: int) -> tuple[np.ndarray, np.ndarray]:
    """
    Target row range of each block of BLOCK cells (span = 2) or pixels (span = 1) of each source row.

    Returns lo, hi of shape (Hs - span + 1, n_blocks): min and max of the valid v over the block's vertices
    (inf / -inf when none is valid).
    """
    hs, ws = v.shape
    n_rows = hs - span + 1
    n_cells = ws - span + 1
    n_blocks = (n_cells + BLOCK - 1) // BLOCK
    lo = np.full((max(n_rows, 0), n_blocks), np.inf)
    hi = np.full((max(n_rows, 0), n_blocks), -np.inf)
    for j in prange(max(n_rows, 0)):
        for blk in range(n_blocks):
            a = np.inf
            b = -np.inf
            i_end = min(ws, (blk + 1) * BLOCK + span - 1)
            for s in range(span):
                for i in range(blk * BLOCK, i_end):
                    y = v[j + s, i]
                    a = min(a, y)
                    b = max(b, y)
            lo[j, blk] = a
            hi[j, blk] = b
    return lo, hi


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
    """Integer pixel range [x0, x1] x [ya, yb] of a triangle clipped to the columns xa..xb and the rows y0..y1."""
    fx0 = max(math.ceil(min(ax, bx, cx)), float(xa))
    fx1 = min(math.floor(max(ax, bx, cx)), float(xb))
    fy0 = max(math.ceil(min(ay, by, cy)), float(y0))
    fy1 = min(math.floor(max(ay, by, cy)), float(y1))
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
def _narrow(kind: int, xc: float, lo: float, hi: float) -> tuple[float, float]:
    """Narrow [lo, hi] by one edge crossing xc (closed: ceil for a left end, floor for a right end)."""
    if kind > 0:
        return lo, min(hi, math.floor(xc))
    if kind < 0:
        return max(lo, math.ceil(xc)), hi
    return lo, hi


# ---------------------------------------------------------------------------------------------------------- z-buffer
#: 1/Z along a row: 1/Z is evaluated in float64 at the triangle's first column x0 and split into float32 hi + lo;
#: each pixel x then takes hi + (lo + float32(gx) * (x - x0)) in float32, within about one float32 ulp of the float64
#: plane (the old per-pixel float64 evaluation rounded once). That bound needs the step to be small against the
#: value: a triangle whose vertex depths differ by more than STEEP_RATIO * z_min (drawn only when the
#: discontinuity guard is looser than that) evaluates its plane per pixel in float64 instead.
STEEP_RATIO = 0.25


@njit(cache=True, nogil=True, inline='always')
def _steep(za: float, zb: float, zc: float) -> bool:
    """Whether a triangle's vertex depths differ by more than STEEP_RATIO * z_min."""
    zmin = min(za, zb, zc)
    return max(za, zb, zc) - zmin > STEEP_RATIO * zmin


@njit(cache=True, nogil=True, inline='always')
def _row_start(g00: float, gy: float, gx: float, fy: float, x0: int) -> tuple[np.float32, np.float32]:
    """
    The 1/Z plane g00 + gy * y + gx * x at row fy, column x0, as float32 hi + lo (hi the nearest float32).

    The row's float32 steps start from it (see STEEP_RATIO).
    """
    g = g00 + gy * fy + gx * float(x0)
    hi = np.float32(g)
    return hi, np.float32(g - float(hi))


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
def _z_setup(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, cx: float, cy: float, cz: float
) -> tuple[
    bool, float, float, float, float, float, float, float, float, float, float, float, float, float, float, float,
    float, float, float, float, float, float, float, float, float, float, float, float, float, float, float,
]:  # fmt: skip
    """
    Triangle setup of the z-buffer: canonical edges, vertex weights and the 1/Z plane.

    Returns (ok, edge 0 (o x, o y, dx, dy, sign), edge 1, edge 2, iza, izb, izc, edge-function coefficients
    (e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x), g00, gy, gx); ok is False for a degenerate triangle. The signs
    are normalised to a positive area. The weight of a is edge b->c, of b edge c->a, of c edge a->b; each edge
    function is affine, w_e(x, y) = e_c + e_y * y + e_x * x, and 1/Z = (wa/za + wb/zb + wc/zc) / area =
    g00 + gy * y + gx * x.
    """
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2,
     area) = _oriented_edges(ax, ay, bx, by, cx, cy)  # fmt: skip
    if not ok:
        area = 1.0
    iza = 1.0 / (az * area)
    izb = 1.0 / (bz * area)
    izc = 1.0 / (cz * area)
    e0c = s0 * (d0y * o0x - d0x * o0y)
    e1c = s1 * (d1y * o1x - d1x * o1y)
    e2c = s2 * (d2y * o2x - d2x * o2y)
    e0y = s0 * d0x
    e1y = s1 * d1x
    e2y = s2 * d2x
    e0x = -s0 * d0y
    e1x = -s1 * d1y
    e2x = -s2 * d2y
    g00 = e0c * iza + e1c * izb + e2c * izc
    gy = e0y * iza + e1y * izb + e2y * izc
    gx = e0x * iza + e1x * izb + e2x * izc
    return (
        ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, iza, izb, izc,
        e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x, g00, gy, gx,
    )  # fmt: skip


@njit(cache=True, nogil=True, inline='always')
def _draw_z(
    ax: float,
    ay: float,
    az: float,
    ia: int,
    bx: float,
    by: float,
    bz: float,
    ib: int,
    cx: float,
    cy: float,
    cz: float,
    ic: int,
    y0: int,
    y1: int,
    izbuf: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    coef: np.ndarray,
    chan_out: np.ndarray,
) -> None:
    """
    Draw one triangle (vertex flat indices ia, ib, ic) into the band's 1/Z buffer and the channel planes.

    izbuf row 0 is target row y0; chan_out is indexed by target rows. 1/Z is affine in the image
    (perspective-correct depth), and so is c/Z for every channel c, so a linear channel costs one multiply-add per
    written pixel: c = (c/Z) / (1/Z). A nearest channel takes the value of the vertex with the largest
    perspective-correct weight. Strict test on the float32 1/Z (see STEEP_RATIO; nearer wins, first writer wins
    ties), closed edges.
    """
    width = izbuf.shape[1]
    x0, x1, ya, yb = _bbox(ax, ay, bx, by, cx, cy, 0, width - 1, y0, y1)
    if x0 > x1:
        return
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, iza, izb, izc,
     e0c, e1c, e2c, e0y, e1y, e2y, e0x, e1x, e2x, g00, gy, gx) = _z_setup(ax, ay, az, bx, by, bz, cx, cy, cz)  # fmt: skip
    if not ok:
        return
    n_ch = vals.shape[0]
    hs_ws = vals.shape[2]
    ja = ia // hs_ws
    jb = ib // hs_ws
    jc = ic // hs_ws
    iia = ia - ja * hs_ws
    iib = ib - jb * hs_ws
    iic = ic - jc * hs_ws
    any_nearest = False
    for c in range(n_ch):
        va = vals[c, ja, iia]
        vb = vals[c, jb, iib]
        vc = vals[c, jc, iic]
        if nearest[c]:
            any_nearest = True
            coef[c, 0] = va
            coef[c, 1] = vb
            coef[c, 2] = vc
        else:
            coef[c, 0] = e0c * iza * va + e1c * izb * vb + e2c * izc * vc
            coef[c, 1] = e0y * iza * va + e1y * izb * vb + e2y * izc * vc
            coef[c, 2] = e0x * iza * va + e1x * izb * vb + e2x * izc * vc
    # Row spans: each edge's crossing with row y is computed from the edge's canonical origin and slope only, so
    # the two triangles sharing an edge get the identical crossing; one takes its floor, the other its ceil, and a
    # pixel exactly on the edge goes to both (closed edges): no cracks whatever the rounding. Horizontal edges bound
    # no row interval, they lie on the first or last row of the triangle's own row range.
    k0 = _edge_bound(s0, d0y)
    k1 = _edge_bound(s1, d1y)
    k2 = _edge_bound(s2, d2y)
    m0 = d0x / d0y if k0 != 0 else 0.0
    m1 = d1x / d1y if k1 != 0 else 0.0
    m2 = d2x / d2y if k2 != 0 else 0.0
    flo = float(x0)
    fhi = float(x1)
    gx32 = np.float32(gx)
    steep = _steep(az, bz, cz)
    for y in range(ya, yb + 1):
        fy = float(y)
        lo, hi = _narrow(k0, o0x + m0 * (fy - o0y), flo, fhi)
        lo, hi = _narrow(k1, o1x + m1 * (fy - o1y), lo, hi)
        lo, hi = _narrow(k2, o2x + m2 * (fy - o2y), lo, hi)
        if lo > hi:
            continue
        g0 = g00 + gy * fy
        gr, er = _row_start(g00, gy, gx, fy, x0)
        # unsigned indices: no negative-index wrap-around test, so the span loop vectorizes
        uy = np.uint64(y)
        ur = np.uint64(y - y0)
        if n_ch == 0:
            for x in range(int(lo), int(hi) + 1):
                ux = np.uint64(x)
                iz = np.float32(g0 + gx * x) if steep else gr + (er + gx32 * np.float32(x - x0))
                izbuf[ur, ux] = max(izbuf[ur, ux], iz)
            continue
        for x in range(int(lo), int(hi) + 1):
            ux = np.uint64(x)
            iz = np.float32(g0 + gx * x) if steep else gr + (er + gx32 * np.float32(x - x0))
            if iz > izbuf[ur, ux]:
                izbuf[ur, ux] = iz
                inv = 1.0 / (g0 + gx * x)
                fx = float(x)
                pick = 0
                if any_nearest:
                    pa = (e0c + e0y * fy + e0x * fx) * iza
                    pb = (e1c + e1y * fy + e1x * fx) * izb
                    pc = (e2c + e2y * fy + e2x * fx) * izc
                    pick = 0 if (pa >= pb and pa >= pc) else (1 if pb >= pc else 2)
                for c in range(n_ch):
                    if nearest[c]:
                        chan_out[c, uy, ux] = coef[c, pick]
                    else:
                        chan_out[c, uy, ux] = (coef[c, 0] + coef[c, 1] * fy + coef[c, 2] * fx) * inv


# ---------------------------------------------------------------------------------------------------------- z-buffer, cell pass
#: The depth-only z-buffer draws a cell's one or two triangles together, CELL_ROWS target rows by CELL_LANES columns
#: at most (a 2x2 source cell covers ~6 x 6 target pixels at the paper's sizes; larger cells take the per-triangle
#: path). The row bounds of all rows are computed at once and each row is one fixed-width, branch-free vector pass.
CELL_LANES = 16
CELL_ROWS = 16
#: Per triangle slot of the cell scratch: for each edge e, [5e:5e+5] = origin x, origin y, dx/dy, left pad, right pad
#: (the pads, 0 or -inf / +inf, make the crossing bound the left or the right end of the row interval); [15:18] =
#: the 1/Z plane g00, gy, gx. The integer slot (ti) holds x0, x1, ya, yb (the clipped bounding box) and the corner
#: the triangle drops from its cell.
_SLOT = 18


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
def _setup_z(
    ax: float,
    ay: float,
    az: float,
    bx: float,
    by: float,
    bz: float,
    cx: float,
    cy: float,
    cz: float,
    width: int,
    y0: int,
    y1: int,
    t: np.ndarray,
    ti: np.ndarray,
    slot: int,
) -> bool:
    """
    Set up one depth-only triangle in cell slot ``slot`` for _draw_cell_z.

    The same bounding box, canonical edges and 1/Z plane as _draw_z, so the pixels and values drawn are identical.
    Returns False when the triangle draws nothing (outside the band, degenerate).
    """
    x0, x1, ya, yb = _bbox(ax, ay, bx, by, cx, cy, 0, width - 1, y0, y1)
    if x0 > x1:
        return False
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2, _iza, _izb, _izc,
     _e0c, _e1c, _e2c, _e0y, _e1y, _e2y, _e0x, _e1x, _e2x, g00, gy, gx) = _z_setup(ax, ay, az, bx, by, bz, cx, cy, cz)  # fmt: skip
    if not ok:
        return False
    t[slot, 15] = g00
    t[slot, 16] = gy
    t[slot, 17] = gx
    _store_edge(t, slot, 0, _edge_bound(s0, d0y), o0x, o0y, d0x, d0y)
    _store_edge(t, slot, 5, _edge_bound(s1, d1y), o1x, o1y, d1x, d1y)
    _store_edge(t, slot, 10, _edge_bound(s2, d2y), o2x, o2y, d2x, d2y)
    ti[slot, 0] = x0
    ti[slot, 1] = x1
    ti[slot, 2] = ya
    ti[slot, 3] = yb
    return True


@njit(cache=True, nogil=True, inline='always')
def _bound(
    ox: float, oy: float, m: float, lpad: float, rpad: float, fy: float, lo: float, hi: float
) -> tuple[float, float]:
    """Narrow [lo, hi] by one edge's crossing with row fy (canonical, as _narrow; branch-free by the pads)."""
    xc = ox + m * (fy - oy)
    return max(lo, xc + lpad), min(hi, xc + rpad)


@njit(cache=True, nogil=True, error_model='numpy')
def _draw_cell_z(
    t: np.ndarray, ti: np.ndarray, n_tri: int, x0: int, ya: int, yb: int, y0: int, izbuf: np.ndarray, rb: np.ndarray
) -> None:
    """
    Draw the n_tri (1 or 2) depth-only, not steep triangles set up in t, ti, whose union fits CELL_ROWS x CELL_LANES.

    x0 is the union's first column and ya..yb its rows (the caller has them from its fit test). izbuf is the band's
    1/Z buffer, row 0 = target row y0. Row y of a triangle covers the integer x with lo <= x <= hi, lo and hi the
    max and min of its edges' crossings (the closed, crack-free test of _draw_z: x >= crossing is
    x >= ceil(crossing) for integer x), and takes max(izbuf, its float32 1/Z step from the row's first column, see
    STEEP_RATIO): bit-identical to _draw_z. rb is (8 * CELL_ROWS,) float32 scratch. The bounds (as integers, exact
    in float32) and split row planes of all rows are computed in one vectorized float64 pass (half of CELL_ROWS when
    the cell is that low); each row is then one float32 pass of CELL_LANES lanes (a narrower pass measured slower:
    LLVM unrolls it instead of vectorizing it).
    """
    width = izbuf.shape[1]
    q = 1 if n_tri == 2 else 0
    xw = min(x0, width - CELL_LANES)
    fxw = float(xw)
    # the second slot repeats the first, drawn nowhere, when there is one triangle
    bya = ti[q, 2] if n_tri == 2 else np.int64(1)
    byb = ti[q, 3] if n_tri == 2 else np.int64(0)
    n_rows = CELL_ROWS // 2 if yb - ya < CELL_ROWS // 2 else CELL_ROWS
    for r in range(n_rows):
        y = ya + r
        fy = float(y)
        lo1 = float(ti[0, 0])
        hi1 = float(ti[0, 1]) if (y >= ti[0, 2]) & (y <= ti[0, 3]) else -np.inf
        lo1, hi1 = _bound(t[0, 0], t[0, 1], t[0, 2], t[0, 3], t[0, 4], fy, lo1, hi1)
        lo1, hi1 = _bound(t[0, 5], t[0, 6], t[0, 7], t[0, 8], t[0, 9], fy, lo1, hi1)
        lo1, hi1 = _bound(t[0, 10], t[0, 11], t[0, 12], t[0, 13], t[0, 14], fy, lo1, hi1)
        lo2 = float(ti[q, 0])
        hi2 = float(ti[q, 1]) if (y >= bya) & (y <= byb) else -np.inf
        lo2, hi2 = _bound(t[q, 0], t[q, 1], t[q, 2], t[q, 3], t[q, 4], fy, lo2, hi2)
        lo2, hi2 = _bound(t[q, 5], t[q, 6], t[q, 7], t[q, 8], t[q, 9], fy, lo2, hi2)
        lo2, hi2 = _bound(t[q, 10], t[q, 11], t[q, 12], t[q, 13], t[q, 14], fy, lo2, hi2)
        # bounds relative to the window start (exact: an integer off a double of the same sign and larger size)
        rb[r] = math.ceil(lo1 - fxw)
        rb[CELL_ROWS + r] = math.floor(hi1 - fxw)
        rb[2 * CELL_ROWS + r] = math.ceil(lo2 - fxw)
        rb[3 * CELL_ROWS + r] = math.floor(hi2 - fxw)
        rb[4 * CELL_ROWS + r], rb[5 * CELL_ROWS + r] = _row_start(t[0, 15], t[0, 16], t[0, 17], fy, ti[0, 0])
        rb[6 * CELL_ROWS + r], rb[7 * CELL_ROWS + r] = _row_start(t[q, 15], t[q, 16], t[q, 17], fy, ti[q, 0])
    gx1 = np.float32(t[0, 17])
    gx2 = np.float32(t[q, 17])
    d1 = np.float32(xw - ti[0, 0])
    d2 = np.float32(xw - ti[q, 0])
    zero = np.float32(0.0)
    for r in range(yb - ya + 1):
        uy = np.uint64(ya - y0 + r)
        lo1 = rb[r]
        hi1 = rb[CELL_ROWS + r]
        lo2 = rb[2 * CELL_ROWS + r]
        hi2 = rb[3 * CELL_ROWS + r]
        g1 = rb[4 * CELL_ROWS + r]
        e1 = rb[5 * CELL_ROWS + r]
        g2 = rb[6 * CELL_ROWS + r]
        e2 = rb[7 * CELL_ROWS + r]
        for k in range(CELL_LANES):
            fk = np.float32(k)
            p1 = g1 + (e1 + gx1 * (fk + d1)) if (fk >= lo1) & (fk <= hi1) else zero
            p2 = g2 + (e2 + gx2 * (fk + d2)) if (fk >= lo2) & (fk <= hi2) else zero
            p = max(p1, p2)
            ux = np.uint64(xw + k)
            izbuf[uy, ux] = max(izbuf[uy, ux], p)


@njit(cache=True, nogil=True, error_model='numpy')
def _finish_rows(izbuf: np.ndarray, y0: int, y1: int, out_mm: bool, out: np.ndarray, chan_out: np.ndarray) -> None:
    """
    A band's 1/Z rows to output depth rows y0..y1: uint16 mm (0 and > 65535 mm invalid) or float metres (NaN).

    izbuf row 0 is target row y0. The conversion is float32 (izbuf's precision) and branch-free, so it vectorizes;
    1/0 = inf falls out of range. Channel planes get NaN where no surface was drawn. The rows are left cleared (0)
    for the next band: the kernels clear each thread's buffer once and then only here.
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
        if out_mm:
            for x in range(width):
                ux = np.uint64(x)
                mm = thousand / izbuf[ur, ux] + half
                out[uy, ux] = np.uint16(np.int32(mm if (mm >= one) & (mm < top) else np.float32(0.0)))
        else:
            for x in range(width):
                ux = np.uint64(x)
                iz = izbuf[ur, ux]
                out[uy, ux] = one / iz if iz > 0.0 else np.float32(math.nan)
        if n_ch > 0:
            for x in range(width):
                ux = np.uint64(x)
                if izbuf[ur, ux] <= 0.0:
                    for c in range(n_ch):
                        chan_out[c, uy, ux] = math.nan
        for x in range(width):  # cleared for the thread's next band while the row is in cache
            izbuf[ur, np.uint64(x)] = 0.0


@njit(cache=True, nogil=True, inline='always')
def _triangle_corners(j: int, i: int, drop: int) -> tuple[int, int, int, int, int, int]:
    """(ja, ia, jb, ib, jc, ic): the triangle "cell (i, j) minus corner drop", its corners in index order."""
    ca = 1 if drop == 0 else 0
    cb = 2 if drop <= 1 else 1
    cc = 3 if drop <= 2 else 2
    return j + (ca >> 1), i + (ca & 1), j + (cb >> 1), i + (cb & 1), j + (cc >> 1), i + (cc & 1)


@njit(cache=True, nogil=True)
def _zbuffer_band(
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    vals: np.ndarray,
    nearest: np.ndarray,
    discontinuity_ratio: float,
    lo: np.ndarray,
    hi: np.ndarray,
    y0: int,
    y1: int,
    width: int,
    izbuf: np.ndarray,
    chan_out: np.ndarray,
) -> None:
    """
    One band of raster_zbuffer: draw every triangle reaching target rows y0..y1 into izbuf (row 0 = y0), channels.

    A function of its own, not the body of raster_zbuffer's parallel loop: numba's parfor passes then see a
    one-line loop (the kernel compiled in half the time), and it is compiled once for both output dtypes.
    """
    hs, ws = u.shape
    n_ch = vals.shape[0]
    coef = np.empty((n_ch, 3))
    t = np.empty((2, _SLOT))
    ti = np.empty((2, 5), np.int64)
    rb = np.empty(8 * CELL_ROWS, np.float32)
    for j in range(hs - 1):
        for blk in range(lo.shape[1]):
            if hi[j, blk] < y0 or lo[j, blk] > y1:
                continue
            for i in range(blk * BLOCK, min(ws - 1, (blk + 1) * BLOCK)):
                u0 = u[j, i]
                u1 = u[j, i + 1]
                u2 = u[j + 1, i]
                u3 = u[j + 1, i + 1]
                v0 = v[j, i]
                v1 = v[j, i + 1]
                v2 = v[j + 1, i]
                v3 = v[j + 1, i + 1]
                n_valid = 0
                missing = -1
                vmin = np.inf
                vmax = -np.inf
                if not math.isnan(u0):
                    n_valid += 1
                    vmin = min(vmin, v0)
                    vmax = max(vmax, v0)
                else:
                    missing = 0
                if not math.isnan(u1):
                    n_valid += 1
                    vmin = min(vmin, v1)
                    vmax = max(vmax, v1)
                else:
                    missing = 1
                if not math.isnan(u2):
                    n_valid += 1
                    vmin = min(vmin, v2)
                    vmax = max(vmax, v2)
                else:
                    missing = 2
                if not math.isnan(u3):
                    n_valid += 1
                    vmin = min(vmin, v3)
                    vmax = max(vmax, v3)
                else:
                    missing = 3
                if n_valid < 3 or vmax < y0 or vmin > y1:
                    continue
                z0 = z[j, i]
                z1 = z[j, i + 1]
                z2 = z[j + 1, i]
                z3 = z[j + 1, i + 1]
                if n_valid == 3:
                    drops = (missing, -1)
                elif abs(z0 - z3) <= abs(z1 - z2):
                    drops = (2, 1)
                else:
                    drops = (3, 0)
                n_tri = 0
                any_steep = False
                for drop in drops:
                    if drop < 0:
                        continue
                    ja, ia, jb, ib, jc, ic = _triangle_corners(j, i, drop)
                    ax, ay, az = u[ja, ia], v[ja, ia], z[ja, ia]
                    bx, by, bz = u[jb, ib], v[jb, ib], z[jb, ib]
                    cx, cy, cz = u[jc, ic], v[jc, ic], z[jc, ic]
                    zmin = min(az, bz, cz)
                    zmax = max(az, bz, cz)
                    if zmax - zmin > discontinuity_ratio * zmin:
                        continue
                    steep = _steep(az, bz, cz)
                    any_steep |= steep
                    # with channels (or a steep triangle) every triangle takes the per-triangle path; depth
                    # only, it is set up for the cell pass (and dropped here when it draws nothing)
                    if n_ch > 0 or steep or _setup_z(ax, ay, az, bx, by, bz, cx, cy, cz, width, y0, y1, t, ti, n_tri):
                        ti[n_tri, 4] = drop
                        n_tri += 1
                if n_tri == 0:
                    continue
                if n_ch == 0 and width >= CELL_LANES and not any_steep:
                    cx0 = min(ti[0, 0], ti[n_tri - 1, 0])
                    cx1 = max(ti[0, 1], ti[n_tri - 1, 1])
                    cya = min(ti[0, 2], ti[n_tri - 1, 2])
                    cyb = max(ti[0, 3], ti[n_tri - 1, 3])
                    if cx1 - cx0 < CELL_LANES and cyb - cya < CELL_ROWS:
                        _draw_cell_z(t, ti, n_tri, cx0, cya, cyb, y0, izbuf, rb)
                        continue
                for s in range(n_tri):  # channels, or a cell larger than the cell pass: triangle by triangle
                    ja, ia, jb, ib, jc, ic = _triangle_corners(j, i, ti[s, 4])
                    _draw_z(
                        u[ja, ia],
                        v[ja, ia],
                        z[ja, ia],
                        ja * ws + ia,
                        u[jb, ib],
                        v[jb, ib],
                        z[jb, ib],
                        jb * ws + ib,
                        u[jc, ic],
                        v[jc, ic],
                        z[jc, ic],
                        jc * ws + ic,
                        y0,
                        y1,
                        izbuf,
                        vals,
                        nearest,
                        coef,
                        chan_out,
                    )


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
    out_mm: bool,
    out: np.ndarray,
) -> None:
    """
    Rasterize the source mesh with a z-buffer: every target pixel takes the nearest surface, channels included.

    A full cell is split along the diagonal whose end depths differ least (it follows creases and silhouettes); a
    cell with one invalid corner gives one triangle. A triangle whose vertex depths differ by more than
    ``discontinuity_ratio * z_min`` is not drawn (occlusion shadows stay empty). vals (C, Hs, Ws) float32 are the
    channels, nearest (C,) bool their interpolation. Without channels a cell's triangles are drawn together by
    _draw_cell_z (the same pixels and values as _draw_z, in vector passes). Writes chan_out (C, H, W) float32
    (NaN = empty) and out (H, W) uint16 mm or float32 m. band_izbuf (threads, >= band_rows, W) float32 is per-thread
    scratch for one band's 1/Z (0 = empty): it stays in the core's cache instead of making a trip through memory.
    """
    height, width = out.shape
    lo, hi = _block_ranges(v, 2)
    n_bands = (height + band_rows - 1) // band_rows
    band_izbuf[:] = 0.0  # then _finish_rows clears each band's rows after use
    for b in prange(n_bands):
        band = _band_of(np.int64(b), n_bands, n_threads)
        y0 = np.int64(band * band_rows)
        y1 = np.int64(min(height, y0 + band_rows) - 1)
        izbuf = band_izbuf[numba.get_thread_id()]  # type: ignore[attr-defined]
        _zbuffer_band(u, v, z, vals, nearest, discontinuity_ratio, lo, hi, y0, y1, width, izbuf, chan_out)
        _finish_rows(izbuf, y0, y1, out_mm, out, chan_out)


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
    out_mm: bool,
    out: np.ndarray,
) -> None:
    """
    One point per source pixel, rounded to the nearest target pixel, strict z-test (depth_image_proc's register).

    Channels (C, Hs, Ws) float32 are copied from the winning source pixel into chan_out (C, H, W). band_izbuf as
    for raster_zbuffer.
    """
    hs, ws = u.shape
    height, width = out.shape
    n_ch = vals.shape[0]
    lo, hi = _block_ranges(v, 1)
    n_bands = (height + band_rows - 1) // band_rows
    band_izbuf[:] = 0.0  # then _finish_rows clears each band's rows after use
    for b in prange(n_bands):
        band = _band_of(np.int64(b), n_bands, n_threads)
        y0 = np.int64(band * band_rows)
        y1 = np.int64(min(height, y0 + band_rows) - 1)
        izbuf = band_izbuf[numba.get_thread_id()]  # type: ignore[attr-defined]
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
        _finish_rows(izbuf, y0, y1, out_mm, out, chan_out)


# ---------------------------------------------------------------------------------------------------------- TMRP
#: TMRP works on tiles of TMRP_ROWS target rows by TMRP_TILE_COLS columns, each owned by one thread, in vector lanes
#: (one lane per target column, all four triangle slots of a source cell per lane, in the reference's order). Step
#: _SUM_ALL sums *every* contribution: Σw, Σw·val per channel, the count, the first source cell and whether a second
#: cell contributed, and, when asked, the heaviest contribution's dominant vertex. Where all contributions come from
#: one cell, all their dominant vertices are corners of that cell, so every one of them lies in the 3x3 window of
#: whichever is the reference: the min/max filter keeps them all and those sums are the result. The rest (pixels
#: covered by more than one cell, about 1 % of the covered pixels at the paper's sizes: silhouettes, folds, edges
#: through pixel centres) and pixels with a single contribution (whose value is that contribution's own, not
#: w·val / w) are marked, and two more steps re-do them exactly, visiting only the cells that reach a marked group:
#: _REFERENCE finds each marked pixel's first min (max) of V and its dominant vertex, _KEEP sums the contributions
#: in that vertex's window.
TMRP_ROWS = 32
TMRP_TILE_COLS = 512
#: The lane pass runs whole vectors of 4 lanes, so a tile row has this many spare columns.
_LANE_PAD = 8
_STRIDE = TMRP_TILE_COLS + _LANE_PAD
#: Lane-pass state: float64 planes of TMRP_ROWS x _STRIDE in one per-thread buffer. One buffer at fixed plane
#: offsets, so the compiler sees that the planes never overlap and vectorizes the lane loops without run-time alias
#: checks (separate arrays defeat it). Planes: Σw, count, first cell (-1 none, -2 a second cell contributed),
#: heaviest weight, its dominant vertex (flat source index), marked (1.0), the reference's V (times the filter's
#: sign), its dominant vertex's column and row, then Σw·val of each channel, then each channel's value of the first
#: kept contribution.
LANE_PLANE = TMRP_ROWS * _STRIDE
_F_SW = 0
_F_N = 1
_F_CELL = 2
_F_BW = 3
_F_BV = 4
_F_MARK = 5
_F_RV = 6
_F_RI = 7
_F_RJ = 8
LANE_FIELDS = 9
#: Steps of the lane pass.
_SUM_ALL = 0
_REFERENCE = 1
_KEEP = 2
#: Per triangle slot of the lane pass' scratch: [0:15] the edges as row bounds (see _store_edge), [15:18] the edge
#: signs, [18:21] dx, [21:24] origin y, [24:27] dy * origin x, [27] 1 / area (the row coefficients of the
#: barycentrics), [28:31] their x coefficients, [31:34] the corners' flat source indices, [34:37] their source
#: rows, [37:40] their source columns, then 3 values (at a, b, c) per channel.
_TSLOT = 40
#: Row scratch of the lane pass: per slot, lo, hi (lane units), and the three barycentric row offsets.
_RB = 5
#: Granularity of the per-tile map of marked pixels (rows, columns): _REFERENCE and _KEEP skip cells outside it.
MARK_ROWS = 8
MARK_COLS = 8

#: A cell's valid corners are named by code (row << VCODE_SHIFT) | column.
VCODE_SHIFT = 32
VCODE_MASK = (1 << VCODE_SHIFT) - 1


@njit(cache=True, nogil=True, inline='always')
def _tmrp_setup(
    ax: float,
    ay: float,
    ja: int,
    ia: int,
    bx: float,
    by: float,
    jb: int,
    ib: int,
    cx: float,
    cy: float,
    jc: int,
    ic: int,
    vals: np.ndarray,
    xa: int,
    xb: int,
    y0: int,
    y1: int,
    t: np.ndarray,
    ti: np.ndarray,
    slot: int,
) -> bool:
    """
    Set up one triangle (corners at source (row, column) (ja, ia), ...) in lane-pass slot ``slot``.

    Returns False when it draws nothing in columns xa..xb, rows y0..y1 (outside, or degenerate).
    """
    x0, x1, ya, yb = _bbox(ax, ay, bx, by, cx, cy, xa, xb, y0, y1)
    if x0 > x1:
        return False
    (ok, o0x, o0y, d0x, d0y, s0, o1x, o1y, d1x, d1y, s1, o2x, o2y, d2x, d2y, s2,
     area) = _oriented_edges(ax, ay, bx, by, cx, cy)  # fmt: skip
    if not ok:
        return False  # degenerate: the reference would poison its pixels with 0/0
    inv = 1.0 / area
    _store_edge(t, slot, 0, _edge_bound(s0, d0y), o0x, o0y, d0x, d0y)
    _store_edge(t, slot, 5, _edge_bound(s1, d1y), o1x, o1y, d1x, d1y)
    _store_edge(t, slot, 10, _edge_bound(s2, d2y), o2x, o2y, d2x, d2y)
    t[slot, 15] = s0
    t[slot, 16] = s1
    t[slot, 17] = s2
    t[slot, 18] = d0x
    t[slot, 19] = d1x
    t[slot, 20] = d2x
    t[slot, 21] = o0y
    t[slot, 22] = o1y
    t[slot, 23] = o2y
    t[slot, 24] = d0y * o0x
    t[slot, 25] = d1y * o1x
    t[slot, 26] = d2y * o2x
    t[slot, 27] = inv
    t[slot, 28] = -s0 * d0y * inv
    t[slot, 29] = -s1 * d1y * inv
    t[slot, 30] = -s2 * d2y * inv
    ws = vals.shape[2]
    t[slot, 31] = float(ja * ws + ia)
    t[slot, 32] = float(jb * ws + ib)
    t[slot, 33] = float(jc * ws + ic)
    t[slot, 34], t[slot, 35], t[slot, 36] = float(ja), float(jb), float(jc)
    t[slot, 37], t[slot, 38], t[slot, 39] = float(ia), float(ib), float(ic)
    for c in range(vals.shape[0]):
        t[slot, _TSLOT + 3 * c] = vals[c, ja, ia]
        t[slot, _TSLOT + 3 * c + 1] = vals[c, jb, ib]
        t[slot, _TSLOT + 3 * c + 2] = vals[c, jc, ic]
    ti[slot, 0] = x0
    ti[slot, 1] = x1
    ti[slot, 2] = ya
    ti[slot, 3] = yb
    return True


@njit(cache=True, nogil=True, inline='always')
def _quad_triangle(
    g0: float, g1: float, g2: float, dy0: float, dy1: float, dy2: float, area: float
) -> tuple[bool, float, float, float, float, float, float, float, float, float, float, float, float, float]:
    """
    One triangle of a full cell from its edges' direction signs, dy and signed area.

    g is +1 where the edge runs from its canonical origin, the area as _oriented_edges computes it. Returns (ok, s0, s1, s2, inv, the edges' left and right pads (see _store_edge), ba, bb, bc): the signs
    normalised to a positive area, as _oriented_edges and _tmrp_setup have them.
    """
    ok, g0, g1, g2, area = _orient(g0, g1, g2, area)
    inv = 1.0 / area if ok else 0.0
    lp0, rp0 = _pads(_edge_bound(g0, dy0))
    lp1, rp1 = _pads(_edge_bound(g1, dy1))
    lp2, rp2 = _pads(_edge_bound(g2, dy2))
    return ok, g0, g1, g2, inv, lp0, rp0, lp1, rp1, lp2, rp2, -g0 * dy0 * inv, -g1 * dy1 * inv, -g2 * dy2 * inv


@njit(cache=True, nogil=True, inline='always')
def _quad_edge(ax: float, ay: float, bx: float, by: float) -> tuple[float, float, float, float, float, float, float]:
    """Canonical edge a-b (see _edge_setup) as (ox, oy, dx, dy, direction sign of a->b, slope dx/dy, dy * ox)."""
    ox, oy, dx, dy, g = _edge_setup(ax, ay, bx, by)
    return ox, oy, dx, dy, g, (dx / dy if dy != 0.0 else 0.0), dy * ox


@njit(cache=True, nogil=True, inline='always')
def _quad_row(
    on: bool,
    fx0: float,
    fx1: float,
    xc0: float,
    xc1: float,
    xc2: float,
    lp0: float,
    rp0: float,
    lp1: float,
    rp1: float,
    lp2: float,
    rp2: float,
    ev0: float,
    ev1: float,
    ev2: float,
    s0: float,
    s1: float,
    s2: float,
    inv: float,
) -> tuple[float, float, float, float, float]:
    """One triangle's row (lo, hi, ca, cb, cc) from its edges' crossings xc and values ev (lo > hi when off)."""
    if not on:
        return np.inf, -np.inf, 0.0, 0.0, 0.0
    lo = max(fx0, xc0 + lp0, xc1 + lp1, xc2 + lp2)
    hi = min(fx1, xc0 + rp0, xc1 + rp1, xc2 + rp2)
    return lo, hi, s0 * ev0 * inv, s1 * ev1 * inv, s2 * ev2 * inv


@njit(cache=True, nogil=True, error_model='numpy')
def _tmrp_quad(
    u: np.ndarray,
    v: np.ndarray,
    vals: np.ndarray,
    j: int,
    i: int,
    xt0: int,
    xt1: int,
    y0: int,
    y1: int,
    t: np.ndarray,
    rb: np.ndarray,
) -> tuple[int, int, int, int]:
    """
    Set up a full cell's four triangles for _tmrp_lanes at once, sharing their six edges (each is in two).

    Writes the lane constants into t and the rows into rb, with the operations of _tmrp_setup and _tmrp_rows (so
    bit for bit their values) on the cell's corners 0 = TL, 1 = TR, 2 = BL, 3 = BR, triangles (0,1,2) (1,2,3)
    (2,3,0) (3,0,1). Returns the union's x0, x1, ya, yb in columns xt0..xt1, rows y0..y1 (x0 > x1: nothing drawn).
    """
    p0x, p0y = u[j, i], v[j, i]
    p1x, p1y = u[j, i + 1], v[j, i + 1]
    p2x, p2y = u[j + 1, i], v[j + 1, i]
    p3x, p3y = u[j + 1, i + 1], v[j + 1, i + 1]
    o01x, o01y, d01x, d01y, g01, m01, q01 = _quad_edge(p0x, p0y, p1x, p1y)
    o12x, o12y, d12x, d12y, g12, m12, q12 = _quad_edge(p1x, p1y, p2x, p2y)
    o02x, o02y, d02x, d02y, g02, m02, q02 = _quad_edge(p0x, p0y, p2x, p2y)
    o23x, o23y, d23x, d23y, g23, m23, q23 = _quad_edge(p2x, p2y, p3x, p3y)
    o13x, o13y, d13x, d13y, g13, m13, q13 = _quad_edge(p1x, p1y, p3x, p3y)
    o03x, o03y, d03x, d03y, g03, m03, q03 = _quad_edge(p0x, p0y, p3x, p3y)
    # direction signs of each triangle's edges b->c, c->a, a->b (-g: the edge runs the other way; coincident
    # corners, where that differs from _edge_setup, make the triangle degenerate and skipped either way)
    ok0, s00, s01, s02, inv0, lp00, rp00, lp01, rp01, lp02, rp02, ba0, bb0, bc0 = _quad_triangle(
        g12, -g02, g01, d12y, d02y, d01y, g01 * (d01x * (p2y - o01y) - d01y * (p2x - o01x))
    )
    ok1, s10, s11, s12, inv1, lp10, rp10, lp11, rp11, lp12, rp12, ba1, bb1, bc1 = _quad_triangle(
        g23, -g13, g12, d23y, d13y, d12y, g12 * (d12x * (p3y - o12y) - d12y * (p3x - o12x))
    )
    ok2, s20, s21, s22, inv2, lp20, rp20, lp21, rp21, lp22, rp22, ba2, bb2, bc2 = _quad_triangle(
        -g03, g02, g23, d03y, d02y, d23y, g23 * (d23x * (p0y - o23y) - d23y * (p0x - o23x))
    )
    ok3, s30, s31, s32, inv3, lp30, rp30, lp31, rp31, lp32, rp32, ba3, bb3, bc3 = _quad_triangle(
        g01, g13, -g03, d01y, d13y, d03y, -g03 * (d03x * (p1y - o03y) - d03y * (p1x - o03x))
    )
    ax0, ax1, aya, ayb = _bbox(p0x, p0y, p1x, p1y, p2x, p2y, xt0, xt1, y0, y1)
    bx0, bx1, bya, byb = _bbox(p1x, p1y, p2x, p2y, p3x, p3y, xt0, xt1, y0, y1)
    cx0, cx1, cya, cyb = _bbox(p2x, p2y, p3x, p3y, p0x, p0y, xt0, xt1, y0, y1)
    dx0, dx1, dya, dyb = _bbox(p3x, p3y, p0x, p0y, p1x, p1y, xt0, xt1, y0, y1)
    ok0 = ok0 and ax0 <= ax1
    ok1 = ok1 and bx0 <= bx1
    ok2 = ok2 and cx0 <= cx1
    ok3 = ok3 and dx0 <= dx1
    x0 = xt1 + 1
    x1 = xt0
    ya = y1 + 1
    yb = y0
    if ok0:
        x0, x1, ya, yb = min(x0, ax0), max(x1, ax1), min(ya, aya), max(yb, ayb)
    if ok1:
        x0, x1, ya, yb = min(x0, bx0), max(x1, bx1), min(ya, bya), max(yb, byb)
    if ok2:
        x0, x1, ya, yb = min(x0, cx0), max(x1, cx1), min(ya, cya), max(yb, cyb)
    if ok3:
        x0, x1, ya, yb = min(x0, dx0), max(x1, dx1), min(ya, dya), max(yb, dyb)
    if x0 > x1:
        return x0, x1, ya, yb
    fx0 = float(x0)
    for r in range(yb - ya + 1):
        y = ya + r
        fy = float(y)
        xc01 = o01x + m01 * (fy - o01y)
        xc12 = o12x + m12 * (fy - o12y)
        xc02 = o02x + m02 * (fy - o02y)
        xc23 = o23x + m23 * (fy - o23y)
        xc13 = o13x + m13 * (fy - o13y)
        xc03 = o03x + m03 * (fy - o03y)
        ev01 = d01x * (fy - o01y) + q01
        ev12 = d12x * (fy - o12y) + q12
        ev02 = d02x * (fy - o02y) + q02
        ev23 = d23x * (fy - o23y) + q23
        ev13 = d13x * (fy - o13y) + q13
        ev03 = d03x * (fy - o03y) + q03
        g = r * 4 * _RB
        rb[g], rb[g + 1], rb[g + 2], rb[g + 3], rb[g + 4] = _quad_row(
            ok0 and aya <= y <= ayb, float(ax0), float(ax1), xc12, xc02, xc01, lp00, rp00, lp01, rp01, lp02, rp02,
            ev12, ev02, ev01, s00, s01, s02, inv0,
        )  # fmt: skip
        rb[g + 5], rb[g + 6], rb[g + 7], rb[g + 8], rb[g + 9] = _quad_row(
            ok1 and bya <= y <= byb, float(bx0), float(bx1), xc23, xc13, xc12, lp10, rp10, lp11, rp11, lp12, rp12,
            ev23, ev13, ev12, s10, s11, s12, inv1,
        )  # fmt: skip
        rb[g + 10], rb[g + 11], rb[g + 12], rb[g + 13], rb[g + 14] = _quad_row(
            ok2 and cya <= y <= cyb, float(cx0), float(cx1), xc03, xc02, xc23, lp20, rp20, lp21, rp21, lp22, rp22,
            ev03, ev02, ev23, s20, s21, s22, inv2,
        )  # fmt: skip
        rb[g + 15], rb[g + 16], rb[g + 17], rb[g + 18], rb[g + 19] = _quad_row(
            ok3 and dya <= y <= dyb, float(dx0), float(dx1), xc01, xc13, xc03, lp30, rp30, lp31, rp31, lp32, rp32,
            ev01, ev13, ev03, s30, s31, s32, inv3,
        )  # fmt: skip
        for q in range(4):
            rb[g + 5 * q] -= fx0
            rb[g + 5 * q + 1] -= fx0
    # lane constants; a triangle that draws nothing covers no lane, its constants only have to be finite
    t[0, 28], t[0, 29], t[0, 30] = (ba0, bb0, bc0) if ok0 else (0.0, 0.0, 0.0)
    t[1, 28], t[1, 29], t[1, 30] = (ba1, bb1, bc1) if ok1 else (0.0, 0.0, 0.0)
    t[2, 28], t[2, 29], t[2, 30] = (ba2, bb2, bc2) if ok2 else (0.0, 0.0, 0.0)
    t[3, 28], t[3, 29], t[3, 30] = (ba3, bb3, bc3) if ok3 else (0.0, 0.0, 0.0)
    ws = u.shape[1]
    f0 = float(j * ws + i)
    f1 = f0 + 1.0
    f2 = f0 + ws
    f3 = f2 + 1.0
    t[0, 31], t[0, 32], t[0, 33] = f0, f1, f2
    t[1, 31], t[1, 32], t[1, 33] = f1, f2, f3
    t[2, 31], t[2, 32], t[2, 33] = f2, f3, f0
    t[3, 31], t[3, 32], t[3, 33] = f3, f0, f1
    r0, r1, c0, c1 = float(j), float(j + 1), float(i), float(i + 1)
    t[0, 34], t[0, 35], t[0, 36], t[0, 37], t[0, 38], t[0, 39] = r0, r0, r1, c0, c1, c0
    t[1, 34], t[1, 35], t[1, 36], t[1, 37], t[1, 38], t[1, 39] = r0, r1, r1, c1, c0, c1
    t[2, 34], t[2, 35], t[2, 36], t[2, 37], t[2, 38], t[2, 39] = r1, r1, r0, c0, c1, c0
    t[3, 34], t[3, 35], t[3, 36], t[3, 37], t[3, 38], t[3, 39] = r1, r0, r0, c1, c0, c1
    for c in range(vals.shape[0]):
        q = _TSLOT + 3 * c
        w0 = vals[c, j, i]
        w1 = vals[c, j, i + 1]
        w2 = vals[c, j + 1, i]
        w3 = vals[c, j + 1, i + 1]
        t[0, q], t[0, q + 1], t[0, q + 2] = w0, w1, w2
        t[1, q], t[1, q + 1], t[1, q + 2] = w1, w2, w3
        t[2, q], t[2, q + 1], t[2, q + 2] = w2, w3, w0
        t[3, q], t[3, q + 1], t[3, q + 2] = w3, w0, w1
    return x0, x1, ya, yb


@njit(cache=True, nogil=True, inline='always')
def _lane(
    fk: float, fx: float, lo: float, hi: float, ca: float, ba: float, cb: float, bb: float, cc: float, bc: float
) -> tuple[bool, float, float, float, float]:
    """One lane of one triangle: (inside, la, lb, lc, w = max lambda) at column fx (lane fk of the row)."""
    la = ca + ba * fx
    lb = cb + bb * fx
    lc = cc + bc * fx
    return (fk >= lo) & (fk <= hi), la, lb, lc, max(la, lb, lc)


@njit(cache=True, nogil=True, inline='always')
def _lane_sum(ins: bool, w: float, val: float, sw: float, sv: float, n: float) -> tuple[float, float, float]:
    """Add one lane's contribution (when inside) to Σw, Σw·val and the count."""
    return sw + (w if ins else 0.0), sv + (w * val if ins else 0.0), n + (1.0 if ins else 0.0)


@njit(cache=True, nogil=True, inline='always')
def _lane_best(
    ins: bool, la: float, lb: float, lc: float, fa: float, fb: float, fc: float, bw: float, bv: float
) -> tuple[float, float]:
    """Keep the heaviest contribution (first of equals) and its dominant vertex (ties to the higher corner)."""
    w = la
    d = fa
    w, d = (lb, fb) if lb >= w else (w, d)
    w, d = (lc, fc) if lc >= w else (w, d)
    heavier = ins & (w > bw)
    return (w if heavier else bw), (d if heavier else bv)


@njit(cache=True, nogil=True, inline='always')
def _lane_ref(
    ins: bool, la: float, lb: float, lc: float, key: float, k: tuple[float, ...], rv: float, ri: float, rj: float
) -> tuple[float, float, float]:
    """Keep the first min of key (V times the filter's sign) and its dominant vertex's column and row."""
    better = ins & (key < rv)
    di = _lane_dom(la, lb, lc, k[3], k[4], k[5])
    dj = _lane_dom(la, lb, lc, k[0], k[1], k[2])
    return (key if better else rv), (di if better else ri), (dj if better else rj)


@njit(cache=True, nogil=True, inline='always')
def _lane_keep(
    ins: bool, w: float, val: float, sw: float, sv: float, sg: float, n: float
) -> tuple[float, float, float, float]:
    """Add a kept contribution to Σw, Σw·val, the first kept value and the count."""
    return (
        sw + (w if ins else 0.0),
        sv + (w * val if ins else 0.0),
        val if ins & (n == 0.0) else sg,
        n + (1.0 if ins else 0.0),
    )


@njit(cache=True, nogil=True, error_model='numpy')
def _tmrp_rows(t: np.ndarray, ti: np.ndarray, n_tri: int, x0: int, ya: int, yb: int, n_ch: int, rb: np.ndarray) -> None:
    """
    Row scratch rb of the lane pass for the n_tri (1-4) triangles set up in t, ti (see _tmrp_setup), rows ya..yb.

    Per row and slot: lo, hi relative to column x0, and the barycentrics' row offsets ca, cb, cc; a slot that does
    not reach the row (or is unused) gets lo = inf, hi = -inf. Unused slots' lane constants are zeroed.
    """
    fx0 = float(x0)
    for r in range(yb - ya + 1):
        fy = float(ya + r)
        for s in range(4):
            q = (r * 4 + s) * _RB
            if s >= n_tri or fy < ti[s, 2] or fy > ti[s, 3]:
                rb[q] = np.inf
                rb[q + 1] = -np.inf
                rb[q + 2] = 0.0
                rb[q + 3] = 0.0
                rb[q + 4] = 0.0
                continue
            lo, hi = _bound(t[s, 0], t[s, 1], t[s, 2], t[s, 3], t[s, 4], fy, float(ti[s, 0]), float(ti[s, 1]))
            lo, hi = _bound(t[s, 5], t[s, 6], t[s, 7], t[s, 8], t[s, 9], fy, lo, hi)
            lo, hi = _bound(t[s, 10], t[s, 11], t[s, 12], t[s, 13], t[s, 14], fy, lo, hi)
            inv = t[s, 27]
            rb[q] = lo - fx0
            rb[q + 1] = hi - fx0
            rb[q + 2] = t[s, 15] * (t[s, 18] * (fy - t[s, 21]) + t[s, 24]) * inv
            rb[q + 3] = t[s, 16] * (t[s, 19] * (fy - t[s, 22]) + t[s, 25]) * inv
            rb[q + 4] = t[s, 17] * (t[s, 20] * (fy - t[s, 23]) + t[s, 26]) * inv
    for s in range(n_tri, 4):
        for k in range(_TSLOT + 3 * n_ch):
            t[s, k] = 0.0


@njit(cache=True, nogil=True, inline='always')
def _lane_dom(la: float, lb: float, lc: float, fa: float, fb: float, fc: float) -> float:
    """The dominant corner's fa, fb or fc: argmax lambda, ties to the later corner."""
    w = la
    d = fa
    w, d = (lb, fb) if lb >= w else (w, d)
    return fc if lc >= w else d


@njit(cache=True, nogil=True, inline='always')
def _lane_kept(
    ins: bool, marked: bool, filtered: bool, la: float, lb: float, lc: float, ri: float, rj: float, t: tuple[float, ...]
) -> bool:
    """Whether a marked pixel keeps a contribution: inside, and its dominant vertex in the reference's window."""
    di = _lane_dom(la, lb, lc, t[3], t[4], t[5])
    dj = _lane_dom(la, lb, lc, t[0], t[1], t[2])
    return ins & marked & ((not filtered) | ((abs(di - ri) <= 1.0) & (abs(dj - rj) <= 1.0)))


@njit(cache=True, nogil=True, error_model='numpy')
def _tmrp_lanes(
    t: np.ndarray,
    x0: int,
    x1: int,
    ya: int,
    yb: int,
    y0: int,
    xt0: int,
    cell: float,
    step: int,
    sgn: float,
    track_best: bool,
    st: np.ndarray,
    rb: np.ndarray,
) -> None:
    """
    One step of the lane pass for one cell: its four triangle slots (lane constants in t, rows in rb).

    The cell's union is x0..x1, ya..yb. st is the thread's lane-pass state (see LANE_PLANE; row 0 = target row y0, column 0 = target column xt0).
    Row y of a triangle covers the integer x with lo <= x <= hi, lo and hi its edges' crossings (closed edges,
    crack-free), and at x the barycentrics are la = ca(y) + ba * x, .... Steps (see TMRP_ROWS): _SUM_ALL every
    contribution; _REFERENCE the first min (sgn = 1) or max (sgn = -1) of V of each marked pixel; _KEEP the
    contributions of marked pixels in their reference's window (all without a filter, sgn = 0), with the
    single-contribution value.
    """
    n_ch = (t.shape[1] - _TSLOT) // 3
    fx0 = float(x0)
    n_lanes = ((x1 - x0) // 4 + 1) * 4
    ba0, bb0, bc0 = t[0, 28], t[0, 29], t[0, 30]
    ba1, bb1, bc1 = t[1, 28], t[1, 29], t[1, 30]
    ba2, bb2, bc2 = t[2, 28], t[2, 29], t[2, 30]
    ba3, bb3, bc3 = t[3, 28], t[3, 29], t[3, 30]
    # corner rows and columns of each slot (for the reference's window)
    k0 = (t[0, 34], t[0, 35], t[0, 36], t[0, 37], t[0, 38], t[0, 39])
    k1 = (t[1, 34], t[1, 35], t[1, 36], t[1, 37], t[1, 38], t[1, 39])
    k2 = (t[2, 34], t[2, 35], t[2, 36], t[2, 37], t[2, 38], t[2, 39])
    k3 = (t[3, 34], t[3, 35], t[3, 36], t[3, 37], t[3, 38], t[3, 39])
    filtered = sgn != 0.0
    # Each lane loop below loads its row's bounds and offsets from rb into locals itself: a helper taking rb
    # inlined per row costs a reference-count pair per row (measured), and loads inside the lane loop would be
    # re-done per lane (the compiler cannot prove rb and st apart).
    f_n = np.uint64(_F_N * LANE_PLANE)
    f_mark = np.uint64(_F_MARK * LANE_PLANE)
    f_ri = np.uint64(_F_RI * LANE_PLANE)
    f_rj = np.uint64(_F_RJ * LANE_PLANE)
    if step == _REFERENCE:
        va0, vb0, vc0 = t[0, _TSLOT] * sgn, t[0, _TSLOT + 1] * sgn, t[0, _TSLOT + 2] * sgn
        va1, vb1, vc1 = t[1, _TSLOT] * sgn, t[1, _TSLOT + 1] * sgn, t[1, _TSLOT + 2] * sgn
        va2, vb2, vc2 = t[2, _TSLOT] * sgn, t[2, _TSLOT + 1] * sgn, t[2, _TSLOT + 2] * sgn
        va3, vb3, vc3 = t[3, _TSLOT] * sgn, t[3, _TSLOT + 1] * sgn, t[3, _TSLOT + 2] * sgn
        f_rv = np.uint64(_F_RV * LANE_PLANE)
        for r in range(yb - ya + 1):
            g = r * 4 * _RB
            lo0, hi0, ca0, cb0, cc0 = rb[g], rb[g + 1], rb[g + 2], rb[g + 3], rb[g + 4]
            lo1, hi1, ca1, cb1, cc1 = rb[g + 5], rb[g + 6], rb[g + 7], rb[g + 8], rb[g + 9]
            lo2, hi2, ca2, cb2, cc2 = rb[g + 10], rb[g + 11], rb[g + 12], rb[g + 13], rb[g + 14]
            lo3, hi3, ca3, cb3, cc3 = rb[g + 15], rb[g + 16], rb[g + 17], rb[g + 18], rb[g + 19]
            base = np.uint64((ya + r - y0) * _STRIDE + x0 - xt0)
            for k in range(n_lanes):
                fk = float(k)
                fx = fx0 + fk
                p = base + np.uint64(k)
                marked = st[f_mark + p] > 0.0
                rv = st[f_rv + p]
                ri = st[f_ri + p]
                rj = st[f_rj + p]
                # V * sgn (exact): the first min of it is the first min (max) of V
                i0, la, lb, lc, _ = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
                rv, ri, rj = _lane_ref(i0 & marked, la, lb, lc, la * va0 + lb * vb0 + lc * vc0, k0, rv, ri, rj)
                i1, la, lb, lc, _ = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
                rv, ri, rj = _lane_ref(i1 & marked, la, lb, lc, la * va1 + lb * vb1 + lc * vc1, k1, rv, ri, rj)
                i2, la, lb, lc, _ = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
                rv, ri, rj = _lane_ref(i2 & marked, la, lb, lc, la * va2 + lb * vb2 + lc * vc2, k2, rv, ri, rj)
                i3, la, lb, lc, _ = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
                rv, ri, rj = _lane_ref(i3 & marked, la, lb, lc, la * va3 + lb * vb3 + lc * vc3, k3, rv, ri, rj)
                st[f_rv + p] = rv
                st[f_ri + p] = ri
                st[f_rj + p] = rj
        return
    # channel 0 last: it keeps the count, which the other channels' single values read first
    for cc in range(n_ch):
        c = (cc + 1) % n_ch
        q = _TSLOT + 3 * c
        va0, vb0, vc0 = t[0, q], t[0, q + 1], t[0, q + 2]
        va1, vb1, vc1 = t[1, q], t[1, q + 1], t[1, q + 2]
        va2, vb2, vc2 = t[2, q], t[2, q + 1], t[2, q + 2]
        va3, vb3, vc3 = t[3, q], t[3, q + 1], t[3, q + 2]
        sv_at = np.uint64((LANE_FIELDS + c) * LANE_PLANE)
        sg_at = np.uint64((LANE_FIELDS + n_ch + c) * LANE_PLANE)
        for r in range(yb - ya + 1):
            g = r * 4 * _RB
            lo0, hi0, ca0, cb0, cc0 = rb[g], rb[g + 1], rb[g + 2], rb[g + 3], rb[g + 4]
            lo1, hi1, ca1, cb1, cc1 = rb[g + 5], rb[g + 6], rb[g + 7], rb[g + 8], rb[g + 9]
            lo2, hi2, ca2, cb2, cc2 = rb[g + 10], rb[g + 11], rb[g + 12], rb[g + 13], rb[g + 14]
            lo3, hi3, ca3, cb3, cc3 = rb[g + 15], rb[g + 16], rb[g + 17], rb[g + 18], rb[g + 19]
            base = np.uint64((ya + r - y0) * _STRIDE + x0 - xt0)
            if step == _SUM_ALL and c == 0:
                # V also keeps Σw, the count and the cells
                for k in range(n_lanes):
                    fk = float(k)
                    fx = fx0 + fk
                    p = base + np.uint64(k)
                    sw = st[p]
                    n = st[f_n + p]
                    sv = st[sv_at + p]
                    i0, la, lb, lc, w = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
                    sw, sv, n = _lane_sum(i0, w, la * va0 + lb * vb0 + lc * vc0, sw, sv, n)
                    i1, la, lb, lc, w = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
                    sw, sv, n = _lane_sum(i1, w, la * va1 + lb * vb1 + lc * vc1, sw, sv, n)
                    i2, la, lb, lc, w = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
                    sw, sv, n = _lane_sum(i2, w, la * va2 + lb * vb2 + lc * vc2, sw, sv, n)
                    i3, la, lb, lc, w = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
                    sw, sv, n = _lane_sum(i3, w, la * va3 + lb * vb3 + lc * vc3, sw, sv, n)
                    fc = st[np.uint64(_F_CELL * LANE_PLANE) + p]
                    seen = (fc == cell) | (fc == -1.0)
                    fc = (cell if seen else -2.0) if i0 | i1 | i2 | i3 else fc
                    st[p] = sw
                    st[f_n + p] = n
                    st[np.uint64(_F_CELL * LANE_PLANE) + p] = fc
                    st[sv_at + p] = sv
            elif step == _SUM_ALL:
                for k in range(n_lanes):
                    fk = float(k)
                    fx = fx0 + fk
                    p = base + np.uint64(k)
                    sv = st[sv_at + p]
                    i0, la, lb, lc, w = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
                    _, sv, _ = _lane_sum(i0, w, la * va0 + lb * vb0 + lc * vc0, 0.0, sv, 0.0)
                    i1, la, lb, lc, w = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
                    _, sv, _ = _lane_sum(i1, w, la * va1 + lb * vb1 + lc * vc1, 0.0, sv, 0.0)
                    i2, la, lb, lc, w = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
                    _, sv, _ = _lane_sum(i2, w, la * va2 + lb * vb2 + lc * vc2, 0.0, sv, 0.0)
                    i3, la, lb, lc, w = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
                    _, sv, _ = _lane_sum(i3, w, la * va3 + lb * vb3 + lc * vc3, 0.0, sv, 0.0)
                    st[sv_at + p] = sv
            else:
                # _KEEP: Σw and the count only with channel 0 (the last); the others count locally
                for k in range(n_lanes):
                    fk = float(k)
                    fx = fx0 + fk
                    p = base + np.uint64(k)
                    marked = st[f_mark + p] > 0.0
                    ri = st[f_ri + p]
                    rj = st[f_rj + p]
                    sw = st[p]
                    n = st[f_n + p]
                    sv = st[sv_at + p]
                    sg = st[sg_at + p]
                    i0, la, lb, lc, w = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
                    i0 = _lane_kept(i0, marked, filtered, la, lb, lc, ri, rj, k0)
                    sw, sv, sg, n = _lane_keep(i0, w, la * va0 + lb * vb0 + lc * vc0, sw, sv, sg, n)
                    i1, la, lb, lc, w = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
                    i1 = _lane_kept(i1, marked, filtered, la, lb, lc, ri, rj, k1)
                    sw, sv, sg, n = _lane_keep(i1, w, la * va1 + lb * vb1 + lc * vc1, sw, sv, sg, n)
                    i2, la, lb, lc, w = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
                    i2 = _lane_kept(i2, marked, filtered, la, lb, lc, ri, rj, k2)
                    sw, sv, sg, n = _lane_keep(i2, w, la * va2 + lb * vb2 + lc * vc2, sw, sv, sg, n)
                    i3, la, lb, lc, w = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
                    i3 = _lane_kept(i3, marked, filtered, la, lb, lc, ri, rj, k3)
                    sw, sv, sg, n = _lane_keep(i3, w, la * va3 + lb * vb3 + lc * vc3, sw, sv, sg, n)
                    st[sv_at + p] = sv
                    st[sg_at + p] = sg
                    if c == 0:
                        st[p] = sw
                        st[f_n + p] = n
    if not track_best:
        return
    fa0, fb0, fc0 = t[0, 31], t[0, 32], t[0, 33]
    fa1, fb1, fc1 = t[1, 31], t[1, 32], t[1, 33]
    fa2, fb2, fc2 = t[2, 31], t[2, 32], t[2, 33]
    fa3, fb3, fc3 = t[3, 31], t[3, 32], t[3, 33]
    keep = step == _KEEP
    for r in range(yb - ya + 1):
        g = r * 4 * _RB
        lo0, hi0, ca0, cb0, cc0 = rb[g], rb[g + 1], rb[g + 2], rb[g + 3], rb[g + 4]
        lo1, hi1, ca1, cb1, cc1 = rb[g + 5], rb[g + 6], rb[g + 7], rb[g + 8], rb[g + 9]
        lo2, hi2, ca2, cb2, cc2 = rb[g + 10], rb[g + 11], rb[g + 12], rb[g + 13], rb[g + 14]
        lo3, hi3, ca3, cb3, cc3 = rb[g + 15], rb[g + 16], rb[g + 17], rb[g + 18], rb[g + 19]
        base = np.uint64((ya + r - y0) * _STRIDE + x0 - xt0)
        for k in range(n_lanes):
            fk = float(k)
            fx = fx0 + fk
            p = base + np.uint64(k)
            bw = st[np.uint64(_F_BW * LANE_PLANE) + p]
            bv = st[np.uint64(_F_BV * LANE_PLANE) + p]
            marked = (st[f_mark + p] > 0.0) | (not keep)
            ri = st[f_ri + p]
            rj = st[f_rj + p]
            f_k = filtered & keep
            i0, la, lb, lc, _ = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
            i0 = _lane_kept(i0, marked, f_k, la, lb, lc, ri, rj, k0)
            bw, bv = _lane_best(i0, la, lb, lc, fa0, fb0, fc0, bw, bv)
            i1, la, lb, lc, _ = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
            i1 = _lane_kept(i1, marked, f_k, la, lb, lc, ri, rj, k1)
            bw, bv = _lane_best(i1, la, lb, lc, fa1, fb1, fc1, bw, bv)
            i2, la, lb, lc, _ = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
            i2 = _lane_kept(i2, marked, f_k, la, lb, lc, ri, rj, k2)
            bw, bv = _lane_best(i2, la, lb, lc, fa2, fb2, fc2, bw, bv)
            i3, la, lb, lc, _ = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
            i3 = _lane_kept(i3, marked, f_k, la, lb, lc, ri, rj, k3)
            bw, bv = _lane_best(i3, la, lb, lc, fa3, fb3, fc3, bw, bv)
            st[np.uint64(_F_BW * LANE_PLANE) + p] = bw
            st[np.uint64(_F_BV * LANE_PLANE) + p] = bv


@njit(cache=True, nogil=True, inline='always')
def _any_marked(
    groups: np.ndarray, xa: float, xb: float, ya: float, yb: float, xt0: int, xt1: int, y0: int, y1: int
) -> bool:
    """Whether any group of the tile (columns xt0..xt1, rows y0..y1) within xa..xb, ya..yb holds a marked pixel."""
    if not (xa <= xb):  # NaN: no range known
        xa = float(xt0)
        xb = float(xt1)
    if not (ya <= yb):
        ya = float(y0)
        yb = float(y1)
    if xb < xt0 or xa > xt1 or yb < y0 or ya > y1:
        return False
    # clipped to the tile before any conversion to int (a range may reach far beyond the image)
    qa = (int(max(xa, float(xt0))) - xt0) // MARK_COLS
    qb = (int(min(xb, float(xt1))) - xt0) // MARK_COLS
    ra = (int(max(ya, float(y0))) - y0) // MARK_ROWS
    rb = (int(min(yb, float(y1))) - y0) // MARK_ROWS
    found = False
    for gr in range(ra, rb + 1):
        for q in range(qa, qb + 1):
            found |= groups[gr, q]
    return found


@njit(cache=True, nogil=True)
def _tmrp_ranges(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """
    Target ranges of the cells of each source row, per block of BLOCK cells and for the whole row.

    Returns (4, Hs - 1, n_blocks + 1): v min, v max, u min, u max; column n_blocks is the whole row.
    """
    lo, hi = _block_ranges(v, 2)
    ulo, uhi = _block_ranges(u, 2)
    n_rows, n_blocks = lo.shape
    ranges = np.empty((4, n_rows, n_blocks + 1))
    for j in range(n_rows):
        for blk in range(n_blocks):
            ranges[0, j, blk] = lo[j, blk]
            ranges[1, j, blk] = hi[j, blk]
            ranges[2, j, blk] = ulo[j, blk]
            ranges[3, j, blk] = uhi[j, blk]
        ranges[0, j, n_blocks] = lo[j].min() if n_blocks > 0 else np.inf
        ranges[1, j, n_blocks] = hi[j].max() if n_blocks > 0 else -np.inf
        ranges[2, j, n_blocks] = ulo[j].min() if n_blocks > 0 else np.inf
        ranges[3, j, n_blocks] = uhi[j].max() if n_blocks > 0 else -np.inf
    return ranges


@njit(cache=True, nogil=True, inline='always')
def _reaches(ranges: np.ndarray, j: int, blk: int, xt0: int, xt1: int, y0: int, y1: int) -> bool:
    """Whether block blk (the whole row: blk = n_blocks) of source row j may reach the tile (NaN: it may)."""
    return not (ranges[1, j, blk] < y0 or ranges[0, j, blk] > y1 or ranges[3, j, blk] < xt0 or ranges[2, j, blk] > xt1)


@njit(cache=True, nogil=True, inline='always')
def _valid_corners(u: np.ndarray, j: int, i: int, idx: np.ndarray) -> tuple[int, float, float]:
    """Codes of cell (i, j)'s valid corners in corner order into idx; returns (how many, their min u, max u)."""
    n = 0
    cu0 = np.inf
    cu1 = -np.inf
    for c in range(4):
        jj = j + (c >> 1)
        ii = i + (c & 1)
        uu = u[jj, ii]
        if not math.isnan(uu):
            idx[n] = (jj << VCODE_SHIFT) | ii
            n += 1
            cu0 = min(cu0, uu)
            cu1 = max(cu1, uu)
    return n, cu0, cu1


@njit(cache=True, nogil=True, inline='always')
def _tmrp_corners(idx: np.ndarray, n: int, t: int) -> tuple[int, int, int]:
    """
    Corner codes of a cell's triangle t: the reference's triangles and corner order.

    3 valid corners: the one triangle of them in order; 4: (TL,TR,BL) (TR,BL,BR) (BL,BR,TL) (BR,TL,TR).
    """
    if n == 4:
        return idx[t], idx[(t + 1) % 4], idx[(t + 2) % 4]
    return idx[0], idx[1], idx[2]


@njit(cache=True, nogil=True)
def _tmrp_lane_pass(
    u: np.ndarray,
    v: np.ndarray,
    vals: np.ndarray,
    ranges: np.ndarray,
    y0: int,
    y1: int,
    xt0: int,
    xt1: int,
    step: int,
    sgn: float,
    track_best: bool,
    st: np.ndarray,
    groups: np.ndarray,
) -> None:
    """
    One step of the lane pass (see TMRP_ROWS) for every cell reaching the tile, in row-major order.

    The steps after _SUM_ALL only visit cells that may reach a group holding a marked pixel.
    """
    hs, ws = u.shape
    n_ch = vals.shape[0]
    t = np.empty((4, _TSLOT + 3 * n_ch))
    ti = np.empty((4, 4), np.int64)
    rb = np.empty(TMRP_ROWS * 4 * _RB)
    idx = np.empty(4, np.int64)
    n_blocks = ranges.shape[2] - 1
    culled = step != _SUM_ALL
    for j in range(hs - 1):
        if not _reaches(ranges, j, n_blocks, xt0, xt1, y0, y1):
            continue
        for blk in range(n_blocks):
            if not _reaches(ranges, j, blk, xt0, xt1, y0, y1):
                continue
            if culled and not _any_marked(
                groups, ranges[2, j, blk], ranges[3, j, blk], ranges[0, j, blk], ranges[1, j, blk], xt0, xt1, y0, y1
            ):
                continue
            for i in range(blk * BLOCK, min(ws - 1, (blk + 1) * BLOCK)):
                n, cu0, cu1 = _valid_corners(u, j, i, idx)
                if n < 3 or cu1 < xt0 or cu0 > xt1:
                    continue
                if culled:
                    cv0 = min(v[j, i], v[j, i + 1], v[j + 1, i], v[j + 1, i + 1])  # NaN: no range known
                    cv1 = max(v[j, i], v[j, i + 1], v[j + 1, i], v[j + 1, i + 1])
                    if not _any_marked(groups, cu0, cu1, cv0, cv1, xt0, xt1, y0, y1):
                        continue
                cell = float(j * ws + i)
                if n == 4:
                    x0, x1, ya, yb = _tmrp_quad(u, v, vals, j, i, xt0, xt1, y0, y1, t, rb)
                    if x0 <= x1:
                        _tmrp_lanes(t, x0, x1, ya, yb, y0, xt0, cell, step, sgn, track_best, st, rb)
                    continue
                n_tri = 0
                for tr in range(1 if n == 3 else 4):
                    pa, pb, pc = _tmrp_corners(idx, n, tr)
                    ja, ia = pa >> VCODE_SHIFT, pa & VCODE_MASK
                    jb, ib = pb >> VCODE_SHIFT, pb & VCODE_MASK
                    jc, ic = pc >> VCODE_SHIFT, pc & VCODE_MASK
                    if _tmrp_setup(
                        u[ja, ia], v[ja, ia], ja, ia, u[jb, ib], v[jb, ib], jb, ib, u[jc, ic], v[jc, ic], jc, ic,
                        vals, xt0, xt1, y0, y1, t, ti, n_tri,
                    ):  # fmt: skip
                        n_tri += 1
                if n_tri == 0:
                    continue
                x0 = ti[0, 0]
                x1 = ti[0, 1]
                ya = ti[0, 2]
                yb = ti[0, 3]
                for s in range(1, n_tri):
                    x0 = min(x0, ti[s, 0])
                    x1 = max(x1, ti[s, 1])
                    ya = min(ya, ti[s, 2])
                    yb = max(yb, ti[s, 3])
                _tmrp_rows(t, ti, n_tri, x0, ya, yb, n_ch, rb)
                _tmrp_lanes(t, x0, x1, ya, yb, y0, xt0, cell, step, sgn, track_best, st, rb)


@njit(cache=True, nogil=True, parallel=True)
def raster_tmrp(
    u: np.ndarray,
    v: np.ndarray,
    vals: np.ndarray,
    filter_mode: int,
    s_state: np.ndarray,
    s_groups: np.ndarray,
    out: np.ndarray,
    best_vertex: np.ndarray,
    plane0: np.ndarray,
    conv: np.ndarray,
) -> None:
    """
    The paper's eq. 7 on a source-raster grid of target positions (u, v) and values vals (C, Hs, Ws).

    Channel 0 is V, the value the min/max reference filter compares; every channel is blended with the same
    contributions. out (C, H, W) float64 gets NaN where no contribution survives. best_vertex (H, W) int32 gets
    the flat source index of the dominant vertex of the heaviest surviving contribution (-1 where empty), or is
    (0, 0) and then not tracked. plane0 (H, W) of any numeric dtype, unless (0, 0), takes channel 0 instead of out[0],
    converted as finish_plane converts with conv = (scale, round (0 or 1), lo, hi, fill). Per-thread tile scratch, allocated once by the caller: s_state (threads,
    (LANE_FIELDS + 2 C) * LANE_PLANE) float64 and s_groups (threads, TMRP_ROWS // MARK_ROWS, TMRP_TILE_COLS //
    MARK_COLS) bool.
    """
    height = out.shape[1]
    width = out.shape[2]
    n_ch = vals.shape[0]
    track_best = best_vertex.shape[0] > 0
    sgn = 1.0 if filter_mode == FILTER_MIN else (-1.0 if filter_mode == FILTER_MAX else 0.0)
    ranges = _tmrp_ranges(u, v)
    n_bands = (height + TMRP_ROWS - 1) // TMRP_ROWS
    n_tiles = (width + TMRP_TILE_COLS - 1) // TMRP_TILE_COLS
    n_items = n_bands * n_tiles
    stride = _spread_stride(n_items)
    for k in prange(n_items):
        tid = numba.get_thread_id()  # type: ignore[attr-defined]
        # a static schedule gives each thread a contiguous run of k: spread it over the whole image
        item = (k * stride) % n_items
        band = item // n_tiles
        y0 = np.int64(band * TMRP_ROWS)
        y1 = np.int64(min(height, y0 + TMRP_ROWS) - 1)
        xt0 = np.int64((item % n_tiles) * TMRP_TILE_COLS)
        xt1 = np.int64(min(width, xt0 + TMRP_TILE_COLS) - 1)
        rows = y1 - y0 + 1
        cols = xt1 - xt0 + 1
        st = s_state[tid]
        groups = s_groups[tid]
        _lane_reset(st, rows, cols, n_ch, track_best)
        # the step as a plain int64, not a literal: one compiled lane pass instead of three (tmrp compiled in 65 s,
        # now 41 s), the same speed (measured in one process: within 3 % either way at #1 and #2)
        _tmrp_lane_pass(u, v, vals, ranges, y0, y1, xt0, xt1, np.int64(_SUM_ALL), sgn, track_best, st, groups)
        if _mark(st, rows, cols, n_ch, sgn != 0.0, groups):
            if sgn != 0.0:
                _tmrp_lane_pass(u, v, vals, ranges, y0, y1, xt0, xt1, np.int64(_REFERENCE), sgn, track_best, st, groups)
            _tmrp_lane_pass(u, v, vals, ranges, y0, y1, xt0, xt1, np.int64(_KEEP), sgn, track_best, st, groups)
        _finish_lanes(st, rows, cols, y0, xt0, track_best, out, best_vertex, plane0, conv)


@njit(cache=True, nogil=True)
def _spread_stride(n: int) -> int:
    """A stride coprime to n near n / golden ratio: k -> k * stride % n permutes 0..n-1 and spreads any run of k."""
    stride = max(1, int(n * 0.618))
    while True:
        a, b = stride, n
        while b:
            a, b = b, a % b
        if a == 1:
            return stride
        stride += 1


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
def _mark(st: np.ndarray, rows: int, cols: int, n_ch: int, filtered: bool, groups: np.ndarray) -> bool:
    """
    Mark the pixels the _REFERENCE and _KEEP steps re-do, and empty their sums.

    Marked: a single contribution (its value is its own, not w·val / w), or (filtered) contributions from more than
    one cell. Fills the marked plane and groups (see MARK_ROWS); returns whether any pixel is marked.
    """
    groups[:] = False
    any_marked = False
    f_n = np.uint64(_F_N * LANE_PLANE)
    f_mark = np.uint64(_F_MARK * LANE_PLANE)
    for r in range(rows):
        at = np.uint64(r * _STRIDE)
        n_marked = 0.0
        for xl in range(cols):
            p = at + np.uint64(xl)
            m = (st[f_n + p] == 1.0) | (filtered & (st[np.uint64(_F_CELL * LANE_PLANE) + p] == -2.0))
            st[f_mark + p] = 1.0 if m else 0.0
            n_marked += 1.0 if m else 0.0
        if n_marked == 0.0:
            continue
        any_marked = True
        for xl in range(cols):
            p = at + np.uint64(xl)
            if st[f_mark + p] > 0.0:
                groups[r // MARK_ROWS, xl // MARK_COLS] = True
                st[p] = 0.0
                st[f_n + p] = 0.0
                st[np.uint64(_F_BW * LANE_PLANE) + p] = 0.0
                st[np.uint64(_F_BV * LANE_PLANE) + p] = -1.0
                st[np.uint64(_F_RV * LANE_PLANE) + p] = np.inf
                for c in range(n_ch):
                    st[np.uint64((LANE_FIELDS + c) * LANE_PLANE) + p] = 0.0
    return any_marked


@njit(cache=True, nogil=True, error_model='numpy')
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
                    val = st[sv_at + np.uint64(xl)] / st[p] if n > 1.0 else st[sg_at + np.uint64(xl)]
                    plane0[uy, np.uint64(xt0 + xl)] = _convert(
                        val if n > 0.0 else math.nan, scale, round_int, lo, hi, fill
                    )
                continue
            for xl in range(cols):
                ux = np.uint64(xt0 + xl)
                p = at + np.uint64(xl)
                n = st[np.uint64(_F_N * LANE_PLANE) + p]
                val = st[sv_at + np.uint64(xl)] / st[p] if n > 1.0 else st[sg_at + np.uint64(xl)]
                out[uc, uy, ux] = val if n > 0.0 else math.nan
        if track_best:
            for xl in range(cols):
                p = at + np.uint64(xl)
                best_vertex[uy, np.uint64(xt0 + xl)] = np.int32(st[np.uint64(_F_BV * LANE_PLANE) + p])


@njit(cache=True, nogil=True, inline='always')
def _convert(val: float, scale: float, round_int: bool, lo: float, hi: float, fill: float) -> float:
    """Scale val; NaN -> fill; when round_int rounded half up, and outside [lo, hi] -> fill."""
    scaled = val * scale
    if round_int:
        r = math.floor(scaled + 0.5)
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
