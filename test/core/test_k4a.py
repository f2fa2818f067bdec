# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Azure Kinect calibration, SDK point conversions and the SDK-congruent registration method."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from tmrp_ros.core import CalibrationError, Registration, RigidTransform
from tmrp_ros.core.k4a import K4aCalibration, K4aIntrinsics

REAL = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'azure-kinect' / 'calibration.json'
needs_real = pytest.mark.skipif(not REAL.exists(), reason='the Azure Kinect calibration is not beside the checkout')
DEPTH_PARAMS = [0.513, 0.517, 0.4928, 0.4929, 0.548, -0.021, -0.0027, 0.890, 0.086, -0.0139, 0.0, 0.0, -7.2e-5, 2.1e-5]
COLOR_PARAMS = [0.4998, 0.5066, 0.4780, 0.6374, 0.33, -2.49, 1.45, 0.209, -2.30, 1.375, 0.0, 0.0, -1.3e-4, -1.6e-4]


def _blob(color_size: tuple[int, int] = (4096, 3072), color_radius: float = 0.0) -> dict[str, Any]:
    def cam(loc: str, params: list[float], size: tuple[int, int], radius: float, rt: dict[str, Any]) -> object:
        return {
            'Intrinsics': {
                'ModelParameterCount': 14,
                'ModelParameters': params,
                'ModelType': 'CALIBRATION_LensDistortionModelBrownConrady',
            },
            'Location': loc,
            'MetricRadius': radius,
            'Rt': rt,
            'SensorWidth': size[0],
            'SensorHeight': size[1],
        }

    ident = {'Rotation': [1, 0, 0, 0, 1, 0, 0, 0, 1], 'Translation': [0, 0, 0]}
    rot = RigidTransform.from_rpy([0, 0, 0], [-0.086, 0.0005, -0.0011]).rotation
    rt = {'Rotation': rot.ravel().tolist(), 'Translation': [-0.032, -0.0022, 0.0039]}
    return {
        'CalibrationInformation': {
            'Cameras': [
                cam('CALIBRATION_CameraLocationD0', DEPTH_PARAMS, (1024, 1024), 1.74, ident),
                cam('CALIBRATION_CameraLocationPV0', COLOR_PARAMS, color_size, color_radius, rt),
            ]
        }
    }


@needs_real
def test_real_unit_720p_matches_the_sdk_worked_example() -> None:
    """The retail unit's 720P intrinsics are the SDK's: cx 639.304, cy 365.853, fx 611.795, fy 611.927."""
    cal = K4aCalibration.from_json(REAL.read_text(), 'NFOV_UNBINNED', '720P')
    c = cal.color_intrinsics
    assert (c.width, c.height) == (1280, 720)
    np.testing.assert_allclose([c.cx, c.cy, c.fx, c.fy], [639.304, 365.853, 611.795, 611.927], atol=1e-3)
    assert c.metric_radius == pytest.approx(1.7)  # MetricRadius 0 -> 1.7


@pytest.mark.parametrize(
    ('mode', 'b', 'o', 'size'),
    [
        ('NFOV_2X2BINNED', 512, (96, 90), (320, 288)),
        ('NFOV_UNBINNED', 1024, (192, 180), (640, 576)),
        ('WFOV_2X2BINNED', 512, (0, 0), (512, 512)),
        ('WFOV_UNBINNED', 1024, (0, 0), (1024, 1024)),
    ],
)
def test_depth_mode_intrinsics(mode: str, b: int, o: tuple[int, int], size: tuple[int, int]) -> None:
    """c = c_n * B - O - 0.5, f = f_n * B, output size per mode; p2 comes before p1 in the blob."""
    d = K4aCalibration.from_json(json.dumps(_blob()), mode, '720P').depth_intrinsics
    assert (d.width, d.height) == size
    np.testing.assert_allclose([d.cx, d.cy], [0.513 * b - o[0] - 0.5, 0.517 * b - o[1] - 0.5], rtol=1e-6)
    np.testing.assert_allclose([d.fx, d.fy], [0.4928 * b, 0.4929 * b], rtol=1e-6)
    assert d.p2 == pytest.approx(-7.2e-5)
    assert d.p1 == pytest.approx(2.1e-5)
    assert d.metric_radius == pytest.approx(1.74)


