# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Fixtures for tests with real rclpy processes on real DDS.

Before rclpy is imported anywhere: discovery on localhost only and the large-image Fast DDS profile. Each test gets
its own ROS domain id (and an rclpy context on it), so tests never see each other's traffic.
"""

from __future__ import annotations

import itertools
import os
import signal
import time
from typing import TYPE_CHECKING, Any

import pytest

from tmrp_ros.ros.launching import local_ros_env

os.environ.update(local_ros_env(domain_id=int(os.environ.get('ROS_DOMAIN_ID', '42'))))

rclpy = pytest.importorskip('rclpy')

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

# A shell starts a background job with SIGINT ignored, and its children inherit that: Python then installs no
# KeyboardInterrupt handler, and a node or player the tests stop with SIGINT (Ctrl-C) would play on. A handled signal
# is reset to its default in a child, so handling it here gives the children the Ctrl-C of a foreground run.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

_DOMAINS = itertools.count(10 + (os.getpid() % 8) * 10)


@pytest.fixture(scope='session', autouse=True)
def _warm_kernels() -> None:
    """Compile every kernel once, so that node processes load them from numba's cache."""
    from tmrp_ros.core import warm_up

    warm_up()


@pytest.fixture
def ros_env() -> dict[str, str]:
    """The environment of this test's processes: localhost only, a domain id of its own."""
    return local_ros_env(domain_id=next(_DOMAINS) % 100)


@pytest.fixture
def ros_node(ros_env: dict[str, str]) -> Iterator[Any]:
    """An rclpy node of the test process on the test's domain."""
    from rclpy.context import Context
    from rclpy.node import Node

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    node = Node('tmrp_test_probe', context=ctx)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


#: Seconds a node may take to start: with an empty numba cache it compiles its configured method first (zbuffer about
#: 30 s on our machines, tmrp about 70 s); generous, for a busy CI machine.
STARTUP_S = 300.0


def spin_until(node: Any, done: Callable[[], bool], timeout: float) -> bool:
    """Spin ``node`` until ``done()`` or ``timeout`` seconds; returns done()."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end and not done():
            executor.spin_once(timeout_sec=0.05)
        return done()
    finally:
        executor.remove_node(node)
        executor.shutdown()
