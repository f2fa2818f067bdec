# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Registration: identity, planes, valid gaps, the paper's challenges (A)-(D) on ray-cast scenes, inputs."""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest

from tmrp_ros.core import CameraModel, InputError, Method, Registration, RigidTransform
from tmrp_ros.core import synthetic as syn

METHODS: tuple[Method, ...] = ('zbuffer', 'tmrp', 'splat')


def _erode(mask: np.ndarray, px: int) -> np.ndarray:
    return cv2.erode(mask.astype(np.uint8), np.ones((2 * px + 1, 2 * px + 1), np.uint8)).astype(bool)


def _gt(frame: syn.SyntheticFrame) -> syn.GroundTruth:
    assert frame.truth is not None
    return frame.truth


def _interior(frame: syn.SyntheticFrame, materials: tuple[int, ...], px: int = 3) -> np.ndarray:
    """Measurable target pixels at least px pixels inside the region of one of these materials."""
    out = np.zeros(_gt(frame).measurable.shape, bool)
    for mat in materials:
        out |= _erode(_gt(frame).measurable & (_gt(frame).material == mat), px)
    return out


SURFACES = (syn.WALL, syn.FLOOR, syn.SPHERE, syn.BOARD, syn.POLE)


@functools.cache
def _scene() -> tuple[CameraModel, CameraModel, RigidTransform, syn.SyntheticFrame]:
    source, target, t = syn.camera_pair((160, 144), (640, 360))
    return source, target, t, syn.render_frame(source, target, t, t=0.7)


@functools.cache
def _registered(method: Method) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    source, target, t, frame = _scene()
    reg = Registration(source, target, t, method, channel_interpolation={'labels': 'nearest'})
    res = reg.register(frame.depth_m, {'ir': frame.ir, 'labels': frame.labels})
    return res.depth, res.channels


@pytest.mark.parametrize('method', METHODS)
def test_identity_returns_the_input(method: Method) -> None:
    """Same camera, identity transform: every valid pixel comes back unchanged, uint16 and float32."""
    cam = CameraModel(width=40, height=30, K=[[35.0, 0.0, 19.5], [0.0, 35.0, 14.5], [0.0, 0.0, 1.0]])
    rng = np.random.default_rng(1)
    depth_mm = rng.integers(500, 4000, size=(30, 40)).astype(np.uint16)
    depth_mm[5:9, 10:14] = 0
    reg = Registration(cam, cam, RigidTransform.identity(), method, discontinuity_ratio=np.inf)
    out = reg.register(depth_mm).depth
    assert out.dtype == np.uint16
    np.testing.assert_array_equal(out[depth_mm > 0], depth_mm[depth_mm > 0])
    depth_m = (depth_mm * np.float32(0.001)).astype(np.float32)
    depth_m[depth_mm == 0] = np.nan
    out_m = reg.register(depth_m).depth
    assert out_m.dtype == np.float32
    np.testing.assert_allclose(out_m[depth_mm > 0], depth_m[depth_mm > 0], rtol=2e-7)
    labels = rng.integers(0, 255, size=(30, 40)).astype(np.uint8)
    ir = rng.integers(0, 60000, size=(30, 40)).astype(np.uint16)
    ch = reg.register(depth_mm, {'labels': labels, 'ir': ir}).channels
    np.testing.assert_array_equal(ch['labels'][depth_mm > 0], labels[depth_mm > 0])
    np.testing.assert_array_equal(ch['ir'][depth_mm > 0], ir[depth_mm > 0])


def _plane_depth(cam: CameraModel, t_world_cam: RigidTransform, normal: np.ndarray, offset: float) -> np.ndarray:
    """Z in camera cam of the plane normal . p = offset (world frame), by ray casting through its ray table."""
    rays = np.concatenate([cam.ray_table, np.ones((cam.height, cam.width, 1))], axis=2)
    d_w = rays @ t_world_cam.rotation.T
    s = (offset - normal @ t_world_cam.translation) / (d_w @ normal)
    return np.where(s > 0, s, np.nan)


