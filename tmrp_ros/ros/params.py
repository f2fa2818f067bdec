# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The one schema of parameter names, types, defaults and validation, shared by the node and the bag tool.

ROS-free: the node declares these as ROS parameters, the bag tool reads them from the same YAML file
(``config/tmrp_ros.yaml``, whose defaults a test keeps equal to this schema). :func:`validate` checks a complete set
of values and returns :class:`Settings`, which turns them into the options :class:`~tmrp_ros.core.Registration` takes.
"""

from __future__ import annotations

import array
import dataclasses
import functools
import math
import urllib.parse
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from tmrp_ros.core import CameraModel, RigidTransform
from tmrp_ros.core.errors import CalibrationError, EncodingError, TmrpError
from tmrp_ros.core.registration import INTERPOLATIONS, METHODS
from tmrp_ros.ros.compressed import CompressedDepthConfig

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = [
    'PARAMETERS',
    'Parameter',
    'ParameterError',
    'Settings',
    'build_extrinsic',
    'defaults',
    'load_yaml',
    'validate',
]

QOS_CHOICES = ('sensor_data', 'reliable', 'best_effort')
ENCODING_CHOICES = ('same', '16UC1', '32FC1')
TRANSPORT_CHOICES = ('raw', 'compressed')
CHANNEL_TRANSPORTS = ('raw', 'compressed', 'compressedDepth')


class ParameterError(TmrpError):
    """A parameter value is out of its domain."""


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One parameter: name, default (its type is the parameter's type), description, allowed choices."""

    name: str
    default: Any
    description: str
    choices: tuple[str, ...] = ()
    read_only: bool = False


