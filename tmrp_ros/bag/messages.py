# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
rosbags message builders shared by the bag tool, the Azure Kinect tools and the bag fixtures.

Each takes the typestore the message is for (ROS 2, or ROS 1 where ``ros1`` is set: a header with seq, CameraInfo
with D K R P in capitals). Images wrap the array's own bytes; serialize_cdr / serialize_ros1 makes the one copy.
"""

from __future__ import annotations

import types
from typing import TYPE_CHECKING, Any

import numpy as np

from tmrp_ros.ros import msgconv

if TYPE_CHECKING:
    from tmrp_ros.core import CameraModel

__all__ = ['camera_info', 'camera_info_of', 'header', 'image']


def header(ts: Any, stamp_ns: int, frame_id: str, *, ros1: bool = False) -> Any:
    """std_msgs/Header at ``stamp_ns`` nanoseconds."""
    stamp = ts.types['builtin_interfaces/msg/Time'](sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    if ros1:
        return ts.types['std_msgs/msg/Header'](seq=0, stamp=stamp, frame_id=frame_id)
    return ts.types['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id)


def image(ts: Any, hdr: Any, arr: np.ndarray, encoding: str | None = None) -> Any:
    """sensor_msgs/Image over the array's bytes (encoding from its dtype when not given)."""
    fields, data = msgconv.image_layout(arr, encoding)
    return ts.types['sensor_msgs/msg/Image'](header=hdr, data=data.reshape(-1).view(np.uint8), **fields)


def camera_info_of(ts: Any, hdr: Any, src: Any, *, ros1: bool = False) -> Any:
    """sensor_msgs/CameraInfo holding the calibration fields of any CameraInfo-like object."""
    roi = src.roi
    roi_msg = ts.types['sensor_msgs/msg/RegionOfInterest'](
        x_offset=int(roi.x_offset),
        y_offset=int(roi.y_offset),
        height=int(roi.height),
        width=int(roi.width),
        do_rectify=bool(roi.do_rectify),
    )
    arrays = {name: np.asarray(getattr(src, name), np.float64) for name in ('d', 'k', 'r', 'p')}
    if ros1:
        arrays = {name.upper(): value for name, value in arrays.items()}
    return ts.types['sensor_msgs/msg/CameraInfo'](
        header=hdr,
        height=int(src.height),
        width=int(src.width),
        distortion_model=str(src.distortion_model),
        binning_x=int(src.binning_x),
        binning_y=int(src.binning_y),
        roi=roi_msg,
        **arrays,
    )


def camera_info(ts: Any, hdr: Any, model: CameraModel, *, ros1: bool = False) -> Any:
    """sensor_msgs/CameraInfo of a CameraModel (R = identity, P = [K | 0])."""
    holder = types.SimpleNamespace(roi=types.SimpleNamespace())
    msgconv.fill_camera_info(holder, model)
    return camera_info_of(ts, hdr, holder, ros1=ros1)
