# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
tmrp_bag register-many on a real dask LocalCluster (worker processes on loopback): outputs bit-identical to
register, a truncated bag among good ones, a worker killed mid-bag, a re-run that skips.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from typing import TYPE_CHECKING, Any

import pytest

from tmrp_ros.bag import main, register_bag
from tmrp_ros.bag.fleet import SUMMARY_NAME, collect_inputs, register_many
from tmrp_ros.bag.reader import UsageError
from tmrp_ros.ros.launching import config_path
from tmrp_ros.ros.params import load_yaml
from tmrp_ros.testing import read_bag, write_synthetic_bag

if TYPE_CHECKING:
    from pathlib import Path

pytest.importorskip('rosbags')
pytest.importorskip('distributed')

VALUES = load_yaml(config_path('synthetic.yaml')) | {'channels': ['ir']}
OPTIONS = {'values': VALUES}


def _contents(path: Path) -> dict[str, dict[int, bytes]]:
    """topic -> stamp -> the message's data bytes (images) or calibration (camera_infos)."""
    out: dict[str, dict[int, bytes]] = {}
    for topic, msgs in read_bag(path).items():
        out[topic] = {
            s: bytes(m.data) if hasattr(m, 'data') else repr((m.width, m.height, list(m.k), list(m.p))).encode()
            for s, m in msgs.items()
        }
    return out


def _bags(folder: Path, n: int, **kwargs: Any) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n):
        path = folder / f'bag{k}'
        write_synthetic_bag(path, frames=kwargs.get('frames', 3), source_size=kwargs.get('source', (80, 72)),
                            target_size=kwargs.get('target', (320, 180)))  # fmt: skip
        paths.append(path)
    return paths


def _sequential(bags: list[Path], out: Path) -> dict[str, dict[str, dict[int, bytes]]]:
    out.mkdir()
    want = {}
    for bag in bags:
        register_bag(bag, out / bag.name, values=VALUES)
        want[bag.name] = _contents(out / bag.name)
    return want


def test_outputs_equal_register_and_a_rerun_skips(tmp_path: Path) -> None:
    """4 bags on 2 workers: each output bit-identical to register's; the summary JSON; a re-run does no work."""
    bags = _bags(tmp_path / 'in', 4)
    want = _sequential(bags, tmp_path / 'seq')
    results = register_many([tmp_path / 'in'], tmp_path / 'out', options=OPTIONS, workers=2, progress=False)
    assert [r.status for r in results] == ['done'] * 4
    assert [r.frames_out for r in results] == [3] * 4
    for bag in bags:
        assert _contents(tmp_path / 'out' / bag.name) == want[bag.name]
    doc = json.loads((tmp_path / 'out' / SUMMARY_NAME).read_text())
    assert doc['totals']['done'] == 4
    assert doc['totals']['frames_out'] == 12
    assert len({b['worker'] for b in doc['bags']}) >= 1
    again = register_many([tmp_path / 'in'], tmp_path / 'out', options=OPTIONS, workers=2, progress=False)
    assert [r.status for r in again] == ['skipped'] * 4
    assert json.loads((tmp_path / 'out' / SUMMARY_NAME).read_text())['totals']['skipped'] == 4


def test_a_truncated_bag_fails_with_its_reason_and_the_others_finish(tmp_path: Path, capsys: Any) -> None:
    bags = _bags(tmp_path / 'in', 3)
    data = next(p for p in bags[1].iterdir() if p.suffix == '.db3')
    blob = data.read_bytes()
    data.write_bytes(blob[: len(blob) // 2])
    listing = tmp_path / 'bags.txt'
    listing.write_text('# the fleet\n' + '\n'.join(f'in/{b.name}' for b in bags) + '\n')
    args = ['register-many', str(listing), '--out-dir', str(tmp_path / 'out'), '--workers', '2', '--no-progress']
    assert main([*args, '--params-file', str(config_path('synthetic.yaml')), '-p', "channels:=['ir']"]) == 1
    text = capsys.readouterr().out
    assert 'bag1  failed' in text
    assert 'truncated or corrupted' in text or 'malformed' in text
    assert (tmp_path / 'out' / 'bag0').is_dir()
    assert (tmp_path / 'out' / 'bag2').is_dir()
    assert not (tmp_path / 'out' / 'bag1').exists()
    assert not list((tmp_path / 'out').glob('.*partial*'))


def test_a_worker_killed_mid_bag_leaves_every_output_complete(tmp_path: Path) -> None:
    """SIGKILL the worker writing a bag (its pid names the staging folder): the bag is redone elsewhere, exactly."""
    bags = _bags(tmp_path / 'in', 4, frames=20, source=(160, 144), target=(1280, 720))
    want = _sequential(bags, tmp_path / 'seq')
    out = tmp_path / 'out'
    killed: list[int] = []
    box: dict[str, Any] = {}

    def run() -> None:
        box['results'] = register_many([tmp_path / 'in'], out, options=OPTIONS, workers=2, progress=False)

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.monotonic() + 120
    while not killed and thread.is_alive() and time.monotonic() < deadline:
        for staging in out.glob('.*.partial-*') if out.exists() else []:
            if any(staging.iterdir()):  # the writer has started: the bag is mid-way
                pid = int(staging.name.rsplit('-', 1)[1])
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                break
        time.sleep(0.01)
    thread.join(timeout=300)
    assert killed, 'no bag was caught in progress'
    results = box['results']
    assert [r.status for r in results] == ['done'] * 4, [(r.status, r.reason) for r in results]
    for bag in bags:
        assert _contents(out / bag.name) == want[bag.name]
    assert not list(out.glob('.*partial*'))


def test_inputs_folders_lists_and_mistakes(tmp_path: Path) -> None:
    bags = _bags(tmp_path / 'in', 2)
    (tmp_path / 'list.txt').write_text(f'{bags[1]}\n\n{bags[0]}\nin/bag1\n')
    assert collect_inputs([tmp_path / 'list.txt', tmp_path / 'in']) == [bags[1].resolve(), bags[0].resolve()]
    with pytest.raises(UsageError, match='no such bag'):
        collect_inputs([tmp_path / 'nope'])
    (tmp_path / 'empty').mkdir()
    with pytest.raises(UsageError, match='no bag in it'):
        collect_inputs([tmp_path / 'empty'])
    (tmp_path / 'other' / 'bag0').mkdir(parents=True)
    (tmp_path / 'other' / 'bag0' / 'metadata.yaml').write_text('x')
    with pytest.raises(UsageError, match='two inputs would write'):
        register_many([tmp_path / 'in', tmp_path / 'other'], tmp_path / 'out', options=OPTIONS, progress=False)
    with pytest.raises(UsageError, match='unknown parameter'):
        register_many([tmp_path / 'in'], tmp_path / 'out', options={'values': {'metod': 'x'}}, progress=False)
    args = ['register-many', str(tmp_path / 'nope'), '--out-dir', str(tmp_path / 'o')]
    assert main(args) == 2
