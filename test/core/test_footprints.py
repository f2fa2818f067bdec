# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Edge completion (kernels.footprints): every valid sample owns its footprint, the mesh's surfaces stay as they were."""

from __future__ import annotations

import cv2
import numba
import numpy as np
import pytest

from tmrp_ros.core import CameraModel, InputError, Registration, RigidTransform
from tmrp_ros.core import synthetic as syn
from tmrp_ros.core.kernels import footprints


def _cam(width: int, height: int, f: float, scale: int = 1) -> CameraModel:
    """A pinhole camera; scale > 1 is the same view with scale x scale pixels per pixel (centres at integers)."""
    return CameraModel(
        width=width * scale,
        height=height * scale,
        K=[[f * scale, 0.0, (width * scale - 1) / 2], [0.0, f * scale, (height * scale - 1) / 2], [0.0, 0.0, 1.0]],
    )


def _noisy(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """uint16 depth in which nearly every pixel is a discontinuity, 30 % invalid, with lone samples."""
    depth = rng.integers(500, 4000, size=shape).astype(np.uint16)
    depth[rng.random(shape) < 0.3] = 0
    return depth


def test_identity_returns_any_depth_image_unchanged() -> None:
    """Noise, lone samples and gaps: uint16 bit for bit, float32 to the mesh's float32 1/Z, channels exactly."""
    cam = _cam(40, 30, 35.0)
    rng = np.random.default_rng(3)
    depth_mm = _noisy(rng, (30, 40))
    depth_mm[10, 10] = 1500  # a lone sample
    depth_mm[9:12, 9:12][depth_mm[9:12, 9:12] != 1500] = 0
    ir = rng.integers(1, 60000, size=(30, 40)).astype(np.uint16)
    labels = rng.integers(1, 255, size=(30, 40)).astype(np.uint8)
    reg = Registration(cam, cam, RigidTransform.identity(), channel_interpolation={'labels': 'nearest'})
    res = reg.register(depth_mm, {'ir': ir, 'labels': labels})
    np.testing.assert_array_equal(res.depth, depth_mm)
    valid = depth_mm > 0
    np.testing.assert_array_equal(res.channels['ir'][valid], ir[valid])
    np.testing.assert_array_equal(res.channels['labels'][valid], labels[valid])
    assert (res.channels['ir'][~valid] == 0).all()
    depth_m = np.where(valid, depth_mm * np.float32(0.001), np.nan).astype(np.float32)
    out = reg.register(depth_m).depth
    np.testing.assert_array_equal(np.isnan(out), ~valid)
    np.testing.assert_allclose(out[valid], depth_m[valid], rtol=1.2e-7, atol=0)
    mesh = Registration(cam, cam, RigidTransform.identity(), edge_completion=False).register(depth_m).depth
    footprint_only = valid & np.isnan(mesh)
    assert footprint_only.sum() > 300  # the guard rejects most cells of noise: the mesh alone loses these
    np.testing.assert_array_equal(out[footprint_only], depth_m[footprint_only])  # a footprint writes the sample


def test_a_lone_sample_draws_its_footprint() -> None:
    """One valid sample, 4x upsampled, same view: exactly its 4x4 target pixels take its depth and channel."""
    src = _cam(12, 10, 20.0)
    dst = _cam(12, 10, 20.0, scale=4)
    depth = np.zeros((10, 12), np.uint16)
    depth[4, 7] = 1234
    ir = np.full((10, 12), 99, np.uint16)
    res = Registration(src, dst, RigidTransform.identity()).register(depth, {'ir': ir})
    want = np.zeros((40, 48), np.uint16)
    want[16:20, 28:32] = 1234
    np.testing.assert_array_equal(res.depth, want)
    np.testing.assert_array_equal(res.channels['ir'] > 0, want > 0)
    mesh = Registration(src, dst, RigidTransform.identity(), edge_completion=False).register(depth).depth
    assert (mesh == 0).all()


def test_a_cable_one_sample_wide_is_drawn_over_the_background() -> None:
    """A vertical cable (1 m) one source pixel wide in front of a wall (2 m): its footprint column, 4 px wide."""
    src = _cam(16, 12, 20.0)
    dst = _cam(16, 12, 20.0, scale=4)
    depth = np.full((12, 16), 2000, np.uint16)
    depth[:, 6] = 1000
    out = Registration(src, dst, RigidTransform.identity()).register(depth).depth
    np.testing.assert_array_equal(out[:, 24:28], 1000)
    np.testing.assert_array_equal(out[:, :24], 2000)  # the wall up to the cable, its own half pixel included
    np.testing.assert_array_equal(out[:, 28:], 2000)
    mesh = Registration(src, dst, RigidTransform.identity(), edge_completion=False).register(depth).depth
    assert not (mesh == 1000).any()  # the mesh alone loses the cable: every cell spans it and the wall
    assert (mesh[:, 22:30] == 0).all()


def test_a_larger_target_keeps_the_border_footprints() -> None:
    """A plane seen 4x upsampled: the output covers the whole source raster, border half pixels included."""
    src = _cam(20, 15, 25.0)
    dst = _cam(20, 15, 25.0, scale=4)
    depth = np.full((15, 20), 1.5, np.float32)
    out = Registration(src, dst, RigidTransform.identity()).register(depth).depth
    np.testing.assert_array_equal(out, np.float32(1.5))
    mesh = Registration(src, dst, RigidTransform.identity(), edge_completion=False).register(depth).depth
    assert np.isnan(mesh[:, :2]).all() and np.isnan(mesh[:2, :]).all()  # noqa: PT018 - the half pixel ring
    # larger in size too: a wider target around the same view, the source's footprint and nothing beyond
    wide = CameraModel(width=100, height=80, K=np.array([[100.0, 0, 49.5], [0, 100.0, 39.5], [0, 0, 1]]))
    out = Registration(src, wide, RigidTransform.identity()).register(depth).depth
    filled = np.isfinite(out)
    assert filled[10:70, 10:90].all()  # rows 10..69, columns 10..89: the source's 20 x 15 pixels, 4 x 4 each
    assert filled.sum() == 80 * 60


@pytest.fixture(scope='module')
def scene() -> tuple[Registration, Registration, syn.SyntheticFrame]:
    source, target, t = syn.camera_pair((160, 144), (640, 360))
    frame = syn.render_frame(source, target, t, t=0.7)
    kw = {'channel_interpolation': {'labels': 'nearest'}}
    with_edges = Registration(source, target, t, **kw)  # type: ignore[arg-type]
    mesh = Registration(source, target, t, edge_completion=False, **kw)  # type: ignore[arg-type]
    return with_edges, mesh, frame


@pytest.mark.parametrize('dtype', ['mm', 'm'])
@pytest.mark.parametrize('channels', ['none', 'ir', 'ir+labels'])
def test_surfaces_the_mesh_drew_are_unchanged(
    scene: tuple[Registration, Registration, syn.SyntheticFrame], dtype: str, channels: str
) -> None:
    """Every pixel the mesh drew keeps its depth and channels unless a footprint nearer by the ratio covers it."""
    with_edges, mesh, frame = scene
    depth = frame.depth_mm if dtype == 'mm' else frame.depth_m
    sets: dict[str, dict[str, np.ndarray]] = {
        'none': {},
        'ir': {'ir': frame.ir},
        'ir+labels': {'ir': frame.ir, 'labels': frame.labels},
    }
    chans = sets[channels]
    got = with_edges.register(depth, chans)
    want = mesh.register(depth, chans)
    z_got = got.depth.astype(np.float64) * (0.001 if dtype == 'mm' else 1.0)
    z_want = want.depth.astype(np.float64) * (0.001 if dtype == 'mm' else 1.0)
    drawn = want.valid
    same = drawn & (got.depth == want.depth)
    nearer = drawn & (z_want > z_got * (1.0 + with_edges.discontinuity_ratio))
    np.testing.assert_array_equal(same | nearer, drawn)
    assert nearer.sum() < 0.02 * drawn.sum()  # foreground footprints over the background they hide
    added = got.valid & ~drawn
    assert added.sum() > 0.005 * drawn.sum()
    for name in chans:
        np.testing.assert_array_equal(got.channels[name][same], want.channels[name][same])
        assert set(np.unique(got.channels[name][added])) <= set(np.unique(chans[name]))  # the samples' own values


def test_edges_complete_the_silhouettes_and_shadows_stay_empty(
    scene: tuple[Registration, Registration, syn.SyntheticFrame],
) -> None:
    """Pixels near silhouettes fill (right surface); shadows beyond a source pixel of the edge stay empty."""
    with_edges, mesh, frame = scene
    assert frame.truth is not None
    truth = frame.truth
    got = with_edges.register(frame.depth_m).depth
    want = mesh.register(frame.depth_m).depth
    meas = truth.measurable
    tol = np.maximum(0.02, 0.02 * truth.depth_m)
    right_got = np.isfinite(got) & (np.abs(got - truth.depth_m) <= tol)
    right_want = np.isfinite(want) & (np.abs(want - truth.depth_m) <= tol)
    assert right_got[meas].mean() > right_want[meas].mean() + 0.002
    # the occlusion shadows beyond the footprints: more than 2 target px (0.8 source px here) from what is measurable
    far = cv2.distanceTransform((~meas).astype(np.uint8), cv2.DIST_L2, 5) > 2.0
    shadow = truth.occluded & far
    assert shadow.sum() > 50
    assert np.isnan(got[shadow]).all()


def test_the_result_does_not_depend_on_the_thread_count(
    scene: tuple[Registration, Registration, syn.SyntheticFrame],
) -> None:
    """Bands own their footprints' pixels; within a band the samples come in source raster order."""
    with_edges, _, frame = scene
    threads = numba.get_num_threads()
    want = with_edges.register(frame.depth_mm, {'ir': frame.ir})
    try:
        numba.set_num_threads(1)
        got = with_edges.register(frame.depth_mm, {'ir': frame.ir})
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(got.depth, want.depth)
    np.testing.assert_array_equal(got.channels['ir'], want.channels['ir'])


def test_boundary_samples_are_the_valid_samples_outside_full_cells() -> None:
    """The kernel's boundary set equals a numpy statement of the rule on a jittered raster with gaps and jumps."""
    rng = np.random.default_rng(5)
    z = 1.0 + 0.01 * rng.random((30, 41))
    z[5:9, 10:20] = 2.0  # a jump
    z[rng.random(z.shape) < 0.05] = np.nan
    ratio = 0.05
    corners = np.stack([z[:-1, :-1], z[:-1, 1:], z[1:, :-1], z[1:, 1:]])
    with np.errstate(invalid='ignore'):
        full = np.isfinite(corners).all(0) & (corners.max(0) - corners.min(0) <= ratio * corners.min(0))
    inner = np.zeros(z.shape, bool)
    inner[1:-1, 1:-1] = full[:-1, :-1] & full[:-1, 1:] & full[1:, :-1] & full[1:, 1:]
    want = np.flatnonzero(np.isfinite(z) & ~inner)
    for n_chunks in (1, 2, 3, 8, 29, 30, 40):  # chunks of rows done in parallel: one row each, and more than rows
        samples = np.full(z.size, -1, np.int64)
        n = footprints.boundary_samples(z, ratio, np.empty((n_chunks, 3, 41), np.uint8), samples)
        np.testing.assert_array_equal(samples[:n], want, err_msg=f'{n_chunks} chunks')


def test_edge_completion_must_be_a_bool() -> None:
    cam = _cam(8, 6, 10.0)
    with pytest.raises(InputError, match='edge_completion must be True or False'):
        Registration(cam, cam, RigidTransform.identity(), edge_completion='yes')  # type: ignore[arg-type]