def test_color_modes_and_the_legacy_16_9_prestep() -> None:
    """16:9 modes crop a 4:3 frame (fy = fy_n * 960 at 720P); a 3840x2160 blob first maps onto 4096x3072."""
    c = K4aCalibration.from_json(json.dumps(_blob()), 'NFOV_UNBINNED', '720P').color_intrinsics
    np.testing.assert_allclose(
        [c.fx, c.fy, c.cx, c.cy],
        [0.4780 * 1280, 0.6374 * 960, 0.4998 * 1280 - 0.5, 0.5066 * 960 - 120 - 0.5],
        rtol=1e-6,
    )
    legacy = K4aCalibration.from_json(json.dumps(_blob((3840, 2160))), 'NFOV_UNBINNED', '3072P').color_intrinsics
    np.testing.assert_allclose([legacy.fx, legacy.fy], [0.4780 * 4096, 0.6374 * 2304 / 3072 * 3072], rtol=1e-6)
    np.testing.assert_allclose(legacy.cy, (0.5066 * 2304 + 384) / 3072 * 3072 - 0.5, rtol=1e-6)
    with pytest.raises(CalibrationError, match='4:3 or 16:9'):
        K4aCalibration.from_json(json.dumps(_blob((4000, 3200))), 'NFOV_UNBINNED', '720P')


def test_bad_blobs_are_refused() -> None:
    """Unknown modes, missing cameras and short parameter lists raise CalibrationError."""
    with pytest.raises(CalibrationError, match='unknown depth mode'):
        K4aCalibration.from_json(json.dumps(_blob()), 'NFOV', '720P')
    blob = _blob()
    short = copy.deepcopy(blob)
    short['CalibrationInformation']['Cameras'][0]['Intrinsics']['ModelParameters'] = [0.5] * 10
    with pytest.raises(CalibrationError, match='14 model parameters'):
        K4aCalibration.from_json(json.dumps(short), 'NFOV_UNBINNED', '720P')
    with pytest.raises(CalibrationError, match='not an Azure Kinect'):
        K4aCalibration.from_json('{}', 'NFOV_UNBINNED', '720P')


@needs_real
@pytest.mark.parametrize('camera', ['depth', 'color'])
def test_2d_3d_2d_round_trips_within_a_thousandth_of_a_pixel(camera: str) -> None:
    """
    Unproject (SDK Newton) then project returns the valid grid pixels within 1e-3 px.

    In float32 the colour lens (k up to 2.5) leaves 0.04 % of its pixels between 1e-3 and 2.5e-3 px: the SDK's
    validity test (e <= 1e-6 px^2) admits them and the mm scaling adds float32 rounding.
    """
    cal = K4aCalibration.from_json(REAL.read_text(), 'NFOV_UNBINNED', '720P')
    intr = cal.depth_intrinsics if camera == 'depth' else cal.color_intrinsics
    jj, ii = np.mgrid[0 : intr.height : 3, 0 : intr.width : 3]
    uv = np.column_stack([ii.ravel(), jj.ravel()]).astype(np.float32)
    xyz, valid = cal.convert_2d_to_3d(uv, 1500.0, camera, camera)  # type: ignore[arg-type]
    assert valid.mean() > 0.9
    back, valid2 = cal.convert_3d_to_2d(xyz[valid], camera, camera)  # type: ignore[arg-type]
    assert valid2.all()
    err = np.hypot(*(back - uv[valid]).T)
    assert np.percentile(err, 99.9) <= 1e-3
    assert err.max() <= (1e-3 if camera == 'depth' else 3e-3)
    same, ok = cal.convert_2d_to_2d(uv, 1500.0, camera, camera)  # type: ignore[arg-type]
    assert ok.all()
    np.testing.assert_array_equal(same, uv)


@needs_real
def test_projection_is_opencv_rational_plus_the_radius_cutoff() -> None:
    """Brown-Conrady with codx = cody = 0 equals OpenCV's rational model inside the metric radius."""
    cal = K4aCalibration.from_json(REAL.read_text(), 'NFOV_UNBINNED', '720P')
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-0.6, 0.6, (500, 2)), np.ones(500)]) * 1000.0
    uv, valid = cal.convert_3d_to_2d(pts, 'color', 'color')
    assert valid.all()
    cam = cal.color_camera
    ref, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, np.asarray(cam.D))
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=2e-3)
    far, ok = cal.convert_3d_to_2d([[2000.0, 0.0, 1000.0]], 'color', 'color')  # r = 2 > 1.7
    assert not ok[0]
    np.testing.assert_array_equal(far, [[0.0, 0.0]])


