# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_register_node in real processes on real DDS: output equals the core's, parameters, bad input, QoS, names."""

from __future__ import annotations

import contextlib
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from test.ros.conftest import STARTUP_S, spin_until
from tmrp_ros.core import CameraModel, Registration
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.launching import config_path, ros_process
from tmrp_ros.ros.params import load_yaml, validate

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SMALL = ['-p', 'source_width:=160', '-p', 'target_width:=640', '-p', 'cache_frames:=3', '-p', 'publish_rgb:=false']
NODE = ['--params-file', str(config_path('synthetic.yaml')), '-p', "channels:=['ir']"]


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


class Recorder:
    """Keeps every message of some topics, by stamp."""

    def __init__(self, node: Any, topics: dict[str, tuple[type, Any]]) -> None:
        """Subscribe ``name -> (type, qos)``."""
        self.msgs: dict[str, dict[int, Any]] = {name: {} for name in topics}
        self.subs = [
            node.create_subscription(t, name, lambda m, n=name: self.msgs[n].__setitem__(_stamp(m), m), qos)
            for name, (t, qos) in topics.items()
        ]

    def common(self, *names: str) -> list[int]:
        """Stamps present on all these topics."""
        sets = [set(self.msgs[n]) for n in names]
        return sorted(set.intersection(*sets))


@contextlib.contextmanager
def _pair(ros_env: dict[str, str], tmp_path: Path, pub: list[str], node: list[str]) -> Iterator[None]:
    with (
        ros_process('tmrp_ros.ros.synthetic_publisher', pub, env=ros_env, log=tmp_path / 'pub.log'),
        ros_process('tmrp_ros.ros.node', node, env=ros_env, log=tmp_path / 'node.log'),
    ):
        yield


