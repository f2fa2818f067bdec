# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
tmrp_synthetic_publisher: a moving ray-cast scene as a depth camera + RGB camera pair would publish it.

Publishes ``depth/image_rect`` (16UC1 mm, or 32FC1 with depth_encoding), ``ir/image`` (mono16),
``depth/camera_info``, ``rgb/camera_info`` and ``rgb/image_rect_color`` (rgb8) at ``rate`` Hz (with ``compressed``
also image_transport's compressedDepth and compressed forms), at the paper's sizes
(experiment 1: 320x288 -> 2560x1440, 2: 640x576 -> 4096x3072) or any ``source_width``/``target_width``. The scene
(core/synthetic.py) has valid gaps, thin objects, a hole and occlusions; ``cache_frames`` frames of its motion are
rendered at start and replayed in a loop, each with a fresh stamp. The extrinsic to give the node is in
config/synthetic.yaml (and logged at start).
"""

from __future__ import annotations

import time
from typing import Any

import cv2
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from tmrp_ros.core import CameraModel, RigidTransform, synthetic
from tmrp_ros.process.threads import configure_threading
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.compressed import CompressedDepthConfig, encode_compressed, encode_compressed_depth
from tmrp_ros.ros.executable import spin_node, usage, wants_help
from tmrp_ros.ros.params import Parameter, ParameterError

__all__ = ['PARAMETERS', 'SyntheticPublisher', 'main']

PARAMETERS: tuple[Parameter, ...] = (
    Parameter('rate', 10.0, 'Frames per second.'),
    Parameter('experiment', 1, 'Sizes: 1 (320x288 -> 2560x1440) or 2 (640x576 -> 4096x3072).', ('1', '2')),
    Parameter('source_width', 0, "Depth width instead of the experiment's (height keeps the aspect); 0: as is."),
    Parameter('target_width', 0, "RGB width instead of the experiment's (height keeps the aspect); 0: as is."),
    Parameter('distorted', False, 'Give both cameras lens distortion (rational_polynomial).'),
    Parameter('depth_encoding', '16UC1', 'Depth encoding: 16UC1 (mm) or 32FC1 (m).', ('16UC1', '32FC1')),
    Parameter('publish_rgb', True, 'Also publish rgb/image_rect_color (rgb8).'),
    Parameter('publish_ir', True, 'Also publish ir/image (mono16).'),
    Parameter('cache_frames', 8, 'Frames of the motion rendered at start and replayed in a loop.'),
    Parameter('frames', 0, 'Stop after this many frames; 0: never.'),
    Parameter('reliability', 'reliable', 'QoS reliability of every topic.', ('reliable', 'best_effort')),
    Parameter('depth_frame_id', 'depth_optical_frame', 'frame_id of the depth and IR images and camera_info.'),
    Parameter('rgb_frame_id', 'rgb_optical_frame', 'frame_id of the RGB image and camera_info.'),
    Parameter(
        'compressed',
        '',
        "Also publish image_transport's compressed topics, while subscribed: depth/image_rect/compressedDepth with "
        "this codec, ir/image/compressed and rgb/image_rect_color/compressed (PNG); '' means none.",
        ('', 'png', 'rvl'),
    ),
)

SIZES = {1: ((320, 288), (2560, 1440)), 2: ((640, 576), (4096, 3072))}
_COLOURS = np.array(
    [[30, 30, 40], [180, 170, 150], [20, 20, 20], [120, 100, 80], [200, 60, 50], [60, 140, 200], [240, 220, 60]],
    np.float64,
)


def render_colour(
    source: CameraModel, target: CameraModel, extrinsic: RigidTransform, scene_t: float, scale: int = 4
) -> np.ndarray:
    """The target camera's RGB picture at 1/scale resolution, upscaled: material colour, shaded by distance."""
    small = target.scaled(max(2, target.width // scale), max(2, target.height // scale))
    truth = synthetic.render_frame(source, small, extrinsic, t=scene_t).truth
    assert truth is not None
    shade = np.clip(2.2 / np.maximum(np.nan_to_num(truth.depth_m, nan=3.0), 0.5), 0.4, 1.4)
    rgb = _COLOURS[truth.material] * shade[..., None]
    big = cv2.resize(rgb.clip(0, 255).astype(np.uint8), (target.width, target.height), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(big)


class SyntheticPublisher(Node):
    """Publishes the synthetic scene; parameters: rate, experiment, sizes, distorted, encodings, QoS, frames."""

    def __init__(self, **kwargs: Any) -> None:
        """Render the cached frames and start the timer."""
        super().__init__('tmrp_synthetic_publisher', **kwargs)
        p: dict[str, Any] = {d.name: self.declare_parameter(d.name, d.default).value for d in PARAMETERS}
        for d in PARAMETERS:
            if d.choices and str(p[d.name]) not in d.choices:
                msg = f'{d.name} must be one of {", ".join(d.choices)}, got {p[d.name]!r}'
                raise ParameterError(msg)
        if not p['rate'] > 0:
            msg = f'rate must be > 0, got {p["rate"]}'
            raise ParameterError(msg)
        for name in ('source_width', 'target_width', 'cache_frames', 'frames'):
            if p[name] < 0:
                msg = f'{name} must be >= 0, got {p[name]}'
                raise ParameterError(msg)
        self.p = p
        (sw, sh), (tw, th) = SIZES[int(p['experiment'])]
        if p['source_width']:
            sh, sw = round(sh * p['source_width'] / sw), int(p['source_width'])
        if p['target_width']:
            th, tw = round(th * p['target_width'] / tw), int(p['target_width'])
        self.source, self.target, self.extrinsic = synthetic.camera_pair((sw, sh), (tw, th), distorted=p['distorted'])
        t0 = time.monotonic()
        n = max(1, int(p['cache_frames']))
        self.frames = [synthetic.render_frame(self.source, t=k / max(1.0, p['rate'])) for k in range(n)]
        self.colours = (
            [render_colour(self.source, self.target, self.extrinsic, k / max(1.0, p['rate'])) for k in range(n)]
            if p['publish_rgb']
            else []
        )
        q = self.extrinsic.quaternion_xyzw
        self.get_logger().info(
            f'{n} frames of {sw}x{sh} -> {tw}x{th} rendered in {time.monotonic() - t0:.1f} s; node extrinsic: '
            f'translation {self.extrinsic.translation.tolist()} rotation {q.tolist()}'
        )
        reliability = ReliabilityPolicy.BEST_EFFORT if p['reliability'] == 'best_effort' else ReliabilityPolicy.RELIABLE
        qos = QoSProfile(depth=5, reliability=reliability)
        self.pub_depth = self.create_publisher(Image, 'depth/image_rect', qos)
        self.pub_ir = self.create_publisher(Image, 'ir/image', qos)
        self.pub_rgb = self.create_publisher(Image, 'rgb/image_rect_color', qos)
        self.pub_depth_info = self.create_publisher(CameraInfo, 'depth/camera_info', qos)
        self.pub_rgb_info = self.create_publisher(CameraInfo, 'rgb/camera_info', qos)
        self.compressed: dict[str, Any] = {}
        if p['compressed']:
            self.compressed = {
                'depth': self.create_publisher(CompressedImage, 'depth/image_rect/compressedDepth', qos),
                'ir': self.create_publisher(CompressedImage, 'ir/image/compressed', qos),
                'rgb': self.create_publisher(CompressedImage, 'rgb/image_rect_color/compressed', qos),
            }
        self.depth_info = CameraInfo()
        msgconv.fill_camera_info(self.depth_info, self.source)
        self.depth_info.header.frame_id = p['depth_frame_id']
        self.rgb_info = CameraInfo()
        msgconv.fill_camera_info(self.rgb_info, self.target)
        self.rgb_info.header.frame_id = p['rgb_frame_id']
        self.count = 0
        self.timer = self.create_timer(1.0 / float(p['rate']), self._tick)

    def _tick(self) -> None:
        if self.p['frames'] and self.count >= self.p['frames']:
            self.timer.cancel()
            return
        k = self.count % len(self.frames)
        frame = self.frames[k]
        stamp = self.get_clock().now().to_msg()
        self.depth_info.header.stamp = stamp
        self.rgb_info.header.stamp = stamp
        self.pub_depth_info.publish(self.depth_info)
        self.pub_rgb_info.publish(self.rgb_info)
        if self.p['publish_ir']:
            ir = Image()
            ir.header.stamp = stamp
            ir.header.frame_id = self.p['depth_frame_id']
            msgconv.fill_image(ir, frame.ir, 'mono16')
            self.pub_ir.publish(ir)
            self._publish_compressed('ir', ir.header, encode_compressed, frame.ir, 'mono16', 'png')
        if self.colours:
            rgb = Image()
            rgb.header.stamp = stamp
            rgb.header.frame_id = self.p['rgb_frame_id']
            msgconv.fill_image(rgb, self.colours[k], 'rgb8')
            self.pub_rgb.publish(rgb)
            self._publish_compressed('rgb', rgb.header, encode_compressed, self.colours[k], 'rgb8', 'png')
        depth = Image()
        depth.header.stamp = stamp
        depth.header.frame_id = self.p['depth_frame_id']
        if self.p['depth_encoding'] == '32FC1':
            msgconv.fill_image(depth, frame.depth_m, '32FC1')
        else:
            msgconv.fill_image(depth, frame.depth_mm, '16UC1')
        if self.compressed:
            arr = frame.depth_m if self.p['depth_encoding'] == '32FC1' else frame.depth_mm
            config = CompressedDepthConfig(format=self.p['compressed'])
            self._publish_compressed('depth', depth.header, encode_compressed_depth, arr, config)
        self.pub_depth.publish(depth)
        self.count += 1

    def _publish_compressed(self, key: str, header: Any, encode: Any, *args: Any) -> None:
        """The compressed form of an image just published, when that topic has subscribers."""
        pub = self.compressed.get(key)
        if pub is None or not pub.get_subscription_count():
            return
        msg = CompressedImage()
        msg.header = header
        msg.format, data = encode(*args)
        msg.data = data
        pub.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Run the publisher until shutdown; --help prints its parameters."""
    if wants_help(args):
        print(usage('tmrp_synthetic_publisher', (__doc__ or '').strip().split(': ', 1)[-1], PARAMETERS))
        return
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    spin_node(SyntheticPublisher, 'tmrp_synthetic_publisher', args)


if __name__ == '__main__':
    main()
