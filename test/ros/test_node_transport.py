# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
tmrp_register_node with image_transport's compressed inputs and outputs and the coloured point cloud, live: real
processes on real DDS. The publisher sends every frame raw and compressed; the node reads only the compressed ones.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from test.ros.conftest import STARTUP_S, spin_until
from test.ros.test_node import NODE, _expected, _hand_rig, _pair, _recorder, _watch_diagnostics
from tmrp_ros.core import CameraModel
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.compressed import decode_compressed_depth, encode_compressed_depth
from tmrp_ros.ros.launching import config_path, ros_process

if TYPE_CHECKING:
    from pathlib import Path

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.mark.parametrize('codec', ['png', 'rvl'])
def test_compressed_inputs_give_the_raw_frames_and_the_outputs_are_complete(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path, codec: str
) -> None:
    """
    image_transport:=compressed: depth from .../compressedDepth, IR and RGB from .../compressed; the registered
    frames equal the core on the raw frames of the same stamps; the compressedDepth output decodes to the raw output;
    the cloud is the registered depth through the RGB camera, coloured by the RGB image.
    """
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CompressedImage, Image, PointCloud2

    rec = _recorder(
        ros_node,
        {
            'rgb/image_rect_color': (Image, qos_profile_sensor_data),
            'depth_registered/image_rect/compressedDepth': (CompressedImage, 10),
            'depth_registered/points': (PointCloud2, 10),
        },
    )
    pub = ['-p', 'source_width:=160', '-p', 'target_width:=640', '-p', 'cache_frames:=3', '-p', 'rate:=4.0']
    pub += ['-p', f'compressed:={codec}']
    node = [*NODE, '-p', 'image_transport:=compressed', '-p', 'publish_points:=true', '-p', 'rgb_max_offset:=0.0']
    node += ['-p', f'compressed_depth.format:={codec}']
    outs = ('depth_registered/image_rect', 'depth_registered/image_rect/compressedDepth', 'ir_registered/image')
    inputs = ('depth/image_rect', 'ir/image', 'rgb/image_rect_color')

    def matched() -> list[int]:
        return rec.common(*inputs, *outs, 'depth_registered/points')

    with _pair(ros_env, tmp_path, pub, node):
        assert spin_until(ros_node, lambda: len(matched()) >= 2, STARTUP_S), (tmp_path / 'node.log').read_text()[-3000:]
        subs = ros_node.get_publishers_info_by_topic('/depth/image_rect/compressedDepth')
        assert subs  # the publisher offers it (and the node reads it: the raw topic has only this probe reading)
        assert ros_node.count_subscribers('/depth/image_rect') == 1
        assert ros_node.count_subscribers('/depth/image_rect/compressedDepth') == 1
    rgb_info = next(iter(rec.msgs['rgb/camera_info'].values()))
    target = CameraModel.from_camera_info(rgb_info, 'rectified')
    for stamp in matched()[:2]:
        want_depth, want_ir = _expected(rec, stamp)
        got = msgconv.image_to_array(rec.msgs['depth_registered/image_rect'][stamp])
        np.testing.assert_array_equal(got, want_depth)
        np.testing.assert_array_equal(msgconv.image_to_array(rec.msgs['ir_registered/image'][stamp]), want_ir)
        comp = rec.msgs['depth_registered/image_rect/compressedDepth'][stamp]
        assert comp.format == f'16UC1; compressedDepth {codec}'
        assert comp.header.frame_id == 'rgb_optical_frame'
        decoded, _ = decode_compressed_depth(comp.format, comp.data)
        np.testing.assert_array_equal(decoded, want_depth)
        assert bytes(comp.data) == encode_compressed_depth(want_depth, _config(codec))[1]
        cloud = rec.msgs['depth_registered/points'][stamp]
        assert (cloud.height, cloud.width, cloud.point_step, cloud.is_dense) == (target.height, target.width, 32, False)
        pts = np.frombuffer(cloud.data, np.uint8).reshape(target.height, target.width, 32)
        xyz = pts[..., :12].copy().view('<f4')
        valid = want_depth > 0
        np.testing.assert_allclose(xyz[valid][:, 2], want_depth[valid] / 1000.0, rtol=1e-6)
        vv, uu = np.nonzero(valid)
        rays, _ = target.unproject(np.stack([uu, vv], -1).astype(np.float64))
        np.testing.assert_allclose(
            xyz[valid][:, :2], rays * (want_depth[valid] / 1000.0)[:, None], rtol=2e-6, atol=1e-6
        )
        assert np.isnan(xyz[~valid]).all()
        rgb = msgconv.image_to_array(rec.msgs['rgb/image_rect_color'][stamp]).astype(np.uint32)
        packed = pts[..., 16:20].copy().view('<u4')[..., 0]
        np.testing.assert_array_equal(packed, (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2])


