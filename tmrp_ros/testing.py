# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Write bags of the synthetic scene (ROS 2 sqlite3 / mcap, ROS 1), for the tests and the bag benchmark."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from tmrp_ros.bag import messages as bagmsg
from tmrp_ros.core import synthetic

if TYPE_CHECKING:
    from pathlib import Path


__all__ = ['write_synthetic_bag']

NS = '/cam'


def write_synthetic_bag(
    path: Path,
    *,
    storage: str = 'sqlite3',
    frames: int = 5,
    source_size: tuple[int, int] = (80, 72),
    target_size: tuple[int, int] = (320, 180),
    with_ir: bool = True,
    info_delay_ns: int = 0,
) -> list[synthetic.SyntheticFrame]:
    """
    Write ``frames`` synthetic frames under /cam (depth/image_rect 16UC1, depth/camera_info, rgb/camera_info, ir/image).

    storage: ``sqlite3`` or ``mcap`` (ROS 2 bag folder at path) or ``ros1`` (a .bag file at path). Stamps are
    1 s + k * 0.1 s, message log times equal to the stamps, except that the camera_infos are logged info_delay_ns
    later (a driver that publishes the image before its camera_info). Returns the frames written.
    """
    from rosbags.typesys import Stores, get_typestore

    source, target, _ = synthetic.camera_pair(source_size, target_size, distorted=False)
    rendered = [synthetic.render_frame(source, t=0.1 * k) for k in range(frames)]
    ros1 = storage == 'ros1'
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_KILTED)
    topics = {
        'depth': f'{NS}/depth/image_rect',
        'dinfo': f'{NS}/depth/camera_info',
        'rinfo': f'{NS}/rgb/camera_info',
        'ir': f'{NS}/ir/image',
    }
    types_ = {
        'depth': 'sensor_msgs/msg/Image',
        'dinfo': 'sensor_msgs/msg/CameraInfo',
        'rinfo': 'sensor_msgs/msg/CameraInfo',
        'ir': 'sensor_msgs/msg/Image',
    }
    if not with_ir:
        del topics['ir']
    if ros1:
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(path)
        serialize = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        writer = Writer(path, version=9, storage_plugin=plugin)
        serialize = ts.serialize_cdr
    with writer:
        conns = {k: writer.add_connection(t, types_[k], typestore=ts) for k, t in topics.items()}
        for k, frame in enumerate(rendered):
            stamp = 1_000_000_000 + k * 100_000_000
            dh = bagmsg.header(ts, stamp, 'depth_optical_frame', ros1=ros1)
            rh = bagmsg.header(ts, stamp, 'rgb_optical_frame', ros1=ros1)
            msgs = {
                'dinfo': bagmsg.camera_info(ts, dh, source, ros1=ros1),
                'rinfo': bagmsg.camera_info(ts, rh, target, ros1=ros1),
                'ir': bagmsg.image(ts, dh, frame.ir, 'mono16'),
                'depth': bagmsg.image(ts, dh, frame.depth_mm, '16UC1'),
            }
            for key in sorted(topics, key=lambda k: k.endswith('info')):  # images first, then the infos
                delay = info_delay_ns if key.endswith('info') else 0
                writer.write(conns[key], stamp + delay, serialize(msgs[key], types_[key]))
    return rendered
