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

import dataclasses
import types
from typing import TYPE_CHECKING, Any

import numpy as np

from tmrp_ros.bag.reader import BagError
from tmrp_ros.core import RigidTransform

if TYPE_CHECKING:
    from pathlib import Path

    from numpy.typing import NDArray

    from tmrp_ros.core import CameraModel

__all__ = [
    'REALSENSE_FRAME_ID',
    'RealSenseRecording',
    'camera_info_view',
    'depth_in_units',
    'extrinsic_of',
    'read_recording',
]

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


@dataclasses.dataclass(frozen=True)
class RealSenseRecording:
    """
    A librealsense recording read whole: both cameras (``raw`` calibration), the extrinsic and the frames.

    depth: (stamp ns, (Hs, Ws) uint16 raw units) per depth image; colour: (stamp ns, (Ht, Wt, 3) uint8 RGB) per
    colour image (bgr8 recordings are reordered to RGB); units_m: metres per depth unit (None when not recorded).
    """

    source: CameraModel
    target: CameraModel
    T_target_source: RigidTransform
    units_m: float | None
    depth: list[tuple[int, NDArray[np.uint16]]]
    colour: list[tuple[int, NDArray[np.uint8]]]


def read_recording(path: Path) -> RealSenseRecording:
    """
    Read a librealsense bag (its layout, see the module docstring): cameras, extrinsic, depth units, frames.

    Raises:
        BagError: not readable, or a depth stream, a colour camera_info or the extrinsic missing.
    """
    from rosbags.highlevel import AnyReader

    from tmrp_ros.core import CameraModel
    from tmrp_ros.ros import msgconv

    infos: dict[str, Any] = {}
    extrinsic = None
    units = None
    depth: list[tuple[int, NDArray[np.uint16]]] = []
    colour: list[tuple[int, NDArray[np.uint8]]] = []
    try:
        with AnyReader([path]) as reader:
            for conn, _, raw in reader.messages():
                topic = conn.topic
                if not topic.startswith('/device_0/sensor_'):
                    continue
                if topic.endswith('/info/camera_info'):
                    infos[topic] = camera_info_view(reader.deserialize(raw, conn.msgtype), topic)
                elif '/Color_0/tf/' in topic:
                    extrinsic = extrinsic_of(reader.deserialize(raw, conn.msgtype))
                elif topic.endswith('/option/Depth Units/value'):
                    value: Any = reader.deserialize(raw, conn.msgtype)
                    units = float(value.data)
                elif topic.endswith('/image/data') and ('/Depth_0/' in topic or '/Color_0/' in topic):
                    msg: Any = reader.deserialize(raw, conn.msgtype)
                    stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
                    img = msgconv.image_to_array(msg).copy()
                    if '/Depth_0/' in topic:
                        depth.append((stamp, img))
                    else:
                        colour.append(
                            (stamp, img[..., ::-1].copy() if msg.encoding.startswith('bgr') else img[..., :3])
                        )
    except Exception as err:  # rosbags raises its own family; name the file
        if isinstance(err, BagError):
            raise
        msg_text = f'{path}: cannot read the RealSense recording: {err}'
        raise BagError(msg_text) from None
    depth_info = [k for k in infos if '/Depth_0/' in k]
    colour_info = [k for k in infos if '/Color_0/' in k]
    if not depth or not depth_info or not colour_info or extrinsic is None:
        msg_text = f'{path}: not a librealsense recording with depth, both camera_infos and the Color tf'
        raise BagError(msg_text)
    source = CameraModel.from_camera_info(infos[depth_info[0]], 'raw')
    target = CameraModel.from_camera_info(infos[colour_info[0]], 'raw')
    return RealSenseRecording(source, target, extrinsic, units, depth, colour)