PARAMETERS: tuple[Parameter, ...] = (
    Parameter('queue_size', 5, 'Depth of the input subscriptions and of the exact-time match of channels to depth.'),
    Parameter('use_rgb_timestamp', False, 'Stamp outputs with the RGB camera_info stamp instead of the depth stamp.'),
    Parameter(
        'method',
        'zbuffer',
        'zbuffer (nearest surface, discontinuity guard), tmrp (the paper), splat (one point per pixel), k4a (the '
        'Azure Kinect SDK). A method other than the one the node started with compiles in the background on first '
        'use (the previous one keeps serving until it is ready).',
        METHODS,
    ),
    Parameter('filter', 'min', "TMRP's reference filter (method tmrp only).", ('min', 'max', 'none')),
    Parameter('discontinuity_ratio', 0.05, 'zbuffer: skip triangles with (z_max - z_min) > ratio * z_min.'),
    Parameter(
        'edge_completion',
        True,
        'zbuffer: every valid depth sample also owns its footprint (half a source pixel beyond silhouettes, gaps '
        'and the border; lone samples, one-pixel cables); the mesh alone when false.',
    ),
    Parameter(
        'edge_guide',
        'none',
        'rgb: subscribe rgb/image_rect_color and let its colours decide the pixels within half a source pixel of '
        'each registered depth edge (foreground or background side), with method zbuffer; none: unguided.',
        ('none', 'rgb'),
    ),
    Parameter(
        'guide_max_offset',
        0.02,
        'edge_guide rgb: seconds between the depth stamp and the nearest RGB image still used (0: exact only); a '
        'frame without one is published unguided and counted (unguided_no_rgb).',
    ),
    Parameter('depth_min', 0.0, 'Source depths at or below this are invalid, metres.'),
    Parameter('depth_max', 0.0, 'Source depths at or above this are invalid, metres; 0 means no limit.'),
    Parameter(
        'channels',
        [''],
        'Extra channels in the depth raster: each NAME subscribes NAME/image and publishes '
        "NAME_registered/image. [''] means none.",
    ),
    Parameter(
        'channel_interpolation',
        [''],
        "linear or nearest per entry of channels (labels: nearest); [''] means all linear.",
    ),
    Parameter(
        'calibration',
        'rectified',
        'rectified: use P (image_rect, like depth_image_proc); raw: use K and D.',
        ('rectified', 'raw'),
    ),
    Parameter(
        'depth_camera_info_url',
        '',
        'file:// URL of a camera_calibration YAML for the depth camera, used instead of depth/camera_info (for '
        "drivers that publish none or a wrong one); '' uses the topic.",
    ),
    Parameter(
        'rgb_camera_info_url',
        '',
        "file:// URL of a camera_calibration YAML for the RGB camera, used instead of rgb/camera_info; '' uses the "
        'topic.',
    ),
    Parameter(
        'rgb_frame_id',
        'rgb_camera_optical_frame',
        'frame_id of the outputs when rgb_camera_info_url is set and no rgb/camera_info arrives (otherwise the '
        'camera_info names the frame).',
    ),
    Parameter('output_encoding', 'same', 'same as the input, or 16UC1 (mm) or 32FC1 (m).', ENCODING_CHOICES),
    Parameter(
        'input_qos',
        'sensor_data',
        'QoS of the inputs: sensor_data (best effort, matches every publisher), reliable or best_effort.',
        QOS_CHOICES,
    ),
    Parameter('output_qos', 'reliable', 'QoS of the outputs (reliable is the system default).', QOS_CHOICES),
    Parameter('target_width', 0, 'Output width; 0 takes the RGB camera_info width (times target_scale).'),
    Parameter('target_height', 0, 'Output height; 0 takes the RGB camera_info height (times target_scale).'),
    Parameter('target_scale', 1.0, 'Scale of the output against the RGB camera_info size (when no width is set).'),
    Parameter('max_target_pixels', 50_000_000, 'Refuse outputs larger than this many pixels.'),
    Parameter(
        'max_source_pixels',
        8_000_000,
        'Refuse depth camera_infos that claim more pixels than this (checked before anything is allocated).',
    ),
    Parameter('extrinsic.translation', [0.0, 0.0, 0.0], 'Translation of the extrinsic, metres.'),
    Parameter('extrinsic.rotation', [0.0, 0.0, 0.0, 1.0], 'Rotation of the extrinsic as a quaternion (x, y, z, w).'),
    Parameter('extrinsic.rpy', [0.0], 'Instead of rotation: roll, pitch, yaw in radians ([0.0] means unused).'),
    Parameter(
        'extrinsic.matrix', [0.0], 'Instead of translation + rotation: 16 doubles, row-major 4x4 ([0.0] means unused).'
    ),
    Parameter(
        'extrinsic.direction',
        'source_to_target',
        'source_to_target: the extrinsic maps depth-frame points '
        'into the RGB frame; target_to_source: the opposite (as in the paper eq. 1).',
        ('source_to_target', 'target_to_source'),
    ),
    Parameter(
        'use_tf',
        False,
        'Look the extrinsic up in TF (rgb frame <- depth frame) when tf2_ros can be '
        'imported; the extrinsic.* parameters are the fallback.',
    ),
    Parameter('diagnostics_period', 1.0, 'Seconds between /diagnostics messages.'),
    Parameter(
        'pin_threads',
        False,
        "For each frame, pin the registering thread and numba's worker threads to a CPU each (Linux, numba's OpenMP "
        'layer; free again between frames): on a virtual machine a frame after an idle gap otherwise runs both on '
        'one vCPU. Off by default: with the consumers on the same cores it can starve their DDS receive (README).',
    ),
    Parameter(
        'image_transport',
        'raw',
        'How image inputs arrive (image_transport): raw, or compressed (depth subscribes <topic>/compressedDepth, '
        'channels and the RGB image <topic>/compressed).',
        TRANSPORT_CHOICES,
    ),
    Parameter(
        'depth_image_transport',
        '',
        "Transport of depth/image_rect only: '' (image_transport), raw or compressed (compressedDepth, PNG or RVL).",
        ('', *TRANSPORT_CHOICES),
    ),
    Parameter(
        'channel_image_transport',
        [''],
        "Transport per entry of channels: raw, compressed (PNG/JPEG) or compressedDepth; [''] means image_transport.",
    ),
    Parameter(
        'rgb_image_transport',
        '',
        "Transport of rgb/image_rect_color (for points): '' (image_transport), raw or compressed.",
        ('', *TRANSPORT_CHOICES),
    ),
    Parameter(
        'compressed_depth.format',
        'png',
        'Codec of depth_registered/image_rect/compressedDepth (published, lazily, beside the raw output).',
        ('png', 'rvl'),
    ),
    Parameter('compressed_depth.png_level', 3, 'PNG compression level, 0-9 (compressedDepth output).'),
    Parameter(
        'compressed_depth.depth_max',
        10.0,
        'compressedDepth output: 16UC1 values above it (metres) become 0, 32FC1 ones at or above it invalid.',
    ),
    Parameter(
        'compressed_depth.depth_quantization',
        100.0,
        'compressedDepth output of 32FC1: the depth (m) at which the inverse-depth step is 1 m.',
    ),
    Parameter(
        'publish_points',
        False,
        'Subscribe rgb/image_rect_color and publish depth_registered/points (PointCloud2 x, y, z, rgb in the RGB '
        'optical frame, as depth_image_proc point_cloud_xyzrgb), lazily.',
    ),
    Parameter('points_organized', True, 'points: height x width with NaN where invalid, or one row of valid points.'),
    Parameter(
        'rgb_max_offset',
        0.02,
        'points: seconds between the depth stamp and the nearest RGB image stamp still matched (0: exact only).',
    ),
)
_BY_NAME = {p.name: p for p in PARAMETERS}


