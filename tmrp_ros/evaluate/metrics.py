# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The quality figures of a registered depth image against ray-cast truth, and agreement between two registrations.

Definitions (target pixels; depth in metres, NaN = empty):

- **measurable**: the target's first hit returns depth and the depth camera sees that very point within its raster's
  footprint (its projection lies within [-0.5, W - 0.5] x [-0.5, H - 0.5] of the source and nothing nearer hides it):
  what an ideal registration fills.
- **right / wrong**: a filled pixel is on the right surface when |Z - Z_true| <= max(2 cm, 2 % Z_true), on the wrong
  one otherwise; a filled pixel that is not measurable is a false fill.
- **edge band**: pixels within 1.5 source pixels (in target pixels: times the focal lengths' ratio, + 0.5 for the
  rounding) of an *edge sample* as the target sees it (the sample's own depth projected): a valid sample with a
  4-neighbour whose depth differs by more than 3 % of the smaller, a 4-neighbour that is invalid, or on the raster's
  outer ring. Measured in the target image, so both sides of a silhouette are in it, the near side of an occlusion
  shadow too.
- Outside the band: **coverage** (share of measurable pixels filled), **wrong surface** and **false fill** (shares of
  all pixels outside the band), **MAE** and **p99** of |Z - Z_true| over the right pixels (mm).
- In the band: **band filled right** (share of measurable band pixels filled on the right surface) and **band
  wrong** (share of filled band pixels that are wrong or false fills).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import cv2
import numpy as np

from tmrp_ros.core.guide import target_px_per_source_px

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from tmrp_ros.core.camera import CameraModel
    from tmrp_ros.core.synthetic import GroundTruth
    from tmrp_ros.core.transform import RigidTransform

#: Right surface: |Z - Z_true| <= max(TOL_ABS_M, TOL_REL * Z_true).
TOL_ABS_M = 0.02
TOL_REL = 0.02
#: Edge samples: a 4-neighbour's depth differs by more than this share of the smaller one.
EDGE_JUMP = 0.03
#: Edge band: within this many source pixels of an edge sample.
BAND_SRC_PX = 1.5


@dataclasses.dataclass(frozen=True)
class Quality:
    """One registration's figures against the truth (shares in [0, 1], errors in mm); see the module docstring."""

    coverage: float
    wrong: float
    false_fill: float
    mae_mm: float
    p99_mm: float
    band_right: float
    band_wrong: float
    band_pixels: int


def edge_samples(depth_src_m: NDArray[np.floating]) -> NDArray[np.bool_]:
    """
    (Hs, Ws) bool: the valid samples at an edge: a 4-neighbour deeper or shallower by > EDGE_JUMP of the smaller,
    a 4-neighbour that is invalid, or on the raster's outer ring.
    """  # noqa: D205
    d = np.asarray(depth_src_m, np.float64)
    valid = np.isfinite(d) & (d > 0)
    edge = np.zeros(d.shape, bool)
    edge[0, :] = edge[-1, :] = True
    edge[:, 0] = edge[:, -1] = True
    with np.errstate(invalid='ignore'):
        for axis in (0, 1):
            a = d[:-1, :] if axis == 0 else d[:, :-1]
            b = d[1:, :] if axis == 0 else d[:, 1:]
            va = valid[:-1, :] if axis == 0 else valid[:, :-1]
            vb = valid[1:, :] if axis == 0 else valid[:, 1:]
            jump = (va != vb) | (va & vb & (np.abs(a - b) > EDGE_JUMP * np.minimum(a, b)))
            if axis == 0:
                edge[:-1, :] |= jump
                edge[1:, :] |= jump
            else:
                edge[:, :-1] |= jump
                edge[:, 1:] |= jump
    return edge & valid


def edge_band(edge_uv: NDArray[np.float64], target_size: tuple[int, int], px_per_source_px: float) -> NDArray[np.bool_]:
    """
    (Ht, Wt) bool: target pixels within BAND_SRC_PX source pixels of an edge sample as the target sees it.

    edge_uv (N, 2): the edge samples' target pixels (their own depth through the extrinsic and the target lens);
    px_per_source_px: the target's pixels per source pixel (the focal lengths' ratio). Measured in the target image,
    so that both sides of a silhouette count, the occlusion shadow's near side included.
    """
    wt, ht = target_size
    seeds = np.ones((ht, wt), np.uint8)
    uv = np.rint(edge_uv[np.isfinite(edge_uv).all(axis=1)]).astype(np.intp)
    keep = (uv[:, 0] >= 0) & (uv[:, 0] < wt) & (uv[:, 1] >= 0) & (uv[:, 1] < ht)
    seeds[uv[keep, 1], uv[keep, 0]] = 0
    dist = cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.asarray(dist <= BAND_SRC_PX * px_per_source_px + 0.5)


def measurable(truth: GroundTruth, source_size: tuple[int, int]) -> NDArray[np.bool_]:
    """(Ht, Wt) bool: hits that return depth and that the source sees within its raster's footprint."""
    ws, hs = source_size
    u = truth.source_uv[..., 0]
    v = truth.source_uv[..., 1]
    with np.errstate(invalid='ignore'):
        inside = (u >= -0.5) & (u <= ws - 0.5) & (v >= -0.5) & (v <= hs - 0.5)
    return np.asarray(truth.seen & inside)


def quality(
    depth_m: NDArray[np.floating], truth: GroundTruth, band: NDArray[np.bool_], meas: NDArray[np.bool_]
) -> Quality:
    """The figures of one registered depth (Ht, Wt) metres, NaN empty, against the truth (see the module docstring)."""
    d = np.asarray(depth_m, np.float64)
    t = truth.depth_m
    filled = np.isfinite(d)
    with np.errstate(invalid='ignore'):
        err = np.abs(d - t)
        right = filled & meas & (err <= np.maximum(TOL_ABS_M, TOL_REL * t))
    wrong = filled & meas & ~right
    false = filled & ~meas
    out = ~band
    n_out = max(1, int(out.sum()))
    errs = err[right & out] * 1000.0
    band_meas = band & meas
    band_filled = band & filled
    return Quality(
        coverage=float(filled[meas & out].mean()) if (meas & out).any() else 1.0,
        wrong=float((wrong & out).sum() / n_out),
        false_fill=float((false & out).sum() / n_out),
        mae_mm=float(errs.mean()) if errs.size else float('nan'),
        p99_mm=float(np.percentile(errs, 99)) if errs.size else float('nan'),
        band_right=float(right[band_meas].mean()) if band_meas.any() else 1.0,
        band_wrong=float(((wrong | false) & band_filled).sum() / max(1, int(band_filled.sum()))),
        band_pixels=int(band.sum()),
    )


@dataclasses.dataclass(frozen=True)
class Agreement:
    """Two registrations of the same frame (no truth): where both, only one, or neither has depth, and how close."""

    both: float
    only_a: float
    only_b: float
    median_mm: float
    p95_mm: float
    differ: float


def agreement(a_m: NDArray[np.floating], b_m: NDArray[np.floating]) -> Agreement:
    """Shares of all pixels valid in both / only a / only b; |a - b| median and p95 (mm) and the share of the both-
    valid pixels that differ by more than max(2 cm, 2 %) (another surface)."""  # noqa: D205, D209
    a = np.asarray(a_m, np.float64)
    b = np.asarray(b_m, np.float64)
    va = np.isfinite(a)
    vb = np.isfinite(b)
    both = va & vb
    diff = np.abs(a[both] - b[both])
    ref = np.minimum(a[both], b[both])
    return Agreement(
        both=float(both.mean()),
        only_a=float((va & ~vb).mean()),
        only_b=float((vb & ~va).mean()),
        median_mm=float(np.median(diff) * 1000.0) if diff.size else float('nan'),
        p95_mm=float(np.percentile(diff, 95) * 1000.0) if diff.size else float('nan'),
        differ=float((diff > np.maximum(TOL_ABS_M, TOL_REL * ref)).mean()) if diff.size else 0.0,
    )


def project_samples(
    source: CameraModel, target: CameraModel, T_target_source: RigidTransform, depth_src_m: NDArray[np.floating],
    mask: NDArray[np.bool_],
) -> NDArray[np.float64]:  # fmt: skip
    """(N, 2) target pixels of the source samples where mask (Hs, Ws) is set, each at its depth (NaN: no pixel)."""
    rays = source.ray_table[mask]
    d = np.asarray(depth_src_m, np.float64)[mask]
    pts = np.concatenate([rays * d[:, None], d[:, None]], axis=1)
    pts_t = pts @ T_target_source.rotation.T + T_target_source.translation
    uv, ok = target.project(pts_t)
    return np.where(ok[:, None], uv, np.nan)


def band_of(
    source: CameraModel, target: CameraModel, T_target_source: RigidTransform, depth_src_m: NDArray[np.floating]
) -> NDArray[np.bool_]:
    """(Ht, Wt) bool: the edge band of a source depth frame (metres) registered into target (see edge_band)."""
    edge = edge_samples(depth_src_m)
    uv = project_samples(source, target, T_target_source, depth_src_m, edge)
    return edge_band(uv, (target.width, target.height), target_px_per_source_px(source, target))