@pytest.mark.parametrize(('distorted', 'rtol', 'rtol_edge'), [(False, 1e-6, 1e-6), (True, 1e-4, 5e-4)])
def test_zbuffer_reproduces_a_slanted_plane(distorted: bool, rtol: float, rtol_edge: float) -> None:
    """
    A slanted plane: registered Z equals the target's ray-cast Z, to the border samples' footprints.

    With pinhole lenses 1/Z is affine in the image, so the result is exact up to the float32 input, footprints
    included (they extend the plane); with the Kinect's lenses the triangles are flat only to first order, within
    1e-4, and the footprints' half pixel beyond the border samples (a plane fitted to their corners) within 5e-4.
    """
    source, target, t = syn.camera_pair((80, 72), (320, 180), distorted=distorted)
    normal = np.array([0.3, -0.2, -1.0])
    normal /= np.linalg.norm(normal)
    offset = float(normal @ [0, 0, 2.0])
    depth = _plane_depth(source, RigidTransform.identity(), normal, offset).astype(np.float32)
    truth = _plane_depth(target, t.inverse(), normal, offset)
    mesh = Registration(source, target, t, 'zbuffer', edge_completion=False).register(depth).depth
    out = Registration(source, target, t, 'zbuffer').register(depth).depth
    drawn = np.isfinite(mesh)
    np.testing.assert_array_equal(out[drawn], mesh[drawn])
    both = drawn & np.isfinite(truth)
    assert both.sum() > 0.5 * np.isfinite(truth).sum()  # the colour lens sees wider than the depth lens
    np.testing.assert_allclose(out[both], truth[both], rtol=rtol)
    edge = np.isfinite(out) & ~drawn
    assert edge.sum() > 2 * (source.width + source.height)  # a ring of footprints around the mesh
    assert np.isfinite(truth[edge]).all()
    np.testing.assert_allclose(out[edge], truth[edge], rtol=rtol_edge)


def test_tmrp_reproduces_a_fronto_parallel_plane_exactly() -> None:
    """TMRP interpolates Z affinely (the paper's method), exact for a plane parallel to the target image."""
    source, target, _ = syn.camera_pair((80, 72), (320, 180), distorted=False)
    t = RigidTransform(rotation=np.eye(3), translation=[0.03, -0.01, 0.0])
    depth = np.full((72, 80), 1.5, np.float32)
    out = Registration(source, target, t, 'tmrp').register(depth).depth
    assert np.isfinite(out).mean() > 0.5
    np.testing.assert_allclose(out[np.isfinite(out)], 1.5, rtol=1e-7)


@pytest.mark.parametrize('method', ['zbuffer', 'tmrp'])
def test_invalid_source_pixels_leave_valid_gaps(method: str) -> None:
    """(A): the no-return patch stays empty; an invalid block in the depth image stays a hole."""
    _, _, _, frame = _scene()
    depth, _ = _registered(method)
    patch = _erode(_gt(frame).material == syn.NO_RETURN, 3)
    assert patch.sum() > 100
    assert np.isnan(depth[patch]).all()


@pytest.mark.parametrize('method', ['zbuffer', 'tmrp'])
def test_no_false_gaps_inside_surfaces(method: str) -> None:
    """(B): every measurable pixel inside the wall, floor, sphere and board is filled, with the right depth."""
    _, _, _, frame = _scene()
    depth, _ = _registered(method)
    inner = _interior(frame, (syn.WALL, syn.FLOOR, syn.SPHERE, syn.BOARD))
    filled = np.isfinite(depth[inner])
    assert filled.mean() > 0.9995
    truth = _gt(frame).depth_m[inner][filled]
    assert np.mean(np.abs(depth[inner][filled] - truth) < 0.01 * truth) > 0.9995


