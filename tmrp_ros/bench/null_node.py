# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The end-to-end bench's transport floor: a node that answers every depth frame with a registered-size image.

``python -m tmrp_ros.bench.null_node`` subscribes to depth/image_rect and rgb/camera_info as tmrp_register_node does
(sensor_data QoS) and, for every depth frame, publishes on depth_registered/image_rect (reliable, as the node's
outputs) a 16UC1 image of the RGB camera's size with the depth frame's header. The image message is built once per
size, so a frame costs here only what every ROS node pays to send it: rclpy's conversion into the C message,
serialization and the transport to the subscriber. What tmrp_register_node spends beyond this floor is its own.
/diagnostics (status ``tmrp_null_node``, every 0.5 s) carries ``publish_ms_median``, ``processing_ms_median`` (the
same figure: publishing is all it does) and ``frames_in``.

Parameter ``build_per_frame`` (default false): build a new message per frame from an image-sized array, as
tmrp_register_node does (:func:`tmrp_ros.ros.msgconv.fill_image`: one copy), to measure that copy in place.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections import deque
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from tmrp_ros.process.memory import keep_large_allocations
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.executable import spin_node, wants_help

__all__ = ['STATUS_NAME', 'NullNode', 'main']

#: The name of its /diagnostics status.
STATUS_NAME = 'tmrp_null_node'


class NullNode(Node):
    """Republishes a prebuilt image of the RGB camera's size for each depth frame (see the module docstring)."""

    def __init__(self) -> None:
        """Subscriptions, the publisher and the diagnostics timer; the image is built at the first camera_info."""
        super().__init__('tmrp_null_node')
        self._image: Image | None = None
        self._publish_ms: deque[float] = deque(maxlen=60)
        self._frames_in = 0
        self._build_per_frame = bool(self.declare_parameter('build_per_frame', False).value)
        self._array = np.zeros((0, 0), np.uint16)
        out_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.RELIABLE)
        self._pub = self.create_publisher(Image, 'depth_registered/image_rect', out_qos)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Image, 'depth/image_rect', self._on_depth, qos_profile_sensor_data)
        self.create_subscription(CameraInfo, 'rgb/camera_info', self._on_rgb_info, qos_profile_sensor_data)
        self.create_timer(0.5, self._publish_diagnostics)

    def _on_rgb_info(self, info: CameraInfo) -> None:
        width, height = int(info.width), int(info.height)
        if width <= 0 or height <= 0:
            return
        if self._image is None or (self._image.width, self._image.height) != (width, height):
            self._array = np.zeros((height, width), np.uint16)
            image = Image()
            msgconv.fill_image(image, self._array)  # once per size, not per frame
            self._image = image

    def _on_depth(self, depth: Image) -> None:
        self._frames_in += 1
        if self._image is None:
            return
        t0 = time.perf_counter()
        if self._build_per_frame:
            self._image = Image()
            msgconv.fill_image(self._image, self._array)
        self._image.header = depth.header
        self._pub.publish(self._image)
        self._publish_ms.append(1000.0 * (time.perf_counter() - t0))

    def _publish_diagnostics(self) -> None:
        median = statistics.median(self._publish_ms) if self._publish_ms else float('nan')
        status = DiagnosticStatus(name=STATUS_NAME, message='republishing')
        status.values = [
            KeyValue(key='frames_in', value=str(self._frames_in)),
            KeyValue(key='publish_ms_median', value=f'{median:.2f}'),
            KeyValue(key='processing_ms_median', value=f'{median:.2f}'),
        ]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._pub_diag.publish(msg)


def main(args: list[str] | None = None) -> Any:
    """Spin the null node until Ctrl-C (with the node's malloc settings, so that the floor is like for like)."""
    if wants_help(args):
        print('usage: python -m tmrp_ros.bench.null_node [--help] [--ros-args -p build_per_frame:=true ...]\n')
        print((__doc__ or '').strip())
        return 0
    keep_large_allocations()
    spin_node(NullNode, 'tmrp_null_node', args)
    return 0


if __name__ == '__main__':
    sys.exit(main())
