# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Azure Kinect tools: the device calibration for ROS, and offline registration of Azure Kinect MKV recordings.

- ``tmrp_k4a_calibration CALIB --depth-mode M --color-resolution R --out-dir DIR``: CALIB is the raw calibration
  JSON (from ``k4arecorder``'s MKV attachment, ``k4a_device_get_raw_calibration``, or an MKV file itself). Writes
  ``depth_camera_info.yaml`` and ``rgb_camera_info.yaml`` (camera_calibration format, rational_polynomial) and
  ``tmrp_params.yaml`` (the node's extrinsic, ``calibration: raw``), so the node runs with this device's calibration.
- ``tmrp_k4a_register REC.mkv --out OUT [--png DIR] [--method k4a]``: reads the recording with PyAV (depth and IR
  are 16-bit big-endian raw frames, colour MJPG or raw BGRA, the calibration an attachment, each packet's pts the
  device timestamp in microseconds) and writes a ROS 2 bag with depth, IR, colour, registered depth and IR, all
  camera_infos, and the extrinsic as a node parameter file inside the bag folder; ``--png`` writes overlay pictures.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import yaml

from tmrp_ros.bag import messages as bagmsg
from tmrp_ros.core import TmrpError
from tmrp_ros.core.k4a import COLOR_RESOLUTIONS, DEPTH_MODES, K4aCalibration
from tmrp_ros.process.cli import ArgumentParser
from tmrp_ros.process.threads import configure_threading

if TYPE_CHECKING:
    from collections.abc import Iterator


__all__ = ['K4aRecordingError', 'read_recording', 'register_recording', 'write_calibration_files']


class K4aRecordingError(TmrpError):
    """An Azure Kinect recording cannot be read."""


@dataclasses.dataclass
class K4aFrame:
    """One capture: device timestamp (ns) and the images present (depth uint16 mm, ir uint16, colour BGR uint8)."""

    stamp_ns: int
    depth: np.ndarray | None = None
    ir: np.ndarray | None = None
    color: np.ndarray | None = None


@dataclasses.dataclass
class K4aRecording:
    """A recording's calibration text, modes and frames."""

    calibration_json: str
    depth_mode: str
    color_resolution: str
    frames: list[K4aFrame]

    def calibration(self) -> K4aCalibration:
        """The recording's calibration for its own modes."""
        return K4aCalibration.from_json(self.calibration_json, self.depth_mode, self.color_resolution)


def read_recording(path: Path, *, frames: bool = True) -> K4aRecording:
    """
    Read an Azure Kinect MKV with PyAV (with frames=False only its calibration and modes).

    Raises:
        K4aRecordingError: not readable, no calibration attachment, no depth track, an unknown mode.
    """
    try:
        import av
    except ImportError:
        msg = 'reading MKV recordings needs PyAV: pip install av'
        raise K4aRecordingError(msg) from None
    _check_matroska(path)
    try:
        container = av.open(str(path))
    except Exception as err:
        msg = f'{path}: cannot open the recording: {getattr(err, "strerror", None) or err}'
        raise K4aRecordingError(msg) from None
    with container:
        calib = None
        tracks: dict[int, str] = {}
        depth_mode = None
        color_mode = None
        sizes: dict[int, tuple[int, int]] = {}
        for s in container.streams:
            meta = dict(s.metadata)
            if s.type == 'attachment' and (
                'K4A_CALIBRATION_FILE' in meta or meta.get('filename') == 'calibration.json'
            ):
                calib = bytes(s.data).decode('utf-8', 'replace')  # type: ignore[attr-defined]
            title = meta.get('title', '')
            if 'K4A_DEPTH_MODE' in meta or title == 'DEPTH':
                tracks[s.index] = 'depth'
                depth_mode = meta.get('K4A_DEPTH_MODE')
            elif 'K4A_IR_MODE' in meta or title == 'IR':
                tracks[s.index] = 'ir'
            elif 'K4A_COLOR_MODE' in meta or title == 'COLOR':
                tracks[s.index] = 'color'
                color_mode = meta.get('K4A_COLOR_MODE')
            if s.type == 'video':
                sizes[s.index] = (int(s.width), int(s.height))  # type: ignore[attr-defined]
        if calib is None:
            msg = f'{path}: no calibration.json attachment'
            raise K4aRecordingError(msg)
        if 'depth' not in tracks.values() or depth_mode not in DEPTH_MODES:
            msg = f'{path}: no depth track with a known K4A_DEPTH_MODE (got {depth_mode!r})'
            raise K4aRecordingError(msg)
        res = (color_mode or '').split('_')[-1]
        if res not in COLOR_RESOLUTIONS:
            msg = f'{path}: unknown colour mode {color_mode!r}'
            raise K4aRecordingError(msg)
        captures: dict[int, K4aFrame] = {}
        for packet in container.demux() if frames else ():
            kind = tracks.get(packet.stream.index)
            if kind is None or packet.size == 0 or packet.pts is None:
                continue
            stamp = int(packet.pts * packet.time_base * 1_000_000_000)
            frame = captures.setdefault(stamp, K4aFrame(stamp))
            data = bytes(packet)
            w, h = sizes[packet.stream.index]
            if kind in ('depth', 'ir'):
                if len(data) != 2 * w * h:
                    msg = f'{path}: {kind} frame at {stamp / 1e9:.6f} s has {len(data)} bytes, expected {2 * w * h}'
                    raise K4aRecordingError(msg)
                setattr(frame, kind, np.frombuffer(data, '>u2').reshape(h, w).astype(np.uint16))
            elif packet.stream.codec_context.name == 'mjpeg':
                frame.color = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            else:
                frame.color = np.frombuffer(data, np.uint8).reshape(h, w, 4)[..., :3].copy()
    return K4aRecording(calib, str(depth_mode), res, [captures[k] for k in sorted(captures)])


#: Every Matroska (and so every k4arecorder MKV) file starts with the EBML magic number.
_EBML_MAGIC = bytes.fromhex('1a45dfa3')


def _check_matroska(path: Path) -> None:
    """Refuse a file that is not a Matroska recording with a clear line (PyAV would say 'Invalid data')."""
    try:
        with path.open('rb') as f:
            head = f.read(4)
    except OSError as err:
        msg = f'{path}: cannot read the recording: {err.strerror or err}'
        raise K4aRecordingError(msg) from None
    if head != _EBML_MAGIC:
        msg = f'{path}: not a Matroska (MKV) recording (no EBML header); give a k4arecorder .mkv file'
        raise K4aRecordingError(msg)


def read_modes(path: Path) -> tuple[str, str]:
    """(depth mode, colour resolution) from a recording's K4A_DEPTH_MODE and K4A_COLOR_MODE track tags."""
    rec = read_recording(path, frames=False)
    return rec.depth_mode, rec.color_resolution


def write_calibration_files(cal: K4aCalibration, out_dir: Path) -> list[Path]:
    """camera_info YAMLs of both cameras and the node's parameter file for this calibration."""
    out_dir.mkdir(parents=True, exist_ok=True)
    depth_yaml = out_dir / 'depth_camera_info.yaml'
    rgb_yaml = out_dir / 'rgb_camera_info.yaml'
    params = out_dir / 'tmrp_params.yaml'
    depth_yaml.write_text(cal.depth_camera.to_yaml('azure_kinect_depth'))
    rgb_yaml.write_text(cal.color_camera.to_yaml('azure_kinect_rgb'))
    t = cal.depth_to_color
    doc = {
        '/**': {
            'ros__parameters': {
                'calibration': 'raw',
                'method': 'k4a',
                'depth_camera_info_url': depth_yaml.resolve().as_uri(),
                'rgb_camera_info_url': rgb_yaml.resolve().as_uri(),
                'extrinsic': {
                    'translation': [float(v) for v in t.translation],
                    'rotation': [float(v) for v in t.quaternion_xyzw],
                    'direction': 'source_to_target',
                },
            }
        }
    }
    header = (
        f'# tmrp_register_node parameters for this Azure Kinect ({cal.depth_mode} -> {cal.color_resolution}):\n'
        '# the factory depth -> colour extrinsic, the SDK-congruent method, and the camera_infos from the YAML files\n'
        '# beside this one (depth_camera_info_url, rgb_camera_info_url: the topics are then not needed).\n'
    )
    params.write_text(header + yaml.safe_dump(doc, sort_keys=False))
    return [depth_yaml, rgb_yaml, params]


DEFAULT_DEPTH_MODE = 'NFOV_UNBINNED'
DEFAULT_COLOR_RESOLUTION = '720P'


def _modes(path: Path, depth_mode: str | None, color_resolution: str | None) -> tuple[str, str]:
    """The modes to use: a recording's own tags (a contradicting flag is refused), else the flags or defaults."""
    if path.suffix.lower() != '.mkv':
        return depth_mode or DEFAULT_DEPTH_MODE, color_resolution or DEFAULT_COLOR_RESOLUTION
    tag_depth, tag_color = read_modes(path)
    for flag, given, tag in (
        ('--depth-mode', depth_mode, tag_depth),
        ('--color-resolution', color_resolution, tag_color),
    ):
        if given is not None and given != tag:
            msg = f'{flag} {given} contradicts the recording, which was made in {tag} ({path})'
            raise K4aRecordingError(msg)
    return tag_depth, tag_color


def _calibration_text(path: Path) -> str:
    if path.suffix.lower() == '.mkv':
        return read_recording(path, frames=False).calibration_json
    return path.read_text()


def calibration_main(argv: list[str] | None = None) -> int:
    """Entry point of ``tmrp_k4a_calibration``."""
    parser = ArgumentParser(
        prog='tmrp_k4a_calibration', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument('calibration', type=Path, help='raw calibration JSON, or an Azure Kinect MKV recording')
    parser.add_argument(
        '--depth-mode',
        choices=sorted(DEPTH_MODES),
        help=f"default: the MKV's K4A_DEPTH_MODE tag, or {DEFAULT_DEPTH_MODE} for a JSON file",
    )
    parser.add_argument(
        '--color-resolution',
        choices=sorted(COLOR_RESOLUTIONS),
        help=f"default: the MKV's K4A_COLOR_MODE tag, or {DEFAULT_COLOR_RESOLUTION} for a JSON file",
    )
    parser.add_argument('--out-dir', type=Path, required=True)
    args = parser.parse_args(argv)
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    try:
        depth_mode, color_resolution = _modes(args.calibration, args.depth_mode, args.color_resolution)
    except K4aRecordingError as err:
        print(f'tmrp_k4a_calibration: {err}', file=sys.stderr)
        return 2
    try:
        cal = K4aCalibration.from_json(_calibration_text(args.calibration), depth_mode, color_resolution)
        for p in write_calibration_files(cal, args.out_dir):
            print(f'wrote {p}')
    except (TmrpError, OSError) as err:
        print(f'tmrp_k4a_calibration: {err}', file=sys.stderr)
        return 1
    return 0


# ---------------------------------------------------------------------------------------------------------- register
def _frames_with_depth(rec: K4aRecording) -> Iterator[K4aFrame]:
    for f in rec.frames:
        if f.depth is not None:
            yield f


_OUT_TOPICS = (
    ('depth/image_raw', 'Image'),
    ('ir/image_raw', 'Image'),
    ('rgb/image_raw', 'Image'),
    ('depth/camera_info', 'CameraInfo'),
    ('rgb/camera_info', 'CameraInfo'),
    ('depth_registered/image_raw', 'Image'),
    ('depth_registered/camera_info', 'CameraInfo'),
    ('ir_registered/image', 'Image'),
)


def register_recording(
    path: Path,
    out: Path | None,
    *,
    method: str = 'k4a',
    png_dir: Path | None = None,
    storage: str = 'sqlite3',
    overwrite: bool = False,
) -> int:
    """
    Register every depth (and IR) frame of a recording into its colour camera.

    Writes a ROS 2 bag (atomically: a temporary folder renamed at the end) under /k4a/... and, with png_dir, overlay
    pictures. Returns the number of frames registered.
    """
    from tmrp_ros.tools.demo import colourize_depth, overlay

    rec = read_recording(path)
    cal = rec.calibration()
    reg = cal.registration(method, channel_interpolation='linear')
    if out is not None and out.exists() and not overwrite:
        msg = f'{out} exists; pass --overwrite to replace it'
        raise K4aRecordingError(msg)
    writer: Any = None
    tmp: Path | None = None
    ts: Any = None
    conns: dict[str, Any] = {}
    if out is not None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS2_KILTED)
        staging = out.with_name(f'.{out.name}.partial')
        if staging.exists():
            shutil.rmtree(staging)
        staging.mkdir(parents=True)
        tmp = staging / out.name
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        writer = Writer(tmp, version=9, storage_plugin=plugin)
        writer.open()
        for name, typ in _OUT_TOPICS:
            conns[name] = writer.add_connection(f'/k4a/{name}', f'sensor_msgs/msg/{typ}', typestore=ts)
    if png_dir is not None:
        png_dir.mkdir(parents=True, exist_ok=True)
    n = 0
    try:
        for k, frame in enumerate(_frames_with_depth(rec)):
            assert frame.depth is not None
            chans = {'ir': frame.ir} if frame.ir is not None else {}
            result = reg.register(frame.depth, chans)
            if writer is not None:
                dh = bagmsg.header(ts, frame.stamp_ns, 'depth_camera_link')
                rh = bagmsg.header(ts, frame.stamp_ns, 'rgb_camera_link')
                msgs = [
                    ('depth/camera_info', bagmsg.camera_info(ts, dh, cal.depth_camera)),
                    ('rgb/camera_info', bagmsg.camera_info(ts, rh, cal.color_camera)),
                    ('depth/image_raw', bagmsg.image(ts, dh, frame.depth, '16UC1')),
                    ('depth_registered/image_raw', bagmsg.image(ts, rh, result.depth, '16UC1')),
                    ('depth_registered/camera_info', bagmsg.camera_info(ts, rh, cal.color_camera)),
                ]
                if frame.ir is not None:
                    msgs.append(('ir/image_raw', bagmsg.image(ts, dh, frame.ir, 'mono16')))
                    msgs.append(('ir_registered/image', bagmsg.image(ts, rh, result.channels['ir'], 'mono16')))
                if frame.color is not None:
                    msgs.append(('rgb/image_raw', bagmsg.image(ts, rh, frame.color, 'bgr8')))
                for name, msg in msgs:
                    typ = 'sensor_msgs/msg/CameraInfo' if 'camera_info' in name else 'sensor_msgs/msg/Image'
                    writer.write(conns[name], frame.stamp_ns, ts.serialize_cdr(msg, typ))
            if png_dir is not None and frame.color is not None:
                rgb = cv2.cvtColor(frame.color, cv2.COLOR_BGR2RGB)
                over = overlay(rgb, result.depth)
                raw, _ = colourize_depth(frame.depth)
                h = over.shape[0]
                raw_big = cv2.resize(raw, (round(raw.shape[1] * h / raw.shape[0]), h), interpolation=cv2.INTER_NEAREST)
                cv2.imwrite(str(png_dir / f'overlay_{k:04d}.png'), over)
                cv2.imwrite(str(png_dir / f'side_by_side_{k:04d}.png'), np.hstack([raw_big, over]))
            n += 1
        if writer is not None and out is not None and tmp is not None:
            writer.close()
            writer = None
            write_calibration_files(cal, tmp / 'calibration')
            if out.exists():
                shutil.rmtree(out)
            tmp.rename(out)
            tmp = None
            shutil.rmtree(staging)
    finally:
        if writer is not None:
            writer.close()
        if tmp is not None:
            shutil.rmtree(tmp.parent, ignore_errors=True)
    return n


def register_main(argv: list[str] | None = None) -> int:
    """Entry point of ``tmrp_k4a_register``."""
    parser = ArgumentParser(
        prog='tmrp_k4a_register', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument('recording', type=Path)
    parser.add_argument('--out', type=Path, help='ROS 2 bag to write')
    parser.add_argument('--png', type=Path, help='folder for overlay pictures')
    parser.add_argument('--method', default='k4a', choices=('k4a', 'zbuffer', 'tmrp', 'splat'))
    parser.add_argument('--storage', default='sqlite3', choices=('sqlite3', 'mcap'))
    parser.add_argument('--overwrite', action='store_true')
    args = parser.parse_args(argv)
    configure_threading()  # before numba starts its threads (tmrp_ros.process.threads)
    if args.out is None and args.png is None:
        parser.error('give --out and/or --png')
    try:
        n = register_recording(
            args.recording,
            args.out,
            method=args.method,
            png_dir=args.png,
            storage=args.storage,
            overwrite=args.overwrite,
        )
    except K4aRecordingError as err:  # not a recording, no calibration, an output that exists: the arguments
        print(f'tmrp_k4a_register: {err}', file=sys.stderr)
        return 2
    except (TmrpError, OSError) as err:
        print(f'tmrp_k4a_register: {err}', file=sys.stderr)
        return 1
    print(f'registered {n} frame(s) with method {args.method}')
    return 0


if __name__ == '__main__':
    sys.exit(register_main())
