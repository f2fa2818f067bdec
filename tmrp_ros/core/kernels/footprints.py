# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Edge completion for the z-buffer: every valid source sample owns its footprint.

The mesh (:mod:`.zbuffer`) spans the valid sample *centres*, so it stops half a source pixel short of every
silhouette, of every invalid region and of the raster's border, and a sample with no drawn cell (a lone sample, a
one-pixel-wide cable, noise the guard rejects everywhere) draws nothing. Here each valid sample that is not inside the
drawn mesh on all sides (a *boundary* sample: on the raster's border, or a corner of a cell that does not draw both of
its triangles) also draws its footprint, the source pixel's square [i - 0.5, i + 0.5] x [j - 0.5, j + 0.5] on the
sample's own surface extended (1/depth continued with the slope of its same-surface neighbours; fronto-parallel for
a lone sample), its two right-hand corners projected through the extrinsic and the target lens and the other two
mirrored through the sample (the rays through the source pixels' corners, :func:`corner_ray_planes`, are computed
once per calibration). A footprint pixel takes the footprint's Z (the sample's own Z at the sample) and the sample's
channel values where the mesh left the pixel empty, or where what is there lies farther than the footprint by more
than the discontinuity ratio (a foreground sample's footprint over the background it occludes); among footprints
the first writer wins unless a later one is nearer by that ratio.
Surfaces the mesh drew are therefore never changed; occlusion shadows beyond a footprint stay empty.

Parallel over target row bands (:mod:`._edges`), boundary samples in source raster order within a band: the result
does not depend on the thread count. Pixel centres at integer coordinates, (H, W) row-major, depth as the z-buffer
writes it: uint16 mm (0 invalid) or float32 m (NaN invalid).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit, prange

from tmrp_ros.core._lens import distort, distort_rational
from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels._select import opaque
from tmrp_ros.core.kernels.vertices import _normalized, _pixel, _rigid

if TYPE_CHECKING:
    from tmrp_ros.core.camera import CameraModel

#: Boundary samples per chunk whose footprints' row range is checked against a band at once.
CHUNK = 32

#: boundary_samples splits the source rows into SAMPLE_CHUNKS chunks that its threads take in parallel.
SAMPLE_CHUNKS = 8

#: Columns of a footprint row (footprint_quads): [0:8] the corners' target (u, v); [8] the sample's target Z (NaN:
#: no footprint); [9] the lowest corner v; [10:12] the sample's target (u, v); [12] its 1/Z; [13:15] the 1/Z plane's
#: gradient (per pixel in x, in y) over the footprint; [15:23] per edge k (corner k -> k + 1) its row bound
#: (_edge_rows): [15 + 2k] the inverse slope dx/dy (horizontal edge: the side it keeps), [16 + 2k] which end of a
#: row it bounds (1 left, -1 right, 0 horizontal).
QUAD_COLS = 23

#: Three inverse depths in a row are one plane when their second difference is within this share of the larger step.
PLANAR_TOLERANCE = 0.1

#: (samples, quads, chunk_lo, chunk_hi) of no footprint: what the z-buffer kernels take without edge completion.
NO_FOOTPRINTS = (np.empty(0, np.int64), np.empty((0, QUAD_COLS)), np.empty(0), np.empty(0))


@njit(cache=True, nogil=True, inline='always')
def _cells_ok(z: np.ndarray, j: int, ratio: float, out: np.ndarray) -> None:
    """
    out[i] = whether source cell (i, j) has four valid corners spanning at most ratio * z_min, for i < Ws - 1.

    Then both of its triangles pass the guard. Branch-free (NaN = invalid fails every comparison), so it vectorizes.
    """
    for i in range(z.shape[1] - 1):
        z0 = z[j, i]
        z1 = z[j, i + 1]
        z2 = z[j + 1, i]
        z3 = z[j + 1, i + 1]
        zmin = min(z0, z1, z2, z3)
        zmax = max(z0, z1, z2, z3)
        invalid = math.isnan(z0) | math.isnan(z1) | math.isnan(z2) | math.isnan(z3)
        out[i] = (zmax - zmin <= ratio * zmin) and not invalid


@njit(cache=True, nogil=True, parallel=True)
def boundary_samples(z: np.ndarray, ratio: float, rows: np.ndarray, samples: np.ndarray) -> int:
    """
    The boundary samples: valid samples not inside the drawn mesh on all sides, in raster order.

    A valid sample is inside when it is not on the raster's outer ring and its four cells have four valid corners
    spanning at most ratio * z_min (then both triangles of each pass the guard). A cell beyond that range may still
    draw both triangles when its extremes are the corners off its split diagonal; its samples count as boundary
    samples, which costs only their footprints' drawing (a footprint never changes what the mesh drew).
    z (Hs, Ws) float64 is the vertex plane of target Z (NaN = invalid); ratio the z-buffer's discontinuity ratio;
    rows (K, 3, Ws) uint8 scratch for K chunks of source rows, done in parallel (one vectorized pass over each
    chunk's cells). Writes the flat indices j * Ws + i into samples (>= Hs * Ws,) int64 and returns their number.
    """
    hs, ws = z.shape
    n_chunks = min(rows.shape[0], max(hs, 1))
    counts = np.zeros(n_chunks, np.int64)
    for c in prange(n_chunks):
        j0 = c * hs // n_chunks
        j1 = (c + 1) * hs // n_chunks
        # a chunk writes from its first pixel's index on: its samples never pass its own pixels
        counts[c] = _boundary_rows(z, ratio, j0, j1, rows[c], samples, j0 * ws) - j0 * ws
    n = counts[0]
    for c in range(1, n_chunks):  # pack the chunks' runs (each moves down: in order, no overlap hazard)
        start = (c * hs // n_chunks) * ws
        for m in range(counts[c]):
            samples[n + m] = samples[start + m]
        n += counts[c]
    return int(n)


@njit(cache=True, nogil=True)
def _boundary_rows(z: np.ndarray, ratio: float, j0: int, j1: int, rows: np.ndarray, samples: np.ndarray, n: int) -> int:
    """boundary_samples of source rows j0 <= j < j1 into samples from n on; returns the end (rows (3, Ws) scratch)."""
    hs, ws = z.shape
    for j in range(j0, j1):
        if j == 0 or j == hs - 1 or ws < 3:
            for i in range(ws):
                if not math.isnan(z[j, i]):
                    samples[n] = j * ws + i
                    n += 1
            continue
        if j == max(j0, 1):
            _cells_ok(z, j - 1, ratio, rows[1])
        rows[0, :] = rows[1, :]
        _cells_ok(z, j, ratio, rows[1])
        flags = rows[2]
        flags[0] = not math.isnan(z[j, 0])
        flags[ws - 1] = not math.isnan(z[j, ws - 1])
        for i in range(1, ws - 1):  # vectorizes; an inner sample is valid
            inner = rows[0, i - 1] & rows[0, i] & rows[1, i - 1] & rows[1, i]
            flags[i] = np.uint8(not math.isnan(z[j, i])) - np.uint8(inner)
        base = j * ws
        for i in range(ws):  # branch-free compaction
            samples[n] = base + i
            n += np.int64(flags[i])
    return n


@njit(cache=True, nogil=True, inline='always')
def _neighbour(depth: np.ndarray, depth_scale: float, j: int, i: int, w: float, ratio: float) -> tuple[float, bool]:
    """(1/depth of sample (i, j) or NaN when outside or invalid, whether it is on the surface of inverse depth w)."""
    hs, ws = depth.shape
    if j < 0 or j >= hs or i < 0 or i >= ws:
        return math.nan, False
    dn = float(depth[j, i]) * depth_scale
    if not (dn > 0.0 and dn < np.inf):
        return math.nan, False
    d = 1.0 / w
    return 1.0 / dn, abs(dn - d) <= ratio * min(dn, d)


@njit(cache=True, nogil=True, inline='always')
def _inverse_depth_slope(
    depth: np.ndarray, depth_scale: float, j: int, i: int, di: int, dj: int, ratio: float
) -> float:
    """
    d(1/depth) per source pixel along (di, dj) at sample (i, j), from the neighbours on its own surface.

    A neighbour is on the sample's surface when it is valid (> 0, finite) and its depth differs by at most ratio
    times the smaller one; central difference with both, one-sided with one, 0 with none. Both neighbours also
    count when the three inverse depths lie on a line (second difference within PLANAR_TOLERANCE of the steps): a
    plane seen at a grazing angle, whose steps exceed the ratio and whose cells the guard therefore drops.
    """
    w = 1.0 / (float(depth[j, i]) * depth_scale)
    lo, near_lo = _neighbour(depth, depth_scale, j - dj, i - di, w, ratio)
    hi, near_hi = _neighbour(depth, depth_scale, j + dj, i + di, w, ratio)
    if not math.isnan(lo) and not math.isnan(hi):
        step = max(abs(hi - w), abs(w - lo))
        if (near_lo and near_hi) or abs(hi - 2.0 * w + lo) <= PLANAR_TOLERANCE * step:
            return 0.5 * (hi - lo)
    if near_hi:
        return hi - w
    if near_lo:
        return w - lo
    return 0.0


@njit(cache=True, nogil=True, inline='always')
def _edge(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> float:
    """(b - a) x (p - a): positive when p lies left of a -> b (image coordinates, y down)."""
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@njit(cache=True, nogil=True, inline='always')
def _edge_rows(ax: float, ay: float, bx: float, by: float, sign: float) -> tuple[float, float]:
    """
    Edge a -> b of a quad of orientation sign as a row bound: (dx/dy, 1) a left end, (dx/dy, -1) a right end.

    A pixel centre (x, y) is on the inner side when sign * _edge(a, b, (x, y)) >= 0: for dy != 0 that is x >= or
    <= the edge's crossing ax + dx/dy * (y - ay); a horizontal edge gives (sign * dx, 0): the row keeps pixels when
    sign * dx * (y - ay) >= 0.
    """
    dy = by - ay
    if dy == 0.0:
        return sign * (bx - ax), 0.0
    return (bx - ax) / dy, (1.0 if -sign * dy > 0.0 else -1.0)


@njit(cache=True, nogil=True, inline='always')
def _corner(
    d: float,
    rx: float,
    ry: float,
    rt: tuple[float, ...],
    it: tuple[float, ...],
    kt: tuple[float, ...],
    model: int,
    k: np.ndarray,
    max_r2: float,
) -> tuple[float, float, float, bool]:
    """The source point at depth d on ray (rx, ry) in the target image: (u, v, 1/Z, whether it projects)."""
    xn, yn, zt, ok = _normalized(d, rx, ry, rt, -1.0, np.inf, max_r2)
    if model == 1:
        xd, yd = distort_rational(xn, yn, kt)
    elif model == 0:
        xd, yd = xn, yn
    else:
        xd, yd = distort(xn, yn, model, k)
    pu, pv = _pixel(xd, yd, it, ok)
    return pu, pv, 1.0 / zt, ok


@njit(cache=True, nogil=True, inline='always')
def _footprint(
    depth: np.ndarray,
    depth_scale: float,
    ratio: float,
    corner_rays: np.ndarray,
    rt: tuple[float, ...],
    it: tuple[float, ...],
    kt: tuple[float, ...],
    model: int,
    k: np.ndarray,
    max_r2: float,
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    j: int,
    i: int,
    quads: np.ndarray,
    n: int,
) -> None:
    """Row n of footprint_quads: the footprint of sample (i, j) (see footprint_quads)."""
    d = float(depth[j, i]) * depth_scale
    w = 1.0 / d
    sx = _inverse_depth_slope(depth, depth_scale, j, i, 1, 0, ratio)
    sy = _inverse_depth_slope(depth, depth_scale, j, i, 0, 1, ratio)
    if abs(sx) + abs(sy) > w:  # the extended surface would more than double the depth within half a pixel
        sx = 0.0
        sy = 0.0
    us = u[j, i]
    vs = v[j, i]
    izs = 1.0 / z[j, i]
    # the right-hand corners (i + 0.5, j -/+ 0.5) through the lens; the left-hand ones mirror them through the
    # sample (a parallelogram: the footprint is half a pixel, the lens bends it to second order only)
    d0 = 1.0 / (w + sx * 0.5 - sy * 0.5)
    d1 = 1.0 / (w + sx * 0.5 + sy * 0.5)
    pu0, pv0, iz0, ok0 = _corner(d0, corner_rays[0, j, i + 1], corner_rays[1, j, i + 1], rt, it, kt, model, k, max_r2)
    pu1, pv1, iz1, ok1 = _corner(
        d1, corner_rays[0, j + 1, i + 1], corner_rays[1, j + 1, i + 1], rt, it, kt, model, k, max_r2
    )
    ok_all = ok0 and ok1
    pu = (pu0, pu1)
    pv = (pv0, pv1)
    piz = (iz0, iz1)
    # corners in order (i - 0.5, j - 0.5), (i + 0.5, j - 0.5), (i + 0.5, j + 0.5), (i - 0.5, j + 0.5)
    quads[n, 0] = 2.0 * us - pu[1]
    quads[n, 1] = 2.0 * vs - pv[1]
    quads[n, 2] = pu[0]
    quads[n, 3] = pv[0]
    quads[n, 4] = pu[1]
    quads[n, 5] = pv[1]
    quads[n, 6] = 2.0 * us - pu[0]
    quads[n, 7] = 2.0 * vs - pv[0]
    vmin = min(pv[0], pv[1], 2.0 * vs - pv[0], 2.0 * vs - pv[1])
    # the 1/Z plane through the sample and the two projected corners
    du0 = pu[0] - us
    dv0 = pv[0] - vs
    du1 = pu[1] - us
    dv1 = pv[1] - vs
    det = du0 * dv1 - du1 * dv0
    gx = 0.0
    gy = 0.0
    if sx != 0.0 or sy != 0.0:
        gx = ((piz[0] - izs) * dv1 - (piz[1] - izs) * dv0) / det
        gy = (du0 * (piz[1] - izs) - du1 * (piz[0] - izs)) / det
    ok_all &= math.isfinite(gx) and math.isfinite(gy)
    quads[n, 8] = z[j, i] if ok_all else math.nan
    quads[n, 9] = vmin
    quads[n, 10] = us
    quads[n, 11] = vs
    quads[n, 12] = izs
    quads[n, 13] = gx
    quads[n, 14] = gy
    # the quad's orientation (both windings: a mirroring extrinsic flips it), then each edge as a row bound
    ax, ay, bx, by = quads[n, 0], quads[n, 1], quads[n, 2], quads[n, 3]
    cx, cy, dx, dy = quads[n, 4], quads[n, 5], quads[n, 6], quads[n, 7]
    sign = 1.0 if _edge(ax, ay, bx, by, cx, cy) + _edge(ax, ay, cx, cy, dx, dy) >= 0.0 else -1.0
    quads[n, 15], quads[n, 16] = _edge_rows(ax, ay, bx, by, sign)
    quads[n, 17], quads[n, 18] = _edge_rows(bx, by, cx, cy, sign)
    quads[n, 19], quads[n, 20] = _edge_rows(cx, cy, dx, dy, sign)
    quads[n, 21], quads[n, 22] = _edge_rows(dx, dy, ax, ay, sign)


@njit(cache=True, nogil=True, parallel=True, error_model='numpy')
def footprint_quads(
    samples: np.ndarray,
    depth: np.ndarray,
    depth_scale: float,
    ratio: float,
    corner_rays: np.ndarray,
    rot: np.ndarray,
    trans: np.ndarray,
    intr: np.ndarray,
    model: int,
    k: np.ndarray,
    max_r2: float,
    u: np.ndarray,
    v: np.ndarray,
    z: np.ndarray,
    quads: np.ndarray,
) -> None:
    """
    The target footprints of the boundary samples (N,) int64 (flat indices, boundary_samples): (N, QUAD_COLS).

    The footprint's corners (i -/+ 0.5, j -/+ 0.5) lie on the sample's surface extended: 1/depth continues with the
    slope of the sample's own surface (_inverse_depth_slope; 1/depth is affine in the image for a plane), so a
    slanted surface keeps its slant to its last half pixel and a lone sample is fronto-parallel. Each corner goes
    through the extrinsic and the target lens; the row holds the corners' target pixels, the sample's target pixel
    and 1/Z, and the least-squares gradient of the corners' 1/Z about it (see QUAD_COLS). A corner that does not
    project (ray not converged, behind the target camera, outside its lens' domain, the extended surface behind the
    source camera) makes column 8 NaN: that sample draws no footprint. corner_rays (2, Hs + 1, Ws + 1) float64 are
    the normalized source rays through the pixel corners (corner_ray_planes); rot, trans are T_target_source;
    intr, model, k, max_r2 the target lens as the vertex pass takes them; u, v, z the vertex planes.
    """
    ws = depth.shape[1]
    it = (intr[0], intr[1], intr[2], intr[3], intr[4])
    rt = _rigid(rot, trans)
    kt = (k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7])
    for m in prange(samples.shape[0]):
        j = samples[m] // ws
        i = samples[m] - j * ws
        _footprint(depth, depth_scale, ratio, corner_rays, rt, it, kt, model, k, max_r2, u, v, z, j, i, quads, m)


@njit(cache=True, nogil=True, inline='always')
def _span(ax: float, ay: float, m: float, kind: float, fy: float, lo: float, hi: float) -> tuple[float, float]:
    """Narrow the integer columns [lo, hi] of row fy by one footprint edge from a (see _edge_rows; closed)."""
    if kind > 0.0:
        return max(lo, math.ceil(ax + m * (fy - ay))), hi
    if kind < 0.0:
        return lo, min(hi, math.floor(ax + m * (fy - ay)))
    return (lo, hi) if m * (fy - ay) >= 0.0 else (lo, lo - 1.0)


@njit(cache=True, nogil=True)
def chunk_rows(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    (lo, hi) (n_chunks,) float64: the lowest and highest target row of the footprints of each CHUNK of rows of quads.

    inf / -inf for a chunk with no footprint; the bands skip chunks outside their rows at once.
    """
    n = quads.shape[0]
    n_chunks = (n + CHUNK - 1) // CHUNK
    lo = np.full(n_chunks, np.inf)
    hi = np.full(n_chunks, -np.inf)
    for q in range(n_chunks):
        for s in range(q * CHUNK, min(n, (q + 1) * CHUNK)):
            if not math.isnan(quads[s, 8]):
                lo[q] = min(lo[q], quads[s, 9])
                hi[q] = max(hi[q], quads[s, 1], quads[s, 3], quads[s, 5], quads[s, 7])
    return lo, hi


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _footprint_row(
    y: int,
    x0: int,
    x1: int,
    flat: bool,
    zs: float,
    izs: float,
    izr: float,
    gx: float,
    grow: float,
    out_mm: np.ndarray,
    out_m: np.ndarray,
    wrote: np.ndarray,
) -> None:
    """
    One row x0..x1 of a footprint: _band_footprints' tests as selects.

    A pixel takes the footprint's Z where its 1/Z izp is positive, the pixel is empty or holds a Z with
    Z * izp > grow, and (uint16) the rounded millimetres are in 1..65535; otherwise it keeps its value.
    wrote[x - x0] (bool) gets which pixels took it (for the channels).
    """
    uy = np.uint64(y)
    if out_mm.shape[0] > 0:
        for x in range(x0, x1 + 1):
            ux = np.uint64(x)
            izp = izs if flat else izr + gx * float(np.int32(x))  # int32: see the kernels package
            e = out_mm[uy, ux]
            zp = zs if flat else 1.0 / izp
            r = np.floor(zp * 1000.0 + 0.5)
            write = (izp > 0.0) & ((e == 0) | (float(e) * 0.001 * izp > grow)) & (r >= 1.0) & (r < 65536.0)
            out_mm[uy, ux] = np.uint16(np.int32(r if write else 0.0)) if write else e
            wrote[np.uint64(x - x0)] = write
    else:
        for x in range(x0, x1 + 1):
            ux = np.uint64(x)
            izp = izs if flat else izr + gx * float(np.int32(x))
            e32 = opaque(out_m[uy, ux])  # a plain store, see _select
            write = (izp > 0.0) & (math.isnan(e32) | (float(e32) * izp > grow))
            out_m[uy, ux] = np.float32(zs if flat else 1.0 / izp) if write else e32
            wrote[np.uint64(x - x0)] = write


@njit(cache=True, nogil=True)
def _band_footprints(
    samples: np.ndarray,
    quads: np.ndarray,
    chunk_lo: np.ndarray,
    chunk_hi: np.ndarray,
    vals: np.ndarray,
    ratio: float,
    y0: int,
    y1: int,
    chan_out: np.ndarray,
    chan_row0: int,
    mark: np.ndarray,
    out_mm: np.ndarray,
    out_m: np.ndarray,
) -> None:
    """
    Draw the boundary samples' footprints into target rows y0..y1 of the registered depth and channels.

    The z-buffer kernels call it for each band right after finishing the band's rows (still in cache). samples (N,)
    int64 and quads (N, QUAD_COLS) from footprint_quads, chunk_lo/chunk_hi from chunk_rows (N = 0: edge completion
    off); vals (C, Hs, Ws) float32 the source channels; chan_out (C, rows, Wt) float32 (NaN = empty; its row 0 is
    target row chan_row0: the whole planes with 0, a band's scratch with y0); mark (rows, Wt) float32 or (0, 0):
    the band's 1/Z rows (row 0 = target row chan_row0), set to 1.0 where a footprint wrote (its channel values are
    c, not c/Z); and out_mm
    (Ht, Wt) uint16 mm or out_m float32 m, whichever is not (0, 0). A pixel centre inside a footprint (closed
    edges) takes the footprint's Z (the sample's 1/Z plane, see footprint_quads; the sample's Z itself for a
    fronto-parallel one) and the sample's channel values when it is empty or holds a Z > that Z * (1 + ratio).
    """
    width = chan_out.shape[2]
    n_ch = vals.shape[0]
    ws = vals.shape[2]
    n = samples.shape[0]
    grow = 1.0 + ratio
    wrote = np.empty(width + 1, np.bool_)  # which pixels of a footprint's row took its Z (for the channels)
    for q in range(chunk_lo.shape[0]):
        if chunk_hi[q] < y0 or chunk_lo[q] > y1:
            continue
        for s in range(q * CHUNK, min(n, (q + 1) * CHUNK)):
            zs = quads[s, 8]
            if math.isnan(zs):
                continue
            ax, ay, bx, by = quads[s, 0], quads[s, 1], quads[s, 2], quads[s, 3]
            cx, cy, dx, dy = quads[s, 4], quads[s, 5], quads[s, 6], quads[s, 7]
            ya = max(math.ceil(min(ay, by, cy, dy)), float(y0))
            yb = min(math.floor(max(ay, by, cy, dy)), float(y1))
            xa = max(math.ceil(min(ax, bx, cx, dx)), 0.0)
            xb = min(math.floor(max(ax, bx, cx, dx)), float(width - 1))
            if ya > yb or xa > xb:
                continue
            sj = samples[s] // ws
            si = samples[s] - sj * ws
            us, vs, izs, gx, gy = quads[s, 10], quads[s, 11], quads[s, 12], quads[s, 13], quads[s, 14]
            flat = gx == 0.0 and gy == 0.0
            for y in range(int(ya), int(yb) + 1):
                fy = float(y)
                lo, hi = _span(ax, ay, quads[s, 15], quads[s, 16], fy, xa, xb)
                lo, hi = _span(bx, by, quads[s, 17], quads[s, 18], fy, lo, hi)
                lo, hi = _span(cx, cy, quads[s, 19], quads[s, 20], fy, lo, hi)
                lo, hi = _span(dx, dy, quads[s, 21], quads[s, 22], fy, lo, hi)
                izr = izs + gy * (fy - vs) - gx * us
                if hi < lo:
                    continue
                # the same tests as selects, so that the row vectorizes; with channels it also marks the pixels it
                # wrote, and each channel takes the sample's value there (a second select pass)
                _footprint_row(y, int(lo), int(hi), flat, zs, izs, izr, gx, grow, out_mm, out_m, wrote)
                uy = np.uint64(y - chan_row0)
                for c in range(n_ch):
                    uc = np.uint64(c)
                    value = vals[c, sj, si]
                    for x in range(int(lo), int(hi) + 1):
                        ux = np.uint64(x)
                        chan_out[uc, uy, ux] = value if wrote[np.uint64(x - int(lo))] else chan_out[uc, uy, ux]
                if mark.shape[0] > 0:
                    for x in range(int(lo), int(hi) + 1):
                        ux = np.uint64(x)
                        mark[uy, ux] = np.float32(1.0) if wrote[np.uint64(x - int(lo))] else mark[uy, ux]


def corner_ray_planes(source: CameraModel) -> np.ndarray:
    """
    (2, Hs + 1, Ws + 1) float64: the normalized rays (x plane, y plane) through the source pixels' corners.

    Entry [:, jj, ii] is the ray through pixel coordinates (ii - 0.5, jj - 0.5); NaN where undistortion does not
    converge. Computed once per calibration.
    """
    hs, ws = source.height, source.width
    jj, ii = np.mgrid[0 : hs + 1, 0 : ws + 1]
    uv = np.stack([ii.ravel() - 0.5, jj.ravel() - 0.5], axis=1).astype(np.float64)
    rays, _valid = source.unproject(uv)
    return np.ascontiguousarray(rays.T.reshape(2, hs + 1, ws + 1))
