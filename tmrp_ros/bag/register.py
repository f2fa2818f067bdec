# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
``tmrp_bag register``: every depth frame of a bag registered (with its channels) and written as a ROS 2 bag.

Nothing is lost silently: every depth frame is registered or counted with its reason; a message that cannot be
decoded is reported with its topic and time and skipped. Writing goes to a temporary folder beside OUT that is
renamed into place at the end, so an interrupted run leaves no half-written bag under the output name.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import shutil
import sys
import time
import types
from typing import TYPE_CHECKING, Any

from tmrp_ros.bag import messages as bagmsg
from tmrp_ros.bag import realsense as rsbag
from tmrp_ros.bag.reader import COMPRESSED, IMAGE, INFO, BagError, UsageError, _info_view, _open_reader, _stamp_ns
from tmrp_ros.bag.storage import image_parts, prepare_writer, write_parts
from tmrp_ros.bag.topics import Topics, pick_topics
from tmrp_ros.bag.workers import Registrar, Sink
from tmrp_ros.core import CameraModel, TmrpError
from tmrp_ros.core.guide import apply_guide, check_guide, target_px_per_source_px
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.compressed import CompressedDepthConfig, encode_compressed_depth, message_to_array
from tmrp_ros.ros.params import Settings, validate
from tmrp_ros.ros.points import POINT_FIELDS, PointCloudBuilder

if TYPE_CHECKING:
    from collections.abc import Callable
    from pathlib import Path

__all__ = ['OUTPUT_TRANSPORTS', 'Summary', 'Topics', 'register_bag']

OUTPUT_TRANSPORTS = ('raw', 'compressedDepth')
POINTS = 'sensor_msgs/msg/PointCloud2'


@dataclasses.dataclass
class Summary:
    """What a register run did."""

    frames_in: int = 0
    frames_out: int = 0
    dropped: collections.Counter[str] = dataclasses.field(default_factory=collections.Counter)
    undecodable: list[str] = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    #: clouds written (--points), and frames whose cloud was skipped for want of an RGB image near their stamp
    points_out: int = 0
    points_without_rgb: int = 0
    #: edge_guide rgb: frames guided by an RGB image, and frames written unguided for want of one near their stamp
    guided: int = 0
    unguided: int = 0

    def text(self) -> str:
        """One paragraph for the terminal."""
        parts = [
            f'frames in {self.frames_in}, out {self.frames_out}, in {self.seconds:.1f} s '
            f'({self.frames_out / max(self.seconds, 1e-9):.1f} frames/s)'
        ]
        if self.points_out or self.points_without_rgb:
            parts.append(
                f'points: {self.points_out} clouds; {self.points_without_rgb} frames had no RGB image within '
                'rgb_max_offset'
            )
        if self.guided or self.unguided:
            parts.append(
                f'RGB guide: {self.guided} frames guided; {self.unguided} had no usable RGB image within '
                'guide_max_offset (none, not 8-bit, or not the target size) and were written unguided'
            )
        if self.dropped:
            parts.append('dropped: ' + ', '.join(f'{k} {v}' for k, v in sorted(self.dropped.items())))
        for item in self.undecodable[:10]:
            parts.append(f'undecodable: {item}')
        if len(self.undecodable) > 10:
            parts.append(f'... and {len(self.undecodable) - 10} more undecodable messages')
        return '\n'.join(parts)


class _Progress:
    def __init__(self, start_ns: int, end_ns: int, enabled: bool | Callable[[int], None]) -> None:
        self.start, self.end, self.enabled = start_ns, end_ns, enabled
        self.t0 = time.monotonic()
        self.last = 0.0

    def update(self, stamp_ns: int, frames: int, final: bool = False) -> None:
        now = time.monotonic()
        if not self.enabled or (not final and now - self.last < 0.5):
            return
        self.last = now
        if callable(self.enabled):  # register-many: the frames written so far, to the client's progress bar
            self.enabled(frames)
            return
        span = max(1, self.end - self.start)
        frac = min(1.0, max(0.0, (stamp_ns - self.start) / span))
        el = now - self.t0
        eta = f'{el * (1 - frac) / frac:5.1f} s' if frac > 0 else '  --- '
        bar = '#' * int(30 * frac)
        print(
            f'\r[{bar:<30}] {100 * frac:5.1f}% {frames} frames {frames / max(el, 1e-9):5.1f}/s ETA {eta}',
            end='\n' if final else '',
            file=sys.stderr,
            flush=True,
        )


