# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_ros.bench.core's timing helper: wall and CPU time per frame of a real registration."""

from __future__ import annotations

from tmrp_ros.bench.core import frame_times
from tmrp_ros.core import Registration
from tmrp_ros.core.synthetic import camera_pair, render_frame


def test_frame_times_records_wall_and_cpu_time_of_every_frame() -> None:
    source, target, t = camera_pair((40, 30), (80, 60))
    reg = Registration(source, target, t, 'splat')
    depth = [render_frame(source, t=0.25 * k).depth_mm for k in range(2)]
    cpu: list[float] = []
    wall = frame_times(reg, depth, 5, cpu)
    assert len(wall) == 5
    assert len(cpu) == 5
    assert all(w > 0.0 for w in wall)
    assert all(c >= 0.0 for c in cpu)
    assert len(frame_times(reg, depth, 3)) == 3
    assert len(cpu) == 5  # without a list, nothing is recorded
