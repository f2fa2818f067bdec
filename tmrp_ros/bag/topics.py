# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Which topics of a bag ``tmrp_bag register`` reads (and ``tmrp_bag info``, which says so): depth, camera_infos, channels, the RGB image, raw or compressed.

Two layouts are understood without options. The ROS one: ``<ns>/depth/image_rect`` (or ``image_raw``, ``image``),
as a raw Image or image_transport's ``.../compressedDepth``, with ``<ns>/depth/camera_info``, ``<ns>/rgb/camera_info``
(or ``color/``), channels ``<ns>/NAME/image`` (or ``.../compressed``, ``.../compressedDepth``) and the RGB image
``<ns>/rgb/image_rect_color`` (or ``color/image_raw``, raw or ``/compressed``). librealsense's own (rs-record, the
RealSense viewer; :mod:`.realsense`): ``/device_0/sensor_N/Depth_0/image/data`` and the streams beside it.
"""

from __future__ import annotations

import dataclasses
import re
from typing import TYPE_CHECKING, Any

from tmrp_ros.bag.reader import COMPRESSED, IMAGE, INFO, BagError, _open_reader

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

__all__ = ['Topics', 'base_topic', 'info', 'pick_topics']

_TRANSPORTS = ('/compressedDepth', '/compressed')
_REALSENSE_DEPTH = re.compile(r'^(/device_\d+)/(sensor_\d+)/Depth_\d+/image/data$')


@dataclasses.dataclass(frozen=True)
class Topics:
    """Input topics of a register run (absolute names) and the namespace of its outputs."""

    depth: str
    depth_info: str | None
    rgb_info: str | None
    channels: dict[str, str]
    #: outputs go to <namespace>/depth_registered/..., <namespace>/NAME_registered/...
    namespace: str
    #: the RGB image (for --points), or None
    rgb_image: str | None = None
    #: librealsense's layout: the extrinsic (geometry_msgs/Transform) and depth-units topics
    realsense_extrinsic: str | None = None
    realsense_units: str | None = None

    @property
    def realsense(self) -> bool:
        """Whether the bag is in librealsense's layout."""
        return self.realsense_extrinsic is not None


def base_topic(topic: str) -> str:
    """The image topic without image_transport's suffix (``/a/image/compressedDepth`` -> ``/a/image``)."""
    for suffix in _TRANSPORTS:
        if topic.endswith(suffix):
            return topic[: -len(suffix)]
    return topic


def _image_topic(topics: dict[str, str], base: str, *, depth: bool) -> str | None:
    """The recorded form of an image topic: raw first, then its compressed transports."""
    suffixes = ('', '/compressedDepth', '/compressed') if depth else ('', '/compressed', '/compressedDepth')
    for suffix in suffixes:
        msgtype = topics.get(base + suffix)
        if (suffix and msgtype == COMPRESSED) or (not suffix and msgtype == IMAGE):
            return base + suffix
    return None


def pick_topics(reader: Any, args_topics: dict[str, Any], channels: Sequence[str], *, points: bool = False) -> Topics:
    """
    The topics a run reads, from the command line's choices and the bag's connections.

    Raises:
        BagError: no or several depth topics, a named topic that is not an image of the bag, a missing channel.
    """
    topics = {c.topic: c.msgtype for c in reader.connections}
    depth = args_topics.get('depth')
    if depth is None:
        realsense = [t for t in topics if _REALSENSE_DEPTH.match(t) and topics[t] == IMAGE]
        if len(realsense) == 1 and not args_topics.get('depth_info'):
            return _realsense_topics(topics, realsense[0], args_topics, channels, points=points)
        cands = sorted(
            {
                found
                for t in topics
                if base_topic(t).endswith(('depth/image_rect', 'depth/image_raw', 'depth/image'))
                and (found := _image_topic(topics, base_topic(t), depth=True)) is not None
            }
        )
        if len(cands) != 1:
            msg = f'cannot tell the depth topic ({cands or "none found"}); give --depth-topic'
            raise BagError(msg)
        depth = cands[0]
    if topics.get(depth) not in (IMAGE, COMPRESSED):
        msg = f'depth topic {depth} is not a sensor_msgs/msg/Image or CompressedImage topic of this bag'
        raise BagError(msg)
    base = base_topic(depth)
    ns = base.rsplit('/', 2)[0]
    depth_info = args_topics.get('depth_info') or f'{base.rsplit("/", 1)[0]}/camera_info'
    rgb_info = args_topics.get('rgb_info')
    if rgb_info is None:
        for cand in (f'{ns}/rgb/camera_info', f'{ns}/color/camera_info', f'{ns}/rgb/image_rect_color/camera_info'):
            if topics.get(cand) == INFO:
                rgb_info = cand
                break
    given = args_topics.get('channel_topics') or {}
    chans: dict[str, str] = {}
    for name in channels:
        topic = given.get(name) or _image_topic(topics, f'{ns}/{name}/image', depth=False) or f'{ns}/{name}/image'
        if topics.get(topic) not in (IMAGE, COMPRESSED):
            msg = f'channel {name!r}: topic {topic} is not an Image (or CompressedImage) topic of this bag'
            raise BagError(msg)
        chans[name] = topic
    rgb_image = _rgb_image(topics, args_topics.get('rgb_image'), ns) if points else None
    return Topics(
        depth=depth,
        depth_info=depth_info if topics.get(depth_info) == INFO else None,
        rgb_info=rgb_info if rgb_info and topics.get(rgb_info) == INFO else None,
        channels=chans,
        namespace=ns,
        rgb_image=rgb_image,
    )


