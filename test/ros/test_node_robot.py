# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
tmrp_register_node on a robot computer: start-up errors, runtime array parameters, calibration files, absurd
camera_infos, warnings per reason, and what it says while it waits for input. Real processes on real DDS.
"""

from __future__ import annotations

import subprocess
import sys
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from test.ros.conftest import STARTUP_S, spin_until
from test.ros.test_node import _depth_msg, _hand_rig, _watch_diagnostics
from tmrp_ros.core import CameraModel, Registration, synthetic
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.launching import config_path, ros_process
from tmrp_ros.ros.params import load_yaml, validate

if TYPE_CHECKING:
    from pathlib import Path

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BAD_START = [
    (['-p', 'queue_size:=abc'], ('queue_size', "'abc'", 'integer')),
    (['-p', 'channels:=ir'], ('channels', "'ir'", 'list of strings')),
    (['-p', 'method:=bilinear'], ('method', 'bilinear', 'zbuffer')),
    (['-p', 'extrinsic.rotation:=[0.0, 1.0]'], ('extrinsic.rotation', 'quaternion')),
    (['-p', 'depth_camera_info_url:=file:///no/such.yaml'], ('depth_camera_info_url', '/no/such.yaml')),
    (['-p', 'queue_size'], ('cannot start',)),
    (['-p', 'image_transport:=zstd'], ('image_transport', 'zstd', 'compressed')),
    (['-p', 'compressed_depth.png_level:=12'], ('compressed_depth.png_level', '12')),
    (['-p', "channels:=['ir']", '-p', "channel_image_transport:=['jpeg']"], ('channel_image_transport', 'jpeg')),
]


@pytest.mark.parametrize(('args', 'words'), BAD_START, ids=[a[0][1] for a in BAD_START])
def test_a_bad_start_up_parameter_gets_one_line_and_status_2(
    ros_env: dict[str, str], args: list[str], words: tuple[str, ...]
) -> None:
    out = subprocess.run(
        [sys.executable, '-m', 'tmrp_ros.ros.node', '--ros-args', *args],
        check=False,
        capture_output=True,
        text=True,
        env=ros_env,
        timeout=120,
    )
    text = out.stdout + out.stderr
    lines = [line for line in text.splitlines() if line.strip()]
    assert out.returncode == 2, text
    assert 'Traceback' not in text
    assert len(lines) == 1, text
    for word in words:
        assert word in lines[0]


def _frame_sender(depth: np.ndarray, infos: list[Any], pubs: tuple[Any, Any, Any], start_ns: int) -> Any:
    """A function that publishes the hand rig's depth frame with both camera_infos, 50 ms later each call."""
    pub_depth, pub_di, pub_ri = pubs
    stamps = [start_ns]

    def send() -> None:
        stamps[0] += 50_000_000
        msg = _depth_msg(stamps[0], depth)
        for info in infos:
            info.header.stamp = msg.header.stamp
        pub_di.publish(infos[0])
        pub_ri.publish(infos[1])
        pub_depth.publish(msg)

    return send


def _wait_for_first_output(node: Any, send: Any, outputs: list[Any]) -> None:
    start = time.monotonic()
    while not outputs and time.monotonic() - start < STARTUP_S:
        send()
        spin_until(node, lambda: bool(outputs), 1.0)
    assert outputs


