# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Work items claimed in turn: the band kernels' threads take the next band (or tile) from a shared counter.

A parallel kernel runs one loop iteration per thread (``prange(n_threads)``), and each thread claims items until none
is left: ``item = claim(counter)``, an atomic fetch-and-add on ``counter[0]`` (int64, 0 at the start). A thread that
starts late (a vCPU woken from idle) or runs slowly (a core shared with another process) then does fewer items
instead of holding the frame back, as a static split of the items makes it do; an item's output does not depend on
the thread that draws it, so the result is the same bits.

Measured against the static split (the z-buffer kernel, one process, alternating, the same output; AMD EPYC KVM guest,
2 vCPUs): #1 0.83-1.01x and #2 0.86-1.03x the time quiet (the gain where the host slows one vCPU), with frames 25 ms
apart 0.94x, with one core busy #1 0.99-1.02x and #2 0.90-0.96x.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit, types
from numba.extending import intrinsic


@intrinsic
def _fetch_add(typingctx: Any, counter: Any) -> Any:
    """
    The next work item: counter[0] before an atomic increment by one (counter (>= 1,) int64).

    Items are claimed in order 0, 1, 2, ...; a thread stops at the first item >= the item count.
    """
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        # counter[0]: the data pointer of a C-contiguous int64 array
        return builder.atomic_rmw('add', ary.data, context.get_constant(types.int64, 1), 'monotonic')

    return sig, codegen


if TYPE_CHECKING:

    def claim(counter: np.ndarray) -> int:
        """The next work item (see _fetch_add): what numba compiles the call to, as mypy sees it."""
        ...

else:
    claim = _fetch_add


@njit(cache=True, nogil=True, inline='always')
def claim_band(counter: np.ndarray, n_bands: int, band_rows: int, height: int) -> tuple[int, int]:
    """
    The next band's first and last target row (inclusive) of a raster of height rows, or (-1, -1) when none is left.

    Bands of band_rows rows, the last one shorter; counter as claim's.
    """
    band = claim(counter)
    if band >= n_bands:
        return -1, -1
    y0 = np.int64(band * band_rows)
    return y0, np.int64(min(height, y0 + band_rows) - 1)
