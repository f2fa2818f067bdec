# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Camera models: projection against OpenCV, unprojection round trips, constructors and validation."""

from __future__ import annotations

import types

import cv2
import numpy as np
import pytest

from tmrp_ros.core import CalibrationError, CameraModel
from tmrp_ros.core.synthetic import camera_pair

K = np.array([[500.0, 0.0, 319.5], [0.0, 510.0, 239.5], [0.0, 0.0, 1.0]])
MODELS = {
    'plumb_bob': (-0.28, 0.09, 0.001, -0.0005, -0.012),
    'rational_polynomial': (0.5479, -0.0210, 2.06e-05, -7.21e-05, -0.00265, 0.8897, 0.0861, -0.0139),
    'equidistant': (0.05, -0.01, 0.003, -0.0005),
}


def _points(n: int = 2000, half_angle_deg: float = 40.0) -> np.ndarray:
    rng = np.random.default_rng(7)
    t = np.tan(np.deg2rad(half_angle_deg))
    xy = rng.uniform(-t, t, size=(n, 2))
    z = rng.uniform(0.3, 5.0, size=n)
    return np.column_stack([xy * z[:, None], z])


@pytest.mark.parametrize('model', sorted(MODELS))
def test_project_agrees_with_opencv(model: str) -> None:
    """project() equals cv2.projectPoints (cv2.fisheye for equidistant) inside the lens' domain."""
    cam = CameraModel(width=640, height=480, K=K, D=MODELS[model], distortion_model=model)
    pts = _points()
    uv, valid = cam.project(pts)
    assert valid.all()
    d = np.asarray(MODELS[model])
    if model == 'equidistant':
        ref, _ = cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, d)
    else:
        ref, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, d)
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), rtol=0, atol=1e-7)


def test_project_marks_points_behind_and_non_finite_invalid() -> None:
    """Z <= 0 and NaN points are invalid with NaN pixels."""
    cam = CameraModel(width=640, height=480, K=K)
    uv, valid = cam.project([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [np.nan, 0.0, 1.0]])
    assert valid.tolist() == [True, False, False, False]
    assert np.isnan(uv[1:, 0]).all()


@pytest.mark.parametrize('model', sorted(MODELS))
def test_unproject_round_trips(model: str) -> None:
    """unproject then project returns the pixel within 1e-6 px over the whole image, ray table included."""
    cam = CameraModel(
        width=64, height=48, K=K / [[10, 1, 10], [1, 10, 10], [1, 1, 1]], D=MODELS[model], distortion_model=model
    )
    rays = cam.ray_table
    ok = np.isfinite(rays[..., 0])
    assert ok.mean() > 0.99
    jj, ii = np.nonzero(ok)
    pts = np.column_stack([rays[jj, ii], np.ones(ii.size)])
    uv, valid = cam.project(pts)
    assert valid.all()
    np.testing.assert_allclose(uv, np.column_stack([ii, jj]), rtol=0, atol=1e-6)
    rays2, valid2 = cam.unproject(np.column_stack([ii, jj]).astype(float))
    assert valid2.all()
    np.testing.assert_allclose(rays2, rays[jj, ii], rtol=0, atol=1e-9)


def test_ray_table_beats_five_fixed_point_iterations_on_a_wide_lens() -> None:
    """OpenCV's default undistortion (5 iterations) is off by pixels at the edge of the Kinect depth lens; ours is not."""
    source, _, _ = camera_pair((640, 576), (1280, 720))
    rays = source.ray_table
    jj, ii = np.nonzero(np.isfinite(rays[..., 0]))
    uv_ours, _ = source.project(np.column_stack([rays[jj, ii], np.ones(ii.size)]))
    err_ours = np.hypot(uv_ours[:, 0] - ii, uv_ours[:, 1] - jj)
    pix = np.column_stack([ii, jj]).astype(np.float64).reshape(-1, 1, 2)
    und = cv2.undistortPoints(pix, source.K, np.asarray(source.D)).reshape(-1, 2)
    uv_cv, _ = source.project(np.column_stack([und, np.ones(ii.size)]))
    err_cv = np.hypot(uv_cv[:, 0] - ii, uv_cv[:, 1] - jj)
    assert err_ours.max() <= 1e-6
    assert err_cv.max() > 1.0