def defaults() -> dict[str, Any]:
    """Every parameter's default."""
    return {p.name: p.default for p in PARAMETERS}


_KIND = {float: 'numbers', str: 'strings'}


def _check_type(param: Parameter, value: Any) -> Any:
    default = param.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            msg = f'{param.name} must be a bool, got {value!r}'
            raise ParameterError(msg)
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            msg = f'{param.name} must be an integer, got {value!r}'
            raise ParameterError(msg)
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            msg = f'{param.name} must be a number, got {value!r}'
            raise ParameterError(msg)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            msg = f'{param.name} must be a string, got {value!r}'
            raise ParameterError(msg)
        if param.choices and value not in param.choices:
            msg = f'{param.name} must be one of {", ".join(param.choices)}, got {value!r}'
            raise ParameterError(msg)
        return value
    if isinstance(default, list):
        if isinstance(value, array.array) or (hasattr(value, 'tolist') and not isinstance(value, str | bytes)):
            value = value.tolist()  # what rclpy hands over for ros2 param set of a double or integer array
        kind = type(default[0])
        if not isinstance(value, list | tuple):
            msg = f'{param.name} must be a list of {_KIND[kind]} (e.g. {param.default!r}), got {value!r}'
            raise ParameterError(msg)
        out: list[Any] = []
        for item in value:
            if kind is float and isinstance(item, int | float) and not isinstance(item, bool):
                out.append(float(item))
            elif kind is str and isinstance(item, str):
                out.append(item)
            else:
                msg = f'{param.name} must be a list of {_KIND[kind]} (e.g. {param.default!r}), got {value!r}'
                raise ParameterError(msg)
        return out
    msg = f'unsupported parameter type for {param.name}'
    raise ParameterError(msg)


