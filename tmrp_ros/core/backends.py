# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
A backend per registration method: each owns its per-calibration state, its buffers and its per-frame call.

:class:`~tmrp_ros.core.registration.Registration` validates the cameras, options and each frame, picks the backend
of its method (:data:`BACKENDS`) and returns what the backend's ``register`` returns. The mesh methods (zbuffer,
tmrp, splat) share the vertex pass (:class:`MeshBackend`); k4a has the SDK's own (:class:`K4aBackend`). Backends are
built once per calibration and allocate their image-sized buffers then; per frame only the outputs are new.
Per-thread band buffers follow numba's thread count (re-made when it changes).

Depth in: (Hs, Ws) uint16 millimetres (0 invalid) or float32 metres (NaN, inf and 0 invalid), Z along the source
optical axis, checked by Registration. Depth out: (Ht, Wt) in the input's dtype and invalid convention, Z along the
*target* optical axis.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numba
import numpy as np

from tmrp_ros.core.errors import CalibrationError, InputError
from tmrp_ros.core.k4a_lens import K4aIntrinsics, xy_table
from tmrp_ros.core.kernels import _edges, channel_stores, footprints, splat, vertices, zbuffer, zbuffer_channels
from tmrp_ros.core.kernels import k4a as k4a_kernels
from tmrp_ros.core.tmrp import TmrpScratch, band_rows_for

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import NDArray

    from tmrp_ros.core.camera import CameraModel
    from tmrp_ros.core.transform import RigidTransform

__all__ = ['BACKENDS', 'Backend', 'BackendOptions', 'RegistrationResult']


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


@dataclasses.dataclass(frozen=True)
class BackendOptions:
    """What a backend needs of a validated Registration: the calibration and the method's options."""

    source: CameraModel
    target: CameraModel
    T_target_source: RigidTransform
    filter_code: int
    discontinuity_ratio: float
    depth_min_m: float
    depth_max_m: float
    interpolation_of: Callable[[str], str]
    sdk_calibration: tuple[Any, Any, Any, Any] | None
    edge_completion: bool = False


class Backend(abc.ABC):
    """One method's state and per-frame call; each method's subclass implements :meth:`register`."""

    def __init__(self, opts: BackendOptions) -> None:
        """Keep the options, set up the bands and the channel planes."""
        self.opts = opts
        self._planes = np.empty((0, opts.target.height, opts.target.width), np.float32)
        self._set_up_bands()

    def _set_up_bands(self) -> None:
        """Row bands for numba's current thread count (and, in subclasses, the per-thread buffers)."""
        self.band_rows, self.threads = band_rows_for(self.opts.target.height)

    def follow_thread_count(self) -> None:
        """Re-make the per-thread buffers when numba's thread count changed (the kernels index them by thread id)."""
        if numba.get_num_threads() != self.threads:
            self._set_up_bands()

    @abc.abstractmethod
    def register(
        self, depth: NDArray[Any], chans: dict[str, NDArray[Any]], out: NDArray[Any] | None = None
    ) -> RegistrationResult:
        """
        Register one checked frame (native byte order, C-contiguous, the source's shape).

        out, when given (checked: the target's shape, the depth's dtype, C-contiguous), receives the depth.
        """

    def _channel_stack(self, chans: dict[str, NDArray[Any]], names: list[str]) -> NDArray[np.float32]:
        """(C, Hs, Ws) float32 copy of the channels (the kernels read one dtype)."""
        src = self.opts.source
        vals = np.empty((len(names), src.height, src.width), np.float32)
        for c, name in enumerate(names):
            vals[c] = chans[name]
        return vals

    def _channel_planes(self, n_ch: int) -> NDArray[np.float32]:
        """(C, Ht, Wt) float32 scratch for the registered channels, kept between frames."""
        if self._planes.shape[0] != n_ch:
            self._planes = np.empty((n_ch, self.opts.target.height, self.opts.target.width), np.float32)
        return self._planes


