# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
A seeded storm of malformed images and camera_infos at the real node: it stays up, counts what it drops, and the
valid frames afterwards equal the core's. Bounded: STEPS messages, about a minute with the node's start.
"""

from __future__ import annotations

import copy
import math
import random
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from test.ros.conftest import STARTUP_S, spin_until
from test.ros.test_node import _depth_msg, _watch_diagnostics
from tmrp_ros.core import CameraModel, Registration, synthetic
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.launching import config_path, ros_process
from tmrp_ros.ros.params import load_yaml, validate

if TYPE_CHECKING:
    from pathlib import Path

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SEED = 20261216
STEPS = 400
ENCODINGS = ['rgb8', 'bgr8', 'mono8', '8UC3', '32FC3', '64FC1', 'garbage', '', '16SC1', 'mono16', 'bayer_rggb8']


def _mutated_image(rng: random.Random, arr: np.ndarray, stamp: int) -> Any:
    """An Image built from arr, then broken in one of many ways (or left valid)."""
    kind = rng.randrange(9)
    if kind == 1:  # wrong shape for the camera_info
        h, w = rng.choice([(1, 1), (arr.shape[0] // 2, arr.shape[1]), (arr.shape[0], arr.shape[1] + 3)])
        return _depth_msg(stamp, np.ones((h, w), arr.dtype))
    msg = _depth_msg(stamp, arr)
    if kind == 2:
        msg.encoding = rng.choice(ENCODINGS)
    elif kind == 3:  # data shorter or longer than step x height
        cut = rng.randrange(1, 50)
        msg.data = msg.data[:-cut] if rng.random() < 0.5 else bytes(msg.data) + bytes(cut)
    elif kind == 4:  # step and width that disagree
        msg.step = rng.choice([0, 1, msg.step - 1, msg.step + 2, 2**31 - 1])
    elif kind == 5:
        msg.width, msg.height = rng.choice([(0, 0), (2**31 - 1, 1), (msg.width, 0), (100_000, 100_000)])
    elif kind == 6:
        msg.is_bigendian = 1 - msg.is_bigendian
    elif kind == 7:  # float depth full of NaN, inf, negatives
        vals = np.array([math.nan, math.inf, -math.inf, -1.0, 0.0, 1e30, 1.5], np.float32)
        bad = np.asarray(rng.choices(list(vals), k=arr.size), np.float32).reshape(arr.shape)
        msg = _depth_msg(stamp, bad, '32FC1')
    elif kind == 8:
        msg.header.stamp.sec = max(0, msg.header.stamp.sec - rng.randrange(1, 5))  # time going backwards
    return msg


def _mutated_info(rng: random.Random, good: Any) -> Any:
    """A copy of a camera_info with one field broken (or none)."""
    info = copy.deepcopy(good)  # a field copy would share roi (and the header) with the good one
    kind = rng.randrange(8)
    k = list(info.k)
    p = list(info.p)
    if kind == 1:
        info.k = [0.0] * 9
        info.p = [0.0] * 12
    elif kind == 2:
        k[0] = rng.choice([math.nan, math.inf, -k[0], 0.0])
        p[0] = k[0]
        info.k, info.p = k, p
    elif kind == 3:
        info.width, info.height = rng.choice([(0, 0), (100_000, 100_000), (8000, 8000), (3, 2), (info.width, 1)])
    elif kind == 4:
        info.d = [rng.uniform(-5, 5) for _ in range(rng.choice([1, 3, 7, 14]))]
        info.distortion_model = rng.choice(['plumb_bob', 'rational_polynomial', 'equidistant', 'fisheye', '??'])
    elif kind == 5:
        info.d = [math.nan] * 5
        info.distortion_model = 'plumb_bob'
    elif kind == 6:
        info.binning_x = rng.choice([0, 3, 1000])
    elif kind == 7:
        info.roi.width, info.roi.height, info.roi.x_offset = 10, 10, 5000
    return info


def test_a_storm_of_malformed_input_leaves_the_node_up_and_exact(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path
) -> None:
    from sensor_msgs.msg import CameraInfo, Image

    rng = random.Random(SEED)
    source, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=True)
    frame = synthetic.render_frame(source)
    depth, ir = frame.depth_mm, frame.ir
    infos = []
    for model, frame_id in ((source, 'depth_optical_frame'), (target, 'rgb_optical_frame')):
        info = CameraInfo()
        msgconv.fill_camera_info(info, model)
        info.header.frame_id = frame_id
        infos.append(info)
    pub_depth = ros_node.create_publisher(Image, 'depth/image_rect', 10)
    pub_ir = ros_node.create_publisher(Image, 'ir/image', 10)
    pub_di = ros_node.create_publisher(CameraInfo, 'depth/camera_info', 10)
    pub_ri = ros_node.create_publisher(CameraInfo, 'rgb/camera_info', 10)
    outputs: dict[int, tuple[Any, Any]] = {}
    depth_out: dict[int, Any] = {}

    def keep(name: str, msg: Any) -> None:
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        if name == 'depth':
            depth_out[stamp] = msg
        elif stamp in depth_out:
            outputs[stamp] = (depth_out[stamp], msg)

    ros_node.create_subscription(Image, 'depth_registered/image_rect', lambda m: keep('depth', m), 50)
    ros_node.create_subscription(Image, 'ir_registered/image', lambda m: keep('ir', m), 50)
    diag = _watch_diagnostics(ros_node)
    args = ['--params-file', str(config_path('synthetic.yaml')), '-p', "channels:=['ir']"]
    args += ['-p', 'diagnostics_period:=0.5', '-p', 'calibration:=raw']
    stamp = [50_000_000_000]

    def send_valid() -> int:
        stamp[0] += 10_000_000
        for info in infos:
            info.header.stamp.sec, info.header.stamp.nanosec = divmod(stamp[0], 1_000_000_000)
        pub_di.publish(infos[0])
        pub_ri.publish(infos[1])
        ir_msg = _depth_msg(stamp[0], ir, 'mono16')
        pub_ir.publish(ir_msg)
        pub_depth.publish(_depth_msg(stamp[0], depth))
        return stamp[0]

    with ros_process('tmrp_ros.ros.node', args, env=ros_env, log=tmp_path / 'node.log') as proc:
        start = time.monotonic()
        while not outputs and time.monotonic() - start < STARTUP_S:
            send_valid()
            spin_until(ros_node, lambda: bool(outputs), 0.5)
        assert outputs, (tmp_path / 'node.log').read_text()[-3000:]
        t_storm = time.monotonic()
        for _ in range(STEPS):
            stamp[0] += 10_000_000
            which = rng.randrange(4)
            di = _mutated_info(rng, infos[0]) if which == 0 else infos[0]
            ri = _mutated_info(rng, infos[1]) if which == 1 else infos[1]
            for info in (di, ri):
                info.header.stamp.sec, info.header.stamp.nanosec = divmod(stamp[0], 1_000_000_000)
            pub_di.publish(di)
            pub_ri.publish(ri)
            ir_msg = _mutated_image(rng, ir, stamp[0]) if which == 2 else _depth_msg(stamp[0], ir, 'mono16')
            ir_msg.header.stamp = di.header.stamp
            pub_ir.publish(ir_msg)
            depth_msg = _mutated_image(rng, depth, stamp[0]) if which == 3 else _depth_msg(stamp[0], depth)
            pub_depth.publish(depth_msg)
            spin_until(ros_node, lambda: False, 0.02)
        storm_s = time.monotonic() - t_storm
        assert proc.poll() is None, (tmp_path / 'node.log').read_text()[-3000:]
        # afterwards: valid frames again, registered exactly as the core registers them
        outputs.clear()
        sent: list[int] = []
        end = time.monotonic() + 30.0
        while len(outputs) < 3 and time.monotonic() < end:
            sent.append(send_valid())
            spin_until(ros_node, lambda: False, 0.2)
        assert len(outputs) >= 3, (tmp_path / 'node.log').read_text()[-3000:]
        assert spin_until(ros_node, lambda: int(diag.get('dropped_total', 0)) > 0, 5.0)
        assert proc.poll() is None
    settings = validate(load_yaml(config_path('synthetic.yaml')) | {'channels': ['ir'], 'calibration': 'raw'})
    reg = Registration(
        CameraModel.from_camera_info(infos[0], 'raw'),
        CameraModel.from_camera_info(infos[1], 'raw'),
        settings.extrinsic,
        **settings.registration_options,
    )
    want = reg.register(depth, {'ir': ir})
    for got_depth, got_ir in outputs.values():
        np.testing.assert_array_equal(msgconv.image_to_array(got_depth), want.depth)
        np.testing.assert_array_equal(msgconv.image_to_array(got_ir), want.channels['ir'])
    reasons = {k for k, v in diag.items() if k.startswith('dropped.') and int(v) > 0}
    assert len(reasons) >= 3, diag  # several kinds of bad input were seen and counted
    assert storm_s < 60.0