def _expected(
    rec: Recorder,
    stamp: int,
    method: str = 'zbuffer',
    calibration: str = 'rectified',
    guide: np.ndarray | None = None,
    edge_completion: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    depth_info = next(iter(rec.msgs['depth/camera_info'].values()))
    rgb_info = next(iter(rec.msgs['rgb/camera_info'].values()))
    values = {'channels': ['ir'], 'method': method, 'edge_completion': edge_completion}
    settings = validate(load_yaml(config_path('synthetic.yaml')) | values)
    reg = Registration(
        CameraModel.from_camera_info(depth_info, calibration),  # type: ignore[arg-type]
        CameraModel.from_camera_info(rgb_info, calibration),  # type: ignore[arg-type]
        settings.extrinsic,
        **settings.registration_options,
    )
    depth = msgconv.image_to_array(rec.msgs['depth/image_rect'][stamp])
    ir = msgconv.image_to_array(rec.msgs['ir/image'][stamp])
    res = reg.register(depth, {'ir': ir}, guide=guide)
    return res.depth, res.channels['ir']


def _recorder(node: Any, extra: dict[str, tuple[type, Any]] | None = None) -> Recorder:
    """The synthetic publisher's inputs and the node's outputs (and ``extra`` topics)."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image

    return Recorder(
        node,
        {
            'depth/image_rect': (Image, qos_profile_sensor_data),
            'ir/image': (Image, qos_profile_sensor_data),
            'depth/camera_info': (CameraInfo, qos_profile_sensor_data),
            'rgb/camera_info': (CameraInfo, qos_profile_sensor_data),
            'depth_registered/image_rect': (Image, 10),
            'depth_registered/camera_info': (CameraInfo, 10),
            'ir_registered/image': (Image, 10),
            **(extra or {}),
        },
    )


def _matched(rec: Recorder) -> list[int]:
    return rec.common('depth/image_rect', 'ir/image', 'depth_registered/image_rect', 'ir_registered/image')


@pytest.mark.parametrize(('distorted', 'calibration'), [(False, 'rectified'), (True, 'raw')])
def test_registered_frames_equal_the_core_bit_for_bit(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path, distorted: bool, calibration: str
) -> None:
    """publisher -> node -> this subscriber: depth, IR, header and camera_info as the core and the RGB info say."""
    rec = _recorder(ros_node)
    pub = [*SMALL, '-p', 'rate:=5.0', '-p', f'distorted:={str(distorted).lower()}']
    with _pair(ros_env, tmp_path, pub, [*NODE, '-p', f'calibration:={calibration}']):
        assert spin_until(ros_node, lambda: len(_matched(rec)) >= 3, STARTUP_S), (tmp_path / 'node.log').read_text()
    for stamp in _matched(rec)[:3]:
        want_depth, want_ir = _expected(rec, stamp, calibration=calibration)
        out = rec.msgs['depth_registered/image_rect'][stamp]
        assert out.header.frame_id == 'rgb_optical_frame'
        assert out.encoding == '16UC1'
        np.testing.assert_array_equal(msgconv.image_to_array(out), want_depth)
        np.testing.assert_array_equal(msgconv.image_to_array(rec.msgs['ir_registered/image'][stamp]), want_ir)
        info = rec.msgs['depth_registered/camera_info'][stamp]
        rgb = next(iter(rec.msgs['rgb/camera_info'].values()))
        assert (info.width, info.height, info.header.frame_id) == (rgb.width, rgb.height, 'rgb_optical_frame')
        np.testing.assert_array_equal(info.p, rgb.p)
        assert info.distortion_model == ('rational_polynomial' if calibration == 'raw' else 'plumb_bob')
    assert (want_depth > 0).mean() > 0.3


def test_parameters_change_at_runtime(ros_env: dict[str, str], ros_node: Any, tmp_path: Path) -> None:
    """A valid method (and edge completion) change takes effect on the next frames; an invalid one is rejected."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    rec = _recorder(ros_node)
    with _pair(ros_env, tmp_path, [*SMALL, '-p', 'rate:=5.0'], NODE):
        assert spin_until(ros_node, lambda: len(_matched(rec)) >= 1, STARTUP_S), (tmp_path / 'node.log').read_text()
        client = AsyncParameterClient(ros_node, 'tmrp_register_node')
        assert client.wait_for_services(timeout_sec=10.0)
        bad = client.set_parameters([Parameter('method', value='bilinear')])
        assert spin_until(ros_node, bad.done, 10.0)
        bad_result: Any = bad.result()
        assert not bad_result.results[0].successful
        assert 'method' in bad_result.results[0].reason
        good = client.set_parameters([Parameter('method', value='splat')])
        assert spin_until(ros_node, good.done, 10.0)
        good_result: Any = good.result()
        assert good_result.results[0].successful
        t_set = time.monotonic()
        n_before = len(_matched(rec))
        assert spin_until(ros_node, lambda: len(_matched(rec)) >= n_before + 4, 30.0)
        assert time.monotonic() - t_set < 30.0
        stamp = _matched(rec)[-1]
        want_depth, _ = _expected(rec, stamp, method='splat')
        got = msgconv.image_to_array(rec.msgs['depth_registered/image_rect'][stamp])
        np.testing.assert_array_equal(got, want_depth)
        mesh = client.set_parameters([Parameter('method', value='zbuffer'), Parameter('edge_completion', value=False)])
        assert spin_until(ros_node, mesh.done, 10.0)
        assert all(r.successful for r in mesh.result().results)  # type: ignore[union-attr]
        n_before = len(_matched(rec))
        assert spin_until(ros_node, lambda: len(_matched(rec)) >= n_before + 4, 30.0)
    stamp = _matched(rec)[-1]
    want_depth, _ = _expected(rec, stamp, edge_completion=False)
    got = msgconv.image_to_array(rec.msgs['depth_registered/image_rect'][stamp])
    np.testing.assert_array_equal(got, want_depth)
    assert (got != _expected(rec, stamp)[0]).any()  # the footprints are gone


def _watch_diagnostics(node: Any) -> dict[str, str]:
    """The latest key/values the register node published on /diagnostics (updated while spinning)."""
    from diagnostic_msgs.msg import DiagnosticArray

    diag: dict[str, str] = {}

    def on_diag(msg: Any) -> None:
        for st in msg.status:
            if 'tmrp_register_node' in st.name:
                diag.clear()
                diag.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    return diag


def _depth_msg(stamp_ns: int, arr: np.ndarray, encoding: str | None = None) -> Any:
    from sensor_msgs.msg import Image

    msg = Image()
    msg.header.stamp.sec = stamp_ns // 1_000_000_000
    msg.header.stamp.nanosec = stamp_ns % 1_000_000_000
    msg.header.frame_id = 'depth_optical_frame'
    msgconv.fill_image(msg, arr, encoding)
    return msg


def _hand_rig(node: Any, *, compressed: bool = False) -> tuple[np.ndarray, list[Any], tuple[Any, Any, Any], list[Any]]:
    """
    This process as the camera driver: a depth frame, both camera_infos, their publishers, the node's outputs.

    compressed: the depth publisher is image_transport's depth/image_rect/compressedDepth (CompressedImage).
    """
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image

    from tmrp_ros.core import synthetic

    source, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=False)
    depth = synthetic.render_frame(source).depth_mm
    infos = []
    for model, frame in ((source, 'depth_optical_frame'), (target, 'rgb_optical_frame')):
        info = CameraInfo()
        msgconv.fill_camera_info(info, model)
        info.header.frame_id = frame
        infos.append(info)
    pubs = (
        node.create_publisher(CompressedImage, 'depth/image_rect/compressedDepth', 10)
        if compressed
        else node.create_publisher(Image, 'depth/image_rect', 10),
        node.create_publisher(CameraInfo, 'depth/camera_info', 10),
        node.create_publisher(CameraInfo, 'rgb/camera_info', 10),
    )
    outputs: list[Any] = []
    node.create_subscription(Image, 'depth_registered/image_rect', outputs.append, 10)
    return depth, infos, pubs, outputs


