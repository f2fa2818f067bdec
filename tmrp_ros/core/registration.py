# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Registration of a depth image, and channels measured in its raster, into a target camera.

One :class:`Registration` is built per calibration (source camera, target camera, ``T_target_source``): it computes
the source camera's ray table, the target lens parameters and every buffer once. Per frame,
:meth:`Registration.register` runs two kernel calls: vertices (ray x depth -> source point -> target frame ->
target lens), then the chosen rasterizer, which writes depth and channels together.

Depth in: (Hs, Ws) uint16 millimetres (0 invalid) or float32 metres (NaN, inf and 0 invalid), Z along the source
optical axis. Depth out: (Ht, Wt) in the input's dtype and invalid convention, Z along the *target* optical axis.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from typing import TYPE_CHECKING, Any, Literal

import numba
import numpy as np

from tmrp_ros.core.camera import CameraModel
from tmrp_ros.core.errors import CalibrationError, InputError
from tmrp_ros.core.kernels import _edges, splat, vertices, zbuffer
from tmrp_ros.core.tmrp import (
    DEFAULT_MAX_TARGET_PIXELS,
    TmrpScratch,
    band_rows_for,
    check_target_size,
    filter_code,
)
from tmrp_ros.core.transform import RigidTransform

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping

    from numpy.typing import NDArray

__all__ = [
    'DEFAULT_DISCONTINUITY_RATIO',
    'DEFAULT_MAX_SOURCE_PIXELS',
    'METHODS',
    'Interpolation',
    'Method',
    'Registration',
    'RegistrationResult',
    'warm_up',
]

Method = Literal['zbuffer', 'tmrp', 'splat', 'k4a']
Interpolation = Literal['linear', 'nearest']
METHODS: tuple[str, ...] = ('zbuffer', 'tmrp', 'splat', 'k4a')
INTERPOLATIONS: tuple[str, ...] = ('linear', 'nearest')

#: Default limit on the source (depth) camera's pixel count: larger claims are refused before anything is
#: allocated (a 2448x2048 structured-light camera has 5 MPx; the ray table and vertices take 40 bytes a pixel).
DEFAULT_MAX_SOURCE_PIXELS = 8_000_000

#: Default of the z-buffer's depth-discontinuity guard: a triangle is not drawn when
#: (z_max - z_min) > ratio * z_min over its vertices. Measured on the ray-cast scene (core/synthetic.py): with a
#: 320x288 source, ratios below 0.03 open false gaps in the floor seen at grazing angle (0.026 % of surface pixels at
#: 0.02), and every ratio up to 0.2 keeps the occlusion shadows empty (1.0 fills 5.7 % of them); with a 160x144
#: source (twice the pixel angle) 0.03 still leaves the far floor full of gaps, 0.05 none. 0.05 keeps surfaces
#: slanted up to about 80 degrees at these resolutions; the Azure Kinect SDK uses 0.0469 for the same purpose.
DEFAULT_DISCONTINUITY_RATIO = 0.05


@dataclasses.dataclass(frozen=True)
class RegistrationResult:
    """
    One registered frame, aligned to the target camera.

    Attributes:
        depth: (Ht, Wt) target-frame Z, in the input's dtype: uint16 mm with 0 invalid, or float32 m with NaN.
        channels: name -> (Ht, Wt) array in that channel's input dtype; NaN (floats) or 0 (integers) where empty.
        valid_source_points: how many source pixels became vertices (valid depth that lands in the target lens).
    """

    depth: NDArray[Any]
    channels: dict[str, NDArray[Any]]
    valid_source_points: int

    @property
    def valid(self) -> NDArray[np.bool_]:
        """(Ht, Wt) bool: where the registered depth is valid."""
        if self.depth.dtype == np.uint16:
            return np.asarray(self.depth != 0)
        return np.asarray(np.isfinite(self.depth))


def check_source_size(height: int, width: int, max_pixels: int) -> None:
    """
    Refuse a source camera larger than max_pixels (its ray table and vertex planes are 40 bytes a pixel).

    Raises:
        CalibrationError: too many pixels (a camera_info that claims an absurd size).
    """
    if height * width > max_pixels:
        msg = f'source camera of {width}x{height} = {width * height} pixels exceeds max_source_pixels ({max_pixels})'
        raise CalibrationError(msg)


