# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Opening bags with rosbags, the bag tool's errors, and ``tmrp_bag info``."""

from __future__ import annotations

import contextlib
import types
from typing import TYPE_CHECKING, Any

from tmrp_ros.core import TmrpError

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

__all__ = ['IMAGE', 'INFO', 'BagError', 'UsageError', 'info']


IMAGE = 'sensor_msgs/msg/Image'
INFO = 'sensor_msgs/msg/CameraInfo'


class BagError(TmrpError):
    """A bag cannot be read or written as asked."""


class UsageError(BagError):
    """The command line asks for something impossible (no such bag, an output that exists, an empty time range)."""


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _info_view(msg: Any) -> Any:
    """A CameraInfo with ROS 2 field names (ROS 1 spells D, K, R, P in capitals)."""
    if hasattr(msg, 'k'):
        return msg
    return types.SimpleNamespace(
        header=msg.header,
        width=msg.width,
        height=msg.height,
        distortion_model=msg.distortion_model,
        d=msg.D,
        k=msg.K,
        r=msg.R,
        p=msg.P,
        binning_x=msg.binning_x,
        binning_y=msg.binning_y,
        roi=msg.roi,
    )


def _namespace_of(topic: str, suffix: str) -> str:
    return topic[: -len(suffix)] if topic.endswith(suffix) else topic.rsplit('/', 2)[0] + '/'


@contextlib.contextmanager
def _open_reader(path: Path) -> Iterator[Any]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not path.exists():
        msg = f'{path}: no such bag'
        raise UsageError(msg)
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_KILTED))
        reader.open()
    except Exception as err:
        msg = f'{path}: cannot open the bag: {err}'
        raise BagError(msg) from None
    try:
        yield reader
    finally:
        reader.close()


# ---------------------------------------------------------------------------------------------------------- info
def info(path: Path) -> str:
    """Human-readable summary of a bag."""
    with _open_reader(path) as reader:
        lines = [f'bag: {path}', f'duration: {(reader.duration or 0) / 1e9:.3f} s, messages: {reader.message_count}']
        conns = sorted(reader.connections, key=lambda c: c.topic)
        width = max((len(c.topic) for c in conns), default=10)
        for c in conns:
            lines.append(f'  {c.topic:<{width}}  {c.msgtype:<32} {c.msgcount:>7}')
        topics = {c.topic: c.msgtype for c in conns}
        pairs = []
        for topic, msgtype in topics.items():
            if msgtype == IMAGE and 'depth' in topic and 'registered' not in topic:
                ns = topic.rsplit('/', 1)[0]
                info_topic = f'{ns}/camera_info'
                if topics.get(info_topic) == INFO:
                    pairs.append(f'  depth {topic} + {info_topic}')
        rgb_infos = [t for t, m in topics.items() if m == INFO and ('rgb' in t or 'color' in t)]
        lines.append('depth + camera_info pairs:' if pairs else 'no depth + camera_info pair found')
        lines += pairs
        if rgb_infos:
            lines.append('target camera_infos: ' + ', '.join(rgb_infos))
        return '\n'.join(lines)
