# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The compile option of kernel helpers that allocate nothing (tmrp_ros.core.kernels._jit.BORROWING)."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from numba import njit
from numba.core.errors import NumbaError

from tmrp_ros.core.kernels._jit import BORROWING


def _add_row(a: np.ndarray, r: int, x: float) -> None:
    for k in range(a.shape[1]):
        a[r, k] += x


_add_row_borrowing = njit(cache=False, **BORROWING)(_add_row)
_add_row_counting = njit(cache=False)(_add_row)


@njit(cache=False)
def _caller(n: int) -> np.ndarray:
    """Allocates (NRT on) and hands its array and a view of it to the borrowing helper, many times."""
    a = np.zeros((4, 8))
    view = a[1:3]
    for i in range(n):
        _add_row_borrowing(a, i % 4, 1.0)
        _add_row_borrowing(view, 0, 0.5)  # a view: its parent's memory, borrowed too
    return a


def _llvm(dispatcher: object) -> str:
    return str(next(iter(dispatcher.overloads.values())).library.get_llvm_str())  # type: ignore[attr-defined]


def test_borrowing_helper_takes_no_references() -> None:
    """Compiled with BORROWING, a helper's code neither takes nor drops a reference to its array; without, it does."""
    a = np.zeros((2, 3))
    _add_row_borrowing(a, 1, 2.0)
    _add_row_counting(a, 1, 2.0)
    assert a[1].tolist() == [4.0, 4.0, 4.0]
    assert 'NRT_incref' not in _llvm(_add_row_borrowing)
    assert 'NRT_decref' not in _llvm(_add_row_borrowing)
    assert 'NRT_incref' in _llvm(_add_row_counting) or 'NRT_decref' in _llvm(_add_row_counting)


def test_borrowed_arrays_stay_alive_and_correct() -> None:
    """Called from an allocating caller on its array and a view, the helper writes the right values, and Python's
    reference count of an array passed in is unchanged after many calls (nothing taken, nothing dropped)."""
    out = _caller(1000)
    expected = np.zeros((4, 8))
    expected += 250.0
    expected[1] += 500.0  # the view's row 0 is row 1
    np.testing.assert_array_equal(out, expected)
    a = np.zeros((3, 5))
    before = sys.getrefcount(a)
    for _ in range(1000):
        _add_row_borrowing(a, 2, 1.0)
    assert sys.getrefcount(a) == before
    assert a[2].tolist() == [1000.0] * 5


def _allocates(n: int) -> float:
    scratch = np.empty(n)
    scratch[:] = 1.0
    return float(scratch.sum())


def test_borrowing_helper_that_allocates_does_not_compile() -> None:
    """A misuse (a helper that allocates) fails at its first compilation, not at run time; without BORROWING it runs."""
    assert njit(cache=False)(_allocates)(3) == 3.0
    with pytest.raises(NumbaError):
        njit(cache=False, **BORROWING)(_allocates)(3)
