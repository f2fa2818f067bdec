# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The TMRP kernel against a plain per-pixel contribution-list implementation of the reference semantics.

The kernel sums every contribution in vector lanes and re-does only the pixels whose contributions come from more
than one cell (or are a single one) with the exact filter; these meshes make many such pixels (a fold of one surface
over another, raster-distant one, invalid corners, sub-pixel and stretched cells) across the kernel's tile, band and
marked-group boundaries, so a wrong shortcut shows as a wrong pixel.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from tmrp_ros.core.kernels import _edges, tmrp_block, tmrp_setup
from tmrp_ros.core.tmrp import TmrpScratch


def _reference(
    u: np.ndarray, v: np.ndarray, vals: np.ndarray, height: int, width: int, mode: int
) -> tuple[np.ndarray, np.ndarray]:
    """The reference's contribution lists (tmrp-reference.md §2-5, exact barycentrics): out (C, H, W), best_vertex."""
    hs, ws = u.shape
    lists: dict[tuple[int, int], list[tuple[float, int, int, np.ndarray]]] = {}
    for j in range(hs - 1):
        for i in range(ws - 1):
            corners = [
                (jj, ii) for jj, ii in ((j, i), (j, i + 1), (j + 1, i), (j + 1, i + 1)) if not np.isnan(u[jj, ii])
            ]
            if len(corners) < 3:
                continue
            tris = [corners] if len(corners) == 3 else [[corners[(t + k) % 4] for k in range(3)] for t in range(4)]
            for tri in tris:
                px = np.array([u[c] for c in tri])
                py = np.array([v[c] for c in tri])
                area = (px[1] - px[0]) * (py[2] - py[0]) - (py[1] - py[0]) * (px[2] - px[0])
                if area == 0.0:
                    continue
                xs = range(max(math.ceil(px.min()), 0), min(math.floor(px.max()), width - 1) + 1)
                for y in range(max(math.ceil(py.min()), 0), min(math.floor(py.max()), height - 1) + 1):
                    for x in xs:
                        lam = (
                            np.array(
                                [
                                    (px[(k + 2) % 3] - px[(k + 1) % 3]) * (y - py[(k + 1) % 3])
                                    - (py[(k + 2) % 3] - py[(k + 1) % 3]) * (x - px[(k + 1) % 3])
                                    for k in range(3)
                                ]
                            )
                            / area
                        )
                        if lam.min() < 0.0:
                            continue
                        k = max(range(3), key=lambda k: (lam[k], k))
                        val = np.array([sum(lam[m] * vals[c][tri[m]] for m in range(3)) for c in range(len(vals))])
                        lists.setdefault((y, x), []).append((lam[k], tri[k][0], tri[k][1], val))
    out = np.full((len(vals), height, width), np.nan)
    best = np.full((height, width), -1, np.int32)
    for (y, x), contribs in lists.items():
        kept = contribs
        if mode != _edges.FILTER_NONE:
            keys = [c[3][0] for c in contribs]
            ref = contribs[int(np.argmin(keys) if mode == _edges.FILTER_MIN else np.argmax(keys))]
            kept = [c for c in contribs if abs(c[1] - ref[1]) <= 1 and abs(c[2] - ref[2]) <= 1]
        out[:, y, x] = kept[0][3] if len(kept) == 1 else sum(c[0] * c[3] for c in kept) / sum(c[0] for c in kept)
        heaviest = max(range(len(kept)), key=lambda n: (kept[n][0], -n))
        best[y, x] = kept[heaviest][1] * ws + kept[heaviest][2]
    return out, best


