# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
``python -m tmrp_ros.bench.edges``: what edge completion and the RGB guide cost, against the mesh alone.

In one process, frame by frame in turn (machines are noisy): zbuffer with ``edge_completion=False`` (the mesh),
with edge completion (the default) and with the RGB guide, on the ray-cast scene at the paper's sizes (uint16 depth,
the target's ray-cast colour image as the guide), quiet and with an unrelated spinning process on one core. Prints
medians and the ratios to the mesh alone.
"""

from __future__ import annotations

import statistics
import sys
import time
from typing import Any

from tmrp_ros.process.cli import ArgumentParser, comma_list
from tmrp_ros.process.threads import configure_threading

EXPERIMENTS = {'1': ((320, 288), (2560, 1440)), '2': ((640, 576), (4096, 3072)), 's': ((320, 288), (1280, 720))}


def _times(experiment: str, frames: int, busy: Any) -> dict[str, dict[str, float]]:
    from tmrp_ros.core import Registration
    from tmrp_ros.core import synthetic as syn
    from tmrp_ros.evaluate.scenes import SCENES

    src_size, dst_size = EXPERIMENTS[experiment]
    source, target, t = syn.camera_pair(src_size, dst_size)
    scene = SCENES['objects']
    depth, rgbs = [], []
    for k in range(2):
        frame = syn.render_frame(source, target, t, t=0.5 * k)
        assert frame.truth is not None
        depth.append(frame.depth_mm)
        rgbs.append(scene.rgb(frame.truth.material, frame.truth.depth_m))
    runs = {
        'mesh': (Registration(source, target, t, edge_completion=False), False),
        'edges': (Registration(source, target, t), False),
        'edges+rgb': (Registration(source, target, t), True),
    }
    for reg, guided in runs.values():  # warm (compile or load) and touch every buffer
        for d, g in zip(depth, rgbs, strict=True):
            reg.register(d, guide=g if guided else None)
    out: dict[str, dict[str, float]] = {}
    for phase in ('quiet', 'loaded'):
        busy.busy(phase == 'loaded')
        time.sleep(0.2)
        got: dict[str, list[float]] = {name: [] for name in runs}
        for k in range(frames):
            for name, (reg, guided) in runs.items():
                t0 = time.perf_counter()
                reg.register(depth[k % 2], guide=rgbs[k % 2] if guided else None)
                got[name].append(time.perf_counter() - t0)
        out[phase] = {name: 1000.0 * statistics.median(v) for name, v in got.items()}
    busy.busy(False)
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the medians and ratios of each experiment."""
    configure_threading()
    parser = ArgumentParser(prog='python -m tmrp_ros.bench.edges', description=__doc__)
    parser.add_argument('--experiments', type=comma_list(tuple(EXPERIMENTS)), default=['1', 's'])
    parser.add_argument('--frames', type=int, default=30, help='timed frames per variant and phase')
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error(f'--frames must be >= 1, got {args.frames}')
    from tmrp_ros.bench.core import BusyCore

    print('exp  size                   phase    mesh ms  edges ms  (x mesh)  edges+rgb ms  (x mesh)')
    with BusyCore() as busy:
        for exp in args.experiments:
            (sw, sh), (tw, th) = EXPERIMENTS[exp]
            res = _times(exp, args.frames, busy)
            for phase, ms in res.items():
                print(
                    f'{exp:>3}  {f"{sw}x{sh}->{tw}x{th}":21s}  {phase:7s}  {ms["mesh"]:7.2f}  {ms["edges"]:8.2f}  '
                    f'({ms["edges"] / ms["mesh"]:.3f})  {ms["edges+rgb"]:12.2f}  ({ms["edges+rgb"] / ms["mesh"]:.2f})',
                    flush=True,
                )
    return 0


if __name__ == '__main__':
    sys.exit(main())
