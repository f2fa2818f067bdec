# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
RGB-guided silhouettes: near a registered depth edge, each pixel takes the side its colour belongs to.

Sampled at its pixel centres, a depth camera says only that a silhouette lies somewhere between its last foreground
and first background sample: edge completion (:mod:`.footprints`) puts it half-way, so the truth is within half a
source pixel of the registered edge either way. The target camera's image resolves it: guide_donors looks at every
pixel within ``zone_px`` of a *front edge* (a filled pixel with a 4-neighbour that is empty or farther by the
discontinuity ratio) and, in its window of radius ``reach_px``, sorts the pixels into classes: up to N_LEVELS
surfaces (the nearest depth and what lies within the ratio of it, then the nearest beyond, ...) and the empty pixels.
From the pixels of each class that lie outside
the zone (where the registration is certain; all of its pixels for a class that has none there, a cable) it takes
their mean colour. The class whose colour is nearest the pixel's wins when it differs from the pixel's own class' by
at least ``min_contrast`` and the pixel's colour, projected on the line between the two, lies beyond
0.5 + ``margin`` toward it; the pixel then copies the nearest pixel of the winning class or of any class of the
same colour (a shadow is empty but shows its background's colour: whichever is nearer), depth and channels
together, or becomes empty when that pixel is empty. Where the colours do not decide, nothing changes.

Decisions read the unguided result only (never a pixel already changed), so the result does not depend on the
thread count. (H, W) row-major, depth as float32 metres (NaN empty) for the decisions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._edges import _band_of

#: donors[y, x]: KEEP leaves the pixel, EMPTY empties it, any other value is the flat index of the pixel to copy.
KEEP = -1
EMPTY = -2


@njit(cache=True, nogil=True, parallel=True)
def front_edges(depth_m: np.ndarray, ratio: float, out: np.ndarray) -> None:
    """
    Mark the front edges into out (H, W) uint8: 0 at front-edge pixels, 1 elsewhere (the input cv2.distanceTransform measures from).

    A front-edge pixel is filled and has a 4-neighbour that is empty or farther than its depth * (1 + ratio).
    """
    height, width = depth_m.shape
    grow = 1.0 + ratio
    for y in prange(height):
        for x in range(width):
            z = depth_m[y, x]
            edge = False
            if not math.isnan(z):
                limit = z * grow
                for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                    yy = y + dy
                    xx = x + dx
                    if 0 <= yy < height and 0 <= xx < width:
                        zn = depth_m[yy, xx]
                        if math.isnan(zn) or zn > limit:
                            edge = True
            out[y, x] = 0 if edge else 1


#: Rows per block of guide_donors' parallel loop.
GUIDE_ROWS = 8

#: Classes of a window's pixels: up to N_LEVELS depth levels (surfaces, nearest first), then the empty pixels.
N_LEVELS = 4
N_CLASSES = N_LEVELS + 1


@njit(cache=True, nogil=True, inline='always')
def _class_of(z: float, refs: np.ndarray, n_refs: int, grow: float) -> int:
    """The class of depth z: the first level whose reference it is within (1 + ratio) of, the last level, or empty."""
    if math.isnan(z):
        return N_LEVELS
    for k in range(n_refs):
        if z <= refs[k] * grow:
            return k
    return n_refs - 1


@njit(cache=True, nogil=True, parallel=True)
def guide_donors(
    depth_m: np.ndarray,
    rgb: np.ndarray,
    zone: np.ndarray,
    ratio: float,
    reach_px: int,
    min_contrast: float,
    margin: float,
    step: int,
    n_threads: int,
    donors: np.ndarray,
) -> int:
    """
    Decide every pixel near a front edge by colour; returns the number of pixels that change.

    depth_m (H, W) float32 (NaN empty): the unguided registration; rgb (H, W, C) uint8 (C = 3 colour or 1 grey) in the
    same raster; zone (H, W) uint8: 1 within the zone of a front edge (front_edges, then a dilation). The surfaces and colours are read on every step-th row and column of the window (step 2 at
    4 target pixels per source pixel and more: a quarter of the reads, the same classes); the donor is the nearest
    pixel of all. n_threads: numba's thread count (blocks of rows are interleaved over them). Writes donors (H, W) int64 (KEEP, EMPTY or a flat pixel index, see the module docstring).
    """
    height = depth_m.shape[0]
    n_c = rgb.shape[2]
    grow = 1.0 + ratio
    changed = np.zeros(height, np.int64)
    n_blocks = (height + GUIDE_ROWS - 1) // GUIDE_ROWS
    for b in prange(n_blocks):
        # blocks of rows interleaved over the threads: edges cluster in parts of the image
        block = _band_of(np.int64(b), n_blocks, n_threads)
        refs = np.empty(N_LEVELS)
        mean = np.empty((N_CLASSES, n_c))
        mean_all = np.empty((N_CLASSES, n_c))
        count = np.empty(N_CLASSES, np.int64)
        count_all = np.empty(N_CLASSES, np.int64)
        cand = np.empty(N_CLASSES, np.bool_)
        side = (2 * reach_px) // step + 1
        wz = np.empty(side * side)
        wcert = np.empty(side * side, np.bool_)
        wcol = np.empty((side * side, n_c))
        for y in range(block * GUIDE_ROWS, min(height, (block + 1) * GUIDE_ROWS)):
            _decide_row(
                depth_m, rgb, zone, grow, reach_px, min_contrast, margin, step, donors, y, refs, mean, mean_all,
                count, count_all, cand, wz, wcert, wcol, changed,
            )  # fmt: skip
    return int(changed.sum())


@njit(cache=True, nogil=True)
def _decide_row(
    depth_m: np.ndarray,
    rgb: np.ndarray,
    zone: np.ndarray,
    grow: float,
    reach_px: int,
    min_contrast: float,
    margin: float,
    step: int,
    donors: np.ndarray,
    y: int,
    refs: np.ndarray,
    mean: np.ndarray,
    mean_all: np.ndarray,
    count: np.ndarray,
    count_all: np.ndarray,
    cand: np.ndarray,
    wz: np.ndarray,
    wcert: np.ndarray,
    wcol: np.ndarray,
    changed: np.ndarray,
) -> None:
    """guide_donors for the pixels of row y (the scratch arrays are the calling thread's)."""
    height, width = depth_m.shape
    n_c = rgb.shape[2]
    for x in range(width):
        donors[y, x] = KEEP
        if zone[y, x] == 0:
            continue
        y0 = max(0, y - reach_px)
        y1 = min(height - 1, y + reach_px)
        x0 = max(0, x - reach_px)
        x1 = min(width - 1, x + reach_px)
        # the window's samples, gathered once (depth, certainty, colour)
        m = 0
        for yy in range(y0, y1 + 1, step):
            for xx in range(x0, x1 + 1, step):
                wz[m] = depth_m[yy, xx]
                wcert[m] = zone[yy, xx] == 0
                for c in range(n_c):
                    wcol[m, c] = rgb[yy, xx, c]
                m += 1
        # the window's surfaces: nearest depth, then the nearest beyond its ratio, ...
        n_refs = 0
        floor = 0.0
        while n_refs < N_LEVELS:
            zmin = np.inf
            for q in range(m):
                z = wz[q]
                if z > floor and z < zmin:
                    zmin = z
            if zmin == np.inf:
                break
            refs[n_refs] = zmin
            n_refs += 1
            floor = zmin * grow
        if n_refs == 0:
            continue
        # each class' mean colour, from the pixels outside the zone (all of its pixels when it has none there)
        mean[:] = 0.0
        mean_all[:] = 0.0
        count[:] = 0
        count_all[:] = 0
        for q in range(m):
            k = _class_of(wz[q], refs, n_refs, grow)
            for c in range(n_c):
                mean_all[k, c] += wcol[q, c]
                if wcert[q]:
                    mean[k, c] += wcol[q, c]
            count_all[k] += 1
            count[k] += wcert[q]
        best = -1
        best_d2 = np.inf
        for k in range(N_CLASSES):
            if count[k] == 0:
                count[k] = count_all[k]
                mean[k, :] = mean_all[k, :]
            if count[k] == 0:
                continue
            d2 = 0.0
            for c in range(n_c):
                mean[k, c] /= count[k]
                dc = float(rgb[y, x, c]) - mean[k, c]
                d2 += dc * dc
            if d2 < best_d2:
                best_d2 = d2
                best = k
        here = _class_of(depth_m[y, x], refs, n_refs, grow)
        # an empty pixel showing a background's colour may be that background's occlusion shadow: only the
        # nearest surface fills empty pixels
        if best == here or (here == N_LEVELS and best != 0):
            continue
        # decisive only when the pixel's colour lies clearly on the best class' side of its own class' colour
        contrast2 = 0.0
        proj = 0.0
        for c in range(n_c):
            dc = mean[best, c] - mean[here, c]
            contrast2 += dc * dc
            proj += (float(rgb[y, x, c]) - mean[here, c]) * dc
        if contrast2 < min_contrast * min_contrast or proj / contrast2 <= 0.5 + margin:
            continue
        # classes that look like the best one (a shadow shows its background's colour): the nearest pixel of any
        for k in range(N_CLASSES):
            cand[k] = k == best
            if count[k] > 0 and k != here and N_LEVELS in (k, best):
                d2 = 0.0
                for c in range(n_c):
                    dc = mean[k, c] - mean[best, c]
                    d2 += dc * dc
                cand[k] = d2 < min_contrast * min_contrast
        near = np.inf
        pick = -1
        for yy in range(y0, y1 + 1):
            for xx in range(x0, x1 + 1):
                if not cand[_class_of(depth_m[yy, xx], refs, n_refs, grow)]:
                    continue
                d2 = float((yy - y) * (yy - y) + (xx - x) * (xx - x))
                if d2 < near:
                    near = d2
                    pick = yy * width + xx
        if pick < 0:
            continue
        py = pick // width
        donors[y, x] = EMPTY if math.isnan(depth_m[py, pick - py * width]) else pick
        changed[y] += 1


@njit(cache=True, nogil=True, parallel=True)
def apply_donors(donors: np.ndarray, src: np.ndarray, fill: float, out: np.ndarray) -> None:
    """Write out (H, W) = src with each pixel's donor: src.flat[donor], fill for EMPTY, src for KEEP (any dtype)."""
    height, width = donors.shape
    for y in prange(height):
        for x in range(width):
            dnr = donors[y, x]
            if dnr == KEEP:
                out[y, x] = src[y, x]
            elif dnr == EMPTY:
                out[y, x] = fill
            else:
                dy = dnr // width
                out[y, x] = src[dy, dnr - dy * width]
