# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline throughput of ``tmrp_bag register``: frames/s at the paper's sizes, bag reading and writing included.

``python -m tmrp_ros.bag_bench [--frames 60] [--experiments 1,2]`` writes a synthetic bag (16UC1 depth + camera_infos)
into a temporary folder, registers it into sqlite3 and mcap outputs and prints frames/s for each.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

from tmrp_ros.bag import register_bag
from tmrp_ros.bag_fixtures import write_synthetic_bag
from tmrp_ros.core import warm_up
from tmrp_ros.launching import config_path
from tmrp_ros.params import load_yaml

SIZES = {'1': ((320, 288), (2560, 1440)), '2': ((640, 576), (4096, 3072))}


def main(argv: list[str] | None = None) -> int:
    """Run and print the table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--frames', type=int, default=60)
    parser.add_argument('--experiments', default='1,2')
    parser.add_argument('--method', default='zbuffer')
    args = parser.parse_args(argv)
    warm_up((args.method,))
    values = load_yaml(config_path('synthetic.yaml')) | {'method': args.method}
    tmp = Path(tempfile.mkdtemp(prefix='tmrp_bag_bench_'))
    print(
        f'tmrp_bag register throughput, {args.frames} frames, method {args.method} (reading, registering, '
        'serializing and writing included)'
    )
    print(f'{"exp":>3} {"sizes":>22} {"in":>8} {"out":>8} {"frames/s":>9} {"MB/s out":>9}')
    try:
        for exp in args.experiments.split(','):
            src_size, dst_size = SIZES[exp]
            src = tmp / f'in{exp}'
            write_synthetic_bag(src, frames=args.frames, source_size=src_size, target_size=dst_size, with_ir=False)
            for storage in ('sqlite3', 'mcap'):
                out = tmp / f'out{exp}_{storage}'
                t0 = time.perf_counter()
                summary = register_bag(src, out, values=values, storage=storage)
                dt = time.perf_counter() - t0
                size = sum(p.stat().st_size for p in out.rglob('*') if p.is_file()) / 1e6
                print(
                    f'{exp:>3} {f"{src_size[0]}x{src_size[1]}->{dst_size[0]}x{dst_size[1]}":>22} {"sqlite3":>8} '
                    f'{storage:>8} {summary.frames_out / dt:9.1f} {size / dt:9.1f}',
                    flush=True,
                )
                shutil.rmtree(out)
            shutil.rmtree(src)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
