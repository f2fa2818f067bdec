# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_bag: offline registration of ROS 2 (sqlite3, mcap) and ROS 1 bags equals the core, frame by frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from tmrp_ros.bag import BagError, info, main, register_bag
from tmrp_ros.bag.storage import SQLITE_PAGE_SIZE
from tmrp_ros.core import Registration, synthetic
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.launching import config_path
from tmrp_ros.ros.params import load_yaml, validate
from tmrp_ros.testing import write_synthetic_bag

if TYPE_CHECKING:
    from pathlib import Path

pytest.importorskip('rosbags')

VALUES = load_yaml(config_path('synthetic.yaml')) | {'channels': ['ir']}


def _read(path: Path) -> dict[str, dict[int, object]]:
    from rosbags.highlevel import AnyReader

    out: dict[str, dict[int, object]] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)  # type: ignore[attr-defined]
            out.setdefault(conn.topic, {})[stamp] = msg
    return out


def _bag_path(tmp_path: Path, storage: str) -> Path:
    return tmp_path / ('in.bag' if storage == 'ros1' else f'in_{storage}')


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap', 'ros1'])
def test_offline_registration_equals_the_core(tmp_path: Path, storage: str) -> None:
    """Every depth frame is registered exactly as Registration does it, stamped and framed as the node does."""
    src = _bag_path(tmp_path, storage)
    frames = write_synthetic_bag(src, storage=storage, frames=4)
    out = tmp_path / 'out'
    summary = register_bag(src, out, values=VALUES, storage='mcap' if storage == 'sqlite3' else 'sqlite3')
    assert (summary.frames_in, summary.frames_out, sum(summary.dropped.values())) == (4, 4, 0)
    got = _read(out)
    source, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=False)
    settings = validate(VALUES)
    reg = Registration(source, target, settings.extrinsic, **settings.registration_options)
    stamps = sorted(got['/cam/depth_registered/image_rect'])
    assert stamps == [1_000_000_000 + k * 100_000_000 for k in range(4)]
    for k, stamp in enumerate(stamps):
        want = reg.register(frames[k].depth_mm, {'ir': frames[k].ir})
        depth_msg = got['/cam/depth_registered/image_rect'][stamp]
        assert depth_msg.header.frame_id == 'rgb_optical_frame'  # type: ignore[attr-defined]
        np.testing.assert_array_equal(msgconv.image_to_array(depth_msg), want.depth)  # type: ignore[arg-type]
        ir_msg = got['/cam/ir_registered/image'][stamp]
        np.testing.assert_array_equal(msgconv.image_to_array(ir_msg), want.channels['ir'])  # type: ignore[arg-type]
        info_msg = got['/cam/depth_registered/camera_info'][stamp]
        assert (info_msg.width, info_msg.height) == (320, 180)  # type: ignore[attr-defined]
    if storage != 'sqlite3':  # the output is sqlite3: written with large pages, an intact database
        import sqlite3

        db = sqlite3.connect(next(out.glob('*.db3')))
        try:
            assert db.execute('PRAGMA page_size').fetchone() == (SQLITE_PAGE_SIZE,)
            assert db.execute('PRAGMA integrity_check').fetchone() == ('ok',)
        finally:
            db.close()


def test_info_finds_the_depth_pair(tmp_path: Path) -> None:
    """info lists topics with counts and the depth + camera_info pair."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=2)
    text = info(src)
    assert '/cam/depth/image_rect' in text
    assert 'depth /cam/depth/image_rect (raw) + /cam/depth/camera_info' in text
    assert '/cam/rgb/camera_info' in text


def test_existing_output_is_refused_and_copy_inputs(tmp_path: Path) -> None:
    """An existing output needs --overwrite; --copy-inputs writes the inputs too; a time range cuts frames."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=5)
    out = tmp_path / 'out'
    register_bag(src, out, values=VALUES)
    with pytest.raises(BagError, match='--overwrite'):
        register_bag(src, out, values=VALUES)
    summary = register_bag(src, out, values=VALUES, overwrite=True, copy_inputs=True, start_s=0.15, end_s=0.35)
    got = _read(out)
    assert summary.frames_out == 2
    assert '/cam/depth/image_rect' in got
    assert len(got['/cam/depth_registered/image_rect']) == 2


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_truncated_bag_gives_a_clear_error_and_no_output(tmp_path: Path, storage: str) -> None:
    """A bag cut in half fails with one line naming the problem, and leaves no output behind."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, storage=storage, frames=6, source_size=(160, 144), target_size=(320, 180))
    data = next(p for p in src.iterdir() if p.suffix in ('.db3', '.mcap'))
    blob = data.read_bytes()
    data.write_bytes(blob[: len(blob) // 2])
    out = tmp_path / 'out'
    assert (
        main(['register', str(src), str(out), '--params-file', str(config_path('synthetic.yaml')), '--no-progress'])
        == 1
    )
    assert not out.exists()
    assert not list(tmp_path.glob('.out.partial-*'))


def test_missing_calibration_is_reported(tmp_path: Path) -> None:
    """Without a target camera_info or --rgb-calib the tool says what is missing."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=2)
    with pytest.raises(BagError, match=r'no camera_info|rgb'):
        register_bag(src, tmp_path / 'out', values=VALUES, topics={'rgb_info': '/nope/camera_info'})


