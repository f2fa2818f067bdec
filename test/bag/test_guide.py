# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_bag register with edge_guide rgb: each frame guided by the RGB image nearest its stamp, as the core does."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from tmrp_ros.bag import register_bag
from tmrp_ros.core import Registration, synthetic
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.launching import config_path
from tmrp_ros.ros.params import load_yaml, validate
from tmrp_ros.testing import read_bag, rewrite_bag, write_synthetic_bag

if TYPE_CHECKING:
    from pathlib import Path

pytest.importorskip('rosbags')

VALUES = load_yaml(config_path('synthetic.yaml')) | {'channels': ['ir'], 'edge_guide': 'rgb'}


def _core(frames: list[synthetic.SyntheticFrame], rgbs: dict[int, np.ndarray] | None) -> list[Any]:
    source, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=False)
    settings = validate(VALUES)
    reg = Registration(source, target, settings.extrinsic, **settings.registration_options)
    stamps = [1_000_000_000 + k * 100_000_000 for k in range(len(frames))]
    return [
        reg.register(f.depth_mm, {'ir': f.ir}, guide=None if rgbs is None else rgbs[s])
        for f, s in zip(frames, stamps, strict=True)
    ]


def test_guided_frames_equal_the_core_with_the_same_rgb(tmp_path: Path) -> None:
    src = tmp_path / 'in'
    frames = write_synthetic_bag(src, frames=3, with_rgb=True)
    summary = register_bag(src, tmp_path / 'out', values=VALUES)
    assert (summary.frames_out, summary.guided, summary.unguided) == (3, 3, 0)
    rgbs = {s: msgconv.image_to_array(m).copy() for s, m in read_bag(src)['/cam/rgb/image_rect_color'].items()}
    want = _core(frames, rgbs)
    unguided = _core(frames, None)
    got = read_bag(tmp_path / 'out')
    depth = got['/cam/depth_registered/image_rect']
    ir = got['/cam/ir_registered/image']
    changed = 0
    for res, plain, stamp in zip(want, unguided, sorted(depth), strict=True):
        np.testing.assert_array_equal(msgconv.image_to_array(depth[stamp]), res.depth)
        np.testing.assert_array_equal(msgconv.image_to_array(ir[stamp]), res.channels['ir'])
        changed += int((res.depth != plain.depth).sum())
    assert changed > 20  # the guide did move pixels (the scene's colours follow its geometry)


def test_frames_without_an_rgb_image_in_reach_are_written_unguided_and_counted(tmp_path: Path) -> None:
    """RGB 50 ms after each depth stamp: beyond guide_max_offset the frames are written unguided (counted)."""
    src = tmp_path / 'in'
    frames = write_synthetic_bag(src, frames=2, with_rgb=True)

    def shift(topic: str, k: int, msg: Any) -> Any:
        if topic.endswith('image_rect_color'):
            msg.header.stamp.nanosec += 50_000_000
        return msg

    rewrite_bag(src, tmp_path / 'shifted', shift)
    summary = register_bag(tmp_path / 'shifted', tmp_path / 'out', values=VALUES)
    assert (summary.frames_out, summary.guided, summary.unguided) == (2, 0, 2)
    assert 'written unguided' in summary.text()
    got = read_bag(tmp_path / 'out')['/cam/depth_registered/image_rect']
    for res, stamp in zip(_core(frames, None), sorted(got), strict=True):
        np.testing.assert_array_equal(msgconv.image_to_array(got[stamp]), res.depth)
    summary = register_bag(tmp_path / 'shifted', tmp_path / 'out2', values={**VALUES, 'guide_max_offset': 0.06})
    assert (summary.guided, summary.unguided) == (2, 0)


def test_an_rgb_image_of_another_size_is_counted_and_the_frame_written_unguided(tmp_path: Path) -> None:
    src = tmp_path / 'in'
    frames = write_synthetic_bag(src, frames=2, with_rgb=True)

    def shrink(topic: str, k: int, msg: Any) -> Any:
        if topic.endswith('image_rect_color'):  # half the target's size
            small = msgconv.image_to_array(msg)[::2, ::2].copy()
            msg.height, msg.width = small.shape[:2]
            msg.step = small.shape[1] * 3
            msg.data = small.reshape(-1)
        return msg

    rewrite_bag(src, tmp_path / 'small', shrink)
    summary = register_bag(tmp_path / 'small', tmp_path / 'out', values=VALUES)
    assert (summary.frames_out, summary.guided, summary.unguided) == (2, 0, 2)
    got = read_bag(tmp_path / 'out')['/cam/depth_registered/image_rect']
    for res, stamp in zip(_core(frames, None), sorted(got), strict=True):
        np.testing.assert_array_equal(msgconv.image_to_array(got[stamp]), res.depth)
