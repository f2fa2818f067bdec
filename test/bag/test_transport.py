# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_bag with image_transport's compressed topics (in and out) and the coloured point cloud (--points)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from tmrp_ros.bag import info, main, register_bag
from tmrp_ros.core import synthetic
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.compressed import decode_compressed_depth
from tmrp_ros.ros.launching import config_path
from tmrp_ros.ros.params import load_yaml
from tmrp_ros.testing import read_bag, rewrite_bag, write_synthetic_bag

if TYPE_CHECKING:
    from pathlib import Path

pytest.importorskip('rosbags')

VALUES = load_yaml(config_path('synthetic.yaml')) | {'channels': ['ir']}


def _registered(path: Path) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    got = read_bag(path)
    depth = {s: msgconv.image_to_array(m).copy() for s, m in got['/cam/depth_registered/image_rect'].items()}
    ir = {s: msgconv.image_to_array(m).copy() for s, m in got['/cam/ir_registered/image'].items()}
    return depth, ir


@pytest.fixture(scope='module')
def raw_outputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    tmp = tmp_path_factory.mktemp('raw')
    write_synthetic_bag(tmp / 'in', frames=3)
    register_bag(tmp / 'in', tmp / 'out', values=VALUES)
    return _registered(tmp / 'out')


@pytest.mark.parametrize(('depth_transport', 'ir_transport'), [('png', 'raw'), ('rvl', 'png'), ('raw', 'png')])
def test_compressed_inputs_register_bit_identically_to_raw(
    tmp_path: Path, raw_outputs: Any, depth_transport: str, ir_transport: str
) -> None:
    """A bag written with compressedDepth (PNG, RVL) and compressed IR gives exactly the raw bag's outputs."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=3, depth_transport=depth_transport, ir_transport=ir_transport)
    text = info(src)
    if depth_transport != 'raw':
        assert '/cam/depth/image_rect/compressedDepth' in text
        assert 'depth /cam/depth/image_rect/compressedDepth (compressedDepth) + /cam/depth/camera_info' in text
    summary = register_bag(src, tmp_path / 'out', values=VALUES)
    assert (summary.frames_in, summary.frames_out, sum(summary.dropped.values())) == (3, 3, 0)
    depth, ir = _registered(tmp_path / 'out')
    want_depth, want_ir = raw_outputs
    assert sorted(depth) == sorted(want_depth)
    for stamp in want_depth:
        np.testing.assert_array_equal(depth[stamp], want_depth[stamp])
        np.testing.assert_array_equal(ir[stamp], want_ir[stamp])


@pytest.mark.parametrize('codec', ['png', 'rvl'])
def test_compressed_depth_output_decodes_to_the_raw_output(tmp_path: Path, raw_outputs: Any, codec: str) -> None:
    """--output-transport compressedDepth writes image_transport's format; decoded, it is the raw output."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=3)
    out = tmp_path / 'out'
    args = ['register', str(src), str(out), '--params-file', str(config_path('synthetic.yaml')), '--no-progress']
    assert main([*args, '-p', 'channels:=[ir]', '-p', f'compressed_depth.format:={codec}', '--output-transport',
                 'compressedDepth']) == 0  # fmt: skip
    got = read_bag(out)
    assert '/cam/depth_registered/image_rect' not in got
    msgs = got['/cam/depth_registered/image_rect/compressedDepth']
    want_depth, _ = raw_outputs
    assert sorted(msgs) == sorted(want_depth)
    for stamp, msg in msgs.items():
        assert msg.format == f'16UC1; compressedDepth {codec}'
        depth, _ = decode_compressed_depth(msg.format, msg.data)
        np.testing.assert_array_equal(depth, want_depth[stamp])


