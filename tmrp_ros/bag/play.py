# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``tmrp_bag play``: a bag published into the live graph at its recorded pace, with /clock (needs rclpy)."""

from __future__ import annotations

import signal
import time
from typing import TYPE_CHECKING, Any

from tmrp_ros.bag.reader import BagError, _open_reader

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ['play']


def play(
    path: Path, *, rate: float = 1.0, loop: bool = False, start_s: float = 0.0, clock: bool = True, wait_s: float = 0.0
) -> int:
    """Publish a bag at its recorded pace (scaled by rate) with /clock; returns the number of messages sent."""
    import importlib

    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.interfaces import ConnectionExtRosbag2
    from rosbags.typesys import Stores, get_typestore
    from rosgraph_msgs.msg import Clock

    if rate <= 0:
        msg = f'--rate must be > 0, got {rate}'
        raise BagError(msg)
    ts2 = get_typestore(Stores.ROS2_KILTED)
    # rclpy's own SIGINT handler shuts the context down under a publish call (RCLError: publisher's context is
    # invalid); instead Ctrl-C and SIGTERM raise KeyboardInterrupt here and the player stops cleanly
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    node = rclpy.create_node('tmrp_bag_player')
    sent = 0
    try:
        with _open_reader(path) as reader:
            pubs = {}
            ros1 = {}
            for c in reader.connections:
                pkg, _, name = c.msgtype.split('/')
                cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
                qos = QoSProfile(depth=10)
                if isinstance(c.ext, ConnectionExtRosbag2) and c.ext.offered_qos_profiles:
                    rec = c.ext.offered_qos_profiles[0]
                    # rosbags and rclpy number these policies alike: 1 reliable / transient local, 2 best effort /
                    # volatile; anything else (system default, unknown) falls back to reliable / volatile
                    rel, dur = rec.reliability.value, rec.durability.value
                    qos.reliability = ReliabilityPolicy(rel) if rel in (1, 2) else ReliabilityPolicy.RELIABLE
                    qos.durability = DurabilityPolicy(dur) if dur in (1, 2) else DurabilityPolicy.VOLATILE
                    qos.depth = max(1, int(rec.depth) or 10)
                elif c.topic == '/tf_static':
                    qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
                pubs[c.id] = node.create_publisher(cls, c.topic, qos)
                ros1[c.id] = not isinstance(c.ext, ConnectionExtRosbag2)
            clock_pub = node.create_publisher(Clock, '/clock', 10) if clock else None
            t0 = reader.start_time + int(start_s * 1e9)
            # let subscribers match before the first message: every topic that has subscribers in the graph must be
            # matched by its publisher (at least 1 s for discovery, at most 5 s)
            start = time.monotonic()
            topic_of = {c.id: c.topic for c in reader.connections}
            while time.monotonic() - start < 5.0:
                matched = all(
                    pub.get_subscription_count() >= min(1, node.count_subscribers(topic_of[cid]))
                    for cid, pub in pubs.items()
                )
                if matched and time.monotonic() - start >= 1.0:
                    break
                time.sleep(0.05)
            time.sleep(max(0.0, wait_s))  # --wait: extra time for late joiners (their own discovery, laziness)
            while True:
                wall0 = time.monotonic()
                last_clock = 0.0
                for conn, stamp, raw in reader.messages(start=t0):
                    due = wall0 + (stamp - t0) / 1e9 / rate
                    while True:
                        now = time.monotonic()
                        if clock_pub is not None and now - last_clock >= 0.02:
                            sim = t0 + int((now - wall0) * rate * 1e9)
                            c_msg = Clock()
                            c_msg.clock.sec, c_msg.clock.nanosec = divmod(min(sim, stamp), 1_000_000_000)
                            clock_pub.publish(c_msg)
                            last_clock = now
                        if now >= due:
                            break
                        time.sleep(min(0.02, due - now))
                    if clock_pub is not None:
                        c_msg = Clock()
                        c_msg.clock.sec, c_msg.clock.nanosec = divmod(stamp, 1_000_000_000)
                        clock_pub.publish(c_msg)
                    data = ts2.ros1_to_cdr(raw, conn.msgtype) if ros1[conn.id] else raw
                    pubs[conn.id].publish(bytes(data))
                    sent += 1
                if not loop:
                    break
            # do not exit before subscribers have the last messages (they would be lost with us): reliable ones
            # acknowledge, best-effort ones (sensor-data QoS) get a second of grace
            from rclpy.duration import Duration

            for pub in pubs.values():
                pub.wait_for_all_acked(Duration(seconds=2.0))
            time.sleep(1.0)
    finally:
        signal.signal(signal.SIGTERM, previous)
        node.destroy_node()
        rclpy.try_shutdown()
    return sent


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt
