# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""librealsense's own recordings: the real D435 bag registers with no options, and agrees with rs.align."""

from __future__ import annotations

import types
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from tmrp_ros.bag import BagError, info, main, register_bag
from tmrp_ros.bag.realsense import camera_info_view, depth_in_units, read_recording
from tmrp_ros.core import CameraModel, Registration
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.params import validate
from tmrp_ros.testing import read_bag

if TYPE_CHECKING:
    from tmrp_ros.core import RigidTransform

pytest.importorskip('rosbags')

BAG = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'realsense' / 'single_depth_color_640x480.bag'
needs_bag = pytest.mark.skipif(not BAG.exists(), reason='needs ../shared/data/realsense')
DEPTH = '/device_0/sensor_0/Depth_0'
COLOUR = '/device_0/sensor_1/Color_0'


def _recording() -> tuple[CameraModel, CameraModel, RigidTransform, list[tuple[int, np.ndarray]]]:
    rec = read_recording(BAG)
    return rec.source, rec.target, rec.T_target_source, rec.depth


@pytest.fixture(scope='module')
def registered(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('rs') / 'out'
    assert main(['register', str(BAG), str(out), '--no-progress']) == 0  # no options at all
    return out


@needs_bag
def test_info_recognises_librealsenses_layout() -> None:
    text = info(BAG)
    assert "register reads (librealsense's layout)" in text
    assert f'depth {DEPTH}/image/data (raw) + {DEPTH}/info/camera_info' in text
    assert f'extrinsic {COLOUR}/tf/0' in text


@needs_bag
def test_the_d435_bag_registers_with_no_options_exactly_as_the_core(registered: Path) -> None:
    """Both depth frames, with the recording's intrinsics, extrinsic and depth units, equal Registration's."""
    source, target, extrinsic, frames = _recording()
    got = read_bag(registered)
    depth_out = got['/camera/depth_registered/image_rect']
    assert sorted(depth_out) == [s for s, _ in frames]
    reg = Registration(source, target, extrinsic, **validate({}).registration_options)
    for stamp, depth in frames:
        msg = depth_out[stamp]
        assert msg.header.frame_id == 'camera_color_optical_frame'
        assert (msg.width, msg.height, msg.encoding) == (640, 480, '16UC1')
        np.testing.assert_array_equal(msgconv.image_to_array(msg), reg.register(depth).depth)
    info_msg = next(iter(got['/camera/depth_registered/camera_info'].values()))
    assert info_msg.k[0] == pytest.approx(613.20367432)


@needs_bag
def test_agreement_with_librealsense_align(registered: Path) -> None:
    """On the real frame, in the colour camera's Z: >= 95 % valid in both, median |difference| <= 2 mm."""
    from tmrp_ros.bench.rs_align import RsAlign, available, depth_axis_to_target_z

    reason = available()
    if reason:
        pytest.skip(reason)
    source, target, extrinsic, frames = _recording()
    ours_by_stamp = read_bag(registered)['/camera/depth_registered/image_rect']
    align = RsAlign(source, target, extrinsic)
    try:
        for stamp, depth in frames:
            theirs_raw = align.align(depth)
            theirs = depth_axis_to_target_z(
                np.where(theirs_raw > 0, theirs_raw * 0.001, np.nan).astype(np.float32), target, extrinsic
            )
            ours_mm = msgconv.image_to_array(ours_by_stamp[stamp])
            ours = np.where(ours_mm > 0, ours_mm * 0.001, np.nan)
            both = np.isfinite(theirs) & np.isfinite(ours)
            diff_mm = np.abs(theirs - ours)[both] * 1000
            assert both.mean() >= 0.95, both.mean()
            assert np.median(diff_mm) <= 2.0, np.median(diff_mm)
            assert (np.isfinite(ours) & ~np.isfinite(theirs)).mean() < 0.001  # we fill nothing it leaves empty
    finally:
        align.close()


@needs_bag
def test_points_from_the_realsense_bag(tmp_path: Path) -> None:
    """--points pairs the one colour frame (100 ms before the first depth frame) within rgb_max_offset."""
    summary = register_bag(BAG, tmp_path / 'out', values={'rgb_max_offset': 0.15}, points=True)
    assert (summary.points_out, summary.points_without_rgb) == (1, 1)
    clouds = read_bag(tmp_path / 'out')['/camera/depth_registered/points']
    cloud = next(iter(clouds.values()))
    assert (cloud.height, cloud.width, cloud.point_step) == (480, 640, 32)


def test_depth_units_other_than_a_millimetre_give_metres() -> None:
    raw = np.array([[0, 1000, 65535]], np.uint16)
    assert depth_in_units(raw, 0.001) is raw
    out = depth_in_units(raw, 0.0001)
    assert out.dtype == np.float32
    assert np.isnan(out[0, 0])
    np.testing.assert_allclose(out[0, 1:], [0.1, 6.5535], rtol=1e-6)
    with pytest.raises(BagError, match='not usable'):
        depth_in_units(raw, 0.0)


def test_lens_models_without_a_ros_equivalent_are_refused() -> None:
    roi = types.SimpleNamespace(x_offset=0, y_offset=0, width=0, height=0, do_rectify=False)
    msg = types.SimpleNamespace(
        header=None,
        width=640,
        height=480,
        distortion_model='Inverse Brown Conrady',
        D=[0.1, 0, 0, 0, 0],
        K=[600.0, 0, 320, 0, 600, 240, 0, 0, 1],
        binning_x=0,
        binning_y=0,
        roi=roi,
    )
    with pytest.raises(BagError, match='no ROS equivalent'):
        camera_info_view(msg, '/x')
    msg.distortion_model = 'Brown Conrady'
    view = camera_info_view(msg, '/x')
    assert view.distortion_model == 'plumb_bob'
    assert list(view.p[:3]) == [600.0, 0.0, 320.0]
    msg.D = [0.0] * 5
    msg.distortion_model = 'Inverse Brown Conrady'  # all zero: no distortion whatever the name
    assert camera_info_view(msg, '/x').distortion_model == 'plumb_bob'
