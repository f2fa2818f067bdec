# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""python -m tmrp_ros.evaluate at the small size (as CI runs it): the report, its pictures, and what it must show."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
import pytest

from tmrp_ros.evaluate import metrics
from tmrp_ros.evaluate.__main__ import DEFAULT_DATA, main

if TYPE_CHECKING:
    from pathlib import Path


@pytest.fixture(scope='module')
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('evaluation')
    scenes = 'objects,person,workbench,grazing,person_same_colour'
    assert main(['--size', 'small', '--out', str(out), '--scenes', scenes]) == 0
    return out


def test_the_report_holds_the_tables_and_pictures(report: Path) -> None:
    text = (report / 'report.md').read_text()
    assert '| person | zbuffer+rgb |' in text
    assert '| person | zbuffer-mesh |' in text
    for name in ('person_errors.png', 'person_band_zoom.png', 'person_side_by_side.jpg'):
        assert (report / name).stat().st_size > 1000
        assert f'![{name}]({name})' in text
    if (DEFAULT_DATA / 'azure-kinect' / 'recording.mkv').exists():
        assert '| Azure Kinect (NFOV_UNBINNED -> 720P) | zbuffer | k4a |' in text


def test_edge_completion_fills_the_band_and_changes_nothing_elsewhere(report: Path) -> None:
    """Against the mesh alone: the band far better filled, outside it the same coverage, errors and MAE."""
    figures = json.loads((report / 'report.json').read_text())['scenes']
    for scene in ('objects', 'person', 'workbench', 'grazing'):
        edges, mesh = figures[scene]['zbuffer'], figures[scene]['zbuffer-mesh']
        assert edges['band_right'] > mesh['band_right'] + 0.08, scene
        assert edges['coverage'] >= mesh['coverage'] - 1e-4
        # (at this size a 6 mm cable is thinner than a depth pixel: rows that never sample it are wrong for all)
        assert edges['wrong'] <= mesh['wrong'] + 1e-4
        assert edges['false_fill'] <= mesh['false_fill'] + 5e-4
        assert edges['mae_mm'] <= 1.1 * mesh['mae_mm']


def test_the_rgb_guide_improves_the_band_and_same_colours_do_no_harm(report: Path) -> None:
    figures = json.loads((report / 'report.json').read_text())['scenes']
    for scene in ('objects', 'person', 'workbench', 'grazing'):
        plain, guided = figures[scene]['zbuffer'], figures[scene]['zbuffer+rgb']
        assert guided['band_right'] >= plain['band_right'], scene
        assert guided['band_wrong'] < plain['band_wrong'], scene
    plain, guided = figures['person_same_colour']['zbuffer'], figures['person_same_colour']['zbuffer+rgb']
    assert guided['band_right'] >= plain['band_right'] - 0.001
    assert guided['band_wrong'] <= plain['band_wrong'] + 0.001


def test_a_typo_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(['--scenes', 'persn'])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'persn' in err[0]  # noqa: PT018


def test_the_band_is_both_sides_of_a_projected_edge() -> None:
    """Hand-drawn: a 1 m box before a 2 m wall, identity cameras 4x: the band spans 1.5 source px each side."""
    from tmrp_ros.core import CameraModel, RigidTransform

    src = CameraModel(width=16, height=12, K=np.array([[20.0, 0, 7.5], [0, 20.0, 5.5], [0, 0, 1]], float))
    dst = CameraModel(width=64, height=48, K=np.array([[80.0, 0, 31.5], [0, 80.0, 23.5], [0, 0, 1]], float))
    depth = np.full((12, 16), 2.0)
    depth[:, :6] = 1.0
    edge = metrics.edge_samples(depth)
    assert edge[3:9, 5].all() and edge[3:9, 6].all() and not edge[3:9, 2].any() and not edge[3:9, 9].any()  # noqa: PT018
    band = metrics.edge_band(metrics.project_samples(src, dst, RigidTransform.identity(), depth, edge), (64, 48), 4.0)
    row = band[24]
    # samples 5 and 6 sit at target columns 21.5 and 25.5: within 1.5 * 4 + 0.5 px of them
    assert row[16:32].all() and not row[9:15].any() and not row[33:40].any()  # noqa: PT018


def test_unreadable_recordings_are_skipped_with_their_reason(tmp_path: Path) -> None:
    """A recording that is not one gets a note in the report, and the rest of the evaluation is written."""
    data = tmp_path / 'data'
    (data / 'azure-kinect').mkdir(parents=True)
    (data / 'realsense').mkdir()
    (data / 'azure-kinect' / 'recording.mkv').write_text('junk')
    (data / 'realsense' / 'single_depth_color_640x480.bag').write_text('junk')
    out = tmp_path / 'out'
    args = ['--size', 'small', '--scenes', 'person', '--methods', 'zbuffer', '--no-pictures', '--data', str(data)]
    assert main([*args, '--out', str(out)]) == 0
    text = (out / 'report.md').read_text()
    assert 'Azure Kinect recording skipped' in text and 'not a Matroska' in text  # noqa: PT018
    assert 'RealSense recording skipped' in text
    assert '| person | zbuffer |' in text
