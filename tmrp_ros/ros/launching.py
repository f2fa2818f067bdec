# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
A tiny process launcher for the demo, the tests and the benchmarks (pip installs have no ``ros2 launch``). ROS-free.

:func:`local_ros_env` makes the environment every such run must use: discovery on localhost only, its own domain
id, and the large-image Fast DDS profile. The node itself never forces this: on a robot it talks over the network.
"""

from __future__ import annotations

import contextlib
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Iterator, Sequence

__all__ = ['FASTDDS_PROFILE', 'config_path', 'local_ros_env', 'ros_process']

_ROOT = Path(__file__).resolve().parents[2]


def config_path(name: str) -> Path:
    """A file of the package's config/ folder: the source checkout's, else the installed share/tmrp_ros/config."""
    local = _ROOT / 'config' / name
    if local.exists():
        return local
    installed = Path(sys.prefix) / 'share' / 'tmrp_ros' / 'config' / name
    if installed.exists():
        return installed
    msg = f'config file {name} not found in {local.parent} or {installed.parent}'
    raise FileNotFoundError(msg)


FASTDDS_PROFILE = 'fastdds_shm_big.xml'


def local_ros_env(domain_id: int | None = None, base: dict[str, str] | None = None) -> dict[str, str]:
    """
    The environment for a local-only ROS run: LOCALHOST discovery, a domain id (random 5..94 unless given), SHM profile.

    Also applied to this process' os.environ by callers that import rclpy afterwards.
    """
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id if domain_id is not None else random.randint(5, 94))
    env['FASTDDS_DEFAULT_PROFILES_FILE'] = str(config_path(FASTDDS_PROFILE))
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


@contextlib.contextmanager
def ros_process(
    module: str, ros_args: Sequence[str] = (), *, env: dict[str, str], log: Path | None = None
) -> Iterator[subprocess.Popen[bytes]]:
    """Run ``python -m module --ros-args ...``; on exit send SIGINT, then terminate, then kill."""
    out = open(log, 'wb') if log is not None else subprocess.DEVNULL  # noqa: SIM115
    cmd = [sys.executable, '-m', module]
    if ros_args:
        cmd += ['--ros-args', *ros_args]
    proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + 5.0
            while proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(3.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if log is not None and not isinstance(out, int):
            out.close()
