# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Soak test: publisher -> tmrp_register_node -> subscriber for minutes, watching memory, latency and drops over time.

``python -m tmrp_ros.bench.soak --minutes 10`` (``tmrp_soak``) runs the synthetic publisher at experiment #1 and 30 Hz,
the node, and a subscriber here, on a private localhost-only ROS domain. Every ``--interval`` seconds it prints a
row: elapsed time, the node's resident memory (VmRSS of its process), frames delivered in the interval, latency
(header stamp to the subscriber's callback) median and p95, and the node's own counters from /diagnostics (frames
in, dropped). At the end: the time from starting the node to its first registered frame (``--cold``: the node starts
with an empty numba cache of its own), the RSS drift from the
first row to the last, the latency trend (median of the last third of the rows against the first third), and a PNG
of RSS and latency over time (``--png``, default soak.png). Bounded: it stops by itself after ``--minutes``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tmrp_ros.core.registration import METHODS
from tmrp_ros.process.cli import ArgumentParser
from tmrp_ros.process.threads import configure_threading
from tmrp_ros.ros.launching import config_path, local_ros_env, ros_process

__all__ = ['Row', 'draw_plot', 'main', 'rss_mib']


def rss_mib(pid: int) -> float:
    """Resident memory of a process (VmRSS), MiB; NaN when it cannot be read."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


Row = dict[str, float]


def _soak(pid: int, t_spawn: float, minutes: float, interval: float, startup_timeout: float) -> tuple[float, list[Row]]:
    """Subscribe, wait for the first frame, then sample every interval seconds; returns (startup s, rows)."""
    import rclpy
    from rclpy.node import Node

    from tmrp_ros.bench.e2e import watch_outputs

    rclpy.init()
    node = Node('tmrp_soak_subscriber')
    latencies: list[float] = []
    diag = watch_outputs(node, latencies.append)
    rows: list[Row] = []
    try:
        end = time.monotonic() + startup_timeout
        while not latencies and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not latencies:
            msg = f'no registered frame within {startup_timeout:.0f} s of starting the node'
            raise RuntimeError(msg)
        startup = time.monotonic() - t_spawn
        t0 = time.monotonic()
        stop = t0 + 60.0 * minutes
        while time.monotonic() < stop:
            latencies.clear()
            t_end = min(stop, time.monotonic() + interval)
            while time.monotonic() < t_end:
                rclpy.spin_once(node, timeout_sec=0.05)
            lat = sorted(latencies)
            rows.append(
                {
                    't_s': time.monotonic() - t0,
                    'rss_mib': rss_mib(pid),
                    'frames': float(len(lat)),
                    'fps': len(lat) / interval,
                    'lat_med': statistics.median(lat) if lat else float('nan'),
                    'lat_p95': lat[min(len(lat) - 1, int(0.95 * len(lat)))] if lat else float('nan'),
                    'node_in': float(diag.get('frames_in', 'nan')),
                    'node_dropped': float(diag.get('dropped_total', 'nan')),
                }
            )
            _print_row(rows[-1])
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return startup, rows


_HEADER = (
    f'{"t s":>7} {"RSS MiB":>8} {"frames":>7} {"fps":>6} {"lat med":>8} {"lat p95":>8} {"node in":>8} {"dropped":>8}'
)


def _print_row(r: Row) -> None:
    print(
        f'{r["t_s"]:7.0f} {r["rss_mib"]:8.1f} {r["frames"]:7.0f} {r["fps"]:6.1f} {r["lat_med"]:8.1f} '
        f'{r["lat_p95"]:8.1f} {r["node_in"]:8.0f} {r["node_dropped"]:8.0f}',
        flush=True,
    )


def draw_plot(rows: list[Row], path: Path) -> None:
    """A PNG of RSS (top) and latency median / p95 (bottom) over time, drawn with OpenCV."""
    import cv2

    width, height, margin = 900, 560, 60
    img = np.full((height, width, 3), 255, np.uint8)
    t = np.array([r['t_s'] for r in rows], np.float64)
    panels = (
        ('node RSS, MiB', [('rss_mib', (200, 80, 0))], 0),
        ('latency, ms (green: median, red: p95)', [('lat_med', (0, 120, 0)), ('lat_p95', (0, 0, 200))], 1),
    )
    panel_h = (height - 3 * margin) // 2
    t_max = max(float(t.max()) if t.size else 1.0, 1e-9)
    for title, series, k in panels:
        top = margin + k * (panel_h + margin)
        cv2.rectangle(img, (margin, top), (width - margin, top + panel_h), (0, 0, 0), 1)
        values = np.array([[r[key] for r in rows] for key, _ in series], np.float64)
        finite = values[np.isfinite(values)]
        lo = float(finite.min()) if finite.size else 0.0
        hi = float(finite.max()) if finite.size else 1.0
        lo, hi = (lo - 1.0, hi + 1.0) if hi - lo < 2.0 else (lo, hi)
        cv2.putText(img, title, (margin, top - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
        for label, y in ((f'{hi:.1f}', top + 12), (f'{lo:.1f}', top + panel_h - 4)):
            cv2.putText(img, label, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        for (_, colour), vals in zip(series, values, strict=True):
            ok = np.isfinite(vals)
            xs = margin + (t[ok] / t_max) * (width - 2 * margin)
            ys = top + panel_h - (vals[ok] - lo) / (hi - lo) * panel_h
            pts = np.stack([xs, ys], axis=1).round().astype(np.int32)
            if len(pts) > 1:
                cv2.polylines(img, [pts], False, colour, 2, cv2.LINE_AA)
            for p in pts:
                cv2.circle(img, (int(p[0]), int(p[1])), 3, colour, -1, cv2.LINE_AA)
    cv2.putText(
        img, f'time, s (0 .. {t_max:.0f})', (width // 2 - 60, height - 15), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1
    )
    cv2.imwrite(str(path), img)


def summarize(startup_s: float, rows: list[Row]) -> list[str]:
    """The closing lines: start-up, RSS drift, latency trend, drops."""
    lines = [f'node start -> first registered frame: {startup_s:.1f} s']
    if not rows:
        return lines
    third = max(1, len(rows) // 3)
    first = [r['lat_med'] for r in rows[:third] if np.isfinite(r['lat_med'])]
    last = [r['lat_med'] for r in rows[-third:] if np.isfinite(r['lat_med'])]
    drift = rows[-1]['rss_mib'] - rows[0]['rss_mib']
    peak = max(r['rss_mib'] for r in rows)
    lines.append(
        f'RSS: first {rows[0]["rss_mib"]:.1f} MiB, last {rows[-1]["rss_mib"]:.1f}, peak {peak:.1f}: drift {drift:+.1f} MiB'
    )
    if first and last:
        a, b = statistics.median(first), statistics.median(last)
        lines.append(f'latency median: first third {a:.1f} ms, last third {b:.1f} ms ({b - a:+.1f} ms)')
    frames = sum(r['frames'] for r in rows)
    lines.append(
        f'delivered {frames:.0f} frames ({frames / max(rows[-1]["t_s"], 1e-9):.1f} /s); node: '
        f'{rows[-1]["node_in"]:.0f} in, {rows[-1]["node_dropped"]:.0f} dropped'
    )
    return lines


def main(argv: list[str] | None = None) -> int:
    """Run the soak and print the table, the summary and where the picture is."""
    parser = ArgumentParser(prog='tmrp_soak', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--minutes', type=float, default=10.0, help='how long to run (default 10)')
    parser.add_argument('--interval', type=float, default=30.0, help='seconds per row (default 30)')
    parser.add_argument('--rate', type=float, default=30.0, help='publisher rate, Hz (default 30)')
    parser.add_argument('--experiment', choices=('1', '2'), default='1')
    parser.add_argument('--method', choices=METHODS, default='zbuffer')
    parser.add_argument('--png', type=Path, default=Path('soak.png'), help='the plot (default soak.png)')
    parser.add_argument('--startup-timeout', type=float, default=300.0)
    parser.add_argument(
        '--cold',
        action='store_true',
        help='the node gets an empty numba cache of its own (a first start after install without tmrp_ros_precompile)',
    )
    args = parser.parse_args(argv)
    for name in ('minutes', 'interval', 'rate', 'startup_timeout'):
        if not getattr(args, name) > 0:
            parser.error(f'--{name.replace("_", "-")} must be > 0, got {getattr(args, name)}')
    configure_threading()
    env = local_ros_env(int(os.environ['ROS_DOMAIN_ID']) if 'ROS_DOMAIN_ID' in os.environ else None)
    os.environ.update(env)
    logs = Path(tempfile.mkdtemp(prefix='tmrp_soak_'))
    pub = ['-p', f'rate:={args.rate}', '-p', f'experiment:={args.experiment}', '-p', 'publish_rgb:=false']
    pub += ['-p', 'publish_ir:=false']
    node = ['--params-file', str(config_path('synthetic.yaml')), '-p', f'method:={args.method}']
    node += ['-p', 'diagnostics_period:=1.0']
    print(
        f'soak: publisher -> node -> subscriber, experiment #{args.experiment} at {args.rate:.0f} Hz, method '
        f'{args.method}, {args.minutes:g} min, a row every {args.interval:g} s; logs in {logs}'
    )
    with ros_process('tmrp_ros.ros.synthetic_publisher', pub, env=env, log=logs / 'publisher.log'):
        t_spawn = time.monotonic()
        node_env = env | ({'NUMBA_CACHE_DIR': str(logs / 'empty_numba_cache')} if args.cold else {})
        with ros_process('tmrp_ros.ros.node', node, env=node_env, log=logs / 'node.log') as proc:
            print(_HEADER, flush=True)
            try:
                startup, rows = _soak(proc.pid, t_spawn, args.minutes, args.interval, args.startup_timeout)
            except RuntimeError as err:
                print(f'tmrp_soak: {err} (see {logs / "node.log"})', file=sys.stderr)
                return 1
    for line in summarize(startup, rows):
        print(line)
    if rows:
        draw_plot(rows, args.png)
        print(f'plot: {args.png}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
