# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The RGB guide (core.guide, kernels.guide): colour decides the side near registered edges, nothing else moves."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from tmrp_ros.core import CameraModel, InputError, Registration, RigidTransform
from tmrp_ros.core import synthetic as syn
from tmrp_ros.evaluate import metrics
from tmrp_ros.evaluate.scenes import SCENES

FG, BG = (40, 70, 160), (200, 190, 170)


def _cams(scale: int = 4) -> tuple[CameraModel, CameraModel]:
    src = CameraModel(width=16, height=12, K=np.array([[20.0, 0, 7.5], [0, 20.0, 5.5], [0, 0, 1]], float))
    c = (16 * scale - 1) / 2, (12 * scale - 1) / 2
    k = np.array([[20.0 * scale, 0, c[0]], [0, 20.0 * scale, c[1]], [0, 0, 1]], float)
    dst = CameraModel(width=16 * scale, height=12 * scale, K=k)
    return src, dst


def _edge_frame(true_edge_px: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box (1 m, columns 0..5 of the source) before a wall (2 m); the RGB's edge at target column true_edge_px."""
    depth = np.full((12, 16), 2000, np.uint16)
    depth[:, :6] = 1000
    rgb = np.empty((48, 64, 3), np.uint8)
    rgb[:] = BG
    rgb[:, :true_edge_px] = FG
    ir = np.where(depth == 1000, 900, 100).astype(np.uint16)
    return depth, rgb, ir


@pytest.mark.parametrize('true_edge_px', [22, 23, 25, 26])
def test_the_colour_edge_moves_the_silhouette_within_half_a_source_pixel(true_edge_px: int) -> None:
    """Unguided, the box ends half-way between samples 5 and 6 (target column 24); guided, where the RGB's does."""
    src, dst = _cams()
    depth, rgb, ir = _edge_frame(true_edge_px)
    reg = Registration(src, dst, RigidTransform.identity())
    plain = reg.register(depth, {'ir': ir})
    np.testing.assert_array_equal(plain.depth[:, :24], 1000)
    np.testing.assert_array_equal(plain.depth[:, 24:], 2000)
    got = reg.register(depth, {'ir': ir}, guide=rgb)
    np.testing.assert_array_equal(got.depth[:, :true_edge_px], 1000)
    np.testing.assert_array_equal(got.depth[:, true_edge_px:], 2000)
    np.testing.assert_array_equal(got.channels['ir'], np.where(got.depth == 1000, 900, 100))  # with the depth
    mono = reg.register(depth, {'ir': ir}, guide=rgb[..., 1].copy())  # mono8: the green channel differs too
    np.testing.assert_array_equal(mono.depth, got.depth)


def test_the_guide_moves_nothing_beyond_its_zone_and_same_colours_change_nothing() -> None:
    """A colour edge 1.5 source pixels off moves the silhouette by the zone only; 3.5 off (texture) moves nothing."""
    src, dst = _cams()
    reg = Registration(src, dst, RigidTransform.identity())
    depth, rgb, _ = _edge_frame(18)
    plain = reg.register(depth).depth
    got = reg.register(depth, guide=rgb).depth
    first = 23 - 3  # the zone: 0.5 source pixels (4 target px each) + 1 px from the front edge at column 23
    np.testing.assert_array_equal(got[:, :first], plain[:, :first])
    np.testing.assert_array_equal(got[:, 24:], plain[:, 24:])
    assert (got[:, first:24] == 2000).all()  # the zone took the colour's side
    depth, rgb, _ = _edge_frame(10)  # near its edge the box looks like the wall: the colours do not decide
    np.testing.assert_array_equal(reg.register(depth, guide=rgb).depth, plain)
    flat = np.full((48, 64, 3), 128, np.uint8)
    np.testing.assert_array_equal(reg.register(depth, guide=flat).depth, plain)


def test_an_occlusion_shadow_is_not_filled_by_colour() -> None:
    """Empty pixels that show the background's colour may be its shadow: the guide never fills them with it."""
    src, dst = _cams()
    depth = np.full((12, 16), 2000, np.uint16)
    depth[:, 6:8] = 0  # invalid samples: a shadow / a gap in the depth image, seen as wall by the RGB camera
    rgb = np.full((48, 64, 3), BG, np.uint8)
    rgb[:, 30:33] = (10, 10, 10)  # and a dark stripe inside it
    reg = Registration(src, dst, RigidTransform.identity())
    plain = reg.register(depth).depth
    np.testing.assert_array_equal(reg.register(depth, guide=rgb).depth, plain)


def test_guide_result_does_not_depend_on_the_thread_count() -> None:
    source, target, t = syn.camera_pair((160, 144), (640, 360), distorted=False)
    scene = SCENES['person']
    frame = syn.render_frame(source, target, t, scene=scene.caster)
    assert frame.truth is not None
    rgb = scene.rgb(frame.truth.material, frame.truth.depth_m)
    reg = Registration(source, target, t)
    want = reg.register(frame.depth_mm, guide=rgb).depth
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        got = reg.register(frame.depth_mm, guide=rgb).depth
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize('name', ['person', 'objects'])
def test_on_a_ray_cast_scene_the_guide_fixes_the_band(name: str) -> None:
    """Small size: guided edge band much closer to the truth; nothing moves outside it; same colours: no worse."""
    source, target, t = syn.camera_pair((160, 144), (640, 360), distorted=False)
    scene = SCENES[name]
    frame = syn.render_frame(source, target, t, scene=scene.caster)
    truth = frame.truth
    assert truth is not None
    rgb = scene.rgb(truth.material, truth.depth_m)
    band = metrics.band_of(source, target, t, frame.depth_m)
    meas = metrics.measurable(truth, (160, 144))
    reg = Registration(source, target, t)
    plain = reg.register(frame.depth_m).depth
    guided = reg.register(frame.depth_m, guide=rgb).depth
    q0 = metrics.quality(plain, truth, band, meas)
    q1 = metrics.quality(guided, truth, band, meas)
    assert q1.band_right > q0.band_right + 0.015
    assert q1.band_wrong < 0.6 * q0.band_wrong
    moved = ~((guided == plain) | (np.isnan(guided) & np.isnan(plain)))
    assert moved.sum() > 100
    assert not (moved & ~band).any()
    flat = SCENES['person_same_colour'].rgb(truth.material, truth.depth_m)  # every material alike (but shading)
    q2 = metrics.quality(reg.register(frame.depth_m, guide=flat).depth, truth, band, meas)
    assert q2.band_right >= q0.band_right - 0.001
    assert q2.band_wrong <= q0.band_wrong + 0.001


def test_a_bad_guide_is_refused_with_its_reason() -> None:
    src, dst = _cams()
    reg = Registration(src, dst, RigidTransform.identity())
    depth = np.full((12, 16), 1000, np.uint16)
    with pytest.raises(InputError, match='uint8'):
        reg.register(depth, guide=np.zeros((48, 64, 3), np.float32))
    with pytest.raises(InputError, match=r'expects \(48, 64, 3\)'):
        reg.register(depth, guide=np.zeros((12, 16, 3), np.uint8))
    with pytest.raises(InputError, match='numpy array'):
        reg.register(depth, guide=[[1]])  # type: ignore[arg-type]
    splat = Registration(src, dst, RigidTransform.identity(), 'splat')
    with pytest.raises(InputError, match='method zbuffer'):
        splat.register(depth, guide=np.zeros((48, 64, 3), np.uint8))