def test_bad_messages_are_dropped_counted_and_survived(ros_env: dict[str, str], ros_node: Any, tmp_path: Path) -> None:
    """Unsupported encodings, short data, wrong sizes and time going backwards: dropped, counted, node keeps going."""
    depth, infos, (pub_depth, pub_di, pub_ri), outputs = _hand_rig(ros_node)
    diag = _watch_diagnostics(ros_node)
    node_args = ['--params-file', str(config_path('synthetic.yaml')), '-p', 'diagnostics_period:=0.5']
    t = 10_000_000_000

    def send(msg: Any, expect_output: bool) -> None:
        for info in infos:
            info.header.stamp = msg.header.stamp
        pub_di.publish(infos[0])
        pub_ri.publish(infos[1])
        n = len(outputs)
        pub_depth.publish(msg)
        got = spin_until(ros_node, lambda: len(outputs) > n, 5.0 if expect_output else 1.5)
        assert got == expect_output, (msg.encoding, msg.width, (tmp_path / 'node.log').read_text()[-2000:])

    with ros_process('tmrp_ros.ros.node', node_args, env=ros_env, log=tmp_path / 'node.log'):
        # wait for the node: re-send a good frame until it answers
        start = time.monotonic()
        while not outputs and time.monotonic() - start < STARTUP_S:
            send_msg = _depth_msg(t, depth)
            for info in infos:
                info.header.stamp = send_msg.header.stamp
            pub_di.publish(infos[0])
            pub_ri.publish(infos[1])
            pub_depth.publish(send_msg)
            spin_until(ros_node, lambda: bool(outputs), 1.0)
        assert outputs, (tmp_path / 'node.log').read_text()
        t += 1_000_000_000
        send(_depth_msg(t, np.zeros((72, 80, 3), np.uint8), 'rgb8'), expect_output=False)  # unsupported encoding
        t += 1_000_000_000
        short = _depth_msg(t, depth)
        short.data = short.data[:-10]
        send(short, expect_output=False)  # data shorter than step x height
        t += 1_000_000_000
        send(_depth_msg(t, np.zeros((36, 40), np.uint16)), expect_output=False)  # size disagrees with camera_info
        send(_depth_msg(t - 5_000_000_000, depth), expect_output=False)  # time going backwards
        t += 1_000_000_000
        send(_depth_msg(t, depth), expect_output=True)  # and it still works
        assert spin_until(ros_node, lambda: int(diag.get('dropped.encoding', 0)) >= 2, 5.0), diag
    assert int(diag['dropped.input']) >= 1
    assert int(diag['dropped.time_backwards']) >= 1
    # what came in, per input: every depth message counted, the bad ones too; the camera_infos beside them
    assert int(diag['received.depth']) == int(diag['frames_in']) >= 2, diag
    assert int(diag['received.depth_info']) >= 1, diag
    assert int(diag['received.rgb_info']) >= 1, diag
    # the registered frames' time by stage: each measured, none more than the whole
    stages = [float(diag[f'{k}_ms_median']) for k in ('decode', 'register', 'publish')]
    assert all(0.0 <= ms <= float(diag['processing_ms_median']) for ms in stages), diag
    assert stages[1] > 0.0, diag


