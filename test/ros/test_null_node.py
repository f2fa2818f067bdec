# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_ros.bench.null_node (the end-to-end bench's transport floor) in real processes on real DDS."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from test.ros.conftest import STARTUP_S, spin_until
from tmrp_ros.bench.null_node import STATUS_NAME
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.launching import ros_process

if TYPE_CHECKING:
    from pathlib import Path

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SMALL = ['-p', 'source_width:=160', '-p', 'target_width:=640', '-p', 'cache_frames:=3', '-p', 'publish_rgb:=false']


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


@pytest.mark.parametrize('build', ['false', 'true'])
def test_every_depth_frame_gets_a_target_sized_image_with_its_header(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path, build: str
) -> None:
    """Prebuilt or built per frame: a 16UC1 image of the RGB camera's size, the depth frame's stamp, diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image

    depth_stamps: set[int] = set()
    outputs: list[Any] = []
    infos: list[Any] = []
    diag: dict[str, str] = {}

    def on_diag(msg: Any) -> None:
        for st in msg.status:
            if st.name == STATUS_NAME:
                diag.update({kv.key: kv.value for kv in st.values})

    ros_node.create_subscription(
        Image, 'depth/image_rect', lambda m: depth_stamps.add(_stamp(m)), qos_profile_sensor_data
    )
    ros_node.create_subscription(CameraInfo, 'rgb/camera_info', infos.append, qos_profile_sensor_data)
    ros_node.create_subscription(Image, 'depth_registered/image_rect', outputs.append, 10)
    ros_node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    pub = [*SMALL, '-p', 'rate:=10.0']
    with (
        ros_process('tmrp_ros.ros.synthetic_publisher', pub, env=ros_env, log=tmp_path / 'pub.log'),
        ros_process(
            'tmrp_ros.bench.null_node', ['-p', f'build_per_frame:={build}'], env=ros_env, log=tmp_path / 'null.log'
        ),
    ):

        def enough() -> bool:
            answered = [m for m in outputs if _stamp(m) in depth_stamps]
            return len(answered) >= 3 and bool(infos) and diag.get('publish_ms_median', 'nan') != 'nan'

        assert spin_until(ros_node, enough, STARTUP_S), (tmp_path / 'null.log').read_text()
    assert infos
    width, height = int(infos[-1].width), int(infos[-1].height)
    assert (width, height) == (640, 360)
    seen_from = min(depth_stamps)  # the probe may have joined after the null node's first frames
    answered = [m for m in outputs if _stamp(m) >= seen_from]
    for msg in answered:
        assert msg.encoding == '16UC1'
        arr = msgconv.image_to_array(msg)
        assert arr.shape == (height, width)
        assert arr.dtype == np.uint16
        assert _stamp(msg) in depth_stamps  # the header of a depth frame the publisher sent
    assert len({_stamp(m) for m in outputs}) == len(outputs)  # one image per depth frame, not repeats
    assert float(diag['publish_ms_median']) > 0.0
    assert int(diag['frames_in']) >= 1