def test_waiting_array_parameters_absurd_sizes_and_warnings_per_reason(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path
) -> None:
    """
    One node: it says what it waits for; a quaternion set as ros2 param set sends it applies; a camera_info claiming
    100000 x 100000 pixels is refused without building anything; two drop reasons within 5 s are both logged.
    """
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    depth, infos, (pub_depth, pub_di, pub_ri), outputs = _hand_rig(ros_node)
    diag = _watch_diagnostics(ros_node)
    log = tmp_path / 'node.log'
    node_args = ['--params-file', str(config_path('synthetic.yaml')), '-p', 'diagnostics_period:=0.5']
    t = [30_000_000_000]

    def send(arr: np.ndarray = depth, encoding: str | None = None, info: Any = None) -> None:
        t[0] += 100_000_000
        msg = _depth_msg(t[0], arr, encoding)
        for i in (info or infos[0], infos[1]):
            i.header.stamp = msg.header.stamp
        pub_di.publish(info or infos[0])
        pub_ri.publish(infos[1])
        pub_depth.publish(msg)

    with ros_process('tmrp_ros.ros.node', node_args, env=ros_env, log=log):
        # nothing is published yet, but this process subscribes to the output: the node says what it waits for
        assert spin_until(ros_node, lambda: 'waiting on' in log.read_text(), STARTUP_S + 15.0), log.read_text()
        text = log.read_text()
        assert '/depth/image_rect (0 received)' in text
        assert '/depth/camera_info (0 received)' in text
        assert '/rgb/camera_info (0 received)' in text
        _wait_for_first_output(ros_node, send, outputs)

        client = AsyncParameterClient(ros_node, 'tmrp_register_node')
        assert client.wait_for_services(timeout_sec=10.0)
        q = [0.0, 0.0, 0.0, 1.0]
        future = client.set_parameters([Parameter('extrinsic.rotation', Parameter.Type.DOUBLE_ARRAY, q)])
        assert spin_until(ros_node, future.done, 10.0)
        result: Any = future.result()
        assert result.results[0].successful, result.results[0].reason

        huge = type(infos[0])()
        msgconv.copy_camera_info(huge, infos[0])
        huge.header.frame_id = infos[0].header.frame_id
        huge.width = huge.height = 100_000
        t0 = time.monotonic()
        send(np.zeros((72, 80, 3), np.uint8), 'rgb8')  # reason 1: encoding
        assert spin_until(ros_node, lambda: 'dropped.encoding' in diag, 5.0), (diag, log.read_text()[-3000:])
        send(info=huge)  # reason 2: calibration (the claimed size)
        assert spin_until(ros_node, lambda: 'dropped.calibration' in diag, 5.0), (diag, log.read_text()[-3000:])
        assert time.monotonic() - t0 < 5.0  # refused at once, not after building a 10-gigapixel ray table
        n = len(outputs)
        send()
        assert spin_until(ros_node, lambda: len(outputs) > n, 10.0)  # and it keeps working
    text = log.read_text()
    assert 'dropped a frame (encoding, 1 so far)' in text
    assert 'dropped a frame (calibration, 1 so far)' in text
    assert 'max_source_pixels' in text


def test_camera_info_urls_replace_the_topics(ros_env: dict[str, str], ros_node: Any, tmp_path: Path) -> None:
    """A driver that publishes no camera_info: file:// calibration YAMLs; outputs equal the core's."""
    from sensor_msgs.msg import Image

    source, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=True)
    (tmp_path / 'depth.yaml').write_text(source.to_yaml('depth'))
    (tmp_path / 'rgb.yaml').write_text(target.to_yaml('rgb'))
    depth = synthetic.render_frame(source).depth_mm
    pub = ros_node.create_publisher(Image, 'depth/image_rect', 10)
    outputs: list[Any] = []
    ros_node.create_subscription(Image, 'depth_registered/image_rect', outputs.append, 10)
    urls = [
        '-p',
        f'depth_camera_info_url:={(tmp_path / "depth.yaml").as_uri()}',
        '-p',
        f'rgb_camera_info_url:={(tmp_path / "rgb.yaml").as_uri()}',
        '-p',
        'calibration:=raw',
        '-p',
        'rgb_frame_id:=my_rgb_frame',
    ]
    node_args = ['--params-file', str(config_path('synthetic.yaml')), *urls]
    stamp = [40_000_000_000]

    def send() -> None:
        stamp[0] += 100_000_000
        pub.publish(_depth_msg(stamp[0], depth))

    with ros_process('tmrp_ros.ros.node', node_args, env=ros_env, log=tmp_path / 'node.log'):
        _wait_for_first_output(ros_node, send, outputs)
    settings = validate(load_yaml(config_path('synthetic.yaml')) | {'calibration': 'raw'})
    want = Registration(source, target, settings.extrinsic, **settings.registration_options).register(depth).depth
    assert outputs[0].header.frame_id == 'my_rgb_frame'
    np.testing.assert_array_equal(msgconv.image_to_array(outputs[0]), want)