@dataclasses.dataclass(frozen=True)
class Settings:
    """Validated parameters, in the shapes the node and the bag tool use."""

    values: dict[str, Any]
    extrinsic: RigidTransform  # T_target_source
    channels: tuple[str, ...]
    interpolation: dict[str, str]
    #: The cameras read from depth_camera_info_url / rgb_camera_info_url (None: from the topics).
    depth_calibration: CameraModel | None = None
    rgb_calibration: CameraModel | None = None

    @property
    def registration_options(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~tmrp_ros.core.Registration` besides the cameras and the transform."""
        v = self.values
        return {
            'method': v['method'],
            'filter': v['filter'],
            'discontinuity_ratio': v['discontinuity_ratio'],
            'edge_completion': v['edge_completion'],
            'depth_min_m': v['depth_min'],
            'depth_max_m': v['depth_max'] if v['depth_max'] > 0 else math.inf,
            'channel_interpolation': dict(self.interpolation),
            'max_target_pixels': v['max_target_pixels'],
            'max_source_pixels': v['max_source_pixels'],
        }

    def transport(self, image_input: str) -> str:
        """
        The transport of an input: ``depth`` (raw or compressedDepth), ``rgb`` (raw or compressed) or a channel.

        Returns:
            ``raw``, ``compressed`` or ``compressedDepth``: the subtopic is ``/<transport>`` unless raw.
        """
        v = self.values
        if image_input == 'depth':
            mode = v['depth_image_transport'] or v['image_transport']
            return 'compressedDepth' if mode == 'compressed' else 'raw'
        if image_input == 'rgb':
            return str(v['rgb_image_transport'] or v['image_transport'])
        per = [m for m in v['channel_image_transport'] if m]
        if per:
            return str(dict(zip(self.channels, per, strict=True))[image_input])
        return str(v['image_transport'])

    @functools.cached_property
    def compressed_depth(self) -> CompressedDepthConfig:
        """The compressedDepth output's settings (checked by :func:`validate`)."""
        v = self.values
        return CompressedDepthConfig(
            format=v['compressed_depth.format'],
            png_level=v['compressed_depth.png_level'],
            depth_max=v['compressed_depth.depth_max'],
            depth_quantization=v['compressed_depth.depth_quantization'],
        )

    def target_model(self, rgb: CameraModel) -> CameraModel:
        """The output camera: the RGB model, resized by target_width/height or target_scale."""
        v = self.values
        width, height = v['target_width'], v['target_height']
        if width == 0 and height == 0:
            if v['target_scale'] == 1.0:
                return rgb
            width = round(rgb.width * v['target_scale'])
            height = round(rgb.height * v['target_scale'])
        elif width == 0 or height == 0:
            width = width or round(rgb.width * height / rgb.height)
            height = height or round(rgb.height * width / rgb.width)
        return rgb.scaled(int(width), int(height))


def build_extrinsic(values: Mapping[str, Any]) -> RigidTransform:
    """``T_target_source`` from the extrinsic.* values."""
    matrix = list(values['extrinsic.matrix'])
    rpy = list(values['extrinsic.rpy'])
    try:
        if len(matrix) > 1 or matrix != [0.0]:
            if len(matrix) != 16:
                msg = f'extrinsic.matrix must hold 16 doubles (row-major 4x4), got {len(matrix)}'
                raise ParameterError(msg)
            t = RigidTransform.from_matrix(matrix)
        elif len(rpy) > 1 or rpy != [0.0]:
            if len(rpy) != 3:
                msg = f'extrinsic.rpy must hold 3 doubles (roll, pitch, yaw), got {len(rpy)}'
                raise ParameterError(msg)
            t = RigidTransform.from_rpy(values['extrinsic.translation'], rpy)
        else:
            if len(values['extrinsic.translation']) != 3:
                msg = f'extrinsic.translation must hold 3 doubles, got {len(values["extrinsic.translation"])}'
                raise ParameterError(msg)
            if len(values['extrinsic.rotation']) != 4:
                msg = f'extrinsic.rotation must hold a quaternion (x, y, z, w), got {values["extrinsic.rotation"]}'
                raise ParameterError(msg)
            t = RigidTransform.from_quaternion(values['extrinsic.translation'], values['extrinsic.rotation'])
    except CalibrationError as err:
        raise ParameterError(str(err)) from None
    return t.inverse() if values['extrinsic.direction'] == 'target_to_source' else t


def validate(values: Mapping[str, Any]) -> Settings:
    """
    Check a full or partial set of values (missing ones take defaults) and derive the settings.

    Raises:
        ParameterError: an unknown name, a wrong type, a value out of its domain, inconsistent channel lists.
    """
    merged = defaults()
    for name, value in values.items():
        if name not in _BY_NAME:
            msg = f'unknown parameter {name!r}'
            raise ParameterError(msg)
        merged[name] = _check_type(_BY_NAME[name], value)
    if merged['queue_size'] < 1:
        msg = f'queue_size must be >= 1, got {merged["queue_size"]}'
        raise ParameterError(msg)
    if not merged['discontinuity_ratio'] > 0:
        msg = f'discontinuity_ratio must be > 0, got {merged["discontinuity_ratio"]}'
        raise ParameterError(msg)
    if (
        merged['depth_min'] < 0
        or merged['depth_max'] < 0
        or (merged['depth_max'] > 0 and merged['depth_max'] <= merged['depth_min'])
    ):
        msg = f'need 0 <= depth_min < depth_max (or depth_max 0), got {merged["depth_min"]}, {merged["depth_max"]}'
        raise ParameterError(msg)
    for key in ('target_width', 'target_height', 'max_target_pixels', 'max_source_pixels'):
        if merged[key] < 0:
            msg = f'{key} must be >= 0, got {merged[key]}'
            raise ParameterError(msg)
    if not (0 < merged['target_scale'] <= 16):
        msg = f'target_scale must be in (0, 16], got {merged["target_scale"]}'
        raise ParameterError(msg)
    for key in ('max_target_pixels', 'max_source_pixels'):
        if merged[key] == 0:
            msg = f'{key} must be positive'
            raise ParameterError(msg)
    if not merged['diagnostics_period'] > 0:
        msg = f'diagnostics_period must be > 0, got {merged["diagnostics_period"]}'
        raise ParameterError(msg)
    channels = tuple(c for c in merged['channels'] if c)
    for name in channels:
        if not name.replace('_', '').isalnum() or name[0].isdigit():
            msg = f'channel name {name!r} must be a valid topic token (letters, digits, underscores)'
            raise ParameterError(msg)
    if len(set(channels)) != len(channels):
        msg = f'channels must be unique, got {list(channels)}'
        raise ParameterError(msg)
    interp = [m for m in merged['channel_interpolation'] if m]
    if interp and len(interp) != len(channels):
        msg = f'channel_interpolation must name one mode per channel ({len(channels)}), got {interp}'
        raise ParameterError(msg)
    for mode in interp:
        if mode not in INTERPOLATIONS:
            msg = f"channel_interpolation entries must be 'linear' or 'nearest', got {mode!r}"
            raise ParameterError(msg)
    interpolation = dict(zip(channels, interp or ['linear'] * len(channels), strict=True))
    transports = [m for m in merged['channel_image_transport'] if m]
    if transports and len(transports) != len(channels):
        msg = f'channel_image_transport must name one transport per channel ({len(channels)}), got {transports}'
        raise ParameterError(msg)
    for mode in transports:
        if mode not in CHANNEL_TRANSPORTS:
            msg = f'channel_image_transport entries must be one of {", ".join(CHANNEL_TRANSPORTS)}, got {mode!r}'
            raise ParameterError(msg)
    if not merged['guide_max_offset'] >= 0:
        msg = f'guide_max_offset must be >= 0 seconds, got {merged["guide_max_offset"]}'
        raise ParameterError(msg)
    if not merged['rgb_max_offset'] >= 0:
        msg = f'rgb_max_offset must be >= 0 seconds, got {merged["rgb_max_offset"]}'
        raise ParameterError(msg)
    calibration = merged['calibration']
    settings = Settings(
        values=merged,
        extrinsic=build_extrinsic(merged),
        channels=channels,
        interpolation=interpolation,
        depth_calibration=_camera_from_url('depth_camera_info_url', merged['depth_camera_info_url'], calibration),
        rgb_calibration=_camera_from_url('rgb_camera_info_url', merged['rgb_camera_info_url'], calibration),
    )
    try:
        settings.compressed_depth  # noqa: B018  (its domains: the plugin's, checked once, in CompressedDepthConfig)
    except EncodingError as err:
        raise ParameterError(str(err)) from None
    return settings


def url_path(name: str, url: str) -> Path:
    """The file a camera_info_manager-style ``file://`` URL names (``file:///abs/cam.yaml``)."""
    if not url.startswith('file://'):
        msg = f"{name} must be a file:// URL (file:///path/to/camera.yaml) or '', got {url!r}"
        raise ParameterError(msg)
    path = Path(urllib.parse.unquote(url[len('file://') :])).expanduser()
    if not path.is_file():
        msg = f'{name}: {path} is not a file (from {url!r})'
        raise ParameterError(msg)
    return path


def _camera_from_url(name: str, url: str, calibration: str) -> CameraModel | None:
    if not url:
        return None
    path = url_path(name, url)
    try:
        return CameraModel.from_yaml(path, calibration)  # type: ignore[arg-type]
    except (CalibrationError, OSError) as err:
        msg = f'{name}: {path}: {err}'
        raise ParameterError(msg) from None


def load_yaml(path: str | Path, node_name: str = 'tmrp_register_node') -> dict[str, Any]:
    """
    Read parameter values from a ROS 2 params file (``node: ros__parameters: ...`` or ``/**: ...``).

    Nested mappings are flattened with dots (``extrinsic: {translation: ...}`` -> ``extrinsic.translation``).
    """
    doc = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(doc, dict):
        msg = f'{path}: a params file must be a mapping'
        raise ParameterError(msg)
    section: dict[str, Any] = {}
    for key, body in doc.items():
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            continue
        if key in ('/**', node_name, f'/{node_name}', f'/**/{node_name}') or str(key).endswith(f'/{node_name}'):
            section.update(body['ros__parameters'] or {})
    flat: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f'{prefix}.{k}' if prefix else str(k), v)
        else:
            flat[prefix] = value

    walk('', section)
    flat.pop('use_sim_time', None)
    return flat