@pytest.mark.parametrize('reliability', ['best_effort', 'reliable'])
def test_best_effort_and_reliable_publishers_connect(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path, reliability: str
) -> None:
    """The node's sensor-data inputs match both kinds of driver."""
    rec = _recorder(ros_node)
    pub = [*SMALL, '-p', 'rate:=5.0', '-p', f'reliability:={reliability}']
    with _pair(ros_env, tmp_path, pub, NODE):
        assert spin_until(ros_node, lambda: len(rec.msgs['depth_registered/image_rect']) >= 2, STARTUP_S)


def test_namespaced_and_remapped_node(ros_env: dict[str, str], ros_node: Any, tmp_path: Path) -> None:
    """Relative names: a node in /cam0 with its depth input remapped finds the driver and publishes in /cam0."""
    from sensor_msgs.msg import Image

    outputs: list[Any] = []
    ros_node.create_subscription(Image, '/cam0/depth_registered/image_rect', outputs.append, 10)
    pub = [*SMALL, '-p', 'rate:=5.0', '-r', '__ns:=/cam0', '-r', 'depth/image_rect:=depth/image_raw']
    node = [*NODE, '-r', '__ns:=/cam0', '-r', 'depth/image_rect:=depth/image_raw']
    with _pair(ros_env, tmp_path, pub, node):
        assert spin_until(ros_node, lambda: len(outputs) >= 2, STARTUP_S), (tmp_path / 'node.log').read_text()
    assert outputs[0].header.frame_id == 'rgb_optical_frame'


def test_no_subscriber_no_processing(ros_env: dict[str, str], ros_node: Any, tmp_path: Path) -> None:
    """Without subscribers on the outputs the node registers nothing; a subscriber starts the flow."""
    from sensor_msgs.msg import Image

    diag = _watch_diagnostics(ros_node)
    with _pair(ros_env, tmp_path, [*SMALL, '-p', 'rate:=5.0'], [*NODE, '-p', 'diagnostics_period:=0.5']):
        assert spin_until(ros_node, lambda: int(diag.get('frames_in', 0)) >= 5, STARTUP_S), diag
        assert diag['frames_out'] == '0'
        # each one skipped and counted
        assert diag['skipped.no_subscriber'] == diag['frames_in'], diag
        outputs: list[Any] = []
        ros_node.create_subscription(Image, 'depth_registered/image_rect', outputs.append, 10)
        assert spin_until(ros_node, lambda: len(outputs) >= 2, 30.0)