def test_calibration_files_replace_camera_infos(tmp_path: Path) -> None:
    """camera_calibration YAML files given on the command line are used instead of the bag's camera_infos."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=2)
    source, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=False)
    small = target.scaled(160, 90)
    (tmp_path / 'd.yaml').write_text(source.to_yaml('depth'))
    (tmp_path / 'r.yaml').write_text(small.to_yaml('rgb'))
    register_bag(
        src,
        tmp_path / 'out',
        values=VALUES,
        depth_calib=tmp_path / 'd.yaml',
        rgb_calib=tmp_path / 'r.yaml',
        topics={'rgb_info': '/nope/camera_info'},
    )
    got = _read(tmp_path / 'out')
    first = next(iter(got['/cam/depth_registered/image_rect'].values()))
    assert (first.width, first.height) == (160, 90)  # type: ignore[attr-defined]


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_a_depth_frame_before_its_camera_info_is_not_dropped(tmp_path: Path, storage: str) -> None:
    """A driver that publishes the image before its camera_info: the first frame waits for the info (was dropped)."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, storage=storage, frames=3, info_delay_ns=2_000_000)
    summary = register_bag(src, tmp_path / 'out', values=VALUES, storage=storage)
    assert (summary.frames_in, summary.frames_out, dict(summary.dropped)) == (3, 3, {})
    assert len(_read(tmp_path / 'out')['/cam/depth_registered/image_rect']) == 3


def test_camera_info_urls_replace_the_bags_camera_infos(tmp_path: Path) -> None:
    """depth_camera_info_url / rgb_camera_info_url (the node's parameters) work in register too."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=2)
    source, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=False)
    (tmp_path / 'd.yaml').write_text(source.to_yaml('depth'))
    (tmp_path / 'r.yaml').write_text(target.scaled(160, 90).to_yaml('rgb'))
    values = VALUES | {
        'depth_camera_info_url': (tmp_path / 'd.yaml').as_uri(),
        'rgb_camera_info_url': (tmp_path / 'r.yaml').as_uri(),
    }
    summary = register_bag(src, tmp_path / 'out', values=values, topics={'rgb_info': '/nope/camera_info'})
    assert summary.frames_out == 2
    first = next(iter(_read(tmp_path / 'out')['/cam/depth_registered/image_rect'].values()))
    assert (first.width, first.height) == (160, 90)  # type: ignore[attr-defined]


def test_progress_before_the_first_frame_shows_no_nan(capsys: pytest.CaptureFixture[str]) -> None:
    from tmrp_ros.bag.register import _Progress

    bar = _Progress(0, 10_000_000_000, enabled=True)
    bar.update(0, 0, final=True)
    err = capsys.readouterr().err
    assert 'nan' not in err
    assert 'ETA' in err


def test_an_empty_time_range_is_refused(tmp_path: Path) -> None:
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=2)
    with pytest.raises(BagError, match='--end'):
        register_bag(src, tmp_path / 'out', values=VALUES, start_s=0.5, end_s=0.1)
    assert not (tmp_path / 'out').exists()


def test_register_under_numbas_workqueue_layer_does_not_abort(tmp_path: Path) -> None:
    """workqueue aborts the process when two threads launch kernels at once: register then uses one thread."""
    import os
    import subprocess
    import sys

    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=8)
    env = os.environ | {'NUMBA_THREADING_LAYER': 'workqueue'}
    cmd = [sys.executable, '-m', 'tmrp_ros.bag', 'register', str(src), str(tmp_path / 'out'), '--no-progress']
    cmd += ['--params-file', str(config_path('synthetic.yaml')), '-p', "channels:=['ir']"]
    out = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'frames in 8, out 8' in out.stdout
