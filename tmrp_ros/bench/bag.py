# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline throughput of ``tmrp_bag register``: frames/s at the paper's sizes, bag reading and writing included.

``python -m tmrp_ros.bench.bag [--frames 60] [--experiments 1,2] [--repeats 3]`` writes a synthetic bag (16UC1 depth +
camera_infos) into a temporary folder, registers it into sqlite3 and mcap outputs ``--repeats`` times each and prints
the median frames/s (with the slowest and fastest run: this host's timing moves by tens of percent). The baseline,
run in the same process, is the core alone: ``Registration.register`` on the same frames, both cores, no bag.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from tmrp_ros.bag.register import register_bag
from tmrp_ros.bench.core import frame_times
from tmrp_ros.core import warm_up
from tmrp_ros.process.cli import ArgumentParser
from tmrp_ros.process.memory import keep_large_allocations
from tmrp_ros.process.threads import configure_threading
from tmrp_ros.ros.launching import config_path
from tmrp_ros.ros.params import load_yaml
from tmrp_ros.testing import write_synthetic_bag

SIZES = {'1': ((320, 288), (2560, 1440)), '2': ((640, 576), (4096, 3072))}


def _core_only(src_size: tuple[int, int], dst_size: tuple[int, int], method: str, frames: int) -> float:
    """Frames/s of Registration.register alone (median per-frame time) on the bag's scene."""
    from tmrp_ros.core import Registration
    from tmrp_ros.core.synthetic import camera_pair, render_frame

    source, target, t = camera_pair(src_size, dst_size, distorted=False)  # as write_synthetic_bag
    depth = [render_frame(source, t=0.1 * k).depth_mm for k in range(4)]
    reg = Registration(source, target, t, method)  # type: ignore[arg-type]
    times = frame_times(reg, depth, frames)
    return 1.0 / statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    """Run and print the table."""
    parser = ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--frames', type=int, default=60)
    parser.add_argument('--experiments', default='1,2')
    parser.add_argument('--method', default='zbuffer')
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args(argv)
    keep_large_allocations()  # as tmrp_bag does (first: before threads start)
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    warm_up((args.method,))
    values = load_yaml(config_path('synthetic.yaml')) | {'method': args.method}
    tmp = Path(tempfile.mkdtemp(prefix='tmrp_bag_bench_'))
    print(
        f'tmrp_bag register throughput, {args.frames} frames, method {args.method} (reading, registering, '
        'serializing and writing included)'
    )
    print(
        f'{"exp":>3} {"sizes":>22} {"in":>8} {"out":>8} {"frames/s":>9} {"slow":>6} {"fast":>6} {"MB/s out":>9} '
        f'{"core only":>10} {"ratio":>6}'
    )
    try:
        for exp in args.experiments.split(','):
            src_size, dst_size = SIZES[exp]
            src = tmp / f'in{exp}'
            write_synthetic_bag(src, frames=args.frames, source_size=src_size, target_size=dst_size, with_ir=False)
            core_fps = _core_only(src_size, dst_size, args.method, args.frames)
            for storage in ('sqlite3', 'mcap'):
                rates = []
                size = 0.0
                for _ in range(max(1, args.repeats)):
                    out = tmp / f'out{exp}_{storage}'
                    t0 = time.perf_counter()
                    summary = register_bag(src, out, values=values, storage=storage)
                    dt = time.perf_counter() - t0
                    rates.append(summary.frames_out / dt)
                    size = sum(p.stat().st_size for p in out.rglob('*') if p.is_file()) / 1e6 / args.frames
                    shutil.rmtree(out)
                fps = statistics.median(rates)
                print(
                    f'{exp:>3} {f"{src_size[0]}x{src_size[1]}->{dst_size[0]}x{dst_size[1]}":>22} {"sqlite3":>8} '
                    f'{storage:>8} {fps:9.1f} {min(rates):6.1f} {max(rates):6.1f} {size * fps:9.1f} '
                    f'{core_fps:10.1f} {fps / core_fps:6.2f}',
                    flush=True,
                )
            shutil.rmtree(src)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
