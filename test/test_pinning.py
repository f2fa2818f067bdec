# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Per-frame pinning (tmrp_ros.process.pinning): a CPU each during the frame, free again after, off where it cannot."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

import pytest

_CHECK = r"""
import json, os, threading
from tmrp_ros.process.threads import configure_threading
configure_threading()
import numpy as np
from tmrp_ros.core import Registration
from tmrp_ros.core.synthetic import camera_pair, render_frame
from tmrp_ros.process.pinning import FramePinning

source, target, t = camera_pair((160, 144), (640, 360))
reg = Registration(source, target, t, 'zbuffer')
depth = render_frame(source).depth_mm
free = reg.register(depth).depth.copy()
before = sorted(os.sched_getaffinity(0))
p = FramePinning()
p.prepare()
report = {'state': p.state, 'before': before}
def masks():
    return [sorted(os.sched_getaffinity(0))] + [sorted(os.sched_getaffinity(w)) for w in p._workers]
with p.frame():
    report['inside'] = masks()
    report['same'] = bool(np.array_equal(reg.register(depth).depth, free))
report['after'] = masks()
try:
    with p.frame():
        raise KeyError('inside a frame')
except KeyError:
    report['after_raise'] = masks()
def other():
    with p.frame():
        report['other_inside'] = masks()
    report['other_workers'] = list(p._workers)
main_workers = list(p._workers)
th = threading.Thread(target=other)
th.start()
th.join()
report['main_workers'] = main_workers
print(json.dumps(report))
"""


def _report(env: dict[str, str], cpus: set[int] | None = None) -> dict[str, Any]:
    environ = {k: v for k, v in os.environ.items() if k not in ('NUMBA_NUM_THREADS', 'NUMBA_THREADING_LAYER')} | env
    preexec = (lambda: os.sched_setaffinity(0, cpus)) if cpus is not None else None
    out = subprocess.run(
        [sys.executable, '-c', _CHECK], check=True, capture_output=True, text=True, timeout=300, env=environ,
        preexec_fn=preexec,
    )  # fmt: skip
    report: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return report


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='needs two CPUs')
def test_a_frame_pins_each_thread_to_a_cpu_and_frees_them_after() -> None:
    r = _report({'NUMBA_NUM_THREADS': '2'})
    assert r['state'].startswith('on'), r['state']
    caller, worker = r['inside']
    assert len(caller) == 1
    assert len(worker) == 1
    assert caller != worker
    assert r['same']  # the pinned frame's output is the free frame's
    allowed = r['before']
    assert r['after'] == [allowed, allowed]
    assert r['after_raise'] == [allowed, allowed]  # a frame that raises frees them too
    # another registering thread has its own pool of workers (libgomp): found and pinned in turn
    assert r['other_workers'] != r['main_workers']
    caller, worker = r['other_inside']
    assert len(caller) == 1
    assert len(worker) == 1
    assert caller != worker


@pytest.mark.parametrize(
    ('env', 'cpus', 'why'),
    [
        ({'NUMBA_NUM_THREADS': '1'}, None, '1 threads'),
        ({'NUMBA_NUM_THREADS': '2', 'NUMBA_THREADING_LAYER': 'workqueue'}, None, 'not omp'),
        ({'NUMBA_NUM_THREADS': '2'}, {0}, 'on 1 CPUs'),
    ],
)
def test_pinning_is_off_where_it_cannot_help(env: dict[str, str], cpus: set[int] | None, why: str) -> None:
    """One thread, another threading layer, fewer CPUs than threads: off, and frames touch no thread's CPUs."""
    r = _report(env, cpus)
    assert r['state'].startswith('off'), r['state']
    assert why in r['state'], r['state']
    assert r['inside'][0] == r['before'] == r['after'][0]
    assert r['same']
