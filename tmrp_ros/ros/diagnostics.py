# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
tmrp_register_node's counters and its status on ``/diagnostics``.

:class:`NodeCounters` holds what the node counts (frames in and out, drops and degraded frames by reason, messages
received per input, lazy skips) and its recent timings; it takes no lock of its own: the node holds its lock around
every use. :func:`diagnostic_status` turns a snapshot into the one ``DiagnosticStatus`` the node publishes.
"""

from __future__ import annotations

import collections
import dataclasses
import statistics
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

__all__ = ['STAGES', 'NodeCounters', 'diagnostic_status']

#: The stages of a frame the node times (milliseconds): decoding the inputs, registering, publishing.
STAGES = ('decode', 'register', 'publish')
#: How many recent frames the medians cover.
_RECENT = 200
#: The output rate is measured over the frames of the last this many seconds.
_RATE_WINDOW_S = 5.0


def _recent() -> collections.deque[float]:
    return collections.deque(maxlen=_RECENT)


def _median(values: collections.deque[float]) -> float:
    return statistics.median(values) if values else float('nan')


@dataclasses.dataclass
class NodeCounters:
    """The node's counters and recent timings; not thread-safe (the caller locks)."""

    frames_in: int = 0
    frames_out: int = 0
    #: depth frames not registered because no output had a subscriber (the node is lazy)
    skipped_no_subscriber: int = 0
    #: dropped frames by reason
    dropped: collections.Counter[str] = dataclasses.field(default_factory=collections.Counter)
    #: frames published with something missing (unguided for want of an RGB image, no points), by reason
    degraded: collections.Counter[str] = dataclasses.field(default_factory=collections.Counter)
    #: messages received per input (depth, depth_info, rgb_info, rgb_image, channel:NAME)
    received: collections.Counter[str] = dataclasses.field(default_factory=collections.Counter)
    #: per output frame, milliseconds: stamp to publication, the whole frame, and each of STAGES
    latency_ms: collections.deque[float] = dataclasses.field(default_factory=_recent)
    process_ms: collections.deque[float] = dataclasses.field(default_factory=_recent)
    stage_ms: dict[str, collections.deque[float]] = dataclasses.field(
        default_factory=lambda: {stage: _recent() for stage in STAGES}
    )
    #: time.monotonic() of each output frame
    out_times: collections.deque[float] = dataclasses.field(default_factory=_recent)

    def frame_out(self, process_s: float, stage_s: tuple[float, float, float], latency_ms: float, now: float) -> None:
        """Count a published frame: its seconds in all and in each of STAGES, its latency, its monotonic time."""
        self.frames_out += 1
        self.process_ms.append(1000.0 * process_s)
        for stage, seconds in zip(STAGES, stage_s, strict=True):
            self.stage_ms[stage].append(1000.0 * seconds)
        self.latency_ms.append(latency_ms)
        self.out_times.append(now)

    def snapshot(self, now: float) -> dict[str, Any]:
        """Counters and medians (as published), with the output rate over the frames of the last few seconds."""
        recent = [t for t in self.out_times if now - t < _RATE_WINDOW_S]
        rate = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 1 and recent[-1] > recent[0] else 0.0
        return {
            'frames_in': self.frames_in,
            'frames_out': self.frames_out,
            'rate_hz': rate,
            'latency_ms_median': _median(self.latency_ms),
            'processing_ms_median': _median(self.process_ms),
            **{f'{k}_ms_median': _median(ms) for k, ms in self.stage_ms.items()},
            'dropped_total': sum(self.dropped.values()),
            'dropped': dict(self.dropped),
            'degraded': dict(self.degraded),
            'received': dict(self.received),
            'skipped_no_subscriber': self.skipped_no_subscriber,
        }


def diagnostic_status(stats: dict[str, Any], name: str) -> DiagnosticStatus:
    """
    The one status the node publishes, from a :meth:`NodeCounters.snapshot`; every counter is a key.

    WARN while it drops frames (superseded ones aside) or has registered none yet, else OK with its rate.
    """
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = 'tmrp_ros'
    problems = {k: v for k, v in stats['dropped'].items() if k != 'superseded'}
    if problems:
        status.level = DiagnosticStatus.WARN
        status.message = 'dropping frames: ' + ', '.join(f'{k} {v}' for k, v in sorted(problems.items()))
    elif stats['frames_out'] == 0:
        status.level = DiagnosticStatus.WARN
        status.message = 'no frame registered yet'
    else:
        status.level = DiagnosticStatus.OK
        status.message = f'{stats["rate_hz"]:.1f} Hz'
    values: list[tuple[str, Any]] = [
        ('frames_in', stats['frames_in']),
        ('frames_out', stats['frames_out']),
        ('rate_hz', f'{stats["rate_hz"]:.2f}'),
        ('latency_ms_median', f'{stats["latency_ms_median"]:.1f}'),
        *((f'{k}_ms_median', f'{stats[f"{k}_ms_median"]:.1f}') for k in ('processing', *STAGES)),
        ('dropped_total', stats['dropped_total']),
        ('skipped.no_subscriber', stats['skipped_no_subscriber']),
    ]
    values += [(f'dropped.{k}', v) for k, v in sorted(stats['dropped'].items())]
    values += [(f'degraded.{k}', v) for k, v in sorted(stats['degraded'].items())]
    values += [(f'received.{k}', v) for k, v in sorted(stats['received'].items())]
    status.values = [KeyValue(key=k, value=str(val)) for k, val in values]
    return status
