# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
RGB-guided silhouettes: near a registered depth edge, each pixel takes the side its colour belongs to.

Sampled at its pixel centres, a depth camera says only that a silhouette lies somewhere between its last foreground
and first background sample: edge completion (:mod:`.footprints`) puts it half-way, so the truth is within half a
source pixel of the registered edge either way. The target camera's image resolves it: guide_donors looks at every
pixel within ``zone_px`` of a *front edge* (a filled pixel with a 4-neighbour that is empty or farther by the
discontinuity ratio) and, in its window of radius ``reach_px``, splits the pixels into the nearest front edge's side
(its depth within the ratio, or nearer) and the rest (farther or empty). From the pixels of each side that lie outside
the zone (where the registration is certain; all of its pixels for a side that has none there, a cable) it takes
their mean colour; when the two differ by at least
``min_contrast`` and the pixel's colour, projected on the line between them, lies clearly on one side (beyond
0.5 +/- ``margin``), the pixel takes that side: it keeps its value when it is already on it, else it copies the
nearest pixel of that side (depth and channels, so they stay one measurement) or becomes empty when that pixel is
empty (an occlusion shadow, a valid gap). Where the colours do not decide, nothing changes.

Decisions read the unguided result only (never a pixel already changed), so the result does not depend on the
thread count. (H, W) row-major, depth as float32 metres (NaN empty) for the decisions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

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


@njit(cache=True, nogil=True, parallel=True)
def guide_donors(
    depth_m: np.ndarray,
    rgb: np.ndarray,
    dist_px: np.ndarray,
    nearest_edge: np.ndarray,
    ratio: float,
    zone_px: float,
    reach_px: int,
    min_contrast: float,
    margin: float,
    donors: np.ndarray,
) -> int:
    """
    Decide every pixel near a front edge by colour; returns the number of pixels that change.

    depth_m (H, W) float32 (NaN empty): the unguided registration; rgb (H, W, C) uint8 (C = 3 colour or 1 grey) in the
    same raster; dist_px (H, W) float32: each pixel's distance to the nearest front edge (front_edges, then a
    distance transform), nearest_edge (H, W) int64 the flat index of that edge pixel. Writes donors (H, W) int64 (KEEP, EMPTY or a flat pixel index, see the module docstring).
    """
    height, width = depth_m.shape
    n_c = rgb.shape[2]
    grow = 1.0 + ratio
    changed = np.zeros(height, np.int64)
    for y in prange(height):
        mf = np.empty(n_c)
        mo = np.empty(n_c)
        mfz = np.empty(n_c)
        moz = np.empty(n_c)
        for x in range(width):
            donors[y, x] = KEEP
            if dist_px[y, x] > zone_px:
                continue
            y0 = max(0, y - reach_px)
            y1 = min(height - 1, y + reach_px)
            x0 = max(0, x - reach_px)
            x1 = min(width - 1, x + reach_px)
            # the two sides are those of the nearest front edge: its surface (and anything nearer), the rest
            ey = nearest_edge[y, x] // width
            limit = depth_m[ey, nearest_edge[y, x] - ey * width] * grow
            mf[:] = 0.0
            mo[:] = 0.0
            mfz[:] = 0.0
            moz[:] = 0.0
            nf = 0
            no = 0
            nfz = 0
            noz = 0
            for yy in range(y0, y1 + 1):
                for xx in range(x0, x1 + 1):
                    front = depth_m[yy, xx] <= limit  # False for NaN (empty)
                    certain = dist_px[yy, xx] > zone_px
                    for c in range(n_c):
                        val = float(rgb[yy, xx, c])
                        if front:
                            if certain:
                                mf[c] += val
                            mfz[c] += val
                        else:
                            if certain:
                                mo[c] += val
                            moz[c] += val
                    nf += front and certain
                    no += (not front) and certain
                    nfz += front
                    noz += not front
            # a side with no pixel outside the zone (a cable, a thin edge) takes its colour from all of its pixels
            if nf == 0:
                mf[:] = mfz
                nf = nfz
            if no == 0:
                mo[:] = moz
                no = noz
            if nf == 0 or no == 0:
                continue
            contrast2 = 0.0
            proj = 0.0
            for c in range(n_c):
                mf[c] /= nf
                mo[c] /= no
                dc = mf[c] - mo[c]
                contrast2 += dc * dc
                proj += (float(rgb[y, x, c]) - mo[c]) * dc
            if contrast2 < min_contrast * min_contrast:
                continue
            t = proj / contrast2  # 0 at the rest's colour, 1 at the front's
            want_front = t > 0.5 + margin
            if not want_front and not t < 0.5 - margin:
                continue
            here_front = depth_m[y, x] <= limit
            if here_front == want_front:
                continue
            # the nearest pixel of the wanted side (raster order breaks ties)
            best = np.inf
            pick = -1
            for yy in range(y0, y1 + 1):
                for xx in range(x0, x1 + 1):
                    if (depth_m[yy, xx] <= limit) != want_front:
                        continue
                    d2 = float((yy - y) * (yy - y) + (xx - x) * (xx - x))
                    if d2 < best:
                        best = d2
                        pick = yy * width + xx
            if pick < 0:
                continue
            py = pick // width
            donors[y, x] = EMPTY if math.isnan(depth_m[py, pick - py * width]) else pick
            changed[y] += 1
    return int(changed.sum())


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