def register_bag(
    src: Path,
    dst: Path,
    *,
    values: dict[str, Any],
    topics: dict[str, Any] | None = None,
    depth_calib: Path | None = None,
    rgb_calib: Path | None = None,
    storage: str = 'sqlite3',
    copy_inputs: bool = False,
    start_s: float | None = None,
    end_s: float | None = None,
    overwrite: bool = False,
    progress: bool | Callable[[int], None] = False,
    output_transport: str = 'raw',
    points: bool = False,
    registration_threads: int = 2,
) -> Summary:
    """
    Register a bag's depth frames (and channels) into the target camera; write the result as a ROS 2 bag.

    Args:
        src: the input bag (ROS 2 folder or file, or ROS 1 .bag).
        dst: the output ROS 2 bag folder; refused if it exists unless overwrite.
        values: node parameter values (missing ones take the defaults).
        topics: ``depth``, ``depth_info``, ``rgb_info``, ``rgb_image`` (absolute names; guessed when absent) and
            ``channel_topics`` (name -> topic). Image topics may be raw or image_transport's compressed ones; a bag
            in librealsense's layout needs none of them.
        depth_calib: camera_calibration YAML for the depth camera instead of the bag's camera_info.
        rgb_calib: the same for the target camera.
        storage: ``sqlite3`` or ``mcap``.
        copy_inputs: also write every input message, unchanged.
        start_s: skip messages before bag start + this many seconds.
        end_s: stop at bag start + this many seconds.
        overwrite: replace an existing output.
        progress: print a progress bar on stderr; a callable instead gets the frames written so far (every 0.5 s).
        output_transport: ``raw`` (sensor_msgs/Image) or ``compressedDepth`` (the ``compressed_depth.*``
            parameters: PNG or RVL) for the registered depth.
        points: also write ``<ns>/depth_registered/points`` (PointCloud2 x, y, z, rgb) from the RGB image nearest
            each depth stamp within ``rgb_max_offset``.
        registration_threads: frames registered at once, numba on one thread each (register-many: 1 per bag).

    Raises:
        BagError: unreadable input, unknown topics, an existing output, a truncated or corrupted bag.
        ParameterError: bad parameter values.
    """
    from rosbags.interfaces import ConnectionExtRosbag2
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    settings = validate(values)
    if dst.exists() and not overwrite:
        msg = f'{dst} exists; pass --overwrite to replace it'
        raise UsageError(msg)
    for name, value in (('--start', start_s), ('--end', end_s)):
        if value is not None and not value >= 0:
            msg = f'{name} must be >= 0 seconds after the bag start, got {value}'
            raise UsageError(msg)
    if start_s is not None and end_s is not None and not end_s > start_s:
        msg = f'--end ({end_s} s) must be after --start ({start_s} s): nothing would be registered'
        raise UsageError(msg)
    if output_transport not in OUTPUT_TRANSPORTS:
        msg = f'--output-transport must be one of {", ".join(OUTPUT_TRANSPORTS)}, got {output_transport!r}'
        raise UsageError(msg)
    if storage not in ('sqlite3', 'mcap'):
        msg = f"storage must be 'sqlite3' or 'mcap', got {storage!r}"
        raise BagError(msg)
    ts = get_typestore(Stores.ROS2_KILTED)
    calibration = settings.values['calibration']
    fixed_source = CameraModel.from_yaml(depth_calib, calibration) if depth_calib else settings.depth_calibration
    fixed_target = CameraModel.from_yaml(rgb_calib, calibration) if rgb_calib else settings.rgb_calibration
    # the bag is written under a hidden staging folder beside dst and renamed into place at the end
    staging = dst.with_name(f'.{dst.name}.partial-{os.getpid()}')
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    tmp = staging / dst.name
    summary = Summary()
    t_start = time.monotonic()
    try:
        with _open_reader(src) as reader:
            guided = settings.values['edge_guide'] == 'rgb'
            picked = pick_topics(reader, topics or {}, settings.channels, points=points or guided)
            units_m: float | None = None
            if picked.realsense:
                settings, units_m = _realsense_prelude(reader, picked, settings, values)
            if fixed_source is None and picked.depth_info is None:
                msg = f'no camera_info for {picked.depth} in the bag; give --depth-calib'
                raise BagError(msg)
            if fixed_target is None and picked.rgb_info is None:
                msg = 'no target (rgb) camera_info in the bag; give --rgb-info-topic or --rgb-calib'
                raise BagError(msg)
            ns = picked.namespace
            plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
            sink = Sink()
            try:
                writer = sink.call(lambda: Writer(tmp, version=9, storage_plugin=plugin))
                sink.call(writer.open)
                sink.call(lambda: prepare_writer(writer))

                def add(topic: str, msgtype: str, qos: Any = ()) -> Any:
                    return sink.call(
                        lambda: writer.add_connection(topic, msgtype, typestore=ts, offered_qos_profiles=qos)
                    )

                compressed = output_transport == 'compressedDepth'
                outputs = _Outputs(
                    depth=add(
                        f'{ns}/depth_registered/image_rect' + ('/compressedDepth' if compressed else ''),
                        COMPRESSED if compressed else IMAGE,
                    ),
                    info=add(f'{ns}/depth_registered/camera_info', INFO),
                    channels={name: add(f'{ns}/{name}_registered/image', IMAGE) for name in picked.channels},
                    points=add(f'{ns}/depth_registered/points', POINTS) if points else None,
                    compressed=settings.compressed_depth if compressed else None,
                    units_m=units_m,
                )
                copies: dict[int, Any] = {}
                if copy_inputs:
                    for c in reader.connections:
                        qos = c.ext.offered_qos_profiles if isinstance(c.ext, ConnectionExtRosbag2) else ()
                        copies[c.id] = add(c.topic, c.msgtype, qos)
                _run(
                    reader,
                    sink,
                    writer,
                    ts,
                    settings,
                    picked,
                    fixed_source,
                    fixed_target,
                    outputs,
                    copies,
                    start_s,
                    end_s,
                    summary,
                    progress,
                    registration_threads,
                )
                sink.call(writer.close)
            finally:
                sink.close()
        summary.seconds = time.monotonic() - t_start
        if dst.exists():  # renamed away first: a process killed here leaves no half-deleted output under dst
            dst.rename(staging / f'{dst.name}.replaced')
        tmp.rename(dst)
        shutil.rmtree(staging)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return summary