def _rgb_image(topics: dict[str, str], given: str | None, ns: str) -> str:
    if given:
        if topics.get(given) not in (IMAGE, COMPRESSED):
            msg = f'RGB image topic {given} is not an Image or CompressedImage topic of this bag'
            raise BagError(msg)
        return given
    for base in (f'{ns}/rgb/image_rect_color', f'{ns}/color/image_raw', f'{ns}/rgb/image_raw', f'{ns}/rgb/image'):
        found = _image_topic(topics, base, depth=False)
        if found:
            return found
    msg = f'--points and edge_guide rgb need the RGB image: none found under {ns}/rgb or {ns}/color; give --rgb-topic'
    raise BagError(msg)


def _realsense_topics(
    topics: dict[str, str], depth: str, args_topics: dict[str, Any], channels: Sequence[str], *, points: bool
) -> Topics:
    match = _REALSENSE_DEPTH.match(depth)
    assert match is not None
    device, sensor = match.group(1), match.group(2)
    stream_root = depth.rsplit('/image/data', 1)[0]
    colour_roots = sorted(
        t.rsplit('/info/camera_info', 1)[0]
        for t in topics
        if re.match(rf'^{device}/sensor_\d+/Color_\d+/info/camera_info$', t) and topics[t] == INFO
    )
    rgb_info = args_topics.get('rgb_info') or (f'{colour_roots[0]}/info/camera_info' if colour_roots else None)
    if rgb_info is None or topics.get(rgb_info) != INFO:
        msg = f'RealSense bag without a Color stream camera_info under {device}: give --rgb-info-topic or --rgb-calib'
        raise BagError(msg)
    colour_root = rgb_info.rsplit('/info/camera_info', 1)[0]
    extrinsic = f'{colour_root}/tf/0'
    if topics.get(extrinsic) != 'geometry_msgs/msg/Transform':
        msg = f'RealSense bag without the depth -> colour extrinsic ({extrinsic})'
        raise BagError(msg)
    units = f'{device}/{sensor}/option/Depth Units/value'
    given = args_topics.get('channel_topics') or {}
    chans: dict[str, str] = {}
    for name in channels:
        topic = given.get(name)
        if topic is None and name in ('ir', 'infrared'):
            topic = f'{device}/{sensor}/Infrared_1/image/data'
        if topic is None or topics.get(topic) not in (IMAGE, COMPRESSED):
            msg = f'channel {name!r}: no such stream in the RealSense bag ({topic}); give --channel-topic'
            raise BagError(msg)
        chans[name] = topic
    rgb_image = args_topics.get('rgb_image') or f'{colour_root}/image/data'
    if points and topics.get(rgb_image) not in (IMAGE, COMPRESSED):
        msg = f'--points and edge_guide rgb need the RGB image: {rgb_image} is not in the bag'
        raise BagError(msg)
    return Topics(
        depth=depth,
        depth_info=f'{stream_root}/info/camera_info' if topics.get(f'{stream_root}/info/camera_info') == INFO else None,
        rgb_info=rgb_info,
        channels=chans,
        namespace='/camera',
        rgb_image=rgb_image if points else None,
        realsense_extrinsic=extrinsic,
        realsense_units=units if topics.get(units) == 'std_msgs/msg/Float32' else None,
    )


# ---------------------------------------------------------------------------------------------------------- info
def info(path: Path) -> str:
    """
    Human-readable summary of a bag.

    Topics with types and counts, the transport of each image topic (raw, compressed, compressedDepth) and what
    ``register`` would read (ROS or librealsense's layout).
    """
    with _open_reader(path) as reader:
        lines = [f'bag: {path}', f'duration: {(reader.duration or 0) / 1e9:.3f} s, messages: {reader.message_count}']
        conns = sorted(reader.connections, key=lambda c: c.topic)
        width = max((len(c.topic) for c in conns), default=10)
        for c in conns:
            transport = ''
            if c.msgtype == COMPRESSED:
                transport = 'compressedDepth' if c.topic.endswith('/compressedDepth') else 'compressed'
            elif c.msgtype == IMAGE:
                transport = 'raw'
            lines.append(f'  {c.topic:<{width}}  {c.msgtype:<32} {c.msgcount:>7}  {transport}'.rstrip())
        try:
            picked = pick_topics(reader, {}, ())
        except BagError as err:
            lines.append(f'register: {err}')
        else:
            layout = "librealsense's layout" if picked.realsense else 'ROS layout'
            transport = picked.depth[len(base_topic(picked.depth)) :].lstrip('/') or 'raw'
            lines.append(f'register reads ({layout}):')
            lines.append(
                f'  depth {picked.depth} ({transport}) + {picked.depth_info or "no camera_info: --depth-calib"}'
            )
            lines.append(f'  target camera_info {picked.rgb_info or "none: --rgb-info-topic or --rgb-calib"}')
            if picked.realsense:
                lines.append(f'  extrinsic {picked.realsense_extrinsic}, depth units {picked.realsense_units}')
        return '\n'.join(lines)
