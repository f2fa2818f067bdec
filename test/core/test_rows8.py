# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""row_max8, channel_row8 and value_row8 (one narrow z-buffer row as an 8-lane vector: depth only, with a linear
channel, with a nearest channel of one value a triangle) must give the block passes' lane loops bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from tmrp_ros.core.kernels._rows8 import ROW8_LANES, channel_row8, row_max8, value_row8
from tmrp_ros.core.kernels._select import _fmax, opaque, select
from tmrp_ros.core.kernels.zbuffer_cell import _lane_p


@njit(cache=False)
def _lane_loop(izbuf: np.ndarray, uy: int, ux: int, p: np.ndarray) -> None:
    """The block pass's row, as _draw_block writes it for CELL_LANES, here for ROW8_LANES lanes."""
    for k in range(ROW8_LANES):
        fk = np.float32(k)
        p1 = _lane_p(fk, p[0], p[1], p[2], p[3], p[4], p[5])
        p2 = _lane_p(fk, p[6], p[7], p[8], p[9], p[10], p[11])
        at = np.uint64(ux + k)
        izbuf[np.uint64(uy), at] = _fmax(opaque(izbuf[np.uint64(uy), at]), _fmax(p1, p2))


@njit(cache=False)
def _vector(izbuf: np.ndarray, uy: int, ux: int, p: np.ndarray) -> None:
    row_max8(
        izbuf, np.uint64(uy), np.uint64(ux), p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11]
    )


@njit(cache=False)
def _channel_lane_loop(
    izbuf: np.ndarray, cbuf: np.ndarray, ch: int, uy: int, ux: int, p: np.ndarray, last: bool
) -> None:
    """The channel kernel's rows (_draw_block_channels): a channel before the last, or the last and the row's 1/Z."""
    uch, y = np.uint64(ch), np.uint64(uy)
    for k in range(ROW8_LANES):
        fk = np.float32(np.int32(k))
        p1 = _lane_p(fk, p[0], p[1], p[2], p[3], p[4], p[5])
        p2 = _lane_p(fk, p[6], p[7], p[8], p[9], p[10], p[11])
        at = np.uint64(ux + k)
        q1 = p[12] + (p[13] + p[14] * (fk + p[3]))
        q2 = p[15] + (p[16] + p[17] * (fk + p[9]))
        if not last:
            old = izbuf[y, at]
            cur = select(p1 > old, q1, opaque(cbuf[uch, y, at]))
            cbuf[uch, y, at] = select(p2 > _fmax(old, p1), q2, cur)
        else:
            old = opaque(izbuf[y, at])
            best = _fmax(old, p1)
            cur = select(p1 > old, q1, opaque(cbuf[uch, y, at]))
            cbuf[uch, y, at] = select(p2 > best, q2, cur)
            izbuf[y, at] = _fmax(best, p2)


@njit(cache=False)
def _channel_vector(izbuf: np.ndarray, cbuf: np.ndarray, ch: int, uy: int, ux: int, p: np.ndarray, last: bool) -> None:
    uch, y, x = np.uint64(ch), np.uint64(uy), np.uint64(ux)
    if last:
        channel_row8(
            izbuf, cbuf, uch, y, x, p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11],
            p[12], p[13], p[14], p[15], p[16], p[17], True,
        )  # fmt: skip
    else:
        channel_row8(
            izbuf, cbuf, uch, y, x, p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11],
            p[12], p[13], p[14], p[15], p[16], p[17], False,
        )  # fmt: skip