def _config(codec: str) -> Any:
    from tmrp_ros.ros.compressed import CompressedDepthConfig

    return CompressedDepthConfig(format=codec)  # type: ignore[arg-type]


def test_malformed_compressed_depth_is_dropped_counted_and_survived(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path
) -> None:
    """Truncated PNG, wrong header, wrong format string at the live node: each dropped and counted, then a good one."""
    from sensor_msgs.msg import CompressedImage

    from tmrp_ros.core import synthetic

    depth, infos, (pub_depth, pub_di, pub_ri), outputs = _hand_rig(ros_node, compressed=True)
    source, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=False)
    diag = _watch_diagnostics(ros_node)
    fmt, good = encode_compressed_depth(depth)
    t = [20_000_000_000]

    def send(data: bytes, format_: str = fmt) -> int:
        t[0] += 200_000_000
        msg = CompressedImage()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t[0], 1_000_000_000)
        msg.header.frame_id = 'depth_optical_frame'
        msg.format = format_
        msg.data = data
        for info in infos:
            info.header.stamp = msg.header.stamp
        pub_di.publish(infos[0])
        pub_ri.publish(infos[1])
        n = len(outputs)
        pub_depth.publish(msg)
        return n

    node = ['--params-file', str(config_path('synthetic.yaml')), '-p', 'depth_image_transport:=compressed']
    node += ['-p', 'diagnostics_period:=0.5']
    with ros_process('tmrp_ros.ros.node', node, env=ros_env, log=tmp_path / 'node.log'):
        start = time.monotonic()
        while not outputs and time.monotonic() - start < STARTUP_S:
            send(good)
            spin_until(ros_node, lambda: bool(outputs), 1.0)
        assert outputs, (tmp_path / 'node.log').read_text()
        for data, format_ in (
            (good[:60], fmt),  # truncated PNG
            (b'\x07\0\0\0' + good[4:], fmt),  # wrong header
            (good, '16UC1; compressedDepth zstd'),  # wrong format string
        ):
            before = send(data, format_)
            assert not spin_until(ros_node, lambda: len(outputs) > before, 1.5), format_  # noqa: B023
        n = send(good)
        assert spin_until(ros_node, lambda: len(outputs) > n, 5.0)
        assert spin_until(ros_node, lambda: int(diag.get('dropped.encoding', 0)) >= 3, 5.0), diag
        np.testing.assert_array_equal(msgconv.image_to_array(outputs[-1]), _expected_small(source, target, depth))
    log = (tmp_path / 'node.log').read_text()
    assert 'Traceback' not in log


def _expected_small(source: CameraModel, target: CameraModel, depth: np.ndarray) -> np.ndarray:
    from tmrp_ros.core import Registration
    from tmrp_ros.ros.params import load_yaml, validate

    settings = validate(load_yaml(config_path('synthetic.yaml')))
    return Registration(source, target, settings.extrinsic, **settings.registration_options).register(depth).depth


def test_edge_guide_rgb_gives_the_cores_guided_frames(ros_env: dict[str, str], ros_node: Any, tmp_path: Path) -> None:
    """edge_guide:=rgb: each frame equals the core's registration guided by the RGB image of its stamp."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    rec = _recorder(ros_node, {'rgb/image_rect_color': (Image, qos_profile_sensor_data)})
    pub = ['-p', 'source_width:=160', '-p', 'target_width:=640', '-p', 'cache_frames:=3', '-p', 'rate:=4.0']
    node = [*NODE, '-p', 'edge_guide:=rgb', '-p', 'guide_max_offset:=0.0']
    inputs = ('depth/image_rect', 'ir/image', 'rgb/image_rect_color')

    def matched() -> list[int]:
        return rec.common(*inputs, 'depth_registered/image_rect', 'ir_registered/image')

    with _pair(ros_env, tmp_path, pub, node):
        assert spin_until(ros_node, lambda: len(matched()) >= 3, STARTUP_S), (tmp_path / 'node.log').read_text()[-3000:]
    changed = 0
    for stamp in matched()[:3]:
        rgb = msgconv.image_to_array(rec.msgs['rgb/image_rect_color'][stamp])
        want_depth, want_ir = _expected(rec, stamp, guide=rgb)
        plain, _ = _expected(rec, stamp)
        np.testing.assert_array_equal(
            msgconv.image_to_array(rec.msgs['depth_registered/image_rect'][stamp]), want_depth
        )
        np.testing.assert_array_equal(msgconv.image_to_array(rec.msgs['ir_registered/image'][stamp]), want_ir)
        changed += int((want_depth != plain).sum())
    assert changed > 0  # the guide moved pixels, so the equality above shows the node applied it
