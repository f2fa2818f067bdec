# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS-free layers import and work with ROS and rosbags made unimportable."""

from __future__ import annotations

import subprocess
import sys

PROBE = """
import sys
for name in ('rclpy', 'sensor_msgs', 'rosbags', 'diagnostic_msgs', 'tf2_ros', 'message_filters'):
    sys.modules[name] = None  # any import of them now raises ImportError
import numpy as np
import tmrp_ros.core as core
import tmrp_ros.core.synthetic as syn
import tmrp_ros.msgconv
source, target, t = syn.camera_pair((40, 36), (160, 90))
frame = syn.render_frame(source)
out = core.Registration(source, target, t).register(frame.depth_mm).depth
assert out.shape == (90, 160) and (out > 0).any()
print('ok')
"""


def test_core_and_msgconv_run_without_ros() -> None:
    """tmrp_ros.core and tmrp_ros.msgconv never import rclpy, message packages or rosbags."""
    out = subprocess.run([sys.executable, '-c', PROBE], capture_output=True, text=True, check=False, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith('ok')
