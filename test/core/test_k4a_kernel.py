# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The k4a kernels on hand-made vertex fields: the depth-only path against the channel path, and the row extents."""

from __future__ import annotations

import numpy as np
import pytest

from tmrp_ros.core.kernels import k4a
from tmrp_ros.core.kernels.k4a_channels import _k4a_quads_ch
from tmrp_ros.core.kernels.k4a_quads import LINEAR, NEAREST, QUAD_BLOCK, SLOT_FIELDS

NO_CHANNEL = np.zeros(0, np.float32)


def _mesh(rng: np.random.Generator, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, z, valid) of a 24 x 40 vertex field as k4a_vertices writes it (an invalid vertex is 0, 0, 0)."""
    hs, ws = 24, 40
    jj, ii = np.mgrid[0:hs, 0:ws].astype(np.float64)
    scale = {'sdk': 1.25, 'fine': 0.6, 'coarse': 3.3, 'aligned': 1.0}.get(kind, 1.4)
    u = 5.0 + scale * ii + 0.3 * jj
    v = 3.0 + scale * jj - 0.2 * ii
    z = 1000.0 + 30.0 * np.sin(ii / 5.0) + 20.0 * np.cos(jj / 4.0)
    if kind == 'fold':  # the right half mirrored over the left: overlapping quads, ties of equal Z
        u = np.where(ii > ws / 2, u[:, ::-1], u)
        z = np.full((hs, ws), 1000.0)
    if kind == 'chaos':  # a fifth of the vertices anywhere, beyond the image too
        m = rng.random((hs, ws)) < 0.2
        u[m] = rng.uniform(-20, 90, m.sum())
        v[m] = rng.uniform(-20, 60, m.sum())
    u += 0.2 * rng.standard_normal((hs, ws))
    v += 0.2 * rng.standard_normal((hs, ws))
    if kind == 'aligned':  # vertices on pixel centres and half pixels: pixels on edges, the edge rules' ties
        u, v = np.round(u * 2) / 2, np.round(v * 2) / 2
    if kind == 'jumps':  # depth steps beyond the SDK's 4.69 %
        z[rng.random((hs, ws)) < 0.1] *= 1.3
    if kind == 'tiny':  # the right half folded over the left at Z below half a millimetre: Z 0 overwrites
        u = np.where(ii > ws / 2, u[:, ::-1], u)
        z = np.where(ii > ws / 2, 0.4 + 0.01 * np.sin(jj), z)
    u32, v32, z32 = u.astype(np.float32), v.astype(np.float32), z.astype(np.float32)
    if kind == 'nan':
        m = rng.random((hs, ws)) < 0.05
        u32[m] = rng.choice(np.array([np.nan, np.inf, -np.inf, 3e9], np.float32), m.sum())
        v32[rng.random((hs, ws)) < 0.03] = np.nan
    valid = rng.random((hs, ws)) >= {'holes': 0.15, 'nan': 0.05}.get(kind, 0.02)
    u32[~valid], v32[~valid], z32[~valid] = 0, 0, 0
    return u32, v32, z32, valid


def _raster(
    u: np.ndarray, v: np.ndarray, z: np.ndarray, valid: np.ndarray, band_rows: int, channel: bool
) -> np.ndarray:
    height, width = 50, 70
    extents = np.empty((2, u.shape[0], k4a.n_quad_blocks(u.shape[1]) + 1), np.float32)
    k4a.quad_extents(v, valid, extents)
    n_ch = 1 if channel else 0
    custom = np.ones((n_ch, *u.shape), np.float32)
    out = np.full((height, width), 7, np.uint16)  # the kernel clears every row it owns
    custom_out = np.zeros((n_ch, height, width), np.float32)
    modes = np.zeros(n_ch, np.int64)
    k4a.k4a_raster(u, v, z, valid, custom, modes, band_rows, 1, out, custom_out, np.zeros(n_ch, np.float32), extents)
    return out


@pytest.mark.parametrize('kind', ['sdk', 'fine', 'coarse', 'aligned', 'fold', 'chaos', 'jumps', 'tiny', 'nan', 'holes'])
def test_depth_only_path_equals_the_channel_path(kind: str) -> None:
    """
    Without channels the quads take the depth-only passes; with one, the channel passes (k4a_channels). Same depth.

    The fields cover boxes of at most 2 x 2 pixels and larger ones, one invalid corner, folds and ties, depth jumps,
    Z that rounds to 0, NaN and infinite vertices, and bands of 1 to 50 rows.
    """
    rng = np.random.default_rng(sum(map(ord, kind)))
    u, v, z, valid = _mesh(rng, kind)
    drawn = 0
    for band_rows in (1, 3, 7, 50):
        depth_only = _raster(u, v, z, valid, band_rows, channel=False)
        with_channel = _raster(u, v, z, valid, band_rows, channel=True)
        np.testing.assert_array_equal(depth_only, with_channel)
        drawn += int((depth_only > 0).sum())
    assert drawn > 400


@pytest.mark.parametrize('kind', ['sdk', 'fine', 'coarse', 'aligned', 'fold', 'chaos', 'jumps', 'nan', 'holes'])
def test_channel_slots_equal_the_quads_drawn_one_by_one(kind: str) -> None:
    """
    The channel passes (slot values computed over a block at once) give the bits of drawing each quad pixel by pixel.

    One by one (each) is the SDK's per-pixel path with its corner channels; the slots path computes small boxes' values
    in the vectorized passes, substitutes of one invalid corner included, for NEAREST and LINEAR channels of 8 and 16
    bits. Every block of every quad row into one band of 50 x 70 pixels.
    """
    rng = np.random.default_rng(sum(map(ord, kind)) + 1)
    u, v, z, valid = _mesh(rng, kind)
    height, width = 50, 70
    modes = np.array([NEAREST, LINEAR, LINEAR, NEAREST], np.int64)
    n_ch = modes.shape[0]
    highs = (65536, 65536, 256, 7)  # 16-bit, 16-bit, 8-bit, a few labels
    custom = np.stack([rng.integers(0, high, u.shape) for high in highs]).astype(np.float32)
    hs, ws = u.shape
    results = []
    for each in (False, True):
        out = np.zeros((height, width), np.uint16)
        custom_out = np.full((n_ch, height, width), 3.0, np.float32)
        qc = np.empty((n_ch, 4), np.float32)
        slots = np.empty(SLOT_FIELDS * QUAD_BLOCK, np.int32)
        wts = np.empty(16 * QUAD_BLOCK, np.float32)
        vals = np.empty(4 * n_ch * QUAD_BLOCK, np.float32)
        flat, custom_flat = out.reshape(-1), custom_out.reshape(n_ch, -1)
        for j in range(1, hs):
            for blk in range(k4a.n_quad_blocks(ws)):
                i0, i1 = 1 + blk * QUAD_BLOCK, min(ws, 1 + (blk + 1) * QUAD_BLOCK)
                _k4a_quads_ch(
                    u, v, z, valid, custom, modes, j, i0, i1, 0, height, width, n_ch, qc, slots, wts, vals, flat,
                    custom_flat, each,
                )  # fmt: skip
        results.append((out, custom_out))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])
    written = results[0][0] > 0
    assert written.sum() > 300
    assert (results[0][1][:, written] != 3.0).mean() > 0.9  # the channels were drawn where Z was


def test_quad_extents_are_the_valid_rows_of_each_block() -> None:
    """Per vertex row, the min and max v of the valid vertices of each block's 17 columns and of the row; NaN ignored."""
    rng = np.random.default_rng(5)
    hs, ws = 6, 2 * k4a.QUAD_BLOCK + 5
    v = rng.uniform(-10, 100, (hs, ws)).astype(np.float32)
    v[1, 3] = np.nan
    valid = rng.random((hs, ws)) > 0.3
    valid[4] = False  # a row without a valid vertex
    n_blocks = k4a.n_quad_blocks(ws)
    assert n_blocks == 3
    extents = np.empty((2, hs, n_blocks + 1), np.float32)
    k4a.quad_extents(v, valid, extents)
    for j in range(hs):
        for blk in range(n_blocks + 1):
            cols = slice(0, ws) if blk == n_blocks else slice(blk * k4a.QUAD_BLOCK, (blk + 1) * k4a.QUAD_BLOCK + 1)
            vals = v[j, cols][valid[j, cols] & ~np.isnan(v[j, cols])]
            lo, hi = (vals.min(), vals.max()) if vals.size else (np.inf, -np.inf)
            assert extents[0, j, blk] == lo
            assert extents[1, j, blk] == hi


def test_vertices_write_the_extents_of_their_rows() -> None:
    """k4a_vertices' extents equal quad_extents of the vertices it wrote."""
    from tmrp_ros.core import Registration
    from tmrp_ros.core.backends import K4aBackend
    from tmrp_ros.core.synthetic import camera_pair, render_frame

    source, target, t = camera_pair((64, 48), (160, 120))
    reg = Registration(source, target, t, 'k4a')
    depth = render_frame(source).depth_mm
    depth[::7, ::5] = 0
    reg.register(depth)
    backend = reg.backend
    assert isinstance(backend, K4aBackend)
    expected = np.empty_like(backend.extents)
    k4a.quad_extents(backend.v, backend.valid, expected)
    np.testing.assert_array_equal(backend.extents, expected)
    assert np.isfinite(expected).mean() > 0.9
