# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The Azure Kinect tools on the real recording (pyk4a's test asset, MIT): calibration files, MKV -> bag + PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tmrp_ros.core import CameraModel
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.params import load_yaml, validate
from tmrp_ros.tools.k4a import calibration_main, read_recording, register_main

pytest.importorskip('av')
pytest.importorskip('rosbags')
DATA = Path(__file__).resolve().parents[2] / 'shared' / 'data' / 'azure-kinect'
REC = DATA / 'recording.mkv'
pytestmark = pytest.mark.skipif(not REC.exists(), reason='the Azure Kinect recording is not beside the checkout')


def test_reading_the_recording() -> None:
    """One capture: 640x576 depth and IR (big-endian raw), a 1280x720 MJPG colour image, the modes and calibration."""
    rec = read_recording(REC)
    assert (rec.depth_mode, rec.color_resolution) == ('NFOV_UNBINNED', '720P')
    frame = rec.frames[0]
    assert frame.depth is not None and frame.ir is not None and frame.color is not None  # noqa: PT018
    assert frame.depth.shape == (576, 640)
    assert frame.color.shape == (720, 1280, 3)
    invalid = (frame.depth == 0).mean()
    assert 0.2 < invalid < 0.3  # the hexagonal mask, the printed drawing, the window
    assert 300 < np.median(frame.depth[frame.depth > 0]) < 3000


def test_calibration_files_round_trip(tmp_path: Path) -> None:
    """The camera_info YAMLs read back as the SDK-mode cameras; the params file holds the factory extrinsic."""
    assert calibration_main([str(REC), '--out-dir', str(tmp_path)]) == 0
    cal = read_recording(REC).calibration()
    assert CameraModel.from_yaml(tmp_path / 'depth_camera_info.yaml') == cal.depth_camera
    assert CameraModel.from_yaml(tmp_path / 'rgb_camera_info.yaml') == cal.color_camera
    settings = validate(load_yaml(tmp_path / 'tmrp_params.yaml'))
    assert settings.values['calibration'] == 'raw'
    np.testing.assert_allclose(settings.extrinsic.matrix, cal.depth_to_color.matrix, atol=1e-9)


def test_register_recording_to_bag_and_png(tmp_path: Path) -> None:
    """MKV -> ROS 2 bag with the registered depth equal to the k4a method's output, plus overlay pictures."""
    from rosbags.highlevel import AnyReader

    out = tmp_path / 'bag'
    assert register_main([str(REC), '--out', str(out), '--png', str(tmp_path / 'png')]) == 0
    assert (tmp_path / 'png' / 'overlay_0000.png').exists()
    rec = read_recording(REC)
    frame = rec.frames[0]
    assert frame.depth is not None
    want = rec.calibration().registration('k4a').register(frame.depth).depth
    got: dict[str, Any] = {}
    with AnyReader([out]) as reader:
        for conn, _, raw in reader.messages():
            got[conn.topic] = reader.deserialize(raw, conn.msgtype)
    assert set(got) >= {
        '/k4a/depth/image_raw',
        '/k4a/rgb/image_raw',
        '/k4a/depth_registered/image_raw',
        '/k4a/ir_registered/image',
        '/k4a/rgb/camera_info',
    }
    reg = msgconv.image_to_array(got['/k4a/depth_registered/image_raw'])
    np.testing.assert_array_equal(reg, want)
    assert 0.4 < (reg > 0).mean() < 0.9
    assert (out / 'calibration' / 'tmrp_params.yaml').exists()
