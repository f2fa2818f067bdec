# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Process-level threading for the executables: numba's OpenMP layer with a passive wait policy.

numba's default layer here is OpenMP (tbb is not installed), and libgomp's idle threads spin-wait for about 200 ms
after every parallel region (``OMP_WAIT_POLICY`` unset). On a shared robot computer that is the failure mode: with
one unrelated CPU-bound process on one of our two cores, a spinning worker and the busy process fight for that core
and the static schedule waits for the slower half (measured: zbuffer #1 on 2 threads 48 ms against 10 ms on 1
thread). ``OMP_WAIT_POLICY=PASSIVE`` makes idle threads sleep at once; the loaded 2-thread time then stays near the
quiet 1-thread time and the quiet 2-thread time is unchanged (``python -m tmrp_ros.bench --load`` prints both; the
README has the figures). The workqueue layer does as well under load but aborts when two threads launch kernels at
once, which ``tmrp_bag register`` does.

libgomp reads the variable once, when numba first loads it (the first parallel kernel or ``numba.get_num_threads``),
so :func:`configure_threading` must run before that. The executables (node, synthetic publisher, bag tool, Azure
Kinect tools, benchmarks, demo) call it first thing in ``main()``; importing the library never changes a process
setting. A setting the user made (``OMP_WAIT_POLICY``, ``NUMBA_THREADING_LAYER``) is never overridden.
"""

from __future__ import annotations

import os

__all__ = ['concurrent_launches_safe', 'configure_threading', 'threading_summary']

#: The wait policy the executables give libgomp when the user set none.
DEFAULT_WAIT_POLICY = 'PASSIVE'


def _layer_started() -> bool:
    from numba.np.ufunc import parallel

    return bool(getattr(parallel, '_is_initialized', False))


def configure_threading(wait_policy: str | None = DEFAULT_WAIT_POLICY) -> str:
    """
    Give numba's OpenMP threads a passive wait policy unless the user chose one; return a one-line summary.

    Args:
        wait_policy: ``PASSIVE`` (the default) or ``ACTIVE``; None leaves the environment as it is.

    Does nothing when ``OMP_WAIT_POLICY`` is already set, or when numba's threading layer has already started (too
    late to change it; the summary then shows what runs). Other layers (``NUMBA_THREADING_LAYER``) ignore it.
    """
    if wait_policy is not None and 'OMP_WAIT_POLICY' not in os.environ and not _layer_started():
        os.environ['OMP_WAIT_POLICY'] = wait_policy
    return threading_summary()


def threading_summary() -> str:
    """Which numba threading layer runs, with how many threads, and the OpenMP wait policy (starts the layer)."""
    import numba

    threads = numba.get_num_threads()  # starts the layer
    policy = os.environ.get('OMP_WAIT_POLICY', 'unset (libgomp spins)')
    layer = numba.threading_layer()  # type: ignore[attr-defined]
    return f'numba threading layer {layer}, {threads} threads, OMP_WAIT_POLICY {policy}'


def concurrent_launches_safe() -> bool:
    """
    False when numba runs its workqueue layer, which aborts the process if two threads launch kernels at once.

    The callers that would (the bag tool's two registration threads, the node's background compile) then do that
    work on one thread. Starts the layer.
    """
    import numba

    numba.get_num_threads()
    return bool(numba.threading_layer() != 'workqueue')  # type: ignore[attr-defined]