class MeshBackend(Backend):
    """The vertex pass the mesh methods share: source rays, target lens, extrinsic and the (u, v, z) planes."""

    def __init__(self, opts: BackendOptions) -> None:
        """The source camera's ray table, the target lens parameters and the vertex planes, once per calibration."""
        source = opts.source
        self.rays = np.ascontiguousarray(np.moveaxis(source.ray_table, 2, 0))  # (2, Hs, Ws): x plane, y plane
        if not np.isfinite(self.rays[0]).any():
            msg = f'no pixel of the {source.width}x{source.height} source camera could be undistorted'
            raise CalibrationError(msg)
        self.lens = opts.target.kernel_params
        self.rot = np.ascontiguousarray(opts.T_target_source.rotation)
        self.trans = np.ascontiguousarray(opts.T_target_source.translation)
        hs, ws = source.height, source.width
        #: (Hs, Ws) float64 target u, v (pixels) and z (target Z, metres) of every source pixel; NaN where invalid.
        self.u = np.empty((hs, ws))
        self.v = np.empty((hs, ws))
        self.z = np.empty((hs, ws))
        #: (3, Hs, Ws) float32 u, v, z rounded, for the backends that draw float32 geometry (the z-buffer); else none
        self._vertices32 = np.empty((0, 0, 0), np.float32)
        super().__init__(opts)

    def compute_vertices(self, depth: NDArray[Any]) -> int:
        """Fill u, v, z from one depth frame; returns the number of valid vertices."""
        intr, model, coeffs, max_r2 = self.lens
        scale = 0.001 if depth.dtype == np.uint16 else 1.0
        n_valid: int = vertices.compute_vertices(
            depth,
            scale,
            self.rays,
            self.rot,
            self.trans,
            intr,
            model,
            coeffs,
            max_r2,
            self.opts.depth_min_m,
            self.opts.depth_max_m,
            self.u,
            self.v,
            self.z,
            self._vertices32,
        )
        return n_valid


#: The z-buffer and splat kernels take a uint16 and a float32 output and fill the one that is not (0, 0): each is
#: compiled once for both depth dtypes.
_NO_MM = np.empty((0, 0), np.uint16)
_NO_M = np.empty((0, 0), np.float32)
_NO_NEAREST = np.empty(0, np.bool_)


class _BandBackend(MeshBackend, abc.ABC):
    """The z-buffer and the splat: a per-thread 1/Z band buffer, channels as float32 planes."""

    def _set_up_bands(self) -> None:
        super()._set_up_bands()
        self.zbuf = np.empty((self.threads, self.band_rows, self.opts.target.width), np.float32)

    def register(
        self, depth: NDArray[Any], chans: dict[str, NDArray[Any]], out: NDArray[Any] | None = None
    ) -> RegistrationResult:
        """Vertices, then the rasterizer into the depth and channel planes, then the channels in their dtypes."""
        n_valid = self.compute_vertices(depth)
        out_depth, out_mm, out_m = self._depth_outputs(depth, out)
        names = list(chans)
        vals = self._channel_stack(chans, names)
        chan_out = self._channel_planes(len(names))
        self._raster(depth, names, vals, chan_out, out_mm, out_m)
        out_chans = {name: _finish_channel(chan_out[c], chans[name].dtype) for c, name in enumerate(names)}
        return RegistrationResult(out_depth, out_chans, n_valid)

    def _depth_outputs(
        self, depth: NDArray[Any], out: NDArray[Any] | None
    ) -> tuple[NDArray[Any], NDArray[np.uint16], NDArray[np.float32]]:
        """The frame's depth output (out, or new in the input's dtype) and the kernels' (out_mm, out_m) pair for it."""
        target = self.opts.target
        out_depth = np.empty((target.height, target.width), depth.dtype) if out is None else out
        if depth.dtype == np.uint16:
            return out_depth, out_depth, _NO_M
        return out_depth, _NO_MM, out_depth

    @abc.abstractmethod
    def _raster(
        self,
        depth: NDArray[Any],
        names: list[str],
        vals: NDArray[np.float32],
        chan_out: NDArray[np.float32],
        out_mm: NDArray[np.uint16],
        out_m: NDArray[np.float32],
    ) -> None:
        """Rasterize the vertex planes into chan_out (C, Ht, Wt) float32 and out_mm or out_m (the other is (0, 0))."""


