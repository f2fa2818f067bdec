# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The node's counters and its /diagnostics status, without a node (the node tests check them on DDS)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip('diagnostic_msgs')

from diagnostic_msgs.msg import DiagnosticStatus

from tmrp_ros.ros.diagnostics import NodeCounters, diagnostic_status


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_a_fresh_node_warns_that_it_registered_nothing() -> None:
    snap = NodeCounters().snapshot(now=100.0)
    assert snap['frames_in'] == snap['frames_out'] == snap['dropped_total'] == 0
    assert snap['rate_hz'] == 0.0
    assert math.isnan(snap['latency_ms_median'])
    assert math.isnan(snap['register_ms_median'])
    status = diagnostic_status(snap, 'n: registration')
    assert status.level == DiagnosticStatus.WARN
    assert status.message == 'no frame registered yet'
    assert status.name == 'n: registration'
    assert _values(status)['skipped.no_subscriber'] == '0'


def test_frames_out_give_medians_stages_and_the_recent_rate() -> None:
    counts = NodeCounters()
    # 11 frames 0.1 s apart: 10 Hz; one old frame outside the rate window does not count
    counts.frame_out(0.5, (0.1, 0.2, 0.2), 900.0, now=80.0)
    for k in range(11):
        counts.frame_out(0.010 + 0.001 * k, (0.001, 0.008, 0.001 + 0.001 * k), 20.0 + k, now=100.0 + 0.1 * k)
    snap = counts.snapshot(now=101.0)
    assert snap['frames_out'] == 12
    assert snap['rate_hz'] == pytest.approx(10.0)
    assert snap['register_ms_median'] == pytest.approx(8.0)
    assert snap['decode_ms_median'] == pytest.approx(1.0)
    assert snap['publish_ms_median'] == pytest.approx(6.5)  # 12 values: 1..11 ms and 200 ms
    assert snap['processing_ms_median'] == pytest.approx(15.5)
    assert snap['latency_ms_median'] == pytest.approx(25.5)
    status = diagnostic_status(snap, 'n')
    assert status.level == DiagnosticStatus.OK
    assert status.message == '10.0 Hz'
    values = _values(status)
    assert values['register_ms_median'] == '8.0'
    assert values['rate_hz'] == '10.00'


def test_drops_warn_by_reason_but_superseded_frames_do_not() -> None:
    counts = NodeCounters()
    counts.frame_out(0.01, (0.001, 0.008, 0.001), 20.0, now=1.0)
    counts.dropped['superseded'] += 3
    counts.received['depth'] += 4
    counts.received['channel:ir'] += 4
    counts.skipped_no_subscriber += 2
    counts.degraded['unguided'] += 1
    status = diagnostic_status(counts.snapshot(now=1.0), 'n')
    assert status.level == DiagnosticStatus.OK  # latest-wins drops are the design, not a problem
    counts.dropped['encoding'] += 2
    counts.dropped['input'] += 1
    status = diagnostic_status(counts.snapshot(now=1.0), 'n')
    assert status.level == DiagnosticStatus.WARN
    assert status.message == 'dropping frames: encoding 2, input 1'
    values = _values(status)
    assert values['dropped_total'] == '6'
    assert values['dropped.superseded'] == '3'
    assert values['dropped.encoding'] == '2'
    assert values['received.depth'] == '4'
    assert values['received.channel:ir'] == '4'
    assert values['skipped.no_subscriber'] == '2'
    assert values['degraded.unguided'] == '1'