def _folded_mesh(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A jittered 12 x 6 px source raster folded over itself, with invalid corners, and two channels (V, another)."""
    rng = np.random.default_rng(seed)
    hs, ws = 16, 64
    jj, ii = np.mgrid[0:hs, 0:ws].astype(float)
    u = ii * 11.7 - 20.0 + rng.uniform(-3.0, 3.0, (hs, ws))
    v = jj * 6.3 - 5.0 + rng.uniform(-2.0, 2.0, (hs, ws))
    depth = 3.0 + rng.uniform(-0.2, 0.2, (hs, ws))
    # a near patch shifted left over far raster-distant cells (a fold: foreground over background)
    near = (ii >= 20) & (ii < 36) & (jj >= 3) & (jj < 12)
    u[near] -= 60.0
    depth[near] = 1.0 + rng.uniform(-0.1, 0.1, near.sum())
    # a few sub-pixel cells and a stretched one
    u[8, 45:48] = u[8, 45] + rng.uniform(0.0, 0.3, 3)
    v[13, 50] += 40.0
    invalid = rng.uniform(size=(hs, ws)) < 0.04
    u[invalid] = np.nan
    v[invalid] = np.nan
    vals = np.stack([depth, rng.uniform(0.0, 100.0, (hs, ws))])
    return u, v, vals


@pytest.mark.parametrize('mode', [_edges.FILTER_NONE, _edges.FILTER_MIN, _edges.FILTER_MAX])
@pytest.mark.parametrize('seed', [1, 2])
def test_kernel_equals_contribution_lists(mode: int, seed: int) -> None:
    """Every pixel, every channel and the heaviest contribution's vertex equal the reference's (to rounding)."""
    u, v, vals = _folded_mesh(seed)
    height, width = 90, 700  # more than one tile (TMRP_TILE_COLS) wide and band (TMRP_ROWS) tall
    assert width > tmrp_setup.TMRP_TILE_COLS
    assert height > tmrp_setup.TMRP_ROWS
    want, want_best = _reference(u, v, vals, height, width, mode)
    threads = numba.get_num_threads()
    out = np.empty((2, height, width))
    best = np.empty((height, width), np.int32)
    TmrpScratch(2, threads).run(u, v, vals, mode, out, best)
    np.testing.assert_array_equal(np.isnan(out), np.isnan(want))
    np.testing.assert_allclose(out, want, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(best, want_best)
    # one thread takes every tile in turn (512 and 188 columns, 32 and 26 rows) in the state the tile before and a
    # frame before (another mesh, the other filter) left behind: nothing of theirs may reach this frame's output
    one = TmrpScratch(2, 1)
    other_u, other_v, other_vals = _folded_mesh(seed + 10)
    one.run(
        other_u, other_v, other_vals, _edges.FILTER_MAX if mode == _edges.FILTER_MIN else mode, out.copy(), best.copy()
    )
    again = np.empty((2, height, width))
    again_best = np.empty((height, width), np.int32)
    one.run(u, v, vals, mode, again, again_best)
    np.testing.assert_array_equal(again, out)
    np.testing.assert_array_equal(again_best, best)
    # the fold makes the filter matter on many pixels (those the kernel re-does exactly), so its shortcut is tested
    assert np.isfinite(want[0]).sum() > 20_000
    if mode != _edges.FILTER_NONE:
        unfiltered = np.empty((2, height, width))
        TmrpScratch(2, threads).run(u, v, vals, _edges.FILTER_NONE, unfiltered, best)
        assert (np.abs(unfiltered[0] - out[0]) > 1e-6).sum() > 1000
    # without tracking the heaviest vertex, and with depth straight into uint16 mm: the same values
    plain = np.empty((2, height, width))
    mm = np.empty((height, width), np.uint16)
    TmrpScratch(2, threads).run(
        u, v, vals, mode, plain, np.empty((0, 0), np.int32), mm, (1000.0, True, 1.0, 65535.0, 0.0)
    )
    np.testing.assert_array_equal(plain[1], out[1])
    np.testing.assert_array_equal(mm, np.where(np.isnan(out[0]), 0, np.floor(out[0] * 1000.0 + 0.5)).astype(np.uint16))


@pytest.mark.parametrize('seed', [1, 2, 3])
@pytest.mark.parametrize('window', [(0, 699, 0, 89), (0, 511, 32, 63), (512, 699, 0, 31), (100, 140, 10, 20)])
def test_block_set_up_equals_the_per_cell_set_up(seed: int, window: tuple[int, int, int, int]) -> None:
    """_tmrp_block's lanes hold _tmrp_quad's lane constants and rows bit for bit, and the kinds route the rest."""
    u, v, vals = _folded_mesh(seed)
    # degenerate cells: coincident corners, a horizontal and a vertical edge, a zero-area cell
    u[2, 5], v[2, 5] = u[2, 6], v[2, 6]
    v[4, 11] = v[4, 10]
    u[5, 13] = u[6, 13]
    u[9, 3:5], v[9, 3:5] = u[9, 2], v[9, 2]
    u[10, 3:5], v[10, 3:5] = u[9, 2], v[9, 2]
    xt0, xt1, y0, y1 = window
    lanes, n_ch = tmrp_block.QUAD_LANES, vals.shape[0]
    tw = tmrp_setup._TSLOT + 3 * n_ch
    row_fields = 4 * tmrp_setup._RB
    qb = np.zeros(tmrp_block.QB_FIELDS * lanes)
    tb = np.zeros(4 * tw * lanes)
    rbb = np.zeros(tmrp_block.QUAD_ROWS * row_fields * lanes)
    t = np.zeros((4, tw))
    rb = np.zeros(tmrp_setup.TMRP_ROWS * row_fields)
    kinds = {0: 0, 1: 0, 2: 0}
    hs, ws = u.shape
    for j in range(hs - 1):
        for i0 in range(0, ws - 1, lanes):
            n = min(lanes, ws - 1 - i0)
            tmrp_block._tmrp_block(u, v, vals, j, i0, n, xt0, xt1, y0, y1, True, qb, tb, rbb)
            tmrp_block._block_quad_rows(qb, n, rbb)
            for c in range(n):
                kind = int(qb[tmrp_block.QB_KIND * lanes + c])
                kinds[kind] += 1
                if np.isnan(u[j : j + 2, i0 + c : i0 + c + 2]).any():
                    assert kind == 2  # fewer than four corners: the per-cell path
                    continue
                x0, x1, ya, yb = tmrp_setup._tmrp_quad(u, v, vals, j, i0 + c, xt0, xt1, y0, y1, t, rb)
                if x0 > x1:
                    assert kind == 0
                    continue
                assert kind == (1 if yb - ya < tmrp_block.QUAD_ROWS else 2)
                if kind == 2:
                    continue
                box = [
                    qb[f * lanes + c] for f in (tmrp_block.QB_X0, tmrp_block.QB_X1, tmrp_block.QB_YA, tmrp_block.QB_YB)
                ]
                assert box == [x0, x1, ya, yb]
                lane_t = tb.reshape(4, tw, lanes)[:, :, c]
                # the barycentrics' x coefficients, the corners' flat indices and the values, bit for bit
                np.testing.assert_array_equal(lane_t[:, 28:34].view(np.int64), t[:, 28:34].view(np.int64))
                np.testing.assert_array_equal(
                    lane_t[:, tmrp_setup._TSLOT :].view(np.int64), t[:, tmrp_setup._TSLOT :].view(np.int64)
                )
                used = (yb - ya + 1) * row_fields
                lane_rb = rbb.reshape(-1, lanes)[:used, c].reshape(-1, tmrp_setup._RB)
                want_rb = rb[:used].reshape(-1, tmrp_setup._RB)
                np.testing.assert_array_equal(lane_rb[:, :2], want_rb[:, :2])  # lo, hi (a zero's sign is not read)
                np.testing.assert_array_equal(lane_rb[:, 2:].view(np.int64), want_rb[:, 2:].view(np.int64))
    assert kinds[0] > 0
    assert kinds[1] > 0
    assert kinds[2] > 0
    if window == (0, 699, 0, 89):
        assert kinds[1] > 500