@pytest.mark.parametrize('method', ['zbuffer', 'tmrp'])
def test_no_background_between_foreground_pixels(method: str) -> None:
    """(C), (D): inside the sphere, the board and the thin pole, the output is foreground depth, not background."""
    _, _, _, frame = _scene()
    depth, _ = _registered(method)
    # TMRP has no discontinuity test: its min filter cannot stop rubber sheets next to a 3-pixel pole
    expected = {syn.SPHERE: 0.999, syn.BOARD: 0.999, syn.POLE: 0.999 if method == 'zbuffer' else 0.9}
    for mat, share in expected.items():
        fg = _interior(frame, (mat,))
        assert fg.sum() > 100
        truth = _gt(frame).depth_m[fg]
        got = depth[fg]
        ok = np.isfinite(got) & (np.abs(got - truth) < 0.01 * truth)
        assert ok.mean() >= share, (mat, ok.mean())


def test_zbuffer_leaves_occlusion_shadows_empty() -> None:
    """Pixels the target sees but the source cannot (shadows) stay empty with zbuffer, not rubber sheets."""
    _, _, _, frame = _scene()
    depth, _ = _registered('zbuffer')
    shadow = _erode(_gt(frame).occluded, 2)
    assert shadow.sum() > 50
    assert np.isnan(depth[shadow]).mean() > 0.99
    tmrp_depth, _ = _registered('tmrp')
    assert np.isfinite(tmrp_depth[shadow]).mean() > 0.5  # the paper's method fills them (no discontinuity test)


def test_hole_in_the_board_shows_the_background() -> None:
    """The round hole keeps the wall's depth: the board's triangles do not span it."""
    _, _, _, frame = _scene()
    depth, _ = _registered('zbuffer')
    # pixels that see the wall, surrounded by board pixels within 12 px: the hole
    board = _gt(frame).material == syn.BOARD
    near_board = cv2.dilate(board.astype(np.uint8), np.ones((25, 25), np.uint8)).astype(bool)
    hole = _erode(_gt(frame).measurable & (_gt(frame).material == syn.WALL) & near_board, 2)
    hole &= _erode(near_board, 12)
    assert hole.sum() > 20
    np.testing.assert_allclose(depth[hole], _gt(frame).depth_m[hole], rtol=0.01)


def test_channels_follow_the_depth() -> None:
    """IR is interpolated where depth is; labels (nearest) stay input labels and match the ground truth."""
    _, _, _, frame = _scene()
    depth, ch = _registered('zbuffer')
    assert ch['ir'].dtype == np.uint16
    assert ch['labels'].dtype == np.uint8
    np.testing.assert_array_equal(ch['ir'] > 0, np.isfinite(depth) & (ch['ir'] > 0))
    assert set(np.unique(ch['labels'])) <= set(np.unique(frame.labels))
    inner = _interior(frame, SURFACES)
    assert np.mean(ch['labels'][inner] == _gt(frame).material[inner]) > 0.9995
    assert (ch['labels'][~np.isfinite(depth)] == 0).all()


def test_splat_matches_a_direct_implementation() -> None:
    """The baseline is depth_image_proc's rule: round to the nearest pixel, keep the smallest target Z."""
    source, target, t, frame = _scene()
    out = Registration(source, target, t, 'splat').register(frame.depth_mm).depth
    rays = source.ray_table
    d = frame.depth_mm.astype(float) / 1000.0
    ok = (frame.depth_mm > 0) & np.isfinite(rays[..., 0])
    pts = np.column_stack([rays[ok] * d[ok, None], d[ok]])
    pt = t.apply(pts)
    uv, valid = target.project(pt)
    px = np.floor(uv + 0.5)
    inside = valid & (px[:, 0] >= 0) & (px[:, 0] < target.width) & (px[:, 1] >= 0) & (px[:, 1] < target.height)
    ref = np.full((target.height, target.width), np.inf)
    np.minimum.at(ref, (px[inside, 1].astype(int), px[inside, 0].astype(int)), pt[inside, 2])
    ref_mm = np.where(np.isfinite(ref), np.floor(ref * 1000 + 0.5), 0)
    assert np.abs(out.astype(float) - ref_mm).max() <= 1  # float32 z-buffer rounding
    assert np.array_equal(out > 0, ref_mm > 0)


