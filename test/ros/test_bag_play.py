# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_bag play into the live node with use_sim_time: its output equals the offline tool's, stamps included."""

from __future__ import annotations

import subprocess
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from test.ros.conftest import STARTUP_S, spin_until
from tmrp_ros.bag.register import register_bag
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.launching import config_path, ros_process
from tmrp_ros.ros.params import load_yaml
from tmrp_ros.testing import write_synthetic_bag

if TYPE_CHECKING:
    from collections.abc import Callable
    from pathlib import Path

pytestmark = [pytest.mark.ros, pytest.mark.slow]
pytest.importorskip('rosbags')


def out_text(proc: Any) -> str:
    """What a finished (or killed) process printed."""
    if proc.poll() is None:
        proc.kill()
    text: str = proc.communicate(timeout=10)[0].decode(errors='replace')[-2000:]
    return text


#: The stamp of the priming frame (before the bag's first, 1 s): see _prime.
PRIME_NS = 500_000_000


def _prime(ros_node: Any, bag: Path, answered: Callable[[], bool]) -> bool:
    """
    Publish the bag's first frame under the stamp PRIME_NS until ``answered()`` (the node's output for it came back).

    The node is lazy: it skips a frame while its outputs have no subscriber. That its publishers are matched on our
    side does not make our subscriptions matched on its side: when a discovery message is lost, the other side
    learns of it seconds later, and the bag's first frame was skipped (about one run in 15 here; /diagnostics counts
    it as skipped.no_subscriber). An answered frame proves the whole path, as the node tests' first frame does.
    """
    import importlib

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    first: list[tuple[Any, bytes]] = []
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            if t != reader.start_time:
                break
            msg: Any = ts.deserialize_cdr(raw, conn.msgtype)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(PRIME_NS, 1_000_000_000)
            pkg, _, name = conn.msgtype.split('/')
            cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
            first.append((ros_node.create_publisher(cls, conn.topic, 10), bytes(ts.serialize_cdr(msg, conn.msgtype))))
    first.sort(key=lambda pub_data: 'image' in pub_data[0].topic_name)  # the camera_infos before the images
    try:
        for _ in range(30):
            for pub, data in first:
                pub.publish(data)
            if spin_until(ros_node, answered, 1.0):
                return True
        return False
    finally:
        for pub, _ in first:
            ros_node.destroy_publisher(pub)


@pytest.mark.parametrize('transport', ['raw', 'compressed'])
def test_play_into_the_node_equals_offline_registration(
    ros_env: dict[str, str], ros_node: Any, tmp_path: Path, transport: str
) -> None:
    """
    Replay with /clock -> node (use_sim_time) -> recorded here == tmrp_bag register, frame by frame.

    compressed: a bag of image_transport's compressedDepth (RVL) and compressed (PNG IR) topics, republished as
    recorded, into a node subscribing them (image_transport:=compressed).

    At a quarter of the recorded rate: the live node drops a frame that is superseded before it is processed
    (latest wins), and a cold CI machine is slow on the first frame.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from rosbags.highlevel import AnyReader
    from sensor_msgs.msg import Image

    src = tmp_path / 'in'
    compressed = transport == 'compressed'
    write_synthetic_bag(
        src, frames=6, depth_transport='rvl' if compressed else 'raw', ir_transport='png' if compressed else 'raw'
    )
    values = load_yaml(config_path('synthetic.yaml')) | {'channels': ['ir']}
    register_bag(src, tmp_path / 'offline', values=values)
    offline: dict[tuple[str, int], np.ndarray] = {}
    with AnyReader([tmp_path / 'offline']) as reader:
        for conn, _, raw in reader.messages():
            if conn.msgtype == 'sensor_msgs/msg/Image':
                msg: Any = reader.deserialize(raw, conn.msgtype)
                stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
                offline[conn.topic, stamp] = msgconv.image_to_array(msg).copy()

    live: dict[tuple[str, int], np.ndarray] = {}

    def keep(topic: str, msg: Any) -> None:
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        live[topic, stamp] = msgconv.image_to_array(msg).copy()

    subs = [
        ros_node.create_subscription(Image, topic, lambda m, t=topic: keep(t, m), 10)
        for topic in ('/cam/depth_registered/image_rect', '/cam/ir_registered/image')
    ]
    diagnostics: list[str] = []  # the node's last counters, for a failure's message
    ros_node.create_subscription(
        DiagnosticArray,
        '/diagnostics',
        lambda m: diagnostics.append(' '.join(f'{v.key}={v.value}' for s in m.status for v in s.values)),
        10,
    )
    node_args = [
        '--params-file',
        str(config_path('synthetic.yaml')),
        '-p',
        "channels:=['ir']",
        '-p',
        'use_sim_time:=true',
        '-r',
        '__ns:=/cam',
        '-p',
        'diagnostics_period:=0.2',
        '-p',
        f'image_transport:={transport}',
        # reliable (play offers the bag's reliable QoS): under load best effort may lose a message, and this test is
        # about what the node makes of each frame, not about the transport
        '-p',
        'input_qos:=reliable',
    ]
    depth_topic = '/cam/depth/image_rect' + ('/compressedDepth' if transport == 'compressed' else '')
    with ros_process('tmrp_ros.ros.node', node_args, env=ros_env, log=tmp_path / 'node.log'):
        # ready once its subscriptions exist (made after the kernels are warm) and our subscriptions are matched
        # with its outputs: the node is lazy and skips frames nobody listens to
        assert spin_until(ros_node, lambda: ros_node.count_subscribers(depth_topic) > 0, STARTUP_S)
        assert spin_until(ros_node, lambda: all(s.get_publisher_count() > 0 for s in subs), 30.0)
        assert _prime(ros_node, src, lambda: sum(stamp == PRIME_NS for _, stamp in live) == len(subs)), (
            tmp_path / 'node.log'
        ).read_text()[-3000:]
        live.clear()
        player = subprocess.Popen(
            [sys.executable, '-m', 'tmrp_ros.bag', 'play', str(src), '--rate', '0.25', '--wait', '2'],
            env=ros_env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        try:
            assert spin_until(ros_node, lambda: len(live) >= len(offline), 60.0), (
                sorted(set(offline) - set(live)),
                diagnostics[-1:],
                out_text(player),
                (tmp_path / 'node.log').read_text()[-3000:],
            )
        finally:
            out, _ = player.communicate(timeout=60)
    assert player.returncode == 0, out.decode()
    assert set(live) == set(offline)
    for key, want in offline.items():
        np.testing.assert_array_equal(live[key], want)


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_play_stops_cleanly_on_ctrl_c_and_sigterm(ros_env: dict[str, str], tmp_path: Path, sig: str) -> None:
    """Ctrl-C or SIGTERM while play publishes: one line, status 130, no RCLError traceback (it had one)."""
    import signal
    import time

    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=6)
    proc = subprocess.Popen(
        [sys.executable, '-m', 'tmrp_ros.bag', 'play', str(src), '--loop', '--rate', '0.5'],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    time.sleep(4.0)  # past discovery (at least 1 s): publishing
    assert proc.poll() is None, out_text(proc)
    proc.send_signal(getattr(signal, sig))
    try:
        proc.wait(timeout=15)
    finally:
        text = out_text(proc)
    assert proc.returncode == 130, text
    assert 'Traceback' not in text
    assert 'RCLError' not in text
    assert 'interrupted' in text
