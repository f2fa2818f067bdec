# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Process-level memory tuning for the executables that move large images every frame.

glibc serves every allocation above its mmap threshold (128 KiB at start, raised only after such a block is freed)
with a fresh ``mmap``: each registered 2560x1440 image, each serialized message, each copy the storage layer makes
then page-faults its way in (about 1,800 faults and a kernel zeroing per 7.4 MB buffer) and is unmapped again when
freed. Measured on our 2-core machine with ``tmrp_bag register`` at experiment #1: 5,200 minor faults per frame
and about 16 ms of kernel time per frame; with the thresholds below, 250 faults and 5 ms, and frames/s from 35 to
47. The executables (``tmrp_bag``, ``tmrp_register_node`` and the bag benchmark) call :func:`keep_large_allocations`
once at start; the library itself never changes process settings.

The thresholds act on glibc's main arena. A thread other than the main one allocates from an arena of its own, made
of heaps of at most 64 MiB: the node's worker thread (which registers and publishes) and the DDS threads (which hold
the reliable writer's history of image-sized samples) then kept mapping fresh pages for every image (perf: page
faults and kernel page clearing inside memmove). So every thread shares the main arena (``M_ARENA_MAX`` 1; the
kernels allocate a few buffers per band, so the shared lock costs nothing measurable). Measured with
``python -m tmrp_ros.e2e_bench`` at experiment #2 (4096x3072 outputs): the node's copy into the message 12-13 ms
-> 3.8 ms, its publish call 22-33 ms -> 11-15 ms (the null node's floor: 13 ms), frames/s 12 -> 18.
"""

from __future__ import annotations

import ctypes
import sys

__all__ = ['keep_large_allocations']

#: mallopt parameter numbers (glibc malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_M_ARENA_MAX = -8

#: Blocks up to this size come from the heap and are reused (glibc's upper limit on 64-bit hosts is 32 MiB).
MMAP_THRESHOLD_BYTES = 32 << 20
#: Free memory at the top of the heap is returned to the system only beyond this.
TRIM_THRESHOLD_BYTES = 512 << 20


def keep_large_allocations() -> bool:
    """
    Keep image-sized buffers in the heap for reuse instead of mapping and unmapping them per frame, in every thread.

    Returns True when glibc accepted all three settings; False elsewhere (another libc, another system), which changes
    nothing.
    """
    if not sys.platform.startswith('linux'):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return (
        bool(mallopt(_M_ARENA_MAX, 1))
        and bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES))
        and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
    )