def test_mesh_fills_what_splatting_leaves_empty() -> None:
    """At 4x upsampling the splat leaves most pixels empty, the meshes fill them (the issue of issue #265)."""
    _, _, _, frame = _scene()
    inner = _interior(frame, SURFACES)
    cover = {m: np.isfinite(_registered(m)[0][inner]).mean() for m in METHODS}
    assert cover['splat'] < 0.2
    assert cover['zbuffer'] > 0.999
    assert cover['tmrp'] > 0.999


def test_big_endian_and_strided_input() -> None:
    """Non-native byte order and non-contiguous views are converted, not misread."""
    source, target, t, frame = _scene()
    reg = Registration(source, target, t)
    ref = reg.register(frame.depth_mm).depth
    np.testing.assert_array_equal(reg.register(frame.depth_mm.astype('>u2')).depth, ref)
    wide = np.zeros((source.height, source.width * 2), np.uint16)
    wide[:, ::2] = frame.depth_mm
    np.testing.assert_array_equal(reg.register(wide[:, ::2]).depth, ref)


def test_bad_frames_are_refused_with_clear_errors() -> None:
    """Wrong shape, dtype, type or channel raise InputError naming the values."""
    source, target, t, frame = _scene()
    reg = Registration(source, target, t)
    with pytest.raises(InputError, match=r'\(144, 160\)'):
        reg.register(np.zeros((10, 10), np.uint16))
    with pytest.raises(InputError, match='uint16 millimetres or float32'):
        reg.register(np.zeros((144, 160), np.int32))
    with pytest.raises(InputError, match='numpy array'):
        reg.register([[1, 2]])  # type: ignore[arg-type]
    with pytest.raises(InputError, match="channel 'ir'"):
        reg.register(frame.depth_mm, {'ir': np.zeros((3, 3), np.uint16)})
    with pytest.raises(InputError, match="channel 'x'"):
        reg.register(frame.depth_mm, {'x': np.zeros((144, 160), np.bool_)})


def test_bad_options_are_refused() -> None:
    """Unknown method or filter, a non-positive ratio, an absurd target size: InputError before any work."""
    source, target, t, _ = _scene()
    with pytest.raises(InputError, match='method'):
        Registration(source, target, t, 'bilinear')  # type: ignore[arg-type]
    with pytest.raises(InputError, match='filter'):
        Registration(source, target, t, 'tmrp', 'median')  # type: ignore[arg-type]
    with pytest.raises(InputError, match='discontinuity_ratio'):
        Registration(source, target, t, discontinuity_ratio=0.0)
    with pytest.raises(InputError, match='exceeds the limit'):
        Registration(source, target.scaled(20000, 10000), t)
    with pytest.raises(InputError, match='exceeds the limit'):
        Registration(source, target, t, max_target_pixels=1000)


def test_a_source_larger_than_the_limit_is_refused_before_its_ray_table() -> None:
    """A camera_info may claim any size: 100000 x 100000 is refused at once, nothing of that size allocated."""
    from tmrp_ros.core import CalibrationError

    k = [[5e4, 0.0, 5e4], [0.0, 5e4, 5e4], [0.0, 0.0, 1.0]]
    huge = CameraModel(width=100_000, height=100_000, K=k)
    target = CameraModel(width=64, height=48, K=[[50.0, 0.0, 32.0], [0.0, 50.0, 24.0], [0.0, 0.0, 1.0]])
    with pytest.raises(CalibrationError, match='max_source_pixels'):
        Registration(huge, target, RigidTransform.identity())
    assert 'ray_table' not in huge.__dict__  # never built
    small = CameraModel(width=40, height=30, K=[[30.0, 0.0, 20.0], [0.0, 30.0, 15.0], [0.0, 0.0, 1.0]])
    with pytest.raises(CalibrationError, match='1000'):
        Registration(small, target, RigidTransform.identity(), max_source_pixels=1000)
    Registration(small, target, RigidTransform.identity(), max_source_pixels=1200)