def test_qos_overrides_parameters(ros_env: dict[str, str], ros_node: Any, tmp_path: Path) -> None:
    """qos_overrides./<topic>.publisher.reliability (as in image_pipeline) changes an output's QoS."""
    from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import Image

    outputs: list[Any] = []
    ros_node.create_subscription(Image, 'depth_registered/image_rect', outputs.append, qos_profile_sensor_data)
    node = [*NODE, '-p', 'qos_overrides./depth_registered/image_rect.publisher.reliability:=best_effort']
    with _pair(ros_env, tmp_path, [*SMALL, '-p', 'rate:=5.0'], node):
        assert spin_until(ros_node, lambda: len(outputs) >= 2, STARTUP_S), (tmp_path / 'node.log').read_text()
        infos = ros_node.get_publishers_info_by_topic('/depth_registered/image_rect')
    assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.BEST_EFFORT]


def test_use_rgb_timestamp(ros_env: dict[str, str], ros_node: Any, tmp_path: Path) -> None:
    """With use_rgb_timestamp the output carries the RGB camera_info's stamp (depth_image_proc's option)."""
    depth, infos, (pub_depth, pub_di, pub_ri), outputs = _hand_rig(ros_node)
    node_args = ['--params-file', str(config_path('synthetic.yaml')), '-p', 'use_rgb_timestamp:=true']
    rgb_stamp_ns = 7_250_000_000
    infos[1].header.stamp.sec, infos[1].header.stamp.nanosec = divmod(rgb_stamp_ns, 1_000_000_000)
    with ros_process('tmrp_ros.ros.node', node_args, env=ros_env, log=tmp_path / 'node.log'):
        start = time.monotonic()
        t = 20_000_000_000
        while not outputs and time.monotonic() - start < STARTUP_S:
            t += 100_000_000
            msg = _depth_msg(t, depth)
            infos[0].header.stamp = msg.header.stamp
            pub_di.publish(infos[0])
            pub_ri.publish(infos[1])
            pub_depth.publish(msg)
            spin_until(ros_node, lambda: bool(outputs), 1.0)
    assert outputs, (tmp_path / 'node.log').read_text()
    assert _stamp(outputs[0]) == rgb_stamp_ns
    assert outputs[0].header.frame_id == 'rgb_optical_frame'


def test_an_image_before_its_first_camera_info_waits_for_it(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path
) -> None:
    """
    A driver may publish the image before its camera_info: the first frame waits for it (it was dropped).

    Without any camera_info the frame is still dropped (counted as no_camera_info) once the grace has passed.
    """
    depth, infos, (pub_depth, pub_di, pub_ri), outputs = _hand_rig(ros_node)
    diag = _watch_diagnostics(ros_node)
    node_args = ['--params-file', str(config_path('synthetic.yaml')), '-p', 'diagnostics_period:=0.2']
    with ros_process('tmrp_ros.ros.node', node_args, env=ros_env, log=tmp_path / 'node.log'):
        assert spin_until(ros_node, lambda: ros_node.count_subscribers('depth/image_rect') > 0, STARTUP_S)
        pubs = (pub_depth, pub_di, pub_ri)
        assert spin_until(ros_node, lambda: all(p.get_subscription_count() > 0 for p in pubs), 30.0)
        assert spin_until(ros_node, lambda: ros_node.count_publishers('depth_registered/image_rect') > 0, 30.0)
        spin_until(ros_node, lambda: False, 1.0)  # the node's output matched with our subscription
        pub_depth.publish(_depth_msg(30_000_000_000, depth))  # never a camera_info for this one
        assert spin_until(ros_node, lambda: int(diag.get('dropped.no_camera_info', 0)) >= 1, 10.0), diag
        assert not outputs
        stamp_ns = 31_000_000_000
        msg = _depth_msg(stamp_ns, depth)
        pub_depth.publish(msg)
        spin_until(ros_node, lambda: False, 0.1)
        for info in infos:
            info.header.stamp = msg.header.stamp
        pub_di.publish(infos[0])
        pub_ri.publish(infos[1])
        assert spin_until(ros_node, lambda: bool(outputs), 10.0), (tmp_path / 'node.log').read_text()[-2000:]
    assert [_stamp(m) for m in outputs] == [stamp_ns]
