# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Per-frame CPU pinning of numba's kernel threads (Linux, the OpenMP layer): :class:`FramePinning`.

Why. On a virtual machine the hypervisor deschedules a vCPU that idles, and a paravirtualised Linux then avoids waking
a thread onto it: a kernel's worker thread, woken for a frame that arrives after an idle gap (a camera's 33 ms),
starts on the calling thread's vCPU, and the two share one vCPU for most of the frame. Pinning, for the frame only,
the calling thread to the CPU it runs on and each worker to a CPU of its own makes the worker wait for its own vCPU
instead, while the caller draws bands (the band kernels take bands in turn, :mod:`tmrp_ros.core.kernels._claim`).
Between frames every thread has the process's CPUs again, so the node's other threads and the scheduler keep their
freedom. Measured (#1 zbuffer through ``register``, one process, pinned and free frames alternating, the same
output): 25 ms between frames 11.9 -> 8.5 ms (0.72x) quiet and 0.96x with one core busy; back to back 1.00-1.01x
at #1 and 0.94x (quiet) and 0.82x (one core busy) at #2.

libgomp keeps one pool of worker threads per calling thread, so the workers are found (their kernel thread ids, by a
parallel kernel) from the thread that registers, on its first frame or by :meth:`FramePinning.prepare`. Anything
unexpected (not Linux, not the OpenMP layer, one thread or one CPU, a worker gone, a refused affinity call) turns the
pinning off for good and says why in :attr:`FramePinning.state`; a frame is never failed by it.
"""

from __future__ import annotations

import os
import threading
from contextlib import contextmanager, suppress
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic

if TYPE_CHECKING:
    from collections.abc import Iterator

__all__ = ['FramePinning']


@intrinsic
def _gettid(typingctx: Any) -> Any:
    """The calling thread's kernel thread id (libc's gettid, resolved when the kernel is loaded)."""
    sig = types.int64()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        module = builder.module
        fn = module.globals.get('gettid') or ir.Function(module, ir.FunctionType(ir.IntType(32), []), 'gettid')
        return builder.sext(builder.call(fn, []), ir.IntType(64))

    return sig, codegen


@njit(cache=True, parallel=True)
def _thread_ids(out: np.ndarray) -> None:
    """Write into out (threads,) int64 the kernel thread id of each numba thread of the calling thread's pool."""
    for _ in prange(out.shape[0]):
        out[numba.get_thread_id()] = _gettid()  # type: ignore[attr-defined,call-arg]


class FramePinning:
    """
    Pins the calling thread and numba's workers to a CPU each for the length of one frame (see the module docstring).

    Use ``with pinning.frame(): reg.register(...)`` from the one thread that registers. ``enabled=False`` makes
    :meth:`frame` do nothing.
    """

    def __init__(self, enabled: bool = True) -> None:
        """Nothing is looked up yet: the workers belong to the thread that registers (see :meth:`prepare`)."""
        self._on = enabled
        self._owner: int | None = None
        self._workers: list[int] = []
        self._cpus: list[int] = []
        self._saved: set[int] = set()  # the calling thread's CPUs before the frame
        self.state = 'on (workers not yet found)' if enabled else 'off (disabled)'

    def _off(self, why: str) -> None:
        self._on = False
        self.state = f'off ({why})'

    def prepare(self) -> None:
        """Find the calling thread's workers now (about 0.2 s once, a parallel kernel): call it from that thread."""
        if not self._on:
            return
        if not hasattr(os, 'sched_setaffinity'):
            self._off('no sched_setaffinity on this platform')
            return
        threads = numba.get_num_threads()
        layer = numba.threading_layer()  # type: ignore[attr-defined]
        if layer != 'omp':
            self._off(f'numba threading layer {layer}, not omp')
            return
        cpus = sorted(os.sched_getaffinity(0))
        if threads < 2 or len(cpus) < threads:
            self._off(f'{threads} threads on {len(cpus)} CPUs')
            return
        ids = np.zeros(threads, np.int64)
        try:
            _thread_ids(ids)
        except Exception as exc:  # a missing libc symbol or the like: run unpinned
            self._off(f'worker ids unavailable: {exc}')
            return
        me = threading.get_native_id()
        workers = [int(t) for t in ids if int(t) != me]
        if len(workers) != threads - 1 or len(set(workers)) != len(workers):
            self._off(f'unexpected worker ids {ids.tolist()}')
            return
        self._owner, self._workers, self._cpus = me, workers, cpus
        self.state = f'on ({threads} threads on CPUs {cpus})'

    @contextmanager
    def frame(self) -> Iterator[None]:
        """For the block: the calling thread on its CPU, worker k on the k-th other CPU; then all free again."""
        if self._on and self._owner != threading.get_native_id():
            self.prepare()
        if not self._on or not self._pin():
            yield
            return
        try:
            yield
        finally:
            self._free()

    def _pin(self) -> bool:
        if not all(os.path.exists(f'/proc/self/task/{tid}') for tid in self._workers):
            self._off('a worker thread is gone')  # its id could be another process's thread by now: leave it
            return False
        try:
            self._saved = os.sched_getaffinity(0)
            cpu = _current_cpu()
            mine = cpu if cpu in self._saved else self._cpus[0]
            others = [c for c in self._cpus if c != mine]
            os.sched_setaffinity(0, {mine})
            for tid, cpu_k in zip(self._workers, others, strict=False):
                os.sched_setaffinity(tid, {cpu_k})
        except OSError as exc:  # a mask refused (a cgroup changed under us)
            self._free()
            self._off(f'affinity refused: {exc}')
            return False
        return True

    def _free(self) -> None:
        masks = [(0, self._saved or set(self._cpus))] + [(tid, set(self._cpus)) for tid in self._workers]
        for tid, mask in masks:
            with suppress(OSError):
                os.sched_setaffinity(tid, mask)


def _current_cpu() -> int:
    """The CPU the calling thread runs on (-1 when unknown)."""
    try:
        with open('/proc/thread-self/stat', encoding='ascii') as f:
            return int(f.read().rsplit(')', 1)[1].split()[36])
    except (OSError, ValueError, IndexError):
        return -1
