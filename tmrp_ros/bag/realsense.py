# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
librealsense's own recordings (rs-record, the RealSense viewer): ROS 1 bags in its layout, read with no options.

What the layout holds and how it is read (checked against pyrealsense2's own playback of the D435 bag in
../shared/data/realsense: the same extrinsic, intrinsics and depth scale):

- ``/device_0/sensor_N/Depth_0/image/data``: sensor_msgs/Image ``mono16``, raw units of the depth sensor;
- ``/device_0/sensor_N/option/Depth Units/value``: std_msgs/Float32, metres per unit (0.001 on D4xx, 0.0001 or
  others on some models); 0.001 keeps uint16 millimetres, any other scale gives float32 metres;
- ``.../Depth_0/info/camera_info`` and ``/device_0/sensor_M/Color_0/info/camera_info``: K and D with librealsense's
  model names ("Brown Conrady" = OpenCV plumb_bob, "Kannala Brandt4" = equidistant, "Modified Brown Conrady" and
  "Inverse Brown Conrady" its own), an all-zero P and empty frame_ids;
- ``/device_0/sensor_M/Color_0/tf/0``: geometry_msgs/Transform, the extrinsic depth -> colour
  (X_colour = R X_depth + t, metres): our ``T_target_source`` as it stands.
"""

from __future__ import annotations

import types
from typing import TYPE_CHECKING, Any

import numpy as np

from tmrp_ros.bag.reader import BagError
from tmrp_ros.core import RigidTransform

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = ['REALSENSE_FRAME_ID', 'camera_info_view', 'depth_in_units', 'extrinsic_of']

#: frame_id of the outputs (realsense-ros' name of the colour optical frame; the recording names none)
REALSENSE_FRAME_ID = 'camera_color_optical_frame'

_MODELS = {
    'brown conrady': 'plumb_bob',  # librealsense's RS2_DISTORTION_BROWN_CONRADY is OpenCV's model
    'modified brown conrady': 'plumb_bob',  # within 0.06-0.11 px of plumb_bob on D4xx colour lenses
    'kannala brandt4': 'equidistant',
    'none': 'plumb_bob',
}


def camera_info_view(msg: Any, topic: str) -> Any:
    """
    A CameraInfo of the recording with ROS 2 field names, a model name ROS knows and P = [K | 0].

    Raises:
        BagError: a lens model with non-zero coefficients that ROS' models cannot represent.
    """
    d = np.asarray(msg.D if hasattr(msg, 'D') else msg.d, np.float64)
    k = np.asarray(msg.K if hasattr(msg, 'K') else msg.k, np.float64)
    name = str(msg.distortion_model)
    model = _MODELS.get(name.strip().lower())
    if not d.any():
        model, d = 'plumb_bob', np.zeros(5)
    elif model is None:
        msg_text = (
            f'{topic}: librealsense distortion {name!r} with coefficients {d.tolist()} has no ROS equivalent; '
            'give --depth-calib / --rgb-calib'
        )
        raise BagError(msg_text)
    elif model == 'equidistant':
        d = d[:4]
    p = np.zeros((3, 4))
    p[:, :3] = k.reshape(3, 3)
    roi = msg.roi
    return types.SimpleNamespace(
        header=msg.header,
        width=int(msg.width),
        height=int(msg.height),
        distortion_model=model,
        d=d,
        k=k,
        r=np.eye(3).ravel(),
        p=p.ravel(),
        binning_x=int(msg.binning_x),
        binning_y=int(msg.binning_y),
        roi=roi,
    )


def extrinsic_of(msg: Any) -> RigidTransform:
    """``T_target_source`` (depth -> colour) from the Color stream's geometry_msgs/Transform."""
    tr, q = msg.translation, msg.rotation
    return RigidTransform.from_quaternion([tr.x, tr.y, tr.z], [q.x, q.y, q.z, q.w])


def depth_in_units(raw: NDArray[np.uint16], units_m: float | None) -> NDArray[Any]:
    """
    The recording's depth in our conventions: uint16 mm when a unit is a millimetre, else float32 m (NaN invalid).

    Raises:
        BagError: a depth unit that is not positive and finite.
    """
    if units_m is None or abs(units_m - 0.001) < 1e-9:
        return raw
    if not (np.isfinite(units_m) and units_m > 0):
        msg = f'RealSense depth units of {units_m} m are not usable'
        raise BagError(msg)
    out: NDArray[np.float32] = raw.astype(np.float32) * np.float32(units_m)
    out[raw == 0] = np.nan
    return out