@pytest.mark.parametrize(
    ('what', 'mangle'),
    [
        ('truncated PNG', lambda m: setattr(m, 'data', m.data[:60])),
        ('wrong header', lambda m: setattr(m, 'data', np.concatenate([np.full(4, 7, np.uint8), m.data[4:]]))),
        ('wrong format string', lambda m: setattr(m, 'format', '16UC1; compressedDepth zstd')),
    ],
)
def test_malformed_compressed_frames_are_dropped_and_counted(
    tmp_path: Path, raw_outputs: Any, what: str, mangle: Any
) -> None:
    """One malformed compressedDepth frame is dropped with its reason; every other frame is still exact."""
    write_synthetic_bag(tmp_path / 'good', frames=3, depth_transport='png')

    def bad(topic: str, k: int, msg: Any) -> Any:
        if topic.endswith('compressedDepth') and k == 1:
            mangle(msg)
        return msg

    rewrite_bag(tmp_path / 'good', tmp_path / 'bad', bad)
    summary = register_bag(tmp_path / 'bad', tmp_path / 'out', values=VALUES)
    assert (summary.frames_in, summary.frames_out, dict(summary.dropped)) == (3, 2, {'EncodingError': 1}), what
    depth, _ = _registered(tmp_path / 'out')
    want_depth, _ = raw_outputs
    assert len(depth) == 2
    for stamp, arr in depth.items():
        np.testing.assert_array_equal(arr, want_depth[stamp])


@pytest.mark.parametrize('organized', [True, False])
def test_points_are_the_registered_depth_unprojected_with_the_rgb_colours(tmp_path: Path, organized: bool) -> None:
    """--points: x, y, z = Z * the RGB camera's ray through each pixel; rgb = the RGB pixel, packed 0x00RRGGBB."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=2, with_rgb=True)
    values = {**VALUES, 'points_organized': organized}
    summary = register_bag(src, tmp_path / 'out', values=values, points=True)
    assert (summary.points_out, summary.points_without_rgb) == (2, 0)
    got = read_bag(tmp_path / 'out')
    _, target, _ = synthetic.camera_pair((80, 72), (320, 180), distorted=False)
    rgb_of = read_bag(src)['/cam/rgb/image_rect_color']
    for stamp, cloud in got['/cam/depth_registered/points'].items():
        rgb = msgconv.image_to_array(rgb_of[stamp])
        depth = msgconv.image_to_array(got['/cam/depth_registered/image_rect'][stamp])
        assert cloud.header.frame_id == 'rgb_optical_frame'
        assert [(f.name, f.offset, f.datatype, f.count) for f in cloud.fields] == [
            ('x', 0, 7, 1), ('y', 4, 7, 1), ('z', 8, 7, 1), ('rgb', 16, 7, 1)
        ]  # fmt: skip
        assert cloud.point_step == 32
        assert cloud.row_step == 32 * cloud.width
        pts = np.frombuffer(cloud.data, np.uint8).reshape(-1, 32)
        xyz = pts[:, :12].copy().view('<f4')
        packed = pts[:, 16:20].copy().view('<u4')[:, 0]
        vv, uu = np.mgrid[0:180, 0:320]
        valid = depth > 0
        if organized:
            assert (cloud.height, cloud.width, cloud.is_dense) == (180, 320, False)
            sel = valid.ravel()
            assert np.isnan(xyz[~sel]).all()
            xyz_v, packed_v = xyz[sel], packed[sel]
        else:
            assert (cloud.height, cloud.width, cloud.is_dense) == (1, int(valid.sum()), True)
            xyz_v, packed_v = xyz, packed
        z = depth[valid].astype(np.float64) / 1000.0
        rays, ok = target.unproject(np.stack([uu[valid], vv[valid]], -1).astype(np.float64))
        assert ok.all()
        want = np.column_stack([rays * z[:, None], z])
        np.testing.assert_allclose(xyz_v, want, rtol=2e-6, atol=1e-6)
        c = rgb[valid].astype(np.uint32)
        np.testing.assert_array_equal(packed_v, (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2])


def test_points_without_an_rgb_image_in_reach_are_counted(tmp_path: Path) -> None:
    """An RGB image farther than rgb_max_offset from a depth stamp gives no cloud for that frame, counted."""
    src = tmp_path / 'in'
    write_synthetic_bag(src, frames=2, with_rgb=True)

    def shift(topic: str, k: int, msg: Any) -> Any:
        if topic.endswith('image_rect_color'):  # 50 ms after the depth stamp
            msg.header.stamp.nanosec += 50_000_000
        return msg

    rewrite_bag(src, tmp_path / 'shifted', shift)
    summary = register_bag(tmp_path / 'shifted', tmp_path / 'out', values=VALUES, points=True)
    assert (summary.frames_out, summary.points_out, summary.points_without_rgb) == (2, 0, 2)
    summary = register_bag(
        tmp_path / 'shifted', tmp_path / 'out2', values={**VALUES, 'rgb_max_offset': 0.06}, points=True
    )
    assert (summary.points_out, summary.points_without_rgb) == (2, 0)
