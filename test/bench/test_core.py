# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_ros.bench.core's timing helper: wall and CPU time per frame of a real registration."""

from __future__ import annotations

import time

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


def test_frame_times_at_a_rate_starts_the_frames_a_period_apart() -> None:
    source, target, t = camera_pair((40, 30), (80, 60))
    reg = Registration(source, target, t, 'splat')
    depth = [render_frame(source).depth_mm]
    frame_times(reg, depth, 2)  # compiled and warm
    period = (
        0.25  # long against a tiny frame (about 1 ms) even on a loaded machine: the test is of the pacing, not speed
    )
    t0 = time.perf_counter()
    wall = frame_times(reg, depth, 4, period_s=period)
    elapsed = time.perf_counter() - t0
    assert len(wall) == 4
    assert elapsed >= 3 * period  # the 4th frame starts 3 periods after the first
    assert all(w < period for w in wall)  # the waits are not counted in the frames' times
    t0 = time.perf_counter()
    frame_times(reg, depth, 4)
    assert time.perf_counter() - t0 < 3 * period  # back to back without a period
