# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The command line of ``tmrp_bag`` (``info``, ``register``, ``play``).

Bags: ROS 2 (sqlite3, mcap) and ROS 1, raw or image_transport's compressed image topics, and librealsense's own
recordings (rs-record, the RealSense viewer), read with no options.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from tmrp_ros.bag import fleet
from tmrp_ros.bag.play import play
from tmrp_ros.bag.reader import UsageError
from tmrp_ros.bag.register import register_bag
from tmrp_ros.bag.topics import info
from tmrp_ros.core import TmrpError
from tmrp_ros.process.cli import ArgumentParser
from tmrp_ros.process.memory import keep_large_allocations
from tmrp_ros.process.threads import configure_threading
from tmrp_ros.ros.params import ParameterError, load_yaml

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ['main']


def _param_values(params_file: str | None, overrides: Sequence[str]) -> dict[str, Any]:
    values: dict[str, Any] = load_yaml(params_file) if params_file else {}
    for item in overrides:
        if ':=' not in item:
            msg = f'-p takes name:=value, got {item!r}'
            raise ParameterError(msg)
        name, text = item.split(':=', 1)
        values[name] = yaml.safe_load(text)
    return values


def _channel_topic(text: str) -> tuple[str, str]:
    name, sep, topic = text.partition('=')
    if not sep or not name or not topic.startswith('/'):
        msg = f'{text!r} is not NAME=/absolute/topic (e.g. ir=/camera/ir/image)'
        raise argparse.ArgumentTypeError(msg)
    return name, topic


def _register_options(parser: argparse.ArgumentParser) -> None:
    """The options register and register-many share (the node's parameters, topics, calibration, outputs)."""
    parser.add_argument('--params-file', help='node parameter YAML (as for tmrp_register_node)')
    parser.add_argument('-p', dest='overrides', action='append', default=[], metavar='NAME:=VALUE')
    parser.add_argument('--depth-topic')
    parser.add_argument('--depth-info-topic')
    parser.add_argument('--rgb-info-topic')
    parser.add_argument(
        '--channel-topic',
        action='append',
        default=[],
        type=_channel_topic,
        metavar='NAME=TOPIC',
        help='e.g. ir=/cam/ir',
    )
    parser.add_argument('--rgb-topic', help='RGB image for --points and -p edge_guide:=rgb (raw or /compressed)')
    parser.add_argument(
        '--output-transport',
        default='raw',
        choices=('raw', 'compressedDepth'),
        help='registered depth as sensor_msgs/Image, or compressedDepth (png or rvl: -p compressed_depth.format:=rvl)',
    )
    parser.add_argument(
        '--points', action='store_true', help='also write depth_registered/points (PointCloud2 x, y, z, rgb)'
    )
    parser.add_argument('--depth-calib', type=Path, help='camera_calibration YAML of the depth camera')
    parser.add_argument('--rgb-calib', type=Path, help='camera_calibration YAML of the target camera')
    parser.add_argument('--storage', default='sqlite3', choices=('sqlite3', 'mcap'))
    parser.add_argument('--copy-inputs', action='store_true', help='also copy every input message')
    parser.add_argument('--overwrite', action='store_true')


def _register_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """register_bag's keyword arguments from the shared options (what register and register-many pass alike)."""
    return {
        'values': _param_values(args.params_file, args.overrides),
        'topics': {
            'depth': args.depth_topic,
            'depth_info': args.depth_info_topic,
            'rgb_info': args.rgb_info_topic,
            'rgb_image': args.rgb_topic,
            'channel_topics': dict(args.channel_topic),
        },
        'depth_calib': args.depth_calib,
        'rgb_calib': args.rgb_calib,
        'storage': args.storage,
        'copy_inputs': args.copy_inputs,
        'output_transport': args.output_transport,
        'points': args.points,
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tmrp_bag``."""
    parser = ArgumentParser(prog='tmrp_bag', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    p_info = sub.add_parser('info', help='summarise a bag')
    p_info.add_argument('bag', type=Path)
    p_reg = sub.add_parser('register', help='register a bag offline into a new ROS 2 bag')
    p_reg.add_argument('input', type=Path)
    p_reg.add_argument('output', type=Path)
    _register_options(p_reg)
    p_reg.add_argument('--start', type=float, help='seconds after the bag start')
    p_reg.add_argument('--end', type=float, help='seconds after the bag start')
    p_reg.add_argument('--no-progress', action='store_true')
    p_many = sub.add_parser(
        'register-many',
        help='register many bags on dask.distributed (a LocalCluster here, or --scheduler ADDRESS)',
        description=(fleet.__doc__ or '').strip(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p_many.add_argument('inputs', nargs='+', help='bags, folders of bags, or text files listing bags')
    p_many.add_argument('--out-dir', type=Path, required=True, help='one output bag per input, named after it')
    p_many.add_argument('--scheduler', help='address of a running dask scheduler (tcp://host:8786); default: local')
    p_many.add_argument('--workers', type=int, help='LocalCluster workers (default: one per core)')
    _register_options(p_many)
    p_many.add_argument('--no-progress', action='store_true')
    p_play = sub.add_parser('play', help='publish a bag into the live graph with /clock')
    p_play.add_argument('bag', type=Path)
    p_play.add_argument('--rate', type=float, default=1.0)
    p_play.add_argument('--loop', action='store_true')
    p_play.add_argument('--start', type=float, default=0.0)
    p_play.add_argument('--no-clock', action='store_true')
    p_play.add_argument('--wait', type=float, default=0.0, help='seconds to wait after subscribers matched')
    args = parser.parse_args(argv)
    keep_large_allocations()  # first: its arena setting must come before threads start (tmrp_ros.process.memory)
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    try:
        if args.command == 'info':
            print(info(args.bag))
        elif args.command == 'register':
            summary = register_bag(
                args.input,
                args.output,
                start_s=args.start,
                end_s=args.end,
                overwrite=args.overwrite,
                progress=not args.no_progress,
                **_register_kwargs(args),
            )
            print(summary.text())
        elif args.command == 'register-many':
            if args.workers is not None and args.workers < 1:
                parser.error(f'--workers must be >= 1, got {args.workers}')
            t0 = time.monotonic()
            results = fleet.register_many(
                args.inputs,
                args.out_dir,
                options=_register_kwargs(args),
                overwrite=args.overwrite,
                scheduler=args.scheduler,
                workers=args.workers,
                progress=not args.no_progress,
            )
            print(fleet.summary_table(results, time.monotonic() - t0))
            print(f'summary: {args.out_dir / fleet.SUMMARY_NAME}')
            if any(r.status == 'failed' for r in results):
                return 1
        else:
            n = play(
                args.bag, rate=args.rate, loop=args.loop, start_s=args.start, clock=not args.no_clock, wait_s=args.wait
            )
            print(f'published {n} messages')
    except (UsageError, ParameterError) as err:  # the command line: one line, status 2
        print(f'tmrp_bag: {err}', file=sys.stderr)
        return 2
    except (TmrpError, OSError) as err:
        print(f'tmrp_bag: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        what = 'no output written' if args.command == 'register' else 'stopped'
        print(f'tmrp_bag: interrupted; {what}', file=sys.stderr)
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
