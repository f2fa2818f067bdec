# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Registration of a depth image, and channels measured in its raster, into a target camera.

One :class:`Registration` is built per calibration (source camera, target camera, ``T_target_source``): it validates
the cameras and options and builds its method's backend (:mod:`.backends`), which computes the source camera's ray
table, the target lens parameters and every buffer once. Per frame, :meth:`Registration.register` checks the arrays
and hands them to the backend: two kernel calls, the vertices (ray x depth -> source point -> target frame ->
target lens), then the method's rasterizer, which writes depth and channels together.

Depth in: (Hs, Ws) uint16 millimetres (0 invalid) or float32 metres (NaN, inf and 0 invalid), Z along the source
optical axis. Depth out: (Ht, Wt) in the input's dtype and invalid convention, Z along the *target* optical axis.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from tmrp_ros.core.backends import BACKENDS, Backend, BackendOptions, RegistrationResult
from tmrp_ros.core.camera import CameraModel
from tmrp_ros.core.errors import CalibrationError, InputError
from tmrp_ros.core.guide import apply_guide, check_guide, target_px_per_source_px
from tmrp_ros.core.kernels import guide as guide_kernels
from tmrp_ros.core.tmrp import DEFAULT_MAX_TARGET_PIXELS, check_target_size, filter_code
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


def check_source_size(height: int, width: int, max_pixels: int) -> None:
    """
    Refuse a source camera larger than max_pixels (its ray table and vertex planes are 40 bytes a pixel).

    Raises:
        CalibrationError: too many pixels (a camera_info that claims an absurd size).
    """
    if height * width > max_pixels:
        msg = f'source camera of {width}x{height} = {width * height} pixels exceeds max_source_pixels ({max_pixels})'
        raise CalibrationError(msg)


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
        edge_completion: ``zbuffer`` only (default on): every valid source sample also owns its footprint, the
            source pixel's square, where the mesh (which spans the sample centres) leaves it uncovered: half a
            source pixel beyond silhouettes, invalid regions and the raster border, and lone samples. The mesh's
            surfaces are unchanged; a footprint fills only empty pixels or pixels farther than the sample by the
            discontinuity ratio (:mod:`tmrp_ros.core.kernels.footprints`).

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
        edge_completion: bool = True,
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
        if not isinstance(edge_completion, (bool, np.bool_)):
            msg = f'edge_completion must be True or False, got {edge_completion!r}'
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
        self.edge_completion = bool(edge_completion)

        # -- per calibration: the method's backend builds its state and buffers
        self.backend: Backend = BACKENDS[method](
            BackendOptions(
                source=source,
                target=target,
                T_target_source=T_target_source,
                filter_code=self._filter_code,
                discontinuity_ratio=ratio,
                depth_min_m=dmin,
                depth_max_m=dmax,
                interpolation_of=self.interpolation_of,
                sdk_calibration=sdk_calibration,
                edge_completion=bool(edge_completion),
            )
        )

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

    def register(
        self,
        depth: NDArray[Any],
        channels: Mapping[str, NDArray[Any]] | None = None,
        *,
        guide: NDArray[np.uint8] | None = None,
        out: NDArray[Any] | None = None,
    ) -> RegistrationResult:
        """
        Register one frame.

        Args:
            depth: (Hs, Ws) uint16 mm (0 invalid) or float32 m (NaN, inf, 0 invalid), source Z.
            channels: name -> (Hs, Ws) array of any integer or float dtype (IR, thermal, labels), in the depth
                raster.
            guide: optional (Ht, Wt, 3) uint8 colour image (RGB or BGR) or (Ht, Wt) mono8 in the target raster:
                near each registered depth edge, every pixel takes the side its colour belongs to, depth and
                channels together; where the colours do not decide it keeps the unguided result
                (:mod:`tmrp_ros.core.guide`). Method zbuffer only.
            out: optional (Ht, Wt) C-contiguous, writeable array of the depth's dtype that receives the registered
                depth (the result's depth is then this array), e.g. a message's own buffer: no allocation and no
                copy per frame. It must not share memory with the input.

        Returns:
            The registered depth (target Z, the input's dtype) and channels (their own dtypes).

        Raises:
            InputError: wrong type, dtype or shape of depth, a channel, the guide or out.
        """
        depth_arr, chans = self._check_frame(depth, channels)
        if guide is not None and self.method != 'zbuffer':
            msg = f'guide works with method zbuffer (its edges), not {self.method}'
            raise InputError(msg)
        guide_arr = None if guide is None else check_guide(guide, self.target.height, self.target.width)
        out_arr = None if out is None else self._check_out(out, depth_arr)
        self.backend.follow_thread_count()
        result = self.backend.register(depth_arr, chans, out_arr if guide_arr is None else None)
        if guide_arr is not None:
            result, _changed = apply_guide(
                result, guide_arr, self.discontinuity_ratio, target_px_per_source_px(self.source, self.target)
            )
        if out_arr is not None and result.depth is not out_arr:
            out_arr[...] = result.depth
            result = dataclasses.replace(result, depth=out_arr)
        return result

    def _check_out(self, out: object, depth: NDArray[Any]) -> NDArray[Any]:
        ht, wt = self.target.height, self.target.width
        if not isinstance(out, np.ndarray):
            msg = f'out must be a numpy array, got {type(out).__name__}'
            raise InputError(msg)
        if out.dtype != depth.dtype or out.shape != (ht, wt):
            msg = f'out must be a ({ht}, {wt}) array of dtype {depth.dtype} (as the depth), got {out.shape} {out.dtype}'
            raise InputError(msg)
        if not (out.flags.c_contiguous and out.flags.writeable):
            msg = 'out must be C-contiguous and writeable'
            raise InputError(msg)
        if np.shares_memory(out, depth):
            msg = 'out must not share memory with the input depth'
            raise InputError(msg)
        return out


