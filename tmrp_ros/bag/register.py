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
from tmrp_ros.bag.reader import IMAGE, INFO, BagError, UsageError, _info_view, _open_reader, _stamp_ns
from tmrp_ros.core import CameraModel, Registration, TmrpError
from tmrp_ros.ros import msgconv
from tmrp_ros.ros.params import validate

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

__all__ = ['Summary', 'Topics', 'register_bag']


@dataclasses.dataclass
class Summary:
    """What a register run did."""

    frames_in: int = 0
    frames_out: int = 0
    dropped: collections.Counter[str] = dataclasses.field(default_factory=collections.Counter)
    undecodable: list[str] = dataclasses.field(default_factory=list)
    seconds: float = 0.0

    def text(self) -> str:
        """One paragraph for the terminal."""
        parts = [
            f'frames in {self.frames_in}, out {self.frames_out}, in {self.seconds:.1f} s '
            f'({self.frames_out / max(self.seconds, 1e-9):.1f} frames/s)'
        ]
        if self.dropped:
            parts.append('dropped: ' + ', '.join(f'{k} {v}' for k, v in sorted(self.dropped.items())))
        for item in self.undecodable[:10]:
            parts.append(f'undecodable: {item}')
        if len(self.undecodable) > 10:
            parts.append(f'... and {len(self.undecodable) - 10} more undecodable messages')
        return '\n'.join(parts)


@dataclasses.dataclass(frozen=True)
class Topics:
    """Input topics of a register run (absolute names)."""

    depth: str
    depth_info: str | None
    rgb_info: str | None
    channels: dict[str, str]


def _pick_topics(reader: Any, args_topics: dict[str, str | None], channels: Sequence[str]) -> Topics:
    topics = {c.topic: c.msgtype for c in reader.connections}
    depth = args_topics.get('depth')
    if depth is None:
        cands = [
            t
            for t, m in topics.items()
            if m == IMAGE and t.endswith(('depth/image_rect', 'depth/image_raw', 'depth/image'))
        ]
        if len(cands) != 1:
            msg = f'cannot tell the depth topic ({cands or "none found"}); give --depth-topic'
            raise BagError(msg)
        depth = cands[0]
    if topics.get(depth) != IMAGE:
        msg = f'depth topic {depth} is not a sensor_msgs/msg/Image topic of this bag'
        raise BagError(msg)
    ns = depth.rsplit('/', 2)[0]
    depth_info = args_topics.get('depth_info') or f'{depth.rsplit("/", 1)[0]}/camera_info'
    rgb_info = args_topics.get('rgb_info')
    if rgb_info is None:
        for cand in (f'{ns}/rgb/camera_info', f'{ns}/color/camera_info', f'{ns}/rgb/image_rect_color/camera_info'):
            if topics.get(cand) == INFO:
                rgb_info = cand
                break
    chans = {name: f'{ns}/{name}/image' for name in channels}
    chans.update({k: v for k, v in (args_topics.get('channel_topics') or {}).items() if k in chans})  # type: ignore[union-attr]
    for name, topic in chans.items():
        if topics.get(topic) != IMAGE:
            msg = f'channel {name!r}: topic {topic} is not an Image topic of this bag'
            raise BagError(msg)
    return Topics(
        depth=depth,
        depth_info=depth_info if topics.get(depth_info) == INFO else None,
        rgb_info=rgb_info if rgb_info and topics.get(rgb_info) == INFO else None,
        channels=chans,
    )


