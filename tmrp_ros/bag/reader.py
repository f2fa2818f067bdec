# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Opening bags with rosbags, the bag tool's errors and the message type names."""

from __future__ import annotations

import contextlib
import types
from typing import TYPE_CHECKING, Any

from tmrp_ros.core import TmrpError

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

__all__ = ['COMPRESSED', 'IMAGE', 'INFO', 'BagError', 'UsageError']


IMAGE = 'sensor_msgs/msg/Image'
COMPRESSED = 'sensor_msgs/msg/CompressedImage'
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
