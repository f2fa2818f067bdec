# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The kernels' branch-free select and opaque load (tmrp_ros.core.kernels._select)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numba import njit

from tmrp_ros.core.kernels._select import _fmax, _fmin, opaque, select

_SPECIALS = np.array([0.0, -0.0, 1.5, -2.25, np.inf, -np.inf, np.nan, 1e-45, -1e30], np.float64)


@njit(cache=False)
def _select_all(cond: np.ndarray, a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    for i in range(out.size):
        out[i] = select(cond[i], a[i], b[i])


@njit(cache=False)
def _opaque_all(a: np.ndarray, out: np.ndarray) -> None:
    for i in range(out.size):
        out[i] = opaque(a[i])


@njit(cache=False)
def _minmax(a: float, b: float) -> tuple[float, float, float, float]:
    return _fmin(a, b), _fmax(a, b), min(a, b), max(a, b)


@njit(cache=False)
def _mixed(c: bool, a: float, b: int) -> float:  # called with a float32
    return select(c, a, b)


def _bits(x: np.ndarray) -> np.ndarray:
    return x.view(np.uint64 if x.dtype == np.float64 else np.uint32)


@pytest.mark.parametrize('dtype', [np.float64, np.float32])
def test_select_is_the_ternary_bit_for_bit(dtype: type) -> None:
    values: np.ndarray = _SPECIALS.astype(dtype)
    a, b = np.repeat(values, values.size), np.tile(values, values.size)  # every pair
    for cond in (a > b, a < b, np.isnan(a) | (b == 0)):
        out = np.empty_like(a)
        _select_all(cond, a, b, out)
        np.testing.assert_array_equal(_bits(out), _bits(np.where(cond, a, b)))


@pytest.mark.parametrize('dtype', [np.float64, np.float32])
def test_opaque_keeps_every_bit_of_quiet_values(dtype: type) -> None:
    # -0.0, denormals, infinities and a quiet NaN with a payload come back as they went in
    nan_payload = np.array([0x7FF8_0000_0000_1234], np.uint64).view(np.float64)
    if dtype == np.float32:
        nan_payload = np.array([0x7FC0_1234], np.uint32).view(np.float32)
    a = np.concatenate([_SPECIALS.astype(dtype), nan_payload, np.array([np.finfo(dtype).smallest_subnormal], dtype)])
    out = np.empty_like(a)
    _opaque_all(a, out)
    np.testing.assert_array_equal(_bits(out), _bits(a))


def test_fmin_fmax_are_pythons_min_max() -> None:
    for a in _SPECIALS:
        for b in _SPECIALS:
            f_min, f_max, p_min, p_max = _minmax(float(a), float(b))
            assert (
                np.array([f_min, f_max]).view(np.uint64).tolist() == np.array([p_min, p_max]).view(np.uint64).tolist()
            )
            assert np.array([f_max]).view(np.uint64)[0] == np.array([max(float(a), float(b))]).view(np.uint64)[0]


def test_select_unifies_its_operands() -> None:
    assert _mixed(True, np.float32(1.5), 3) == 1.5
    assert _mixed(False, np.float32(1.5), 3) == 3.0


@njit(cache=False)
def _max_into(izbuf: np.ndarray, p: np.ndarray) -> None:
    for i in range(izbuf.size):
        izbuf[i] = _fmax(izbuf[i], p[i])


@njit(cache=False)
def _max_into_opaque(izbuf: np.ndarray, p: np.ndarray) -> None:
    for i in range(izbuf.size):
        izbuf[i] = _fmax(opaque(izbuf[i]), p[i])


_MASKED_STORE = re.compile(r'vmaskmovp[sd]\s+%[xy]mm\d+,\s*%[xy]mm\d+,\s*[-0-9]*\(|\{%k\d\}')


def test_opaque_keeps_a_max_into_array_store_plain() -> None:
    # the z-buffer's test as the kernels write it: where this host's back end folds the plain form into a masked
    # store, the opaque form must not be folded
    izbuf = np.zeros(64, np.float32)
    p = np.linspace(-1.0, 2.0, 64).astype(np.float32)
    expect = np.maximum(izbuf, p)
    _max_into(izbuf, p)
    plain_asm = next(iter(_max_into.inspect_asm().values()))
    izbuf2 = np.zeros(64, np.float32)
    _max_into_opaque(izbuf2, p)
    np.testing.assert_array_equal(izbuf, expect)
    np.testing.assert_array_equal(izbuf2, expect)
    if not _MASKED_STORE.search(plain_asm):
        pytest.skip('this host and LLVM do not fold the plain form into a masked store')
    assert not _MASKED_STORE.search(next(iter(_max_into_opaque.inspect_asm().values())))
