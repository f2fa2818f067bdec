# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Write bags of the synthetic scene (ROS 2 sqlite3 / mcap, ROS 1), for the tests and the bag benchmark."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from tmrp_ros.bag import messages as bagmsg
from tmrp_ros.core import synthetic

if TYPE_CHECKING:
    from pathlib import Path


__all__ = ['read_bag', 'write_synthetic_bag']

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
    depth_transport: str = 'raw',
    ir_transport: str = 'raw',
    with_rgb: bool = False,
) -> list[synthetic.SyntheticFrame]:
    """
    Write ``frames`` synthetic frames under /cam (depth/image_rect 16UC1, depth/camera_info, rgb/camera_info, ir/image).

    storage: ``sqlite3`` or ``mcap`` (ROS 2 bag folder at path) or ``ros1`` (a .bag file at path). Stamps are
    1 s + k * 0.1 s, message log times equal to the stamps, except that the camera_infos are logged info_delay_ns
    later (a driver that publishes the image before its camera_info). depth_transport: ``raw``, or ``png`` / ``rvl``
    for image_transport's ``depth/image_rect/compressedDepth``; ir_transport: ``raw`` or ``png`` (``ir/image/compressed``);
    with_rgb: also ``rgb/image_rect_color`` (rgb8: the target camera's ray-cast view, a colour per material,
    different for foreground and background). Returns the frames written.
    """
    from rosbags.typesys import Stores, get_typestore

    from tmrp_ros.ros.compressed import CompressedDepthConfig, encode_compressed, encode_compressed_depth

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
    if depth_transport != 'raw':
        topics['depth'] += '/compressedDepth'
        types_['depth'] = 'sensor_msgs/msg/CompressedImage'
    if ir_transport != 'raw':
        topics['ir'] += '/compressed'
        types_['ir'] = 'sensor_msgs/msg/CompressedImage'
    if with_rgb:
        topics['rgb'] = f'{NS}/rgb/image_rect_color'
        types_['rgb'] = 'sensor_msgs/msg/Image'
        palette = np.array([(0, 0, 0), (200, 190, 170), (20, 20, 20), (60, 120, 60), (40, 70, 160), (200, 60, 50),
                            (240, 220, 40)], np.uint8)  # fmt: skip
        extrinsic = synthetic.camera_pair(source_size, target_size, distorted=False)[2]
        rgb_images = []
        for k in range(frames):
            truth = synthetic.render_frame(source, target, extrinsic, t=0.1 * k).truth
            assert truth is not None
            rgb_images.append(palette[np.clip(truth.material, 0, len(palette) - 1)])

    def compressed(hdr: Any, fmt_data: tuple[str, bytes]) -> Any:
        fmt, data = fmt_data
        return ts.types['sensor_msgs/msg/CompressedImage'](header=hdr, format=fmt, data=np.frombuffer(data, np.uint8))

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
            if depth_transport != 'raw':
                config = CompressedDepthConfig(format=depth_transport)  # type: ignore[arg-type]
                msgs['depth'] = compressed(dh, encode_compressed_depth(frame.depth_mm, config))
            if ir_transport != 'raw':
                msgs['ir'] = compressed(dh, encode_compressed(frame.ir, 'mono16', 'png'))
            if with_rgb:
                msgs['rgb'] = bagmsg.image(ts, rh, rgb_images[k], 'rgb8')
            for key in sorted(topics, key=lambda k: k.endswith('info')):  # images first, then the infos
                delay = info_delay_ns if key.endswith('info') else 0
                writer.write(conns[key], stamp + delay, serialize(msgs[key], types_[key]))
    return rendered


def read_bag(path: Path) -> dict[str, dict[int, Any]]:
    """Every message of a bag, deserialized: topic -> header stamp (ns) -> message (the last one per stamp)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, dict[int, Any]] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            msg: Any = reader.deserialize(raw, conn.msgtype)
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            out.setdefault(conn.topic, {})[stamp] = msg
    return out


def rewrite_bag(src: Path, dst: Path, mangle: Any) -> None:
    """Copy a ROS 2 bag, passing every message through mangle(topic, k-th message of the topic, msg) -> msg."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    counts: dict[str, int] = {}
    with AnyReader([src]) as reader, Writer(dst, version=9) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=ts) for c in reader.connections}
        for conn, t, raw in reader.messages():
            k = counts.get(conn.topic, 0)
            counts[conn.topic] = k + 1
            msg = mangle(conn.topic, k, reader.deserialize(raw, conn.msgtype))
            writer.write(conns[conn.id], t, ts.serialize_cdr(msg, conn.msgtype))