def _run(
    reader: Any,
    sink: Sink,
    writer: Any,
    ts: Any,
    settings: Any,
    picked: Topics,
    fixed_source: CameraModel | None,
    fixed_target: CameraModel | None,
    out: _Outputs,
    copies: dict[int, Any],
    start_s: float | None,
    end_s: float | None,
    summary: Summary,
    progress: bool | Callable[[int], None],
    registration_threads: int,
) -> None:
    want = {picked.depth, *picked.channels.values()}
    if picked.depth_info:
        want.add(picked.depth_info)
    if picked.rgb_info:
        want.add(picked.rgb_info)
    if picked.rgb_image:
        want.add(picked.rgb_image)
    conns = [c for c in reader.connections if c.topic in want or c.id in copies]
    t0 = reader.start_time
    lo = t0 + int((start_s or 0) * 1e9) if start_s is not None else None
    hi = t0 + int(end_s * 1e9) if end_s is not None else None
    bar = _Progress(lo or t0, hi or reader.end_time, progress)
    topic_of_channel = {v: k for k, v in picked.channels.items()}
    infos: dict[str, Any] = {}
    pending: collections.OrderedDict[int, dict[str, Any]] = collections.OrderedDict()
    reg_key: tuple[Any, ...] | None = None
    target_info: Any = None
    registrar = Registrar(registration_threads)
    inflight: collections.deque[tuple[Any, ...]] = collections.deque()
    # RGB images seen so far (stamp, message), for --points: frames are written two behind the reading position,
    # so an RGB image logged just after its depth frame is still found
    rgb_seen: collections.deque[tuple[int, Any]] = collections.deque(maxlen=4 * max(1, settings.values['queue_size']))
    clouds: dict[CameraModel, PointCloudBuilder] = {}

    def _drain_one() -> None:
        future, hdr, log_time, info, encodings, timestamp, depth_stamp, source, target = inflight.popleft()
        try:
            result = future.result()
        except TmrpError as err:
            summary.dropped[type(err).__name__] += 1
            return
        if settings.values['edge_guide'] == 'rgb' and settings.values['method'] == 'zbuffer':
            near = _nearest_rgb(rgb_seen, depth_stamp, settings.values['guide_max_offset'])
            usable = near is not None and near[0].dtype.name == 'uint8'
            if near is None or not usable or near[0].shape[:2] != (target.height, target.width):
                summary.unguided += 1  # no RGB image in reach, or not 8-bit of the target's size: written unguided
            else:
                img = near[0] if near[0].ndim == 2 else near[0][..., :3]
                result, _changed = apply_guide(
                    result,
                    check_guide(img, target.height, target.width),
                    settings.values['discontinuity_ratio'],
                    target_px_per_source_px(source, target),
                )
                summary.guided += 1
        rgb = _nearest_rgb(rgb_seen, depth_stamp, settings.values['rgb_max_offset']) if out.points is not None else None
        if out.points is not None and rgb is None:
            summary.points_without_rgb += 1

        def write_frame() -> None:
            out_arr = msgconv.convert_depth(result.depth, settings.values['output_encoding'])
            if out.compressed is None:
                write_parts(writer, out.depth, log_time, image_parts(ts, hdr, out_arr))
            else:
                writer.write(out.depth, log_time, _compressed_message(ts, hdr, out_arr, out.compressed))
            writer.write(out.info, log_time, ts.serialize_cdr(dataclasses.replace(info, header=hdr), INFO))
            for name, arr in result.channels.items():
                enc = encodings[name]
                img = image_parts(ts, hdr, arr, enc if enc in msgconv.ENCODINGS else None)
                write_parts(writer, out.channels[name], log_time, img)
            if rgb is not None:
                builder = clouds.get(target)
                if builder is None:
                    builder = clouds[target] = PointCloudBuilder(target)
                cloud = builder.build(result.depth, rgb[0], rgb[1], organized=settings.values['points_organized'])
                writer.write(out.points, log_time, _points_message(ts, hdr, cloud))

        sink.submit(write_frame)
        if rgb is not None:
            summary.points_out += 1
        summary.frames_out += 1
        bar.update(timestamp, summary.frames_out)

    waiting: collections.deque[dict[str, Any]] = collections.deque()  # complete frames before their camera_info

    def _has_infos() -> bool:
        return (fixed_source is not None or picked.depth_info in infos) and (
            fixed_target is not None or (picked.rgb_info is not None and picked.rgb_info in infos)
        )

    def _register_entry(entry: dict[str, Any]) -> None:
        """Hand one complete frame (its depth under '__depth__', channels by name) to the registrar."""
        nonlocal reg_key, target_info
        depth_msg, log_time = entry.pop('__depth__')
        try:
            source = fixed_source
            if source is None:
                assert picked.depth_info is not None
                source = CameraModel.from_camera_info(infos[picked.depth_info], settings.values['calibration'])
            rgb_msg = infos.get(picked.rgb_info) if picked.rgb_info else None
            if fixed_target is not None:
                rgb = fixed_target
            else:
                assert rgb_msg is not None
                rgb = CameraModel.from_camera_info(rgb_msg, settings.values['calibration'])
            target = settings.target_model(rgb)
            key = (source, target)
            if reg_key != key:
                reg_key = key
                target_info = _target_info(ts, rgb_msg, target, settings.values['calibration'])
            limit = settings.values['max_source_pixels']
            allowed = (*msgconv.DEPTH_ENCODINGS, 'mono16') if picked.realsense else None
            depth, _ = message_to_array(depth_msg, depth=True, allowed=allowed, max_pixels=limit)
            if picked.realsense:
                depth = rsbag.depth_in_units(depth, out.units_m)
            decoded = {n: message_to_array(m, depth=False, max_pixels=limit) for n, m in entry.items()}
            chans = {n: arr for n, (arr, _) in decoded.items()}
        except TmrpError as err:
            summary.dropped[type(err).__name__] += 1
            return
        header = depth_msg.header
        src_stamp = rgb_msg.header.stamp if (settings.values['use_rgb_timestamp'] and rgb_msg) else header.stamp
        frame_id = rgb_msg.header.frame_id if rgb_msg is not None else target_info.header.frame_id
        if not frame_id:  # librealsense's recordings name no frames
            frame_id = rsbag.REALSENSE_FRAME_ID if picked.realsense else settings.values['rgb_frame_id']
        hdr = bagmsg.header(ts, int(src_stamp.sec) * 1_000_000_000 + int(src_stamp.nanosec), frame_id)
        encodings = {name: enc for name, (_, enc) in decoded.items()}
        future = registrar.submit(source, target, settings, depth, chans)
        inflight.append((future, hdr, log_time, target_info, encodings, log_time, _stamp_ns(depth_msg), source, target))
        while len(inflight) > 2:
            _drain_one()
        bar.update(log_time, summary.frames_out)

    try:
        messages = reader.messages(connections=conns, start=lo, stop=hi)
        for conn, timestamp, raw in messages:
            if conn.id in copies:
                sink.submit(lambda c=copies[conn.id], t=timestamp, r=raw: writer.write(c, t, r))
            if conn.topic not in want:
                continue
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as err:
                summary.undecodable.append(f'{conn.topic} at {timestamp / 1e9:.6f} s: {err}')
                if conn.topic == picked.depth:
                    summary.frames_in += 1
                    summary.dropped['undecodable'] += 1
                continue
            if conn.topic == picked.rgb_image and conn.topic not in (picked.depth, *picked.channels.values()):
                rgb_seen.append((_stamp_ns(msg), msg))
                continue
            if conn.topic in (picked.depth_info, picked.rgb_info):
                infos[conn.topic] = rsbag.camera_info_view(msg, conn.topic) if picked.realsense else _info_view(msg)
                while waiting and _has_infos():
                    _register_entry(waiting.popleft())
                continue
            stamp = _stamp_ns(msg)
            entry = pending.setdefault(stamp, {})
            if conn.topic == picked.depth:
                summary.frames_in += 1
                entry['__depth__'] = (msg, timestamp)
            else:
                entry[topic_of_channel[conn.topic]] = msg
            if '__depth__' not in entry or len(entry) < 1 + len(picked.channels):
                while len(pending) > 4 * max(1, settings.values['queue_size']):
                    _, old = pending.popitem(last=False)
                    if '__depth__' in old:
                        summary.dropped['incomplete'] += 1
                continue
            del pending[stamp]
            if not _has_infos():  # a depth frame may come before its camera_info (mcap orders by log time)
                waiting.append(entry)
                while len(waiting) > 4 * max(1, settings.values['queue_size']):
                    waiting.popleft()
                    summary.dropped['no_camera_info'] += 1
                continue
            _register_entry(entry)
            bar.update(timestamp, summary.frames_out)
    except BagError:
        raise
    except (OSError, ValueError, KeyError, IndexError, EOFError) as err:
        msg = f'the bag is truncated or corrupted: {type(err).__name__}: {err}'
        raise BagError(msg) from None
    except Exception as err:
        if type(err).__module__.startswith('rosbags') or 'Error' in type(err).__name__:
            msg = f'the bag is truncated or corrupted: {type(err).__name__}: {err}'
            raise BagError(msg) from None
        raise
    finally:
        try:
            while inflight:
                _drain_one()
        finally:
            registrar.close()
    for rest in pending.values():
        if '__depth__' in rest:
            summary.dropped['incomplete'] += 1
    summary.dropped['no_camera_info'] += len(waiting)
    if not summary.dropped['no_camera_info']:
        del summary.dropped['no_camera_info']
    bar.update(hi or reader.end_time, summary.frames_out, final=True)


