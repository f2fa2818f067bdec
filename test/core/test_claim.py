# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The band kernels' work counter (tmrp_ros.core.kernels._claim): every item claimed once, by whichever thread."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from numba import njit, prange
from numba.core.errors import TypingError

from tmrp_ros.core.kernels._claim import claim, claim_band


@njit(cache=False, parallel=True)
def _claim_all(n_items: int, n_loops: int, counter: np.ndarray, times: np.ndarray, by: np.ndarray) -> None:
    """Each of n_loops loop iterations claims items until none is left; times[k] counts item k's claims."""
    for _ in prange(n_loops):
        while True:
            item = claim(counter)
            if item >= n_items:
                break
            times[item] += 1
            by[numba.get_thread_id()] += 1  # type: ignore[attr-defined]


@pytest.mark.parametrize('n_loops', [1, 2, 5])
@pytest.mark.parametrize('n_items', [0, 1, 17, 20000])
def test_every_item_is_claimed_exactly_once(n_items: int, n_loops: int) -> None:
    counter = np.zeros(1, np.int64)
    times = np.zeros(max(n_items, 1), np.int64)
    by = np.zeros(numba.get_num_threads(), np.int64)
    _claim_all(n_items, n_loops, counter, times, by)
    assert (times[:n_items] == 1).all()
    assert int(by.sum()) == n_items
    # each loop iteration's last claim finds the items gone: the counter ends n_loops past them
    assert counter[0] == n_items + n_loops


def test_a_counter_of_another_dtype_is_refused() -> None:
    @njit(cache=False)
    def claim_int32(counter: np.ndarray) -> int:
        return claim(counter)

    with pytest.raises(TypingError):
        claim_int32(np.zeros(1, np.int32))


@njit(cache=False)
def _bands(n_bands: int, band_rows: int, height: int) -> np.ndarray:
    counter = np.zeros(1, np.int64)
    got = np.full((n_bands + 2, 2), -7, np.int64)
    for k in range(n_bands + 2):
        got[k, 0], got[k, 1] = claim_band(counter, n_bands, band_rows, height)
    return got


@pytest.mark.parametrize(('height', 'band_rows'), [(90, 30), (100, 30), (7, 1)])
def test_claim_band_gives_each_band_its_rows_then_none(height: int, band_rows: int) -> None:
    """Bands in turn with their first and last rows (inclusive, the last band shorter), then (-1, -1) for good."""
    n_bands = -(-height // band_rows)
    got = _bands(n_bands, band_rows, height)
    want = [[k * band_rows, min(height, (k + 1) * band_rows) - 1] for k in range(n_bands)] + [[-1, -1]] * 2
    np.testing.assert_array_equal(got, want)
