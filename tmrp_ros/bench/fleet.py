# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
``tmrp_bag register-many`` on a LocalCluster against the same bags run one after another with ``tmrp_bag register``.

``python -m tmrp_ros.bench.fleet [--bags 8] [--frames 30] [--experiment 1] [--workers 2] [--repeats 2]`` writes
``--bags`` synthetic bags (16UC1 depth + camera_infos, sqlite3) into a temporary folder, then, in rounds that
alternate the order, times (a) ``tmrp_bag register`` run as a command for each bag in turn, as a user would, and
(b) ``register_bag`` called for each bag in turn in this process (no start-up per bag) and (c) one
``tmrp_bag register-many`` command over the folder (commands include their process start-up). It prints the
median wall time of each, the ratio, that the outputs are identical, and where a bag's time goes, measured in this
process on one bag: reading (open + deserialize), registering (the core, one thread) and writing (serialize + store).
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from tmrp_ros.process.cli import ArgumentParser
from tmrp_ros.process.memory import keep_large_allocations
from tmrp_ros.process.threads import configure_threading
from tmrp_ros.ros.launching import config_path

SIZES = {'1': ((320, 288), (2560, 1440)), '2': ((640, 576), (4096, 3072))}


def _digest(out: Path) -> str:
    """A digest of every registered image's data in every output bag (the database files differ by their ids)."""
    from tmrp_ros.testing import read_bag

    h = hashlib.sha256()
    for bag in sorted(p for p in out.iterdir() if p.is_dir()):
        for topic, msgs in sorted(read_bag(bag).items()):
            for stamp in sorted(msgs):
                msg = msgs[stamp]
                if hasattr(msg, 'data'):
                    h.update(topic.encode())
                    h.update(bytes(msg.data))
    return h.hexdigest()[:16]


def _stages(bag: Path, frames: int) -> dict[str, float]:
    """Per-frame milliseconds of reading, registering (one thread) and writing one bag."""
    import numba
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from tmrp_ros.bag import messages as bagmsg
    from tmrp_ros.core import CameraModel, Registration
    from tmrp_ros.ros import msgconv
    from tmrp_ros.ros.params import load_yaml, validate

    settings = validate(load_yaml(config_path('synthetic.yaml')))
    t0 = time.perf_counter()
    depth: list[Any] = []
    infos: dict[str, Any] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg: Any = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype.endswith('CameraInfo'):
                infos[conn.topic] = msg
            elif 'depth' in conn.topic:
                depth.append(msgconv.image_to_array(msg))
    read_s = time.perf_counter() - t0
    source = CameraModel.from_camera_info(infos['/cam/depth/camera_info'], 'rectified')
    target = CameraModel.from_camera_info(infos['/cam/rgb/camera_info'], 'rectified')
    reg = Registration(source, target, settings.extrinsic, **settings.registration_options)
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        reg.register(depth[0])
        t0 = time.perf_counter()
        outs = [reg.register(d).depth.copy() for d in depth]
        register_s = time.perf_counter() - t0
    finally:
        numba.set_num_threads(previous)
    ts = get_typestore(Stores.ROS2_KILTED)
    tmp = Path(tempfile.mkdtemp(prefix='tmrp_fleet_stage_'))
    try:
        t0 = time.perf_counter()
        with Writer(tmp / 'out', version=9) as writer:
            conn = writer.add_connection('/cam/depth_registered/image_rect', 'sensor_msgs/msg/Image', typestore=ts)
            for k, out in enumerate(outs):
                hdr = bagmsg.header(ts, k, 'rgb')
                writer.write(conn, k, ts.serialize_cdr(bagmsg.image(ts, hdr, out), 'sensor_msgs/msg/Image'))
        write_s = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    n = max(1, len(depth))
    return {'read': 1e3 * read_s / n, 'register': 1e3 * register_s / n, 'write': 1e3 * write_s / n}


def main(argv: list[str] | None = None) -> int:
    """Run and print the comparison."""
    parser = ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--bags', type=int, default=8)
    parser.add_argument('--frames', type=int, default=30)
    parser.add_argument('--experiment', choices=tuple(SIZES), default='1')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--repeats', type=int, default=2)
    args = parser.parse_args(argv)
    configure_threading()
    keep_large_allocations()
    from tmrp_ros.bag.register import register_bag
    from tmrp_ros.core import warm_up
    from tmrp_ros.ros.params import load_yaml
    from tmrp_ros.testing import write_synthetic_bag

    warm_up(('zbuffer',))
    values = load_yaml(config_path('synthetic.yaml'))

    src_size, dst_size = SIZES[args.experiment]
    tmp = Path(tempfile.mkdtemp(prefix='tmrp_fleet_bench_'))
    exe = [sys.executable, '-m', 'tmrp_ros.bag']
    params = ['--params-file', str(config_path('synthetic.yaml'))]
    try:
        bags = tmp / 'bags'
        bags.mkdir()
        for k in range(args.bags):
            write_synthetic_bag(bags / f'bag{k}', frames=args.frames, source_size=src_size, target_size=dst_size,
                                with_ir=False)  # fmt: skip
        times: dict[str, list[float]] = {'sequential': [], 'in-process': [], 'register-many': []}
        digests: dict[str, str] = {}
        for r in range(args.repeats):
            order = ['sequential', 'in-process', 'register-many']
            if r % 2:
                order.reverse()
            for mode in order:
                out = tmp / f'out_{mode}'
                shutil.rmtree(out, ignore_errors=True)
                out.mkdir()
                t0 = time.monotonic()
                if mode == 'sequential':
                    for bag in sorted(bags.iterdir()):
                        cmd = [*exe, 'register', str(bag), str(out / bag.name), *params, '--no-progress']
                        subprocess.run(cmd, check=True, capture_output=True)
                elif mode == 'in-process':
                    for bag in sorted(bags.iterdir()):
                        register_bag(bag, out / bag.name, values=values)
                else:
                    cmd = [*exe, 'register-many', str(bags), '--out-dir', str(out), *params, '--no-progress']
                    subprocess.run([*cmd, '--workers', str(args.workers)], check=True, capture_output=True)
                times[mode].append(time.monotonic() - t0)
                print(f'  round {r + 1} {mode:<14} {times[mode][-1]:7.1f} s', flush=True)
                if r == 0:
                    digests[mode] = _digest(out)
                shutil.rmtree(out, ignore_errors=True)
        stages = _stages(bags / 'bag0', args.frames)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    frames = args.bags * args.frames
    seq, many = statistics.median(times['sequential']), statistics.median(times['register-many'])
    one = statistics.median(times['in-process'])
    print(
        f'tmrp_bag register-many: {args.bags} bags x {args.frames} frames, {src_size[0]}x{src_size[1]} -> '
        f'{dst_size[0]}x{dst_size[1]}, {args.workers} workers, medians over {args.repeats} rounds'
    )
    print(f'  one after another (tmrp_bag register per bag) {seq:7.1f} s  {frames / seq:6.1f} frames/s')
    print(f'  one after another in one process (register_bag) {one:5.1f} s  {frames / one:6.1f} frames/s')
    print(f'  register-many (LocalCluster)                  {many:7.1f} s  {frames / many:6.1f} frames/s')
    same = digests['sequential'] == digests['register-many'] == digests['in-process']
    print(
        f'  speed-up {seq / many:.2f}x against register per bag, {one / many:.2f}x against one process; identical: {same}'
    )
    print(
        f'  per frame of one bag, in this process: read {stages["read"]:.1f} ms, register (1 thread) '
        f'{stages["register"]:.1f} ms, write {stages["write"]:.1f} ms'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