def warm_up(
    methods: tuple[str, ...] = METHODS,
    progress: Callable[[str], None] | None = None,
    heartbeat_s: float = 10.0,
    channels: bool | None = None,
    interpolations: tuple[str, ...] = INTERPOLATIONS,
    guide: bool = False,
) -> float:
    """
    Compile (or load from numba's cache) every kernel of the given methods, on a tiny frame; returns the seconds.

    Covers uint16 and float32 depth, distorted and undistorted lenses, and uint8/uint16/float32 channels with both
    interpolations, so that the first real frame runs at full speed. With an empty cache the default method
    (zbuffer, edge completion and the block pass included) compiles in about 60 s on our 2-core machine (its channel
    kernel more), tmrp in about 43 s more, splat in 2 s, k4a in about 30 s;
    from the cache each loads in well under a second. progress, when given, gets a line before each method and
    dtype, every heartbeat_s seconds while it compiles, and when it is ready. channels: True compiles only what
    frames with channels run, False only depth alone (zbuffer has a kernel for each: a node knows which it needs),
    None both; interpolations: the channel interpolations to compile for (zbuffer's linear and nearest channels
    run different kernels); guide: also the RGB guide's kernels (:mod:`tmrp_ros.core.guide`).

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
                    for interp in interpolations or INTERPOLATIONS:
                        reg = Registration(src, target, t, method, channel_interpolation=interp)  # type: ignore[arg-type]
                        if channels is not False:
                            reg.register(depth, used)
                        if channels is not True:
                            reg.register(depth)  # zbuffer: depth alone and with channels are two kernels
                        if guide:
                            reg.register(depth, guide=np.zeros((target.height, target.width, 3), np.uint8))
                            reg.register(depth, guide=np.zeros((target.height, target.width), np.uint8))
    if guide:
        with _Heartbeat('the RGB guide', progress, heartbeat_s):
            keep = np.full((2, 2), guide_kernels.KEEP, np.int64)
            for dtype in (np.uint16, np.float32, np.uint8):
                guide_kernels.apply_donors(keep, np.zeros((2, 2), dtype), 0.0, np.zeros((2, 2), dtype))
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