@needs_real
def test_depth_to_color_matches_the_rigid_transform() -> None:
    """3d -> 3d uses the colour camera's Rt (mm); the RigidTransform is the same in metres."""
    cal = K4aCalibration.from_json(REAL.read_text(), 'NFOV_UNBINNED', '720P')
    p = np.array([[100.0, -50.0, 1200.0]])
    got = cal.convert_3d_to_3d(p, 'depth', 'color')
    np.testing.assert_allclose(got, cal.depth_to_color.apply(p / 1000.0) * 1000.0, atol=1e-2)
    np.testing.assert_allclose(cal.convert_3d_to_3d(got, 'color', 'depth'), p, atol=1e-2)


def _pinhole(width: int, height: int, f: float = 20.0) -> K4aIntrinsics:
    return K4aIntrinsics(
        width=width,
        height=height,
        cx=(width - 1) / 2,
        cy=(height - 1) / 2,
        fx=f,
        fy=f,
        k=(0.0,) * 6,
        codx=0.0,
        cody=0.0,
        p1=0.0,
        p2=0.0,
        metric_radius=1.7,
    )


def _k4a_registration(width: int = 6, height: int = 5) -> Registration:
    intr = _pinhole(width, height)
    cam = intr.camera_model()
    sdk = (intr, intr, np.eye(3, dtype=np.float32), np.zeros(3, np.float32))
    return Registration(
        cam, cam, RigidTransform.identity(), 'k4a', sdk_calibration=sdk, channel_interpolation={'lab': 'nearest'}
    )


def test_k4a_edge_rules_on_an_identity_rig() -> None:
    """Each quad owns its top-left pixel (BR-I edges exclusive, ceil bounding box): the last row and column stay empty."""
    reg = _k4a_registration()
    depth = np.full((5, 6), 1000, np.uint16)
    out = reg.register(depth).depth
    np.testing.assert_array_equal(out[:-1, :-1], 1000)
    assert (out[-1] == 0).all()
    assert (out[:, -1] == 0).all()


def test_k4a_discontinuity_and_single_invalid_collapse() -> None:
    """A 5 % jump skips every quad touching it; one invalid corner collapses its quads onto the other three."""
    reg = _k4a_registration()
    depth = np.full((5, 6), 1000, np.uint16)
    depth[2, 3] = 1050  # 5 % > 4.69 %
    out = reg.register(depth).depth
    assert (out[1:3, 2:4] == 0).all()  # the four quads around (3, 2) own these pixels
    assert out[0, 0] == 1000
    depth = np.full((5, 6), 1000, np.uint16)
    depth[2, 3] = 0
    hole = reg.register(depth).depth
    # quads with exactly one invalid corner are drawn as the triangle of the other three
    assert (hole[:-1, :-1] > 0).sum() > (out[:-1, :-1] > 0).sum()
    assert hole[2, 3] == 0 or hole[2, 3] == 1000


def test_k4a_channels_nearest_and_linear() -> None:
    """Custom channels follow the depth: nearest keeps labels, linear interpolates 16-bit values."""
    reg = _k4a_registration()
    depth = np.full((5, 6), 1000, np.uint16)
    labels = np.arange(30, dtype=np.uint8).reshape(5, 6)
    ir = (np.arange(30, dtype=np.uint16) * 100).reshape(5, 6)
    res = reg.register(depth, {'lab': labels, 'ir': ir})
    np.testing.assert_array_equal(res.channels['lab'][:-1, :-1], labels[:-1, :-1])
    np.testing.assert_array_equal(res.channels['ir'][:-1, :-1], ir[:-1, :-1])
    with pytest.raises(Exception, match='8- and 16-bit'):
        reg.register(depth, {'t': np.zeros((5, 6), np.float32)})


@needs_real
def test_k4a_method_on_the_real_calibration_agrees_with_zbuffer() -> None:
    """On a smooth synthetic scene the SDK's affine method and our perspective-correct one agree to 1 mm."""
    from tmrp_ros.core.synthetic import render_frame

    cal = K4aCalibration.from_json(REAL.read_text(), 'NFOV_2X2BINNED', '720P')
    depth = render_frame(cal.depth_camera).depth_mm
    k4a = cal.registration('k4a').register(depth).depth
    zb = cal.registration('zbuffer').register(depth).depth
    both = (k4a > 0) & (zb > 0)
    assert both.mean() > 0.5
    assert np.mean(np.abs(k4a[both].astype(int) - zb[both].astype(int)) <= 1) > 0.99
