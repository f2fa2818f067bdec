# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The z-buffer kernel's two drawing paths: the depth-only cell pass must equal the per-triangle path bit for bit, and
both must keep 1/Z to float32 rounding."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from tmrp_ros.core import CameraModel, Registration, RigidTransform
from tmrp_ros.core import synthetic as syn
from tmrp_ros.core.backends import MeshBackend, _finish_channel
from tmrp_ros.core.kernels import channel_stores, footprints, zbuffer, zbuffer_channels
from tmrp_ros.core.tmrp import band_rows_for


def _float32(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """The vertices as the kernels take them: rounded to float32 (the backend's round_vertices)."""
    return tuple(np.asarray(a, np.float32) for a in arrays)


def _zbuffer(
    u: np.ndarray, v: np.ndarray, z: np.ndarray, size: tuple[int, int], n_ch: int, ratio: float = 0.05
) -> np.ndarray:
    """The kernel's float32 metres, depth only (n_ch = 0: the block pass) or with n_ch channels (per-triangle path)."""
    u, v, z = _float32(u, v, z)
    height, width = size
    hs, ws = u.shape
    vals = np.ones((n_ch, hs, ws), np.float32)
    band_rows, threads = band_rows_for(height)
    band_izbuf = np.full((threads, band_rows, width), np.nan, np.float32)  # the kernel must clear it
    out = np.empty((height, width), np.float32)
    zbuffer.raster_zbuffer(
        u,
        v,
        z,
        vals,
        np.zeros(n_ch, np.bool_),
        ratio,
        band_rows,
        threads,
        band_izbuf,
        np.empty((n_ch, height, width), np.float32),
        np.empty((0, 0), np.uint16),
        out,
        *footprints.NO_FOOTPRINTS,
    )
    return out


@pytest.mark.parametrize('seed', range(6))
@pytest.mark.parametrize('pitch', [0.7, 3.0, 6.0, 13.0])
def test_cell_pass_equals_per_triangle_path_on_jittered_meshes(seed: int, pitch: float) -> None:
    """Random meshes (both windings, slivers, folds, invalid corners, the image border) at several cell sizes."""
    rng = np.random.default_rng(seed)
    height, width = 40, 64
    hs, ws = int(height / pitch) + 3, int(width / pitch) + 3  # the mesh overhangs the image on every side
    jj, ii = np.mgrid[0:hs, 0:ws].astype(np.float64)
    u = ii * pitch - 2.0 + rng.normal(0.0, 0.35 * pitch, (hs, ws))
    v = jj * pitch - 1.5 + rng.normal(0.0, 0.35 * pitch, (hs, ws))
    u = np.where(rng.random((hs, ws)) < 0.3, np.round(u), u)  # vertices on pixel centres
    v = np.where(rng.random((hs, ws)) < 0.3, np.round(v), v)
    z = 1.0 + 0.02 * rng.random((hs, ws))
    u[rng.random((hs, ws)) < 0.08] = np.nan
    v[np.isnan(u)] = np.nan
    depth_only = _zbuffer(u, v, z, (height, width), 0)
    with_channel = _zbuffer(u, v, z, (height, width), 1)
    assert np.isfinite(depth_only).mean() > 0.5
    np.testing.assert_array_equal(depth_only, with_channel)  # NaN where empty, on both


def _with_channels(
    kernel: object, u: np.ndarray, v: np.ndarray, z: np.ndarray, vals: np.ndarray, nearest: np.ndarray,
    size: tuple[int, int], ratio: float,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    u, v, z = _float32(u, v, z)
    height, width = size
    band_rows, threads = band_rows_for(height)
    band_izbuf = np.full((threads, band_rows, width), np.nan, np.float32)
    out = np.empty((height, width), np.float32)
    n_ch = vals.shape[0]
    chan_out = np.full((n_ch, height, width), 7.0, np.float32)
    no_mm = np.empty((0, 0), np.uint16)
    if kernel is zbuffer.raster_zbuffer:
        args = (u, v, z, vals, nearest, ratio, band_rows, threads, band_izbuf, chan_out, no_mm, out)
        kernel(*args, *footprints.NO_FOOTPRINTS)
        return out, chan_out
    band_q = np.full((threads, n_ch, band_rows, width), 7.0, np.float32)  # not cleared: only won pixels are read
    slots = np.stack([np.full(n_ch, channel_stores.OUT_FLOAT32), np.arange(n_ch)], axis=1)
    no_ints = (np.empty((0, 0, 0), np.uint16), np.empty((0, 0, 0), np.uint8))
    lanes = (u, v, z, vals, nearest, ratio, band_rows, threads, band_izbuf, band_q, slots, chan_out, *no_ints)
    zbuffer_channels.raster_zbuffer_channels(*lanes, no_mm, out, *footprints.NO_FOOTPRINTS)
    return out, chan_out


def _tied_mesh(
    rng: np.random.Generator, size: tuple[int, int], pitch: float, ratio: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A jittered mesh over the image and past its border: invalid corners, vertices on pixel centres, equal depths."""
    height, width = size
    hs, ws = int(height / pitch) + 3, int(width / pitch) + 3
    jj, ii = np.mgrid[0:hs, 0:ws].astype(np.float64)
    u = ii * pitch - 2.0 + rng.normal(0.0, 0.35 * pitch, (hs, ws))
    v = jj * pitch - 1.5 + rng.normal(0.0, 0.35 * pitch, (hs, ws))
    u = np.where(rng.random((hs, ws)) < 0.3, np.round(u), u)
    v = np.where(rng.random((hs, ws)) < 0.3, np.round(v), v)
    z = 1.0 + (2.0 if np.isinf(ratio) else 0.02) * rng.random((hs, ws))
    z[rng.random((hs, ws)) < 0.1] = 1.0  # equal depths: ties between overlapping triangles
    u[rng.random((hs, ws)) < 0.08] = np.nan
    v[np.isnan(u)] = np.nan
    return u, v, z


@pytest.mark.parametrize('seed', range(4))
@pytest.mark.parametrize('pitch', [0.7, 3.0, 13.0])
@pytest.mark.parametrize('ratio', [0.05, np.inf])
@pytest.mark.parametrize('size', [(40, 64), (10, 12)])
@pytest.mark.parametrize('linear_only', [False, True])
def test_block_pass_channels_equal_the_per_triangle_channel_path(
    seed: int, pitch: float, ratio: float, size: tuple[int, int], linear_only: bool
) -> None:
    """
    raster_zbuffer_channels (linear channels' c/Z planes in the block pass) gives the bits of raster_zbuffer's
    per-triangle channel path: ties, steep triangles (ratio inf with depths that vary a lot), cells larger than the
    block pass, invalid corners, the border, a target narrower than the lanes (cell by cell). Linear channels only,
    cells of at most NARROW_LANES columns take the narrow row passes, also at the right border (window clamped).
    A nearest channel of patches of one value: cells whose corners agree skip the vertex weights.
    """
    rng = np.random.default_rng(100 + seed)
    height, width = size
    u, v, z = _tied_mesh(rng, size, pitch, ratio)
    hs, ws = u.shape
    jj, ii = np.mgrid[0:hs, 0:ws].astype(np.float64)
    vals = rng.random((4, hs, ws)).astype(np.float32) * 1000
    vals[1] -= 500.0  # signed values: the c/Z plane crosses zero
    nearest = np.array([False, False, True, False] if seed % 2 else [False, True, False, True])
    # a label-like nearest channel: patches of one value (their cells take the one-value pass), borders between
    vals[2 if seed % 2 else 1] = ((ii // 4 + jj // 3) % 3 * 7.0).astype(np.float32)
    if linear_only:
        nearest[:] = False
    want_depth, want = _with_channels(zbuffer.raster_zbuffer, u, v, z, vals, nearest, (height, width), ratio)
    got_depth, got = _with_channels(
        zbuffer_channels.raster_zbuffer_channels, u, v, z, vals, nearest, (height, width), ratio
    )
    assert np.isfinite(want).mean() > (0.4 if width > 16 else 0.1)  # a 12-wide target: few, large cells
    np.testing.assert_array_equal(got_depth, want_depth)
    np.testing.assert_array_equal(got, want)  # NaN where empty, on both


@pytest.mark.parametrize('seed', range(3))
@pytest.mark.parametrize('pitch', [3.0, 6.0])
@pytest.mark.parametrize('ratio', [0.05, np.inf])
def test_one_linear_channel_equals_the_per_triangle_channel_path(seed: int, pitch: float, ratio: float) -> None:
    """One linear channel (IR) takes its own narrow rows (its slopes loaded once a cell): the per-triangle bits."""
    rng = np.random.default_rng(200 + seed)
    u, v, z = _tied_mesh(rng, (40, 64), pitch, ratio)
    vals = (rng.random((1, *u.shape)).astype(np.float32) - 0.5) * 1000
    nearest = np.zeros(1, np.bool_)
    want_depth, want = _with_channels(zbuffer.raster_zbuffer, u, v, z, vals, nearest, (40, 64), ratio)
    got_depth, got = _with_channels(zbuffer_channels.raster_zbuffer_channels, u, v, z, vals, nearest, (40, 64), ratio)
    assert np.isfinite(want).mean() > 0.4
    np.testing.assert_array_equal(got_depth, want_depth)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize('seed', range(3))
@pytest.mark.parametrize('pitch', [2.0, 3.0, 6.0])
@pytest.mark.parametrize('ratio', [0.05, np.inf])
@pytest.mark.parametrize('size', [(40, 64), (24, 21)])
@pytest.mark.parametrize(('flat', 'patch_cols'), [(False, 3), (True, 3), (False, 10**6)])
def test_one_nearest_channel_equals_the_per_triangle_channel_path(
    seed: int, pitch: float, ratio: float, size: tuple[int, int], flat: bool, patch_cols: int
) -> None:
    """
    One nearest channel (labels) takes its own rows: a cell of one value a triangle in 8-lane vectors where it is
    narrow, the vertex weights elsewhere, and a narrow cell with weights at the right border cell by cell. flat: every
    vertex at one depth, so that folded cells tie with their neighbours (the first writer keeps its label).
    patch_cols: patches as wide as the mesh, so that whole blocks of cells are one label (the depth-only set-up).
    """
    rng = np.random.default_rng(300 + seed)
    u, v, z = _tied_mesh(rng, size, pitch, ratio)
    if flat:
        z[:] = 1.0
    hs, ws = u.shape
    jj, ii = np.mgrid[0:hs, 0:ws].astype(np.float64)
    labels = ((ii // patch_cols + jj // 4) % 3 * 5.0).astype(np.float32)  # patches of one value, borders between
    labels[rng.random((hs, ws)) < (0.05 if patch_cols == 3 else 0.002)] = 11.0  # lone vertices: cells of two labels
    vals = labels[None]
    nearest = np.ones(1, np.bool_)
    want_depth, want = _with_channels(zbuffer.raster_zbuffer, u, v, z, vals, nearest, size, ratio)
    got_depth, got = _with_channels(zbuffer_channels.raster_zbuffer_channels, u, v, z, vals, nearest, size, ratio)
    assert np.isfinite(want).mean() > 0.3
    assert len(np.unique(want[np.isfinite(want)])) >= 2
    np.testing.assert_array_equal(got_depth, want_depth)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize('ratio', [0.05, np.inf])
def test_channels_are_stored_in_their_dtypes_as_the_float_planes_convert(ratio: float) -> None:
    """
    raster_zbuffer_channels' uint16 and uint8 outputs equal its float32 planes converted by the backend's
    _finish_channel (rounded half up, 0 where empty, below 0 or above the dtype's range), linear and nearest.
    """
    rng = np.random.default_rng(7)
    height, width, pitch = 40, 64, 3.0
    hs, ws = int(height / pitch) + 3, int(width / pitch) + 3
    jj, ii = np.mgrid[0:hs, 0:ws].astype(np.float64)
    u = ii * pitch - 2.0 + rng.normal(0.0, 1.0, (hs, ws))
    v = jj * pitch - 1.5 + rng.normal(0.0, 1.0, (hs, ws))
    z = 1.0 + 0.02 * rng.random((hs, ws))
    u[rng.random((hs, ws)) < 0.08] = np.nan
    v[np.isnan(u)] = np.nan
    vals = rng.uniform(-300.0, 70000.0, (4, hs, ws)).astype(np.float32)  # beyond both ends of uint16 ..
    vals[2:] = rng.uniform(-30.0, 300.0, (2, hs, ws))  # .. and of uint8
    vals[:, ::3] = np.round(vals[:, ::3]) + 0.5  # exact halves
    nearest = np.array([False, True, False, True])
    _, planes = _with_channels(zbuffer_channels.raster_zbuffer_channels, u, v, z, vals, nearest, (height, width), ratio)
    band_rows, threads = band_rows_for(height)
    slots = np.array([[channel_stores.OUT_UINT16, 0], [channel_stores.OUT_UINT16, 1],
                      [channel_stores.OUT_UINT8, 0], [channel_stores.OUT_UINT8, 1]])  # fmt: skip
    out_u16 = np.full((2, height, width), 7, np.uint16)
    out_u8 = np.full((2, height, width), 7, np.uint8)
    u, v, z = _float32(u, v, z)
    zbuffer_channels.raster_zbuffer_channels(
        u, v, z, vals, nearest, ratio, band_rows, threads, np.zeros((threads, band_rows, width), np.float32),
        np.empty((threads, 4, band_rows, width), np.float32), slots, np.empty((0, 0, 0), np.float32), out_u16,
        out_u8, np.empty((0, 0), np.uint16), np.empty((height, width), np.float32), *footprints.NO_FOOTPRINTS,
    )  # fmt: skip
    got = [out_u16[0], out_u16[1], out_u8[0], out_u8[1]]
    for c, dtype in enumerate([np.uint16, np.uint16, np.uint8, np.uint8]):
        want = _finish_channel(planes[c], np.dtype(dtype))
        assert 0 < (want == 0).mean() < 0.9
        np.testing.assert_array_equal(got[c], want)


@numba.njit(cache=False)
def _rounded(x: np.ndarray, out: np.ndarray) -> None:
    for k in range(x.shape[0]):
        out[k] = channel_stores._round_half_up(x[k])


def test_float32_rounding_has_the_bits_of_float64_rounding() -> None:
    """
    _divide_store's float32 round half up equals floor(float64(x) + 0.5) on every float32 the integer stores can
    keep: the halves and their float32 neighbours up to 70000, 0.49999997 (float32 x + 0.5 rounds it to 1.0), and
    random values and bit patterns; below 0 it gives at most 0, as the stores read it.
    """
    rng = np.random.default_rng(3)
    halves = (np.arange(-10, 70000, dtype=np.float64) + 0.5).astype(np.float32)
    x = np.concatenate([
        halves, np.nextafter(halves, np.float32(np.inf)), np.nextafter(halves, np.float32(-np.inf)),
        np.array([0.49999997, 0.50000006, 0.0, -0.0, 1e-30, -0.49999997, 65535.5, 255.5], np.float32),
        rng.uniform(-2.0, 70000.0, 200_000).astype(np.float32),
        rng.integers(0, 2**32, 200_000, dtype=np.uint64).astype(np.uint32).view(np.float32),
    ])  # fmt: skip
    x = x[np.isfinite(x) & (np.abs(x) < 2.0**23)]
    got = np.empty_like(x)
    _rounded(x, got)
    want = np.floor(x.astype(np.float64) + 0.5)
    keep = x >= 0.0
    np.testing.assert_array_equal(got[keep], want[keep])
    assert (got[~keep] <= 0.0).all()
    assert got[x == np.float32(0.49999997)][0] == 0.0


LENSES = {
    'none': (),
    'plumb_bob': (0.1, -0.05, 0.001, 0.002, 0.01),
    'rational_polynomial': (0.3, -0.1, 0.001, 0.002, 0.01, 0.2, -0.05, 0.02),
    'equidistant': (0.05, -0.01, 0.003, -0.0005),
}


@pytest.mark.parametrize('model', list(LENSES))
def test_vertices_are_the_target_projection_of_the_source_points(model: str) -> None:
    """The vertex pass (its vectorized rational loop and its general loop) equals CameraModel.project."""
    source = CameraModel(
        width=40, height=30, K=[[30.0, 0.0, 19.5], [0.0, 30.0, 14.5], [0.0, 0.0, 1.0]], D=LENSES['plumb_bob']
    )
    target = CameraModel(
        width=80,
        height=60,
        K=[[60.0, 0.0, 39.5], [0.0, 60.0, 29.5], [0.0, 0.0, 1.0]],
        D=LENSES[model],
        distortion_model='plumb_bob' if model == 'none' else model,
    )
    t = RigidTransform.from_rpy([0.05, -0.02, 0.01], [0.02, -0.03, 0.04])
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.5, 4.0, (30, 40)).astype(np.float32)
    depth[rng.random((30, 40)) < 0.1] = np.nan
    reg = Registration(source, target, t, 'zbuffer')
    reg.register(depth)
    d = depth.astype(np.float64)[..., None]
    points = (np.concatenate([source.ray_table * d, d], axis=2).reshape(-1, 3)) @ t.rotation.T + t.translation
    uv, valid = target.project(points)
    valid &= np.isfinite(depth.ravel())
    assert valid.mean() > 0.8
    mesh = reg.backend
    assert isinstance(mesh, MeshBackend)
    np.testing.assert_array_equal(np.isfinite(mesh.u.ravel()), valid)
    np.testing.assert_allclose(mesh.u.ravel()[valid], uv[valid, 0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(mesh.v.ravel()[valid], uv[valid, 1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(mesh.z.ravel()[valid], points[valid, 2], rtol=1e-15)


@pytest.mark.parametrize('pitch', [0.7, 5.0, 13.0])
@pytest.mark.parametrize('slope', [0.01, 0.05, 0.2])
def test_float32_steps_keep_a_plane_to_float32_rounding(pitch: float, slope: float) -> None:
    """
    Every pixel of a plane (1/Z affine in the image) within 2.5 float32 ulp of its exact depth, 1.5 for 99 %, on both paths.

    1/Z runs from 0.1 (past the right edge) up to about 0.1 + 92 * slope (bottom left), so a triangle's 1/Z step
    ranges from gentle to many times its value (steep, see STEEP_RATIO). The kernels take float32 vertices
    (kernels.setup32): a vertex's depth and its reciprocal are each rounded to float32, up to an ulp between them,
    and the float32 plane from them adds its rounding; measured: at most 1.8-2.1 ulp, 99 % within 1.3-1.5, 0.4 on
    average. (With float64 vertices and planes: at most 1.3 ulp; float32 planes taken at the image origin reached
    3.9, a plain float32 step from each row's first column 2-2.9.)
    """
    rng = np.random.default_rng(7)
    height, width = 40, 64
    hs, ws = int(height / pitch) + 4, int(width / pitch) + 4  # one cell of overhang on every side at least
    jj, ii = np.mgrid[0:hs, 0:ws].astype(np.float64)
    u = (ii - 1.0 + rng.uniform(-0.2, 0.2, (hs, ws))) * pitch  # jittered, never folded
    v = (jj - 1.0 + rng.uniform(-0.2, 0.2, (hs, ws))) * pitch
    # the kernels draw float32 vertices: on the plane themselves, so that the test measures the arithmetic only
    u, v = (a.astype(np.float32).astype(np.float64) for a in (u, v))

    def inv_z(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return 0.1 + slope * (width + 16.0 - x) + 0.3 * slope * y  # positive over the overhang too

    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    truth = 1.0 / inv_z(xx, yy)
    ulp = np.spacing(truth.astype(np.float32)).astype(np.float64)
    for n_ch in (0, 1):
        out = _zbuffer(u, v, 1.0 / inv_z(u, v), (height, width), n_ch, ratio=np.inf)
        assert np.isfinite(out).all()
        err_ulp = np.abs(out - truth) / ulp
        assert err_ulp.max() <= 2.5
        assert np.percentile(err_ulp, 99) <= 1.5
        assert err_ulp.mean() <= 0.5


@pytest.mark.parametrize(('source', 'target'), [((160, 144), (640, 360)), ((16, 12), (640, 360))])
def test_depth_is_the_same_with_and_without_channels(source: tuple[int, int], target: tuple[int, int]) -> None:
    """Small cells (the cell pass) and cells larger than its window (the per-triangle fallback) on the scene."""
    src, dst, t = syn.camera_pair(source, target)
    frame = syn.render_frame(src, t=0.3)
    reg = Registration(src, dst, t, 'zbuffer')
    alone = reg.register(frame.depth_mm).depth
    with_ir = reg.register(frame.depth_mm, {'ir': frame.ir}).depth
    assert (alone > 0).mean() > 0.4
    np.testing.assert_array_equal(alone, with_ir)


@pytest.mark.parametrize('method', ['zbuffer', 'splat', 'tmrp'])
def test_result_does_not_depend_on_the_thread_count(method: str) -> None:
    """Per-thread band buffers follow numba's thread count: built on one thread, run on all (and the reverse)."""
    src, dst, t = syn.camera_pair((160, 144), (640, 360))
    frame = syn.render_frame(src, t=0.3)
    threads = numba.get_num_threads()
    reg_all = Registration(src, dst, t, method)  # type: ignore[arg-type]
    both = reg_all.register(frame.depth_mm).depth
    try:
        numba.set_num_threads(1)
        reg_one = Registration(src, dst, t, method)  # type: ignore[arg-type]
        one = reg_one.register(frame.depth_mm).depth
        all_on_one = reg_all.register(frame.depth_mm).depth
    finally:
        numba.set_num_threads(threads)
    one_on_all = reg_one.register(frame.depth_mm).depth
    assert (both > 0).mean() > 0.05  # the splat fills ~9 %, the z-buffer and tmrp ~75 %
    for depth in (one, all_on_one, one_on_all):
        np.testing.assert_array_equal(both, depth)


@pytest.mark.parametrize('span', [1, 2])
def test_block_ranges_are_the_min_and_max_of_each_blocks_valid_rows(span: int) -> None:
    """Each block's target row range: min and max over its vertices' valid v (inf / -inf when none), as numpy says."""
    from tmrp_ros.core.kernels._edges import BLOCK, _block_ranges

    rng = np.random.default_rng(11)
    for hs, ws in ((1, 1), (2, 2), (3, 17), (7, 16), (9, 33), (12, 50), (5, 95)):
        v = rng.normal(100.0, 40.0, (hs, ws))
        v[rng.random(v.shape) < 0.3] = np.nan
        if hs > 3:
            v[:, : BLOCK + 1] = np.nan  # the first block has no valid vertex
        n_rows, n_cells = hs - span + 1, ws - span + 1
        if n_rows < 0 or n_cells < 1:
            continue
        lo, hi = _block_ranges(v, span)
        n_blocks = (n_cells + BLOCK - 1) // BLOCK
        assert lo.shape == hi.shape == (n_rows, n_blocks)
        for j in range(n_rows):
            for blk in range(n_blocks):
                window = v[j : j + span, blk * BLOCK : min(ws, (blk + 1) * BLOCK + span - 1)]
                ok = window[np.isfinite(window)]
                assert lo[j, blk] == (ok.min() if ok.size else np.inf), (hs, ws, j, blk)
                assert hi[j, blk] == (ok.max() if ok.size else -np.inf), (hs, ws, j, blk)
