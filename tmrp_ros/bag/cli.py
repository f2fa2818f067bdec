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
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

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


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tmrp_bag``."""
    parser = ArgumentParser(prog='tmrp_bag', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    p_info = sub.add_parser('info', help='summarise a bag')
    p_info.add_argument('bag', type=Path)
    p_reg = sub.add_parser('register', help='register a bag offline into a new ROS 2 bag')
    p_reg.add_argument('input', type=Path)
    p_reg.add_argument('output', type=Path)
    p_reg.add_argument('--params-file', help='node parameter YAML (as for tmrp_register_node)')
    p_reg.add_argument('-p', dest='overrides', action='append', default=[], metavar='NAME:=VALUE')
    p_reg.add_argument('--depth-topic')
    p_reg.add_argument('--depth-info-topic')
    p_reg.add_argument('--rgb-info-topic')
    p_reg.add_argument(
        '--channel-topic',
        action='append',
        default=[],
        type=_channel_topic,
        metavar='NAME=TOPIC',
        help='e.g. ir=/cam/ir',
    )
    p_reg.add_argument('--rgb-topic', help='RGB image for --points (raw or /compressed)')
    p_reg.add_argument(
        '--output-transport',
        default='raw',
        choices=('raw', 'compressedDepth'),
        help='registered depth as sensor_msgs/Image, or compressedDepth (png or rvl: -p compressed_depth.format:=rvl)',
    )
    p_reg.add_argument(
        '--points', action='store_true', help='also write depth_registered/points (PointCloud2 x, y, z, rgb)'
    )
    p_reg.add_argument('--depth-calib', type=Path, help='camera_calibration YAML of the depth camera')
    p_reg.add_argument('--rgb-calib', type=Path, help='camera_calibration YAML of the target camera')
    p_reg.add_argument('--storage', default='sqlite3', choices=('sqlite3', 'mcap'))
    p_reg.add_argument('--copy-inputs', action='store_true', help='also copy every input message')
    p_reg.add_argument('--start', type=float, help='seconds after the bag start')
    p_reg.add_argument('--end', type=float, help='seconds after the bag start')
    p_reg.add_argument('--overwrite', action='store_true')
    p_reg.add_argument('--no-progress', action='store_true')
    p_play = sub.add_parser('play', help='publish a bag into the live graph with /clock')
    p_play.add_argument('bag', type=Path)
    p_play.add_argument('--rate', type=float, default=1.0)
    p_play.add_argument('--loop', action='store_true')
    p_play.add_argument('--start', type=float, default=0.0)
    p_play.add_argument('--no-clock', action='store_true')
    p_play.add_argument('--wait', type=float, default=0.0, help='seconds to wait after subscribers matched')
    args = parser.parse_args(argv)
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    keep_large_allocations()
    try:
        if args.command == 'info':
            print(info(args.bag))
        elif args.command == 'register':
            chan_topics = dict(args.channel_topic)
            summary = register_bag(
                args.input,
                args.output,
                values=_param_values(args.params_file, args.overrides),
                topics={
                    'depth': args.depth_topic,
                    'depth_info': args.depth_info_topic,
                    'rgb_info': args.rgb_info_topic,
                    'rgb_image': args.rgb_topic,
                    'channel_topics': chan_topics,
                },
                depth_calib=args.depth_calib,
                rgb_calib=args.rgb_calib,
                storage=args.storage,
                copy_inputs=args.copy_inputs,
                start_s=args.start,
                end_s=args.end,
                overwrite=args.overwrite,
                progress=not args.no_progress,
                output_transport=args.output_transport,
                points=args.points,
            )
            print(summary.text())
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