def test_fold_back_radius_limits_the_domain() -> None:
    """A lens whose polynomial folds back refuses points beyond the fold instead of projecting them wrongly."""
    cam = CameraModel(width=640, height=480, K=K, D=(-0.5, 0.0, 0.0, 0.0, 0.0))
    # r_d = r (1 - 0.5 r^2) peaks at r = sqrt(2/3)
    assert cam.max_radius2 == pytest.approx(2.0 / 3.0, rel=1e-3)
    _, valid = cam.project([[0.5, 0.0, 1.0], [1.2, 0.0, 1.0]])
    assert valid.tolist() == [True, False]


def _info(**kw: object) -> types.SimpleNamespace:
    base: dict[str, object] = {
        'width': 640,
        'height': 480,
        'distortion_model': 'plumb_bob',
        'd': [0.1, 0.0, 0.0, 0.0, 0.0],
        'k': K.ravel().tolist(),
        'p': [450.0, 0, 320.0, 0, 0, 455.0, 240.0, 0, 0, 0, 1, 0],
        'binning_x': 0,
        'binning_y': 0,
        'roi': types.SimpleNamespace(x_offset=0, y_offset=0, width=0, height=0, do_rectify=False),
    }
    base.update(kw)
    return types.SimpleNamespace(**base)


def test_from_camera_info_raw_and_rectified() -> None:
    """raw takes K and D; rectified takes P and no distortion."""
    raw = CameraModel.from_camera_info(_info())
    assert (raw.width, raw.height, raw.fx, raw.cx, raw.D) == (640, 480, 500.0, 319.5, (0.1, 0.0, 0.0, 0.0, 0.0))
    rect = CameraModel.from_camera_info(_info(), 'rectified')
    assert (rect.fx, rect.fy, rect.cx, rect.cy, rect.D) == (450.0, 455.0, 320.0, 240.0, ())


def test_from_camera_info_binning_and_roi() -> None:
    """Binning divides focal lengths and maps centres; an ROI shifts the principal point and sets the size."""
    roi = types.SimpleNamespace(x_offset=100, y_offset=50, width=200, height=100, do_rectify=False)
    cam = CameraModel.from_camera_info(_info(binning_x=2, binning_y=2, roi=roi))
    assert (cam.width, cam.height) == (100, 50)
    assert cam.fx == 250.0
    assert cam.cx == pytest.approx((319.5 - 100 - 0.5) / 2)
    assert cam.cy == pytest.approx((239.5 - 50 - 0.5) / 2)


@pytest.mark.parametrize(
    ('kwargs', 'match'),
    [
        ({'p': [0.0] * 12}, 'positive'),
        ({'k': [0.0] * 9}, 'positive'),
        ({'distortion_model': 'kannala'}, 'unknown distortion_model'),
        ({'d': [0.1, 0.2]}, 'distortion coefficients'),
        ({'k': [np.nan] + [0.0] * 8}, 'finite'),
    ],
)
def test_from_camera_info_refuses_bad_calibrations(kwargs: dict[str, object], match: str) -> None:
    """Uncalibrated or malformed camera_infos raise CalibrationError naming the problem."""
    calibration = 'rectified' if 'p' in kwargs else 'raw'
    with pytest.raises(CalibrationError, match=match):
        CameraModel.from_camera_info(_info(**kwargs), calibration)  # type: ignore[arg-type]


def test_yaml_round_trip() -> None:
    """to_yaml / from_yaml (camera_calibration format) keep the model."""
    cam = CameraModel(
        width=640, height=480, K=K, D=MODELS['rational_polynomial'], distortion_model='rational_polynomial'
    )
    assert CameraModel.from_yaml(cam.to_yaml('rgb')) == cam
    with pytest.raises(CalibrationError, match='lacks'):
        CameraModel.from_yaml('image_width: 10\n')