def _target_info(ts: Any, rgb_msg: Any, target: CameraModel, calibration: str) -> Any:
    """The published camera_info: the RGB one as registered (msgconv.target_camera_info), or the target model's."""
    if rgb_msg is None:
        return bagmsg.camera_info(ts, bagmsg.header(ts, 0, 'rgb_optical_frame'), target)
    holder = types.SimpleNamespace()
    msgconv.target_camera_info(holder, rgb_msg, target, calibration)
    return bagmsg.camera_info_of(ts, bagmsg.header(ts, 0, rgb_msg.header.frame_id), holder)


@dataclasses.dataclass(frozen=True)
class _Outputs:
    """The output connections of a run and how they are encoded."""

    depth: Any
    info: Any
    channels: dict[str, Any]
    points: Any | None
    #: compressedDepth settings, or None for raw Images
    compressed: CompressedDepthConfig | None
    #: librealsense's depth units (metres per unit), None elsewhere
    units_m: float | None


def _compressed_message(ts: Any, hdr: Any, depth: Any, compressed: CompressedDepthConfig) -> Any:
    import numpy as np

    fmt, data = encode_compressed_depth(depth, compressed)
    msg = ts.types[COMPRESSED](header=hdr, format=fmt, data=np.frombuffer(data, np.uint8))
    return ts.serialize_cdr(msg, COMPRESSED)