def _fill_for(dtype: np.dtype[Any]) -> float:
    return math.nan if np.issubdtype(dtype, np.floating) else 0.0


def _native(arr: NDArray[Any]) -> NDArray[Any]:
    """C-contiguous, native byte order (numba needs both); no copy when it already is."""
    if not arr.dtype.isnative:
        arr = arr.astype(arr.dtype.newbyteorder('='))
    return np.ascontiguousarray(arr)


class Registration:
    """
    Registers depth (and channels in its raster) from a source camera into a target camera.

    Args:
        source: the depth camera (the raster depth and channels are measured in).
        target: the camera to register into (RGB, thermal, ...); sets the output size.
        T_target_source: maps source-frame points into the target frame.
        method: ``zbuffer`` (default): the source-raster triangle mesh, nearest surface per pixel for every channel,
            perspective-correct interpolation and a depth-discontinuity guard. ``tmrp``: the paper's method (the
            reference's semantics, V = target Z, the filter compares Z; channels blended with the same
            contributions). ``splat``: one point per source pixel with a z-buffer, as depth_image_proc's register.
            ``k4a``: the Azure Kinect SDK's CPU depth -> colour algorithm (float32, its quad rules; uint8/uint16
            channels as its custom images), see :mod:`tmrp_ros.core.k4a`.
        filter: TMRP's reference filter, ``min`` (default), ``max`` or ``none``; used by ``tmrp`` only.
        discontinuity_ratio: ``zbuffer`` skips triangles with (z_max - z_min) > ratio * z_min; inf disables it.
        depth_min_m: source depths at or below this are invalid (metres).
        depth_max_m: source depths at or above this are invalid (metres).
        channel_interpolation: ``linear`` or ``nearest`` for every channel, or a mapping name -> mode (channels not
            named are linear). ``splat`` always copies the nearest value.
        max_target_pixels: refuse larger targets (default 50 MPx).
        max_source_pixels: refuse larger sources (default 8 MPx), before the ray table is built.
        sdk_calibration: for ``k4a``: (source K4aIntrinsics, target K4aIntrinsics, float32 rotation, float32
            translation in mm) as the SDK holds them; derived from the cameras and the transform when absent.

    Raises:
        CalibrationError: bad camera models or transform types, or a source lens with no valid pixel.
        InputError: a bad method, filter, option value or target size.
    """

    def __init__(
        self,
        source: CameraModel,
        target: CameraModel,
        T_target_source: RigidTransform,
        method: Method = 'zbuffer',
        filter: Literal['none', 'min', 'max'] = 'min',  # noqa: A002 - the paper's name
        *,
        discontinuity_ratio: float = DEFAULT_DISCONTINUITY_RATIO,
        depth_min_m: float = 0.0,
        depth_max_m: float = math.inf,
        channel_interpolation: Interpolation | Mapping[str, Interpolation] = 'linear',
        max_target_pixels: int = DEFAULT_MAX_TARGET_PIXELS,
        max_source_pixels: int = DEFAULT_MAX_SOURCE_PIXELS,
        sdk_calibration: tuple[Any, Any, Any, Any] | None = None,
    ) -> None:
        """Validate the calibration and options and allocate every per-calibration buffer."""
        if not isinstance(source, CameraModel) or not isinstance(target, CameraModel):
            msg = f'source and target must be CameraModel, got {type(source).__name__}, {type(target).__name__}'
            raise CalibrationError(msg)
        if not isinstance(T_target_source, RigidTransform):
            msg = f'T_target_source must be a RigidTransform, got {type(T_target_source).__name__}'
            raise CalibrationError(msg)
        if method not in METHODS:
            msg = f'method must be one of {", ".join(METHODS)}, got {method!r}'
            raise InputError(msg)
        self._filter_code = filter_code(filter)
        ratio = float(discontinuity_ratio)
        if not ratio > 0:
            msg = f'discontinuity_ratio must be > 0 (inf disables the guard), got {discontinuity_ratio!r}'
            raise InputError(msg)
        dmin, dmax = float(depth_min_m), float(depth_max_m)
        if not (dmin >= 0 and dmax > dmin):
            msg = f'depth range must satisfy 0 <= depth_min_m < depth_max_m, got [{dmin}, {dmax}]'
            raise InputError(msg)
        if isinstance(channel_interpolation, str):
            if channel_interpolation not in INTERPOLATIONS:
                msg = f"channel_interpolation must be 'linear' or 'nearest', got {channel_interpolation!r}"
                raise InputError(msg)
        else:
            for name, mode in channel_interpolation.items():
                if mode not in INTERPOLATIONS:
                    msg = f"channel_interpolation[{name!r}] must be 'linear' or 'nearest', got {mode!r}"
                    raise InputError(msg)
        check_target_size(target.height, target.width, int(max_target_pixels))
        check_source_size(source.height, source.width, int(max_source_pixels))

        self.source = source
        self.target = target
        self.T_target_source = T_target_source
        self.method: Method = method
        self.filter = filter
        self.discontinuity_ratio = ratio
        self.depth_min_m = dmin
        self.depth_max_m = dmax
        self.channel_interpolation = channel_interpolation
        self.max_target_pixels = int(max_target_pixels)
        self.max_source_pixels = int(max_source_pixels)

        # -- per calibration: rays, lens parameters, buffers
        self._rays = np.ascontiguousarray(np.moveaxis(source.ray_table, 2, 0))  # (2, Hs, Ws): x plane, y plane
        if not np.isfinite(self._rays[0]).any():
            msg = f'no pixel of the {source.width}x{source.height} source camera could be undistorted'
            raise CalibrationError(msg)
        self._lens = target.kernel_params
        self._rot = np.ascontiguousarray(T_target_source.rotation)
        self._trans = np.ascontiguousarray(T_target_source.translation)
        hs, ws = source.height, source.width
        ht, wt = target.height, target.width
        self._u = np.empty((hs, ws))
        self._v = np.empty((hs, ws))
        self._z = np.empty((hs, ws))
        self._ids = np.empty((ht, wt) if method == 'tmrp' else (0, 0), np.int32)
        self._tmrp_scratch: TmrpScratch | None = None
        self._set_up_bands()
        self._planes = np.empty((0, ht, wt), np.float32)
        self._tmrp_out: NDArray[np.float64] | None = None
        self._tmrp_vals = np.empty((0, hs, ws))
        if method == 'k4a':
            self._setup_k4a(sdk_calibration)

    def _set_up_bands(self) -> None:
        """Row bands for numba's current thread count, and the per-thread band buffers of the z-buffer and splat."""
        self._band_rows, self._threads = band_rows_for(self.target.height)
        shape = (
            (self._threads, self._band_rows, self.target.width) if self.method in ('zbuffer', 'splat') else (0, 0, 0)
        )
        self._zbuf = np.empty(shape, np.float32)
        self._tmrp_scratch = None

    # ---------------------------------------------------------------- per frame
    def interpolation_of(self, name: str) -> Interpolation:
        """The interpolation used for channel ``name``."""
        if isinstance(self.channel_interpolation, str):
            return self.channel_interpolation
        return self.channel_interpolation.get(name, 'linear')

    def _check_frame(
        self, depth: object, channels: Mapping[str, object] | None
    ) -> tuple[NDArray[Any], dict[str, NDArray[Any]]]:
        hs, ws = self.source.height, self.source.width
        if not isinstance(depth, np.ndarray):
            msg = f'depth must be a numpy array, got {type(depth).__name__}'
            raise InputError(msg)
        if depth.dtype.newbyteorder('=') not in (np.dtype(np.uint16), np.dtype(np.float32)):
            msg = f'depth must be uint16 millimetres or float32 metres, got dtype {depth.dtype}'
            raise InputError(msg)
        if depth.shape != (hs, ws):
            msg = f'depth has shape {depth.shape} but the source camera is {ws}x{hs} (expects ({hs}, {ws}))'
            raise InputError(msg)
        chans: dict[str, NDArray[Any]] = {}
        for name, arr in (channels or {}).items():
            if not isinstance(arr, np.ndarray):
                msg = f'channel {name!r} must be a numpy array, got {type(arr).__name__}'
                raise InputError(msg)
            if arr.dtype == np.bool_ or not (
                np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
            ):
                msg = f'channel {name!r} must hold integers or floats, got dtype {arr.dtype}'
                raise InputError(msg)
            if arr.shape != (hs, ws):
                msg = f'channel {name!r} has shape {arr.shape}, but the depth raster is ({hs}, {ws})'
                raise InputError(msg)
            chans[str(name)] = _native(arr)
        return _native(depth), chans

    def register(self, depth: NDArray[Any], channels: Mapping[str, NDArray[Any]] | None = None) -> RegistrationResult:
        """
        Register one frame.

        Args:
            depth: (Hs, Ws) uint16 mm (0 invalid) or float32 m (NaN, inf, 0 invalid), source Z.
            channels: name -> (Hs, Ws) array of any integer or float dtype (IR, thermal, labels), in the depth
                raster.

        Returns:
            The registered depth (target Z, the input's dtype) and channels (their own dtypes).

        Raises:
            InputError: wrong type, dtype or shape of depth or a channel.
        """
        depth_arr, chans = self._check_frame(depth, channels)
        if numba.get_num_threads() != self._threads:  # the kernels index per-thread buffers by thread id
            self._set_up_bands()
        if self.method == 'k4a':
            return self._register_k4a(depth_arr, chans)
        ht, wt = self.target.height, self.target.width
        scale = 0.001 if depth_arr.dtype == np.uint16 else 1.0
        intr, model, coeffs, max_r2 = self._lens
        n_valid = vertices.compute_vertices(
            depth_arr,
            scale,
            self._rays,
            self._rot,
            self._trans,
            intr,
            model,
            coeffs,
            max_r2,
            self.depth_min_m,
            self.depth_max_m,
            self._u,
            self._v,
            self._z,
        )
        out_mm = depth_arr.dtype == np.uint16
        out_depth = np.empty((ht, wt), depth_arr.dtype)
        out_chans: dict[str, NDArray[Any]] = {}
        if self.method == 'tmrp':
            self._register_tmrp(depth_arr.dtype, chans, out_depth, out_chans)
            return RegistrationResult(out_depth, out_chans, n_valid)
        names = list(chans)
        vals = self._channel_stack(chans, names)
        chan_out = self._channel_planes(len(names))
        if self.method == 'zbuffer':
            nearest = np.array([self.interpolation_of(n) == 'nearest' for n in names], dtype=np.bool_)
            zbuffer.raster_zbuffer(
                self._u,
                self._v,
                self._z,
                vals,
                nearest,
                self.discontinuity_ratio,
                self._band_rows,
                self._threads,
                self._zbuf,
                chan_out,
                out_mm,
                out_depth,
            )
        else:
            splat.raster_splat(
                self._u,
                self._v,
                self._z,
                vals,
                self._band_rows,
                self._threads,
                self._zbuf,
                chan_out,
                out_mm,
                out_depth,
            )
        for c, name in enumerate(names):
            out_chans[name] = _finish_channel(chan_out[c], chans[name].dtype)
        return RegistrationResult(out_depth, out_chans, n_valid)

    def _setup_k4a(self, sdk: tuple[Any, Any, Any, Any] | None) -> None:
        """SDK-congruent state: float32 intrinsics, the depth xy table, the extrinsic in mm."""
        from tmrp_ros.core import k4a

        if sdk is None:
            src_i = k4a.K4aIntrinsics.from_camera_model(self.source)
            dst_i = k4a.K4aIntrinsics.from_camera_model(self.target)
            rot = self.T_target_source.rotation.astype(np.float32)
            trans = (self.T_target_source.translation * 1000.0).astype(np.float32)
        else:
            src_i, dst_i, rot, trans = sdk
        self._k4a_intr = dst_i.array()
        self._k4a_xy = k4a.xy_table(src_i)
        self._k4a_rot = np.ascontiguousarray(rot, dtype=np.float32)
        self._k4a_trans = np.ascontiguousarray(trans, dtype=np.float32)
        hs, ws = self.source.height, self.source.width
        self._k4a_u = np.empty((hs, ws), np.float32)
        self._k4a_v = np.empty((hs, ws), np.float32)
        self._k4a_z = np.empty((hs, ws), np.float32)
        self._k4a_valid = np.empty((hs, ws), np.bool_)

    def _register_k4a(self, depth: NDArray[Any], chans: dict[str, NDArray[Any]]) -> RegistrationResult:
        """The Azure Kinect SDK's CPU depth -> colour algorithm; channels as its 8/16-bit custom images."""
        from tmrp_ros.core.kernels import k4a as k4a_kernels

        if depth.dtype == np.float32:
            mm = np.where(np.isfinite(depth) & (depth > 0), np.floor(depth * 1000.0 + 0.5), 0.0)
            depth_mm = np.where(mm <= 65535, mm, 0).astype(np.uint16)
        else:
            depth_mm = depth
        names = list(chans)
        for name in names:
            if chans[name].dtype not in (np.dtype(np.uint8), np.dtype(np.uint16)):
                msg = f'method k4a registers 8- and 16-bit channels (the SDK custom images); {name!r} is {chans[name].dtype}'
                raise InputError(msg)
        k4a_kernels.k4a_vertices(
            depth_mm,
            self._k4a_xy,
            self._k4a_rot,
            self._k4a_trans,
            self._k4a_intr,
            self._k4a_u,
            self._k4a_v,
            self._k4a_z,
            self._k4a_valid,
        )
        vals = self._channel_stack(chans, names)
        modes = np.array([0 if self.interpolation_of(n) == 'nearest' else 1 for n in names], dtype=np.int64)
        planes = self._channel_planes(len(names))
        out = np.empty((self.target.height, self.target.width), np.uint16)
        k4a_kernels.k4a_raster(
            self._k4a_u,
            self._k4a_v,
            self._k4a_z,
            self._k4a_valid,
            vals,
            modes,
            self._band_rows,
            self._threads,
            out,
            planes,
            np.zeros(len(names), np.float32),
        )
        out_chans = {name: planes[c].astype(chans[name].dtype) for c, name in enumerate(names)}
        n_valid = int(self._k4a_valid.sum())
        if depth.dtype == np.float32:
            metres = np.where(out > 0, out.astype(np.float32) * np.float32(0.001), np.float32(np.nan))
            return RegistrationResult(metres, out_chans, n_valid)
        return RegistrationResult(out, out_chans, n_valid)

    def _channel_stack(self, chans: dict[str, NDArray[Any]], names: list[str]) -> NDArray[np.float32]:
        """(C, Hs, Ws) float32 copy of the channels (the kernels read one dtype)."""
        vals = np.empty((len(names), self.source.height, self.source.width), np.float32)
        for c, name in enumerate(names):
            vals[c] = chans[name]
        return vals

    def _channel_planes(self, n_ch: int) -> NDArray[np.float32]:
        """(C, Ht, Wt) float32 scratch for the registered channels, kept between frames."""
        if self._planes.shape[0] != n_ch:
            self._planes = np.empty((n_ch, self.target.height, self.target.width), np.float32)
        return self._planes

    def _register_tmrp(
        self,
        depth_dtype: np.dtype[Any],
        chans: dict[str, NDArray[Any]],
        out_depth: NDArray[Any],
        out_chans: dict[str, NDArray[Any]],
    ) -> None:
        ht, wt = self.target.height, self.target.width
        hs, ws = self.source.height, self.source.width
        linear = [n for n in chans if self.interpolation_of(n) == 'linear']
        n_ch = 1 + len(linear)
        if self._tmrp_out is None or self._tmrp_out.shape[0] != n_ch:  # per channel count, not per frame
            self._tmrp_out = np.empty((n_ch, ht, wt))
            self._tmrp_vals = np.empty((n_ch, hs, ws))
        vals = self._tmrp_vals
        vals[0] = self._z
        for c, name in enumerate(linear, start=1):
            vals[c] = chans[name]
        if self._tmrp_scratch is None or self._tmrp_scratch.key[0] != n_ch:
            self._tmrp_scratch = TmrpScratch(n_ch, self._threads)
        # the heaviest contribution's vertex is only tracked for nearest channels
        ids = self._ids if len(linear) < len(chans) else self._ids[:0, :0]
        # depth straight into its output: uint16 mm rounded half up (0 and > 65535 mm invalid) or float metres
        conv = (1000.0, True, 1.0, 65535.0, 0.0) if depth_dtype == np.uint16 else (1.0, False, 0.0, 0.0, math.nan)
        self._tmrp_scratch.run(self._u, self._v, vals, self._filter_code, self._tmrp_out, ids, out_depth, conv)
        for name, chan in chans.items():
            if name in linear:
                out_chans[name] = _finish_channel(self._tmrp_out[linear.index(name) + 1], chan.dtype)
            else:
                out = np.empty((ht, wt), chan.dtype)
                _edges.gather_vertex_channel(self._ids, chan, _fill_for(chan.dtype), out)
                out_chans[name] = out