def test_warm_up_reports_progress_and_refuses_unknown_methods() -> None:
    from tmrp_ros.core import warm_up

    lines: list[str] = []
    seconds = warm_up(('splat',), progress=lines.append)
    assert seconds >= 0.0
    assert any('splat (uint16 depth)' in line and 'ready in' in line for line in lines)
    assert any('splat (float32 depth)' in line for line in lines)
    with pytest.raises(InputError, match='bilinear'):
        warm_up(('bilinear',))


@pytest.mark.parametrize('method', [*METHODS, 'k4a'])
@pytest.mark.parametrize('dtype', ['uint16', 'float32'])
def test_out_receives_the_depth_as_registered_without_it(method: Method, dtype: str) -> None:
    """register(..., out=) writes the same depth into the given array (over stale contents) and returns it."""
    source, target, t, frame = _scene()
    reg = Registration(source, target, t, method)
    depth = frame.depth_mm if dtype == 'uint16' else frame.depth_m
    want = reg.register(depth, {'ir': frame.ir})
    out = np.full((target.height, target.width), 7, depth.dtype)  # stale values must all be overwritten
    got = reg.register(depth, {'ir': frame.ir}, out=out)
    assert got.depth is out
    np.testing.assert_array_equal(out, want.depth)
    np.testing.assert_array_equal(got.channels['ir'], want.channels['ir'])


def test_out_with_the_guide_and_bad_outs() -> None:
    """With the RGB guide out holds the guided depth; a wrong out is refused naming what is wrong."""
    source, target, t, frame = _scene()
    reg = Registration(source, target, t)
    rgb = np.zeros((target.height, target.width, 3), np.uint8)
    rgb[:, target.width // 2 :] = 200
    want = reg.register(frame.depth_mm, guide=rgb).depth
    out = np.zeros((target.height, target.width), np.uint16)
    assert reg.register(frame.depth_mm, guide=rgb, out=out).depth is out
    np.testing.assert_array_equal(out, want)
    with pytest.raises(InputError, match=r'out must be a \(360, 640\) array of dtype uint16'):
        reg.register(frame.depth_mm, out=np.zeros((360, 640), np.float32))
    with pytest.raises(InputError, match=r'out must be a \(360, 640\)'):
        reg.register(frame.depth_mm, out=np.zeros((10, 10), np.uint16))
    with pytest.raises(InputError, match='C-contiguous and writeable'):
        reg.register(frame.depth_mm, out=np.zeros((640, 360), np.uint16).T)
    ro = np.zeros((360, 640), np.uint16)
    ro.flags.writeable = False
    with pytest.raises(InputError, match='C-contiguous and writeable'):
        reg.register(frame.depth_mm, out=ro)
    with pytest.raises(InputError, match='numpy array'):
        reg.register(frame.depth_mm, out=[[0]])  # type: ignore[arg-type]


@pytest.mark.parametrize('band_rows', [1, 5, 37, 360])
def test_zbuffer_output_does_not_depend_on_its_bands(band_rows: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """
    The bands follow the thread count: any banding gives the same bits (mesh, edge completion, IR and labels).

    A cell or a footprint that spans bands is drawn in each, clipped to its rows.
    """
    from tmrp_ros.core import backends
    from tmrp_ros.core.tmrp import band_rows_for

    source, target, t, frame = _scene()
    want_depth, want_channels = _registered('zbuffer')
    want_mm = Registration(source, target, t, 'zbuffer').register(frame.depth_mm).depth
    threads = band_rows_for(target.height)[1]
    monkeypatch.setattr(backends, 'band_rows_for', lambda height, per_thread=8: (band_rows, threads))
    reg = Registration(source, target, t, 'zbuffer', channel_interpolation={'labels': 'nearest'})
    assert reg.backend.band_rows == band_rows
    res = reg.register(frame.depth_m, {'ir': frame.ir, 'labels': frame.labels})
    np.testing.assert_array_equal(res.depth, want_depth)
    for name in ('ir', 'labels'):
        np.testing.assert_array_equal(res.channels[name], want_channels[name])
    np.testing.assert_array_equal(reg.register(frame.depth_mm).depth, want_mm)