@njit(cache=False)
def _value_lane_loop(izbuf: np.ndarray, cbuf: np.ndarray, uy: int, ux: int, p: np.ndarray) -> None:
    """The channel kernel's one-value rows of a single nearest channel: a's value p[12], b's p[13], and the 1/Z."""
    y = np.uint64(uy)
    for k in range(ROW8_LANES):
        fk = np.float32(np.int32(k))
        p1 = _lane_p(fk, p[0], p[1], p[2], p[3], p[4], p[5])
        p2 = _lane_p(fk, p[6], p[7], p[8], p[9], p[10], p[11])
        at = np.uint64(ux + k)
        old = opaque(izbuf[y, at])
        best = _fmax(old, p1)
        cur = select(p1 > old, p[12], opaque(cbuf[0, y, at]))
        cbuf[0, y, at] = select(p2 > best, p[13], cur)
        izbuf[y, at] = _fmax(best, p2)


@njit(cache=False)
def _value_vector(izbuf: np.ndarray, cbuf: np.ndarray, uy: int, ux: int, p: np.ndarray) -> None:
    value_row8(
        izbuf, cbuf, np.uint64(0), np.uint64(uy), np.uint64(ux), p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8],
        p[9], p[10], p[11], p[12], p[13],
    )  # fmt: skip


def _params(rng: np.random.Generator) -> np.ndarray:
    """Two triangles' rows: planes of mixed magnitudes (rounding shows any change of order), bounds on and off lanes."""
    bounds = np.array([-np.inf, -3.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 11.0], np.float32)
    p = np.empty(12, np.float32)
    for t in (0, 6):
        p[t] = rng.normal(0.0, 10.0 ** rng.integers(-4, 2))  # g
        p[t + 1] = rng.normal(0.0, 10.0 ** rng.integers(-6, 0))  # e
        p[t + 2] = rng.normal(0.0, 10.0 ** rng.integers(-7, -1))  # gx
        p[t + 3] = np.float32(rng.integers(0, 9)) if rng.random() < 0.5 else rng.normal(0.0, 3.0)  # d
        if rng.random() < 0.1:
            p[t : t + 3] = -0.0  # a plane of -0.0 inside its bounds, against +0.0 outside: the order of the selects
        lo, hi = rng.choice(bounds, 2)
        p[t + 4], p[t + 5] = (lo, hi) if rng.random() < 0.8 else (hi, lo)  # some rows draw nothing
    if rng.random() < 0.2:
        p[6:] = p[:6]  # ties between the two triangles
    return p


@pytest.mark.parametrize('seed', range(4))
def test_row_max8_equals_the_lane_loop_bit_for_bit(seed: int) -> None:
    """Random rows into a z-buffer of zeros, older values, negatives and signed zeros, at every column and the border."""
    rng = np.random.default_rng(seed)
    height, width = 3, 21
    start = rng.normal(0.0, 0.1, (height, width)).astype(np.float32)
    start[rng.random((height, width)) < 0.4] = 0.0
    start[rng.random((height, width)) < 0.05] = -0.0
    want, got = start.copy(), start.copy()
    for _ in range(400):
        uy, ux = int(rng.integers(0, height)), int(rng.integers(0, width - ROW8_LANES + 1))
        p = _params(rng)
        _lane_loop(want, uy, ux, p)
        _vector(got, uy, ux, p)
    assert (want != start).mean() > 0.3  # the rows drew
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))


@pytest.mark.parametrize('b_inside', [False, True])
def test_row_max8_keeps_the_lane_loops_choice_between_signed_zeros(b_inside: bool) -> None:
    """Triangle a a plane of -0.0, b +0.0 (outside its bounds, or a plane of +0.0), over negatives: a's -0.0 wins."""
    p = np.array([-0.0, -0.0, -0.0, 0.0, -np.inf, np.inf, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0], np.float32)
    if b_inside:
        p[10:] = (-np.inf, np.inf)
    want, got = np.full((1, 8), -1.0, np.float32), np.full((1, 8), -1.0, np.float32)
    _lane_loop(want, 0, 0, p)
    _vector(got, 0, 0, p)
    assert np.signbit(want).all()
    assert (want == 0.0).all()
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))