class ZbufferBackend(_BandBackend):
    """
    Method zbuffer: the source mesh, nearest surface per pixel, the discontinuity guard (:mod:`.kernels.zbuffer`).

    With edge completion every valid sample also owns its footprint (:mod:`.kernels.footprints`).
    """

    def __init__(self, opts: BackendOptions) -> None:
        """The mesh state and, with edge completion, the rays through the source pixels' corners."""
        super().__init__(opts)
        self.corner_rays = footprints.corner_ray_planes(opts.source) if opts.edge_completion else None
        hs, ws = opts.source.height, opts.source.width
        #: per calibration: room for every source pixel as a boundary sample, cell-flag rows per chunk of rows; the
        #: footprint rows grow to the largest frame's count (at most 1.5x it, the allocation is amortised)
        self._samples = np.empty(hs * ws, np.int64)
        self._depth_f32 = np.empty((hs, ws), np.float32)
        #: (3, Hs, Ws) float32: u, v, z rounded to float32 by the vertex pass, the mesh the z-buffer draws
        #: (kernels.setup32)
        self._vertices32 = np.empty((3, hs, ws), np.float32)
        self._rows = np.empty((footprints.SAMPLE_CHUNKS, 3, ws), np.uint8)
        self._quads = np.empty((0, footprints.QUAD_COLS))

    def _set_up_bands(self) -> None:
        super()._set_up_bands()
        #: per thread, the band's channel rows (threads, C, band_rows, Wt) float32; made for the first frame with C
        #: channels (and again when C or the thread count changes)
        self._band_q = np.empty((self.threads, 0, self.band_rows, self.opts.target.width), np.float32)

    def register(
        self, depth: NDArray[Any], chans: dict[str, NDArray[Any]], out: NDArray[Any] | None = None
    ) -> RegistrationResult:
        """Without channels as every band backend; with them, the kernel writes each channel in its own dtype."""
        if not chans:
            return super().register(depth, chans, out)
        n_valid = self.compute_vertices(depth)
        out_depth, out_mm, out_m = self._depth_outputs(depth, out)
        target = self.opts.target
        names = list(chans)
        vals = self._channel_stack(chans, names)
        if self._band_q.shape[1] != len(names):
            self._band_q = np.empty((self.threads, len(names), self.band_rows, target.width), np.float32)
        slots, stacks = _channel_outputs([chans[name].dtype for name in names], target.height, target.width)
        nearest = np.array([self.opts.interpolation_of(n) == 'nearest' for n in names], dtype=np.bool_)
        # drawn in the block pass's lanes (kernels.zbuffer_channels: linear channels as c/Z planes, nearest ones by
        # the vertex weights), the same bits as raster_zbuffer's per-triangle channel path
        u32, v32, z32 = self._float32_vertices()
        zbuffer_channels.raster_zbuffer_channels(
            u32, v32, z32, vals, nearest, self.opts.discontinuity_ratio, self.band_rows, self.threads,
            self.zbuf, self._band_q, slots, *stacks, out_mm, out_m, *self._footprints(depth),
        )  # fmt: skip
        out_chans = {}
        for c, name in enumerate(names):
            plane = stacks[int(slots[c, 0])][int(slots[c, 1])]
            dtype = chans[name].dtype
            out_chans[name] = plane if plane.dtype == dtype else _finish_channel(plane, dtype)
        return RegistrationResult(out_depth, out_chans, n_valid)

    def _footprints(
        self, depth: NDArray[Any]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The frame's boundary samples, their footprints and chunk rows (empty without edge completion)."""
        if self.corner_rays is None:
            return footprints.NO_FOOTPRINTS
        ratio = self.opts.discontinuity_ratio
        n = footprints.boundary_samples(self.z, ratio, self._rows, self._samples)
        if self._quads.shape[0] < n:
            self._quads = np.empty((max(n, (3 * self._quads.shape[0]) // 2), footprints.QUAD_COLS))
        quads = self._quads[:n]
        samples = self._samples[:n]
        intr, model, coeffs, max_r2 = self.lens
        scale = 1.0
        if depth.dtype == np.uint16:  # millimetres as float32 (exact): footprint_quads is compiled for float32 only
            np.copyto(self._depth_f32, depth, casting='unsafe')
            depth, scale = self._depth_f32, 0.001
        footprints.footprint_quads(
            samples, depth, scale, ratio, self.corner_rays, self.rot, self.trans, intr, model, coeffs, max_r2,
            self.u, self.v, self.z, quads,
        )  # fmt: skip
        chunk_lo, chunk_hi = footprints.chunk_rows(quads)
        return samples, quads, chunk_lo, chunk_hi

    def _float32_vertices(self) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
        """The frame's vertices rounded to float32 (compute_vertices): the (Hs, Ws) u, v, z the z-buffer draws."""
        return self._vertices32[0], self._vertices32[1], self._vertices32[2]

    def _raster(
        self,
        depth: NDArray[Any],
        names: list[str],
        vals: NDArray[np.float32],
        chan_out: NDArray[np.float32],
        out_mm: NDArray[np.uint16],
        out_m: NDArray[np.float32],
    ) -> None:
        # depth only: register() takes channels through raster_zbuffer_channels
        u32, v32, z32 = self._float32_vertices()
        zbuffer.raster_zbuffer(
            u32,
            v32,
            z32,
            vals,
            _NO_NEAREST,
            self.opts.discontinuity_ratio,
            self.band_rows,
            self.threads,
            self.zbuf,
            chan_out,
            out_mm,
            out_m,
            *self._footprints(depth),
        )


class SplatBackend(_BandBackend):
    """Method splat: one point per source pixel with a z-buffer (:mod:`.kernels.splat`)."""

    def _raster(
        self,
        depth: NDArray[Any],
        names: list[str],
        vals: NDArray[np.float32],
        chan_out: NDArray[np.float32],
        out_mm: NDArray[np.uint16],
        out_m: NDArray[np.float32],
    ) -> None:
        splat.raster_splat(
            self.u, self.v, self.z, vals, self.band_rows, self.threads, self.zbuf, chan_out, out_mm, out_m
        )


class TmrpBackend(MeshBackend):
    """Method tmrp: the paper's eq. 7 on the vertex grid (:mod:`.kernels.tmrp`), V = target Z."""

    def __init__(self, opts: BackendOptions) -> None:
        """The heaviest-vertex plane; the value stack and outputs are kept per channel count."""
        ht, wt = opts.target.height, opts.target.width
        self.ids = np.empty((ht, wt), np.int32)
        self._scratch: TmrpScratch | None = None
        self._out: NDArray[np.float64] | None = None
        self._vals = np.empty((0, opts.source.height, opts.source.width))
        super().__init__(opts)

    def _set_up_bands(self) -> None:
        super()._set_up_bands()
        self._scratch = None  # per thread: re-made for the new thread count on the next frame

    def register(
        self, depth: NDArray[Any], chans: dict[str, NDArray[Any]], out: NDArray[Any] | None = None
    ) -> RegistrationResult:
        """Vertices, the lane pass (depth straight into its output), then the channels."""
        n_valid = self.compute_vertices(depth)
        ht, wt = self.opts.target.height, self.opts.target.width
        hs, ws = self.opts.source.height, self.opts.source.width
        out_depth = np.empty((ht, wt), depth.dtype) if out is None else out
        linear = [n for n in chans if self.opts.interpolation_of(n) == 'linear']
        n_ch = 1 + len(linear)
        if self._out is None or self._out.shape[0] != n_ch:  # per channel count, not per frame
            self._out = np.empty((n_ch, ht, wt))
            self._vals = np.empty((n_ch, hs, ws))
        vals = self._vals
        vals[0] = self.z
        for c, name in enumerate(linear, start=1):
            vals[c] = chans[name]
        if self._scratch is None or self._scratch.key[0] != n_ch:
            self._scratch = TmrpScratch(n_ch, self.threads)
        # the heaviest contribution's vertex is only tracked for nearest channels
        ids = self.ids if len(linear) < len(chans) else self.ids[:0, :0]
        # depth straight into its output: uint16 mm rounded half up (0 and > 65535 mm invalid) or float metres
        conv = (1000.0, True, 1.0, 65535.0, 0.0) if depth.dtype == np.uint16 else (1.0, False, 0.0, 0.0, math.nan)
        self._scratch.run(self.u, self.v, vals, self.opts.filter_code, self._out, ids, out_depth, conv)
        out_chans: dict[str, NDArray[Any]] = {}
        for name, chan in chans.items():
            if name in linear:
                out_chans[name] = _finish_channel(self._out[linear.index(name) + 1], chan.dtype)
            else:
                out = np.empty((ht, wt), chan.dtype)
                _edges.gather_vertex_channel(self.ids, chan, _fill_for(chan.dtype), out)
                out_chans[name] = out
        return RegistrationResult(out_depth, out_chans, n_valid)


class K4aBackend(Backend):
    """Method k4a: the Azure Kinect SDK's CPU depth -> colour algorithm, float32 (:mod:`.kernels.k4a`)."""

    def __init__(self, opts: BackendOptions) -> None:
        """SDK-congruent state: float32 intrinsics, the depth xy table, the extrinsic in mm, the vertex planes."""
        if opts.sdk_calibration is None:
            src_i = K4aIntrinsics.from_camera_model(opts.source)
            dst_i = K4aIntrinsics.from_camera_model(opts.target)
            rot = opts.T_target_source.rotation.astype(np.float32)
            trans = (opts.T_target_source.translation * 1000.0).astype(np.float32)
        else:
            src_i, dst_i, rot, trans = opts.sdk_calibration
        self.intr = dst_i.array()
        self.xy_planes = np.ascontiguousarray(np.moveaxis(xy_table(src_i), 2, 0))  # (2, H, W): the kernel's layout
        self.rot = np.ascontiguousarray(rot, dtype=np.float32)
        self.trans = np.ascontiguousarray(trans, dtype=np.float32)
        hs, ws = opts.source.height, opts.source.width
        self.u = np.empty((hs, ws), np.float32)
        self.v = np.empty((hs, ws), np.float32)
        self.z = np.empty((hs, ws), np.float32)
        self.valid = np.empty((hs, ws), np.bool_)
        self.extents = np.empty((2, hs, k4a_kernels.n_quad_blocks(ws) + 1), np.float32)
        super().__init__(opts)

    def _set_up_bands(self) -> None:
        """
        Four bands per thread (the others' 8 are for their per-band buffers, which this kernel has none of).

        A quad whose box spans two bands is set up in both: at the bench's k4a experiment 32 bands set up 18 % more
        blocks than one band, 8 bands 4 %, and on two threads 8 bands took 0.93x of 32 bands' time.
        """
        self.band_rows, self.threads = band_rows_for(self.opts.target.height, per_thread=4)

    def register(
        self, depth: NDArray[Any], chans: dict[str, NDArray[Any]], out: NDArray[Any] | None = None
    ) -> RegistrationResult:
        """The SDK's vertices and quad rasterizer; channels as its 8/16-bit custom images."""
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
            depth_mm, self.xy_planes, self.rot, self.trans, self.intr, self.u, self.v, self.z, self.valid, self.extents
        )
        vals = self._channel_stack(chans, names)
        modes = np.array([0 if self.opts.interpolation_of(n) == 'nearest' else 1 for n in names], dtype=np.int64)
        planes = self._channel_planes(len(names))
        ht, wt = self.opts.target.height, self.opts.target.width
        out_mm = out if out is not None and out.dtype == np.uint16 else np.empty((ht, wt), np.uint16)
        k4a_kernels.k4a_raster(
            self.u,
            self.v,
            self.z,
            self.valid,
            vals,
            modes,
            self.band_rows,
            self.threads,
            out_mm,
            planes,
            np.zeros(len(names), np.float32),
            self.extents,
        )
        out_chans = {name: planes[c].astype(chans[name].dtype) for c, name in enumerate(names)}
        n_valid = int(np.count_nonzero(self.valid))
        if depth.dtype == np.float32:
            metres = np.where(out_mm > 0, out_mm.astype(np.float32) * np.float32(0.001), np.float32(np.nan))
            if out is not None:
                out[...] = metres
                metres = out
            return RegistrationResult(metres, out_chans, n_valid)
        return RegistrationResult(out_mm, out_chans, n_valid)


#: method name -> its backend.
BACKENDS: dict[str, type[Backend]] = {
    'zbuffer': ZbufferBackend,
    'tmrp': TmrpBackend,
    'splat': SplatBackend,
    'k4a': K4aBackend,
}


#: The kernel's channel outputs per dtype (zbuffer_channels.OUT_*); any other dtype gets a float32 plane.
_NATIVE_OUTPUTS: dict[np.dtype[Any], int] = {
    np.dtype(np.float32): channel_stores.OUT_FLOAT32,
    np.dtype(np.uint16): channel_stores.OUT_UINT16,
    np.dtype(np.uint8): channel_stores.OUT_UINT8,
}
_STACK_DTYPES = (np.float32, np.uint16, np.uint8)  # in OUT_* order


def _channel_outputs(
    dtypes: list[np.dtype[Any]], height: int, width: int
) -> tuple[NDArray[np.int64], tuple[NDArray[Any], NDArray[Any], NDArray[Any]]]:
    """
    Per channel (kind, index) (C, 2) int64 and the new (n, Ht, Wt) output stacks (float32, uint16, uint8) it indexes.

    A float32, uint16 or uint8 channel is written in its dtype by the kernel; any other takes a float32 plane (then
    _finish_channel).
    """
    slots = np.empty((len(dtypes), 2), np.int64)
    counts = [0, 0, 0]
    for c, dtype in enumerate(dtypes):
        kind = _NATIVE_OUTPUTS.get(np.dtype(dtype), channel_stores.OUT_FLOAT32)
        slots[c] = kind, counts[kind]
        counts[kind] += 1
    stacks = tuple(np.empty((n, height, width), dt) for n, dt in zip(counts, _STACK_DTYPES, strict=True))
    return slots, stacks  # type: ignore[return-value]


def _fill_for(dtype: np.dtype[Any]) -> float:
    return math.nan if np.issubdtype(dtype, np.floating) else 0.0


def _finish_channel(plane: NDArray[np.floating[Any]], dtype: np.dtype[Any]) -> NDArray[Any]:
    """A float channel plane (NaN = empty) in the channel's own dtype: integers rounded half up, 0 where empty."""
    out = np.empty(plane.shape, dtype)
    if np.issubdtype(dtype, np.floating):
        _edges.finish_plane(plane, 1.0, False, 0.0, 0.0, math.nan, out)
    else:
        info = np.iinfo(dtype)
        _edges.finish_plane(plane, 1.0, True, float(info.min), float(info.max), 0.0, out)
    return out