def test_another_method_compiles_in_the_background_while_the_first_serves(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path
) -> None:
    """
    An empty numba cache: the node compiles only its configured method (splat) before serving; switched to k4a at
    runtime it keeps publishing splat frames while k4a compiles on a thread of its own, then publishes k4a frames.
    """
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    depth, infos, pubs, outputs = _hand_rig(ros_node)
    env = ros_env | {'NUMBA_CACHE_DIR': str(tmp_path / 'numba_cache')}  # cold: nothing compiled yet
    log = tmp_path / 'node.log'
    node_args = ['--params-file', str(config_path('synthetic.yaml')), '-p', 'method:=splat']
    send = _frame_sender(depth, infos, pubs, 60_000_000_000)

    with ros_process('tmrp_ros.ros.node', node_args, env=env, log=log):
        _wait_for_first_output(ros_node, send, outputs)
        assert 'kernels of splat (uint16 depth): ready' in log.read_text()
        assert 'kernels of zbuffer' not in log.read_text()  # only the configured method was compiled
        client = AsyncParameterClient(ros_node, 'tmrp_register_node')
        assert client.wait_for_services(timeout_sec=10.0)
        future = client.set_parameters([Parameter('method', value='k4a')])
        assert spin_until(ros_node, future.done, 10.0)
        result: Any = future.result()
        assert result.results[0].successful
        during = len(outputs)
        end = time.monotonic() + 120.0
        while 'switching to k4a' not in log.read_text() and time.monotonic() < end:
            send()
            spin_until(ros_node, lambda: False, 0.1)
        served_while_compiling = len(outputs) - during
        assert 'switching to k4a' in log.read_text(), log.read_text()[-3000:]
        n = len(outputs)
        while len(outputs) < n + 3 and time.monotonic() < end:
            send()
            spin_until(ros_node, lambda: False, 0.1)
    settings = validate(load_yaml(config_path('synthetic.yaml')))
    source = CameraModel.from_camera_info(infos[0], 'rectified')
    target = CameraModel.from_camera_info(infos[1], 'rectified')
    options = settings.registration_options
    want = {
        m: Registration(source, target, settings.extrinsic, **(options | {'method': m})).register(depth).depth
        for m in ('splat', 'k4a')
    }
    assert served_while_compiling >= 3, log.read_text()[-3000:]
    np.testing.assert_array_equal(msgconv.image_to_array(outputs[during]), want['splat'])
    np.testing.assert_array_equal(msgconv.image_to_array(outputs[-1]), want['k4a'])


def test_a_method_switch_under_numbas_workqueue_layer_does_not_abort(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path
) -> None:
    """workqueue aborts on concurrent kernel launches: the node then compiles a new method on its worker."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    depth, infos, pubs, outputs = _hand_rig(ros_node)
    env = ros_env | {'NUMBA_THREADING_LAYER': 'workqueue'}
    log = tmp_path / 'node.log'
    node_args = ['--params-file', str(config_path('synthetic.yaml')), '-p', 'method:=splat']
    send = _frame_sender(depth, infos, pubs, 70_000_000_000)

    with ros_process('tmrp_ros.ros.node', node_args, env=env, log=log) as proc:
        _wait_for_first_output(ros_node, send, outputs)
        client = AsyncParameterClient(ros_node, 'tmrp_register_node')
        assert client.wait_for_services(timeout_sec=10.0)
        future = client.set_parameters([Parameter('method', value='zbuffer')])
        assert spin_until(ros_node, future.done, 10.0)
        n = len(outputs)
        end = time.monotonic() + 60.0
        while len(outputs) < n + 3 and time.monotonic() < end:
            send()
            spin_until(ros_node, lambda: False, 0.1)
        assert proc.poll() is None, log.read_text()[-3000:]
        assert len(outputs) >= n + 3, log.read_text()[-3000:]
    assert 'layer workqueue' in log.read_text()
    assert 'compiling its kernels on the worker' in log.read_text()