class _Progress:
    def __init__(self, start_ns: int, end_ns: int, enabled: bool) -> None:
        self.start, self.end, self.enabled = start_ns, end_ns, enabled
        self.t0 = time.monotonic()
        self.last = 0.0

    def update(self, stamp_ns: int, frames: int, final: bool = False) -> None:
        now = time.monotonic()
        if not self.enabled or (not final and now - self.last < 0.5):
            return
        self.last = now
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
    progress: bool = False,
) -> Summary:
    """
    Register a bag's depth frames (and channels) into the target camera; write the result as a ROS 2 bag.

    Args:
        src: the input bag (ROS 2 folder or file, or ROS 1 .bag).
        dst: the output ROS 2 bag folder; refused if it exists unless overwrite.
        values: node parameter values (missing ones take the defaults).
        topics: ``depth``, ``depth_info``, ``rgb_info`` (absolute names; guessed when absent) and
            ``channel_topics`` (name -> topic).
        depth_calib: camera_calibration YAML for the depth camera instead of the bag's camera_info.
        rgb_calib: the same for the target camera.
        storage: ``sqlite3`` or ``mcap``.
        copy_inputs: also write every input message, unchanged.
        start_s: skip messages before bag start + this many seconds.
        end_s: stop at bag start + this many seconds.
        overwrite: replace an existing output.
        progress: print a progress bar on stderr.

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
            picked = _pick_topics(reader, topics or {}, settings.channels)
            if fixed_source is None and picked.depth_info is None:
                msg = f'no camera_info for {picked.depth} in the bag; give --depth-calib'
                raise BagError(msg)
            if fixed_target is None and picked.rgb_info is None:
                msg = 'no target (rgb) camera_info in the bag; give --rgb-info-topic or --rgb-calib'
                raise BagError(msg)
            ns = picked.depth.rsplit('/', 2)[0]
            plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
            sink = _Sink()
            try:
                writer = sink.call(lambda: Writer(tmp, version=9, storage_plugin=plugin))
                sink.call(writer.open)

                def add(topic: str, msgtype: str, qos: Any = ()) -> Any:
                    return sink.call(
                        lambda: writer.add_connection(topic, msgtype, typestore=ts, offered_qos_profiles=qos)
                    )

                out_depth = add(f'{ns}/depth_registered/image_rect', IMAGE)
                out_info = add(f'{ns}/depth_registered/camera_info', INFO)
                out_chan = {name: add(f'{ns}/{name}_registered/image', IMAGE) for name in picked.channels}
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
                    out_depth,
                    out_info,
                    out_chan,
                    copies,
                    start_s,
                    end_s,
                    summary,
                    progress,
                )
                sink.call(writer.close)
            finally:
                sink.close()
        summary.seconds = time.monotonic() - t_start
        if dst.exists():
            shutil.rmtree(dst) if dst.is_dir() else dst.unlink()
        tmp.rename(dst)
        staging.rmdir()
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return summary


class _Registrar:
    """
    Registers frames on two threads, one core each (numba releases the GIL), in submission order of the futures.

    Each thread keeps its own Registration per calibration (their buffers are per object), so two frames are
    registered at once while the writer thread encodes and stores earlier ones.
    """

    def __init__(self, workers: int = 2) -> None:
        import concurrent.futures
        import threading

        import numba

        from tmrp_ros.process.threads import concurrent_launches_safe

        if not concurrent_launches_safe():  # numba's workqueue layer: one registration thread only
            workers = 1
        self._local = threading.local()
        self._pool = concurrent.futures.ThreadPoolExecutor(
            max_workers=workers, thread_name_prefix='tmrp_bag_register', initializer=lambda: numba.set_num_threads(1)
        )

    def _register(self, source: CameraModel, target: CameraModel, settings: Any, depth: Any, chans: Any) -> Any:
        key = (source, target, settings.extrinsic, tuple(sorted(map(str, settings.registration_options.items()))))
        cache = getattr(self._local, 'regs', None)
        if cache is None or cache[0] != key:
            cache = (key, Registration(source, target, settings.extrinsic, **settings.registration_options))
            self._local.regs = cache
        return cache[1].register(depth, chans)

    def submit(self, source: CameraModel, target: CameraModel, settings: Any, depth: Any, chans: Any) -> Any:
        """A future of the RegistrationResult."""
        return self._pool.submit(self._register, source, target, settings, depth, chans)

    def close(self) -> None:
        """Wait for the workers."""
        self._pool.shutdown(wait=True)


class _Sink:
    """
    Serializes and writes on a thread of its own.

    Registration (numba, both cores, GIL released) then overlaps with CDR encoding and storage writes. Jobs run in
    submission order; the first failure is raised by close() (or by the next submit).
    """

    def __init__(self) -> None:
        import queue
        import threading

        self._jobs: queue.Queue[Any] = queue.Queue(maxsize=3)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name='tmrp_bag_writer', daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._error is None or getattr(job, 'sync', False):
                try:
                    job()
                except BaseException as err:
                    self._error = err

    def call(self, fn: Any) -> Any:
        """Run fn on the writer thread and return its result (SQLite objects live on the thread that made them)."""
        import threading

        done = threading.Event()
        box: dict[str, Any] = {}

        def job() -> None:
            try:
                box['value'] = fn()
            except BaseException as err:
                box['error'] = err
            finally:
                done.set()

        job.sync = True  # type: ignore[attr-defined]
        self._jobs.put(job)
        done.wait()
        if 'error' in box:
            raise box['error']
        return box['value']

    def submit(self, job: Any) -> None:
        """Queue a job (blocks while three are waiting)."""
        if self._error is not None:
            self._raise()
        self._jobs.put(job)

    def _raise(self) -> None:
        err = self._error
        msg = f'writing the output failed: {type(err).__name__}: {err}'
        raise BagError(msg) from err

    def close(self) -> None:
        """Finish every queued job; raise the first failure."""
        self._jobs.put(None)
        self._thread.join()
        if self._error is not None:
            self._raise()


def _run(
    reader: Any,
    sink: _Sink,
    writer: Any,
    ts: Any,
    settings: Any,
    picked: Topics,
    fixed_source: CameraModel | None,
    fixed_target: CameraModel | None,
    out_depth: Any,
    out_info: Any,
    out_chan: dict[str, Any],
    copies: dict[int, Any],
    start_s: float | None,
    end_s: float | None,
    summary: Summary,
    progress: bool,
) -> None:
    want = {picked.depth, *picked.channels.values()}
    if picked.depth_info:
        want.add(picked.depth_info)
    if picked.rgb_info:
        want.add(picked.rgb_info)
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
    registrar = _Registrar()
    inflight: collections.deque[tuple[Any, ...]] = collections.deque()

    def _drain_one() -> None:
        future, hdr, log_time, info, encodings, timestamp = inflight.popleft()
        try:
            result = future.result()
        except TmrpError as err:
            summary.dropped[type(err).__name__] += 1
            return

        def write_frame() -> None:
            out_arr = msgconv.convert_depth(result.depth, settings.values['output_encoding'])
            writer.write(out_depth, log_time, ts.serialize_cdr(bagmsg.image(ts, hdr, out_arr), IMAGE))
            writer.write(out_info, log_time, ts.serialize_cdr(dataclasses.replace(info, header=hdr), INFO))
            for name, arr in result.channels.items():
                enc = encodings[name]
                img = bagmsg.image(ts, hdr, arr, enc if enc in msgconv.ENCODINGS else None)
                writer.write(out_chan[name], log_time, ts.serialize_cdr(img, IMAGE))

        sink.submit(write_frame)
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
            depth = msgconv.image_to_array(depth_msg, allowed=msgconv.DEPTH_ENCODINGS)
            chans = {n: msgconv.image_to_array(m) for n, m in entry.items()}
        except TmrpError as err:
            summary.dropped[type(err).__name__] += 1
            return
        header = depth_msg.header
        src_stamp = rgb_msg.header.stamp if (settings.values['use_rgb_timestamp'] and rgb_msg) else header.stamp
        frame_id = rgb_msg.header.frame_id if rgb_msg is not None else target_info.header.frame_id
        hdr = bagmsg.header(ts, int(src_stamp.sec) * 1_000_000_000 + int(src_stamp.nanosec), frame_id)
        encodings = {name: m.encoding for name, m in entry.items()}
        future = registrar.submit(source, target, settings, depth, chans)
        inflight.append((future, hdr, log_time, target_info, encodings, log_time))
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
            if conn.topic in (picked.depth_info, picked.rgb_info):
                infos[conn.topic] = _info_view(msg)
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