@pytest.mark.parametrize('seed', range(4))
def test_channel_row8_equals_the_channel_lane_loops_bit_for_bit(seed: int) -> None:
    """Rows of two channels (the first before the last, the second the last with the 1/Z) in random order."""
    rng = np.random.default_rng(50 + seed)
    height, width = 3, 21
    start_z = rng.normal(0.0, 0.1, (height, width)).astype(np.float32)
    start_z[rng.random((height, width)) < 0.4] = 0.0
    start_c = rng.normal(0.0, 100.0, (2, height, width)).astype(np.float32)
    want_z, got_z, want_c, got_c = start_z.copy(), start_z.copy(), start_c.copy(), start_c.copy()
    for _ in range(400):
        uy, ux = int(rng.integers(0, height)), int(rng.integers(0, width - ROW8_LANES + 1))
        p = np.concatenate([_params(rng), rng.normal(0.0, 10.0 ** rng.integers(-3, 3), 6).astype(np.float32)])
        for ch in (0, 1):
            _channel_lane_loop(want_z, want_c, ch, uy, ux, p, ch == 1)
            _channel_vector(got_z, got_c, ch, uy, ux, p, ch == 1)
    assert (want_c != start_c).mean() > 0.3  # both channels and the 1/Z drew
    assert (want_z != start_z).mean() > 0.3
    np.testing.assert_array_equal(got_c.view(np.uint32), want_c.view(np.uint32))
    np.testing.assert_array_equal(got_z.view(np.uint32), want_z.view(np.uint32))


@pytest.mark.parametrize('seed', range(4))
def test_value_row8_equals_the_one_value_lane_loop_bit_for_bit(seed: int) -> None:
    """Rows of labels (a different value for each triangle, so that which one wins shows) over older labels."""
    rng = np.random.default_rng(70 + seed)
    height, width = 3, 21
    start_z = rng.normal(0.0, 0.1, (height, width)).astype(np.float32)
    start_z[rng.random((height, width)) < 0.4] = 0.0
    start_c = rng.integers(0, 5, (1, height, width)).astype(np.float32)
    want_z, got_z, want_c, got_c = start_z.copy(), start_z.copy(), start_c.copy(), start_c.copy()
    for _ in range(400):
        uy, ux = int(rng.integers(0, height)), int(rng.integers(0, width - ROW8_LANES + 1))
        p = np.concatenate([_params(rng), rng.integers(5, 9, 2).astype(np.float32)])
        _value_lane_loop(want_z, want_c, uy, ux, p)
        _value_vector(got_z, got_c, uy, ux, p)
    assert (want_c != start_c).mean() > 0.3
    assert (want_z != start_z).mean() > 0.3
    np.testing.assert_array_equal(got_c.view(np.uint32), want_c.view(np.uint32))
    np.testing.assert_array_equal(got_z.view(np.uint32), want_z.view(np.uint32))


def test_row_max8_writes_only_its_eight_pixels() -> None:
    """A row at the right border and one at the left change their eight pixels of their row, nothing else."""
    izbuf = np.zeros((2, 12), np.float32)
    p = np.array([1.0, 0.0, 0.0, 0.0, -np.inf, np.inf] * 2, np.float32)  # every lane 1.0
    _vector(izbuf, 1, 4, p)
    _vector(izbuf, 0, 0, p)
    want = np.zeros((2, 12), np.float32)
    want[1, 4:] = 1.0
    want[0, :8] = 1.0
    np.testing.assert_array_equal(izbuf, want)


def test_row_max8_refuses_other_arrays_at_typing() -> None:
    """A float64 or non-contiguous z-buffer is a typing error, not a wrong write."""
    p = np.zeros(12, np.float32)
    with pytest.raises(TypingError):
        _vector(np.zeros((2, 12), np.float64), 0, 0, p)
    with pytest.raises(TypingError):
        _vector(np.zeros((2, 24), np.float32)[:, ::2], 0, 0, p)
