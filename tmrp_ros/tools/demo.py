# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The demo: synthetic publisher -> tmrp_register_node -> a viewer that saves pictures and prints rate and latency.

``python -m tmrp_ros.tools.demo [--out demo_out] [--seconds 10] [--experiment 1] [--method zbuffer]`` starts the
publisher and the node as processes on a private, localhost-only ROS domain, watches the outputs for a while and
writes ``overlay.png`` (registered depth coloured over the RGB image), ``side_by_side.png`` (the raw depth, upscaled,
next to that overlay) and ``registered_ir.png``, then prints frames/s and latency (median, p95) as the viewer saw
them and the node's own processing time from /diagnostics.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tmrp_ros.process.cli import ArgumentParser
from tmrp_ros.process.threads import configure_threading
from tmrp_ros.ros.launching import config_path, local_ros_env, ros_process

__all__ = ['colourize_depth', 'main', 'overlay']


def colourize_depth(depth: np.ndarray, near: float = 0.5, far: float = 3.5) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) BGR turbo colouring of a depth image (uint16 mm or float m) and its (H, W) validity mask."""
    d = depth.astype(np.float64) / 1000.0 if depth.dtype == np.uint16 else depth.astype(np.float64)
    valid = np.isfinite(d) & (d > 0)
    t = np.clip((np.where(valid, d, far) - near) / (far - near), 0, 1)
    colour = cv2.applyColorMap((255 * (1 - t)).astype(np.uint8), cv2.COLORMAP_TURBO)
    colour[~valid] = 0
    return colour, valid


def overlay(rgb: np.ndarray, depth: np.ndarray, alpha: float = 0.6) -> np.ndarray:
    """Registered depth coloured over the RGB image (BGR out); pixels without depth show the RGB image."""
    colour, valid = colourize_depth(depth)
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR).astype(np.float64)
    out = bgr.copy()
    out[valid] = (1 - alpha) * bgr[valid] + alpha * colour[valid]
    result: np.ndarray = out.astype(np.uint8)
    return result


def _run_viewer(args: argparse.Namespace, out_dir: Path) -> dict[str, Any]:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    from tmrp_ros.ros import msgconv

    rclpy.init()
    node = Node('tmrp_demo_viewer')
    latest: dict[str, dict[int, Any]] = {'reg': {}, 'rgb': {}, 'raw': {}, 'ir': {}}
    arrivals: list[tuple[float, float]] = []
    diag: dict[str, str] = {}

    def keep(kind: str, msg: Any) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        store = latest[kind]
        store[stamp] = msg
        while len(store) > 6:
            store.pop(min(store))
        if kind == 'reg':
            now = node.get_clock().now().nanoseconds
            arrivals.append((time.monotonic(), (now - stamp) / 1e6))

    def on_diag(msg: Any) -> None:
        for st in msg.status:
            if 'tmrp_register_node' in st.name:
                diag.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(Image, 'depth_registered/image_rect', lambda m: keep('reg', m), 5)
    node.create_subscription(Image, 'ir_registered/image', lambda m: keep('ir', m), 5)
    node.create_subscription(Image, 'rgb/image_rect_color', lambda m: keep('rgb', m), qos_profile_sensor_data)
    node.create_subscription(Image, 'depth/image_rect', lambda m: keep('raw', m), qos_profile_sensor_data)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    t_end = time.monotonic() + args.startup_timeout
    while time.monotonic() < t_end and not arrivals:
        rclpy.spin_once(node, timeout_sec=0.1)
    if not arrivals:
        node.destroy_node()
        rclpy.try_shutdown()
        msg = f'no registered frame within {args.startup_timeout} s (see {out_dir}/node.log)'
        raise SystemExit(msg)
    arrivals.clear()
    t_end = time.monotonic() + args.seconds
    while time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    common = sorted(set(latest['reg']) & set(latest['rgb']) & set(latest['raw']))
    with_ir = [stamp for stamp in common if stamp in latest['ir']]
    common = with_ir or common  # prefer a frame whose registered IR arrived too
    pictures = []
    if common:
        stamp = common[-1]
        reg = msgconv.image_to_array(latest['reg'][stamp])
        rgb = msgconv.image_to_array(latest['rgb'][stamp])
        raw = msgconv.image_to_array(latest['raw'][stamp])
        over = overlay(rgb, reg)
        raw_col, _ = colourize_depth(raw)
        h = over.shape[0]
        raw_big = cv2.resize(raw_col, (round(raw.shape[1] * h / raw.shape[0]), h), interpolation=cv2.INTER_NEAREST)
        side = np.hstack([raw_big, over])
        scale = min(1.0, 1280 / over.shape[1])
        cv2.imwrite(
            str(out_dir / 'overlay.png'), cv2.resize(over, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        )
        cv2.imwrite(
            str(out_dir / 'side_by_side.png'), cv2.resize(side, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        )
        pictures += ['overlay.png', 'side_by_side.png']
        if stamp in latest['ir']:
            ir = msgconv.image_to_array(latest['ir'][stamp]).astype(np.float64)
            ir8 = np.clip(ir / max(1.0, np.percentile(ir[ir > 0], 99) if (ir > 0).any() else 1.0) * 255, 0, 255)
            cv2.imwrite(
                str(out_dir / 'registered_ir.png'),
                cv2.resize(ir8.astype(np.uint8), None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA),
            )
            pictures.append('registered_ir.png')
    node.destroy_node()
    rclpy.try_shutdown()
    times = [a for a, _ in arrivals]
    lat = sorted(b for _, b in arrivals)
    return {
        'frames': len(arrivals),
        'fps': (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0,
        'latency_median_ms': statistics.median(lat) if lat else float('nan'),
        'latency_p95_ms': lat[min(len(lat) - 1, int(0.95 * len(lat)))] if lat else float('nan'),
        'node_processing_ms': diag.get('processing_ms_median', '?'),
        'node_dropped': diag.get('dropped_total', '?'),
        'pictures': pictures,
    }


def main(argv: list[str] | None = None) -> int:
    """Run the demo and print its figures."""
    parser = ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default='demo_out', help='folder for the pictures and logs')
    parser.add_argument('--seconds', type=float, default=10.0, help='how long to watch once frames flow')
    parser.add_argument('--experiment', type=int, default=1, choices=(1, 2))
    parser.add_argument('--rate', type=float, default=10.0, help='publisher rate, Hz')
    parser.add_argument('--method', default='zbuffer', choices=('zbuffer', 'tmrp', 'splat', 'k4a'))
    parser.add_argument('--startup-timeout', type=float, default=300.0)
    args = parser.parse_args(argv)
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = local_ros_env(int(os.environ['ROS_DOMAIN_ID']) if 'ROS_DOMAIN_ID' in os.environ else None)
    os.environ.update(env)  # before rclpy is imported in this process
    print(f'demo: ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}, localhost discovery; logs in {out_dir}/', flush=True)
    pub_args = ['-p', f'rate:={args.rate}', '-p', f'experiment:={args.experiment}']
    node_args = [
        '--params-file',
        str(config_path('synthetic.yaml')),
        '-p',
        "channels:=['ir']",
        '-p',
        f'method:={args.method}',
    ]
    with (
        ros_process('tmrp_ros.ros.synthetic_publisher', pub_args, env=env, log=out_dir / 'publisher.log'),
        ros_process('tmrp_ros.ros.node', node_args, env=env, log=out_dir / 'node.log'),
    ):
        result = _run_viewer(args, out_dir)
    print(
        f'registered frames: {result["frames"]} in {args.seconds:.0f} s -> {result["fps"]:.1f} frames/s; '
        f'latency median {result["latency_median_ms"]:.0f} ms, p95 {result["latency_p95_ms"]:.0f} ms; '
        f'node processing median {result["node_processing_ms"]} ms, dropped {result["node_dropped"]}'
    )
    for name in result['pictures']:
        print(f'wrote {out_dir / name}')
    return 0 if result['frames'] > 0 and result['pictures'] else 1


if __name__ == '__main__':
    sys.exit(main())