def _points_message(ts: Any, hdr: Any, cloud: Any) -> Any:
    field = ts.types['sensor_msgs/msg/PointField']
    msg = ts.types[POINTS](
        header=hdr,
        height=cloud.height,
        width=cloud.width,
        fields=[field(name=n, offset=o, datatype=d, count=c) for n, o, d, c in POINT_FIELDS],
        is_bigendian=False,
        point_step=cloud.point_step,
        row_step=cloud.row_step,
        data=cloud.points.view('u1').reshape(-1),
        is_dense=cloud.is_dense,
    )
    return ts.serialize_cdr(msg, POINTS)


def _nearest_rgb(seen: Any, stamp: int, max_offset_s: float) -> tuple[Any, str] | None:
    """The decoded RGB image nearest ``stamp`` within max_offset_s, or None (an undecodable one counts as none)."""
    if not seen:
        return None
    best_stamp, best = min(seen, key=lambda item: abs(item[0] - stamp))
    if abs(best_stamp - stamp) > max_offset_s * 1e9:
        return None
    try:
        return message_to_array(best, depth=False)
    except TmrpError:
        return None


def _realsense_prelude(
    reader: Any, picked: Topics, settings: Settings, values: dict[str, Any]
) -> tuple[Settings, float | None]:
    """The extrinsic and the depth units of a librealsense recording (its first messages of those topics)."""
    wanted = {picked.realsense_extrinsic, picked.realsense_units}
    conns = [c for c in reader.connections if c.topic in wanted]
    found: dict[str, Any] = {}
    for conn, _, raw in reader.messages(connections=conns):
        found.setdefault(conn.topic, reader.deserialize(raw, conn.msgtype))
        if len(found) == len(conns):
            break
    if picked.realsense_extrinsic not in found:
        msg = f'RealSense bag: {picked.realsense_extrinsic} holds no message'
        raise BagError(msg)
    units = found.get(picked.realsense_units) if picked.realsense_units else None
    if not any(name.startswith('extrinsic.') for name in values):  # the recording's extrinsic unless one is given
        settings = dataclasses.replace(settings, extrinsic=rsbag.extrinsic_of(found[picked.realsense_extrinsic]))
    return settings, float(units.data) if units is not None else None
