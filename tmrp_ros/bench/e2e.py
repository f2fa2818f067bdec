# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
End-to-end benchmark: publisher process -> tmrp_register_node process -> subscriber (this process).

``python -m tmrp_ros.bench.e2e [--experiments 1,2] [--rate 30] [--seconds 15]`` runs, per experiment, the synthetic
publisher (depth + camera_infos, optionally IR) at a fixed rate, the node, and a subscriber here, all on the same
machine on a private localhost-only ROS domain. It prints delivered frames/s, latency (header stamp to the
subscriber's callback, median and p95) and the node's own processing time (and of it registering and publishing)
and drops from /diagnostics. Beside each experiment a ``floor`` row runs the same publisher and subscriber with
:mod:`tmrp_ros.bench.null_node` in the node's place: it answers every depth frame with a prebuilt image of the
registered size, so its row is what publishing and transporting that image costs on this machine (``--no-floor``
skips it).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tmrp_ros.core.registration import METHODS
from tmrp_ros.process.cli import ArgumentParser, comma_list
from tmrp_ros.process.threads import configure_threading
from tmrp_ros.ros.launching import config_path, local_ros_env, ros_process

if TYPE_CHECKING:
    from collections.abc import Callable

__all__ = ['main', 'watch_outputs']


def watch_outputs(
    node: Any, on_latency: Callable[[float], None], status_name: str = 'tmrp_register_node'
) -> dict[str, str]:
    """
    Subscribe node to the registered depth and /diagnostics.

    on_latency gets each output's latency (ms, header stamp to this callback); the returned dict holds the latest
    /diagnostics key/values of the status whose name contains status_name (the register node's, or the null node's).
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Image

    diag: dict[str, str] = {}

    def on_image(msg: Any) -> None:
        now = node.get_clock().now().nanoseconds
        on_latency((now - (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)) / 1e6)

    def on_diag(msg: Any) -> None:
        for st in msg.status:
            if status_name in st.name:
                diag.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(Image, 'depth_registered/image_rect', on_image, 5)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    return diag


def _measure(seconds: float, warmup: float, startup_timeout: float, status_name: str) -> dict[str, Any]:
    import rclpy
    from rclpy.node import Node

    rclpy.init()
    node = Node('tmrp_e2e_subscriber')
    arrivals: list[tuple[float, float]] = []
    diag = watch_outputs(node, lambda latency_ms: arrivals.append((time.monotonic(), latency_ms)), status_name)
    end = time.monotonic() + startup_timeout
    while not arrivals and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    end = time.monotonic() + warmup
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    arrivals.clear()
    start_diag = dict(diag)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    lat = sorted(b for _, b in arrivals)
    times = [a for a, _ in arrivals]

    def delta(key: str) -> int:
        return int(diag.get(key, 0)) - int(start_diag.get(key, 0))

    return {
        'frames': len(arrivals),
        'fps': (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0,
        'lat_med': statistics.median(lat) if lat else float('nan'),
        'lat_p95': lat[min(len(lat) - 1, int(0.95 * len(lat)))] if lat else float('nan'),
        'proc_med': diag.get('processing_ms_median', 'nan'),
        'reg_med': diag.get('register_ms_median', 'nan'),
        'pub_med': diag.get('publish_ms_median', 'nan'),
        'frames_in': delta('frames_in'),
        'dropped': delta('dropped_total'),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per experiment."""
    parser = ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--experiments', type=comma_list(('1', '2')), default=['1', '2'], help='1, 2 or 1,2')
    parser.add_argument('--rate', type=float, default=30.0, help='publisher rate, Hz')
    parser.add_argument('--seconds', type=float, default=15.0, help='measured seconds per experiment')
    parser.add_argument('--warmup', type=float, default=3.0)
    parser.add_argument('--method', choices=METHODS, default='zbuffer')
    parser.add_argument('--ir', action='store_true', help='also register the IR channel')
    parser.add_argument('--no-floor', action='store_true', help='skip the transport floor (the null node) rows')
    parser.add_argument('--pin-threads', action='store_true', help='run the node with pin_threads:=true (see README)')
    args = parser.parse_args(argv)
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    env = local_ros_env(int(os.environ['ROS_DOMAIN_ID']) if 'ROS_DOMAIN_ID' in os.environ else None)
    os.environ.update(env)
    print(
        f'end-to-end: publisher -> node -> subscriber, {os.cpu_count()} CPUs shared, publisher at '
        f'{args.rate:.0f} Hz, method {args.method}{" + IR" if args.ir else ""}, {args.seconds:.0f} s measured'
        + (', the node pinned per frame (pin_threads true)' if args.pin_threads else '')
    )
    print(
        f'{"exp":>5} {"sizes":>20} {"frames/s":>9} {"lat med ms":>10} {"lat p95 ms":>10} {"node ms":>8} '
        f'{"reg ms":>7} {"pub ms":>7} {"in":>5} {"out":>5} {"dropped":>7}'
    )
    logs = Path(tempfile.mkdtemp(prefix='tmrp_e2e_'))
    sizes = {'1': '320x288->2560x1440', '2': '640x576->4096x3072'}
    for exp in args.experiments:
        pub = [
            '-p',
            f'rate:={args.rate}',
            '-p',
            f'experiment:={exp}',
            '-p',
            'publish_rgb:=false',
            '-p',
            f'publish_ir:={"true" if args.ir else "false"}',
        ]
        node = [
            '--params-file',
            str(config_path('synthetic.yaml')),
            '-p',
            f'method:={args.method}',
            '-p',
            'diagnostics_period:=0.5',
        ]
        if args.ir:
            node += ['-p', "channels:=['ir']"]
        if args.pin_threads:
            node += ['-p', 'pin_threads:=true']
        runs = [('node', 'tmrp_ros.ros.node', node, 'tmrp_register_node')]
        if not args.no_floor:
            runs.append(('floor', 'tmrp_ros.bench.null_node', [], 'tmrp_null_node'))
        for label, module, module_args, status in runs:
            with (
                ros_process('tmrp_ros.ros.synthetic_publisher', pub, env=env, log=logs / f'pub{exp}_{label}.log'),
                ros_process(module, module_args, env=env, log=logs / f'{label}{exp}.log'),
            ):
                r = _measure(args.seconds, args.warmup, 180.0, status)
            name = exp if label == 'node' else 'floor'
            print(
                f'{name:>5} {sizes[exp]:>20} {r["fps"]:9.1f} {r["lat_med"]:10.1f} {r["lat_p95"]:10.1f} '
                f'{float(r["proc_med"]):8.1f} {float(r["reg_med"]):7.1f} {float(r["pub_med"]):7.1f} '
                f'{r["frames_in"]:5d} {r["frames"]:5d} {r["dropped"]:7d}',
                flush=True,
            )
    print(f'logs: {logs}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