def _finish_channel(plane: NDArray[np.floating[Any]], dtype: np.dtype[Any]) -> NDArray[Any]:
    """A float channel plane (NaN = empty) in the channel's own dtype: integers rounded half up, 0 where empty."""
    out = np.empty(plane.shape, dtype)
    if np.issubdtype(dtype, np.floating):
        _edges.finish_plane(plane, 1.0, False, 0.0, 0.0, math.nan, out)
    else:
        info = np.iinfo(dtype)
        _edges.finish_plane(plane, 1.0, True, float(info.min), float(info.max), 0.0, out)
    return out


def warm_up(
    methods: tuple[str, ...] = METHODS,
    progress: Callable[[str], None] | None = None,
    heartbeat_s: float = 10.0,
) -> float:
    """
    Compile (or load from numba's cache) every kernel of the given methods, on a tiny frame; returns the seconds.

    Covers uint16 and float32 depth, distorted and undistorted lenses, and uint8/uint16/float32 channels with both
    interpolations, so that the first real frame runs at full speed. With an empty cache the default method
    (zbuffer) compiles in about 27 s on our 2-core machine, tmrp in about 40 s more, splat and k4a in 5-7 s;
    from the cache each loads in well under a second. progress, when given, gets a line before each method and
    dtype, every heartbeat_s seconds while it compiles, and when it is ready.

    Raises:
        InputError: an unknown method.
    """
    for method in methods:
        if method not in METHODS:
            msg = f'method must be one of {", ".join(METHODS)}, got {method!r}'
            raise InputError(msg)
    src = CameraModel(
        width=8, height=6, K=[[6.0, 0.0, 3.5], [0.0, 6.0, 2.5], [0.0, 0.0, 1.0]], D=(0.01, 0.0, 0.0, 0.0, 0.0)
    )
    dst = CameraModel(
        width=16,
        height=12,
        K=[[12.0, 0.0, 7.5], [0.0, 12.0, 5.5], [0.0, 0.0, 1.0]],
        D=(0.01, 0.0, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0),
        distortion_model='rational_polynomial',
    )
    plain = CameraModel(width=16, height=12, K=[[12.0, 0.0, 7.5], [0.0, 12.0, 5.5], [0.0, 0.0, 1.0]])
    t = RigidTransform.from_rpy([0.01, 0.0, 0.0], [0.0, 0.01, 0.0])
    depths: dict[str, NDArray[Any]] = {
        'uint16 depth': np.full((6, 8), 1000, np.uint16),
        'float32 depth': np.full((6, 8), 1.0, np.float32),
    }
    chans: dict[str, NDArray[Any]] = {
        'u8': np.ones((6, 8), np.uint8),
        'u16': np.ones((6, 8), np.uint16),
        'f32': np.ones((6, 8), np.float32),
    }
    t_all = time.monotonic()
    for method in methods:
        used = {k: v for k, v in chans.items() if method != 'k4a' or v.dtype != np.float32}
        for label, depth in depths.items():
            with _Heartbeat(f'{method} ({label})', progress, heartbeat_s):
                for target in (dst, plain):
                    for interp in INTERPOLATIONS:
                        reg = Registration(src, target, t, method, channel_interpolation=interp)  # type: ignore[arg-type]
                        reg.register(depth, used)
                        reg.register(depth, {})
    return time.monotonic() - t_all


class _Heartbeat:
    """Progress lines around a block that may compile: before, every period seconds while it runs, after."""

    def __init__(self, what: str, progress: Callable[[str], None] | None, period_s: float) -> None:
        self._what, self._progress, self._period = what, progress, period_s
        self._done = threading.Event()
        self._t0 = 0.0
        self._thread: threading.Thread | None = None

    def __enter__(self) -> None:
        self._t0 = time.monotonic()
        if self._progress is None:
            return
        self._progress(f'kernels of {self._what}: compiling or loading from the cache')
        self._thread = threading.Thread(target=self._beat, name='tmrp_warm_up_progress', daemon=True)
        self._thread.start()

    def _beat(self) -> None:
        assert self._progress is not None
        while not self._done.wait(self._period):
            self._progress(f'kernels of {self._what}: still compiling, {time.monotonic() - self._t0:.0f} s')

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join()
        if self._progress is not None and exc[0] is None:
            self._progress(f'kernels of {self._what}: ready in {time.monotonic() - self._t0:.1f} s')
