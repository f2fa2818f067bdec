# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's outputs: registered depth (raw and image_transport's compressedDepth), camera_info, channels, points.

Every output is lazy: the node registers only while one of them has a subscriber, and the compressedDepth encoding
and the point cloud are computed only for frames that their own subscribers will receive. All share one header
(the RGB frame, the depth stamp or the RGB camera_info's).
"""

from __future__ import annotations

import array
from typing import TYPE_CHECKING, Any

import numpy as np
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, PointCloud2, PointField

from tmrp_ros.ros import msgconv
from tmrp_ros.ros.compressed import encode_compressed_depth
from tmrp_ros.ros.points import POINT_FIELDS, PointCloudBuilder

if TYPE_CHECKING:
    from numpy.typing import NDArray
    from rclpy.node import Node

    from tmrp_ros.core import CameraModel, RegistrationResult
    from tmrp_ros.ros.params import Settings

__all__ = ['Outputs', 'qos_from_name']


def qos_from_name(name: str, depth: int) -> QoSProfile:
    """sensor_data (best effort, matches every publisher), reliable or best_effort, keep-last ``depth``."""
    if name == 'sensor_data':
        profile = QoSProfile(
            history=qos_profile_sensor_data.history,
            depth=max(depth, qos_profile_sensor_data.depth),
            reliability=qos_profile_sensor_data.reliability,
            durability=qos_profile_sensor_data.durability,
        )
        return profile
    reliability = ReliabilityPolicy.RELIABLE if name == 'reliable' else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability)


def _bytes(data: Any) -> array.array[int]:
    buf = array.array('B')
    buf.frombytes(memoryview(data).cast('B'))
    return buf


class Outputs:
    """The publishers of tmrp_register_node and the per-frame publishing."""

    def __init__(self, node: Node, settings: Settings, qos: QoSProfile, qos_options: Any) -> None:
        """Create every publisher (points only with publish_points)."""

        def pub(msg_type: Any, topic: str) -> Any:
            return node.create_publisher(msg_type, topic, qos, qos_overriding_options=qos_options)

        self.depth = pub(Image, 'depth_registered/image_rect')
        self.depth_compressed = pub(CompressedImage, 'depth_registered/image_rect/compressedDepth')
        self.info = pub(CameraInfo, 'depth_registered/camera_info')
        self.channels = {name: pub(Image, f'{name}_registered/image') for name in settings.channels}
        self.points = pub(PointCloud2, 'depth_registered/points') if settings.values['publish_points'] else None
        self._clouds: PointCloudBuilder | None = None
        self._depth_buffer: msgconv.ImageBuffer | None = None

    def depth_buffer(self, height: int, width: int, dtype: np.dtype[Any], settings: Settings) -> NDArray[Any] | None:
        """
        The array to register the next frame's depth into: the depth message's own bytes, allocated once per size.

        None when the output encoding converts the depth (a new array then) or the raw image goes to no subscriber.
        """
        encoding = settings.values['output_encoding']
        if encoding not in ('same', msgconv.encoding_for(np.empty((0, 0), dtype))):
            return None
        if not self.depth.get_subscription_count():
            return None
        if self._depth_buffer is None or not self._depth_buffer.fits(height, width, dtype):
            self._depth_buffer = msgconv.ImageBuffer(height, width, dtype)
        return self._depth_buffer.array

    def _all(self) -> list[Any]:
        pubs = [self.depth, self.depth_compressed, self.info, *self.channels.values()]
        return [*pubs, self.points] if self.points is not None else pubs

    def has_subscribers(self) -> bool:
        """Whether any output has a subscriber (otherwise the node does not register at all)."""
        return any(p.get_subscription_count() for p in self._all())

    def wants_points(self) -> bool:
        """Whether the point cloud has a subscriber."""
        return self.points is not None and self.points.get_subscription_count() > 0

    def publish(
        self,
        header: Any,
        result: RegistrationResult,
        settings: Settings,
        target_info: CameraInfo,
        channel_encodings: dict[str, str],
    ) -> None:
        """
        Publish one registered frame on every output that has subscribers (the raw image and camera_info always).

        Raises:
            EncodingError: the compressedDepth encoder failed.
        """
        out_depth = msgconv.convert_depth(result.depth, settings.values['output_encoding'])
        img = Image()
        img.header = header
        if self._depth_buffer is not None and out_depth is self._depth_buffer.array:
            msgconv.fill_image_from_buffer(img, self._depth_buffer)  # registered into the message's bytes
        else:
            msgconv.fill_image(img, out_depth)
        info = CameraInfo()
        msgconv.copy_camera_info(info, target_info)
        info.header = header
        self.depth.publish(img)
        self.info.publish(info)
        if self.depth_compressed.get_subscription_count():
            fmt, data = encode_compressed_depth(out_depth, settings.compressed_depth)
            cmsg = CompressedImage()
            cmsg.header = header
            cmsg.format = fmt
            cmsg._data = _bytes(data)  # rclpy: skip the setter's second copy (as msgconv.fill_image)
            self.depth_compressed.publish(cmsg)
        for name, arr in result.channels.items():
            chan = Image()
            chan.header = header
            enc = channel_encodings[name]
            msgconv.fill_image(chan, arr, enc if enc in msgconv.ENCODINGS else None)
            self.channels[name].publish(chan)

    def publish_points(
        self,
        header: Any,
        target: CameraModel,
        depth: NDArray[Any],
        rgb: NDArray[Any],
        rgb_encoding: str,
        organized: bool,
    ) -> None:
        """Publish the coloured cloud of a registered frame (rays of the target computed once per calibration)."""
        assert self.points is not None
        if self._clouds is None or self._clouds.target != target:
            self._clouds = PointCloudBuilder(target)
        cloud = self._clouds.build(depth, rgb, rgb_encoding, organized=organized)
        msg = PointCloud2()
        msg.header = header
        msg.height, msg.width = cloud.height, cloud.width
        msg.fields = [PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in POINT_FIELDS]
        msg.is_bigendian = False
        msg.point_step, msg.row_step = cloud.point_step, cloud.row_step
        msg._data = _bytes(cloud.points)
        msg.is_dense = cloud.is_dense
        self.points.publish(msg)
