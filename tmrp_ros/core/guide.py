# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The RGB guide's Python side: checks the guide image, sizes the zone from the cameras, applies the donors.

The decision rule is :mod:`tmrp_ros.core.kernels.guide`'s. Sizes follow the cameras: the registered edge is within
half a source pixel of the true one, so the zone reaches GUIDE_ZONE_SRC_PX source pixels (in target pixels) plus one
pixel from each front edge, and the colour window GUIDE_REACH_SRC_PX.

Timing: the depth and the colour camera are rarely exposed at the same instant. Where something moves, an RGB image
taken dt earlier or later shows its outline displaced by its image speed times dt; the guide then moves the
registered silhouette toward that displaced outline, by at most the zone (about half a source pixel): past that,
an offset cannot make the result worse than the zone's width, and the frame's depth elsewhere is never touched.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import cv2
import numba
import numpy as np

from tmrp_ros.core.errors import InputError
from tmrp_ros.core.kernels import guide as guide_kernels

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from tmrp_ros.core.backends import RegistrationResult
    from tmrp_ros.core.camera import CameraModel

#: The zone around each front edge that the colour may decide, in source pixels (plus one target pixel).
GUIDE_ZONE_SRC_PX = 0.5
#: The colour window's radius, in source pixels.
GUIDE_REACH_SRC_PX = 1.5
#: The two sides' mean colours must differ by at least this (RGB distance, 0-255 units) for the colour to decide.
GUIDE_MIN_CONTRAST = 24.0
#: A pixel decides for a side when its colour projects beyond 0.5 +/- this on the line between the sides' colours.
GUIDE_MARGIN = 0.1


def target_px_per_source_px(source: CameraModel, target: CameraModel) -> float:
    """The target's pixels per source pixel near the optical axes (the focal lengths' geometric mean ratio)."""
    return float(math.sqrt((target.fx * target.fy) / (source.fx * source.fy)))


def check_guide(guide: object, height: int, width: int) -> NDArray[np.uint8]:
    """
    The guide as (H, W, C) uint8, C = 3 (RGB or BGR: only distances count) or 1 (mono8).

    Raises:
        InputError: not a uint8 array of shape (H, W, 3) or (H, W).
    """
    if not isinstance(guide, np.ndarray):
        msg = f'guide must be a numpy array, got {type(guide).__name__}'
        raise InputError(msg)
    if guide.dtype != np.uint8:
        msg = f'guide must be uint8 (rgb8, bgr8 or mono8), got dtype {guide.dtype}'
        raise InputError(msg)
    if guide.shape not in ((height, width, 3), (height, width)):
        msg = (
            f'guide has shape {guide.shape} but the target camera is {width}x{height} (expects ({height}, {width}, 3))'
        )
        raise InputError(msg)
    return np.ascontiguousarray(guide.reshape(height, width, -1))


def apply_guide(
    result: RegistrationResult, guide: NDArray[np.uint8], ratio: float, px_per_source_px: float
) -> tuple[RegistrationResult, int]:
    """
    The result with every pixel near a front edge on the side its colour belongs to; and how many changed.

    guide (Ht, Wt, C) uint8 from check_guide; ratio the discontinuity ratio (what counts as another surface);
    px_per_source_px the target's pixels per source pixel. Depth and channels move together (donors).
    """
    from tmrp_ros.core.backends import RegistrationResult

    depth = result.depth
    if depth.dtype == np.uint16:
        depth_m = np.where(depth > 0, depth.astype(np.float32) * np.float32(0.001), np.float32(np.nan))
    else:
        depth_m = np.ascontiguousarray(depth, np.float32)
    seeds = np.empty(depth_m.shape, np.uint8)
    guide_kernels.front_edges(depth_m, ratio, seeds)
    if seeds.all():
        return result, 0
    radius = int(GUIDE_ZONE_SRC_PX * px_per_source_px + 1.0)  # the zone: a disc of this radius about every front edge
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    zone = cv2.dilate((seeds == 0).view(np.uint8), disc)
    donors = np.empty(depth_m.shape, np.int64)
    reach = max(2, math.ceil(GUIDE_REACH_SRC_PX * px_per_source_px))
    step = 2 if px_per_source_px >= 4.0 else 1
    changed = guide_kernels.guide_donors(
        depth_m, guide, zone, ratio, reach, GUIDE_MIN_CONTRAST, GUIDE_MARGIN, step, numba.get_num_threads(), donors
    )
    if changed == 0:
        return result, 0
    out_depth = np.empty_like(depth)
    guide_kernels.apply_donors(donors, depth, _fill(depth.dtype), out_depth)
    channels: dict[str, NDArray[Any]] = {}
    for name, plane in result.channels.items():
        channels[name] = np.empty_like(plane)
        guide_kernels.apply_donors(donors, plane, _fill(plane.dtype), channels[name])
    return RegistrationResult(out_depth, channels, result.valid_source_points), changed


def _fill(dtype: np.dtype[Any]) -> float:
    return math.nan if np.issubdtype(dtype, np.floating) else 0.0
