# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's eq. 7: Triangle-Mesh-Rasterization-Projection of scattered points with source-raster indices.

Semantics follow the public reference implementation (program ``ply2image``, see shared/docs/tmrp-reference.md
§1-6): one triangle per three valid cells of a 2x2 source-raster neighbourhood and four (both diagonals) per full
one, a closed inside test, weight w = max lambda and the dominant vertex of each contribution (ties to the higher
vertex index), the optional min/max reference filter over the 3x3 source-raster window around the dominant vertex of
the first min (max) contribution, the single-contribution rule and the weighted mean. Pixel centres sit at integer
coordinates.

Where the reference has bugs (its §10) this does it right:

- barycentrics are exact signed areas from edge functions, not Heron's formula (whose radicand goes negative on
  edges and gives NaN); results differ from the reference by its Heron rounding, about 1e-8 relative;
- degenerate (zero-area) triangles contribute nothing instead of 0/0 = NaN poisoning a pixel;
- a triangle whose clamped bounding box collapses to the first/last column or row is still drawn (no border loss);
- non-finite points are treated as absent (the reference has undefined behaviour for them).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numba
import numpy as np

from tmrp_ros.core.errors import InputError
from tmrp_ros.core.kernels import _edges, tmrp_setup
from tmrp_ros.core.kernels import tmrp as lanes

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = ['FILTERS', 'Filter', 'tmrp']

Filter = Literal['none', 'min', 'max']
FILTERS: dict[str, int] = {
    'none': _edges.FILTER_NONE,
    'min': _edges.FILTER_MIN,
    'max': _edges.FILTER_MAX,
}

#: Default cap on the target size (pixels), shared with :class:`~tmrp_ros.core.registration.Registration`.
DEFAULT_MAX_TARGET_PIXELS = 50_000_000


def filter_code(name: str) -> int:
    """Map a filter name to its kernel code, with a clear error for anything else."""
    try:
        return FILTERS[name]
    except (KeyError, TypeError):
        msg = f"filter must be one of 'none', 'min', 'max', got {name!r}"
        raise InputError(msg) from None


def band_rows_for(height: int, per_thread: int = 8) -> tuple[int, int]:
    """
    (rows per band, thread count): about per_thread bands per thread, at least 4 rows each, bands divisible by threads.

    A cell whose rows span two bands is set up in both, and every band costs a pass over the source rows: 8 a thread
    measured 0.95-0.98x the time of 16 at #1, the D435 and the Azure Kinect sizes (the z-buffer alone and with IR,
    quiet and with one core busy) and 0.99-1.04x at #2, the same output (one process, alternating).
    """
    threads = max(1, numba.get_num_threads())
    n_bands = max(threads, min(per_thread * threads, height // 4))
    n_bands -= n_bands % threads
    rows = max(1, math.ceil(height / n_bands))
    return rows, threads


class TmrpScratch:
    """Per-thread tile scratch of the TMRP kernel (see :data:`.kernels.tmrp_setup.TMRP_ROWS`), allocated once per channel count."""

    def __init__(self, n_channels: int, threads: int) -> None:
        """Allocate the lane-pass state and the map of marked pixels of each thread."""
        t, r, w, c = threads, tmrp_setup.TMRP_ROWS, tmrp_setup.TMRP_TILE_COLS, n_channels
        self.key = (n_channels, threads)
        self.threads = threads
        self.arrays = (
            np.empty((t, (tmrp_setup.LANE_FIELDS + 2 * c) * tmrp_setup.LANE_PLANE)),  # lane-pass state
            np.empty((t, r // tmrp_setup.MARK_ROWS, w // tmrp_setup.MARK_COLS), np.bool_),  # groups of marked pixels
            np.empty((t, 2 * r), np.int64),  # each tile row's first and last marked column
        )

    def run(
        self,
        u: NDArray[np.float64],
        v: NDArray[np.float64],
        vals: NDArray[np.float64],
        mode: int,
        out: NDArray[np.float64],
        best_vertex: NDArray[np.int32],
        plane0: NDArray[Any] | None = None,
        conv: tuple[float, bool, float, float, float] = (1.0, False, 0.0, 0.0, math.nan),
    ) -> None:
        """
        Run the kernel into out (C, H, W) and best_vertex (H, W), or (0, 0) not to track it.

        With plane0 (H, W), channel 0 goes there instead, converted as :func:`.kernels._edges.finish_plane` does with
        conv = (scale, round to integers, lo, hi, fill).
        """
        target = np.empty((0, 0)) if plane0 is None else plane0
        lanes.raster_tmrp(u, v, vals, mode, *self.arrays, out, best_vertex, target, np.array(conv, np.float64))


def check_target_size(height: int, width: int, max_pixels: int) -> None:
    """Refuse non-positive or absurd target sizes before anything is allocated."""
    if isinstance(height, bool) or isinstance(width, bool) or int(height) != height or int(width) != width:
        msg = f'target size must be integers, got height={height!r}, width={width!r}'
        raise InputError(msg)
    if height <= 0 or width <= 0:
        msg = f'target size must be positive, got height={height}, width={width}'
        raise InputError(msg)
    if height * width > max_pixels:
        msg = f'target of {width}x{height} = {width * height} pixels exceeds the limit of {max_pixels} pixels'
        raise InputError(msg)


def tmrp(
    x: ArrayLike,
    y: ArrayLike,
    v: ArrayLike,
    rx: ArrayLike,
    ry: ArrayLike,
    height: int,
    width: int,
    filter: Filter = 'min',  # noqa: A002 - the paper's and the reference's name
    *,
    max_target_pixels: int = DEFAULT_MAX_TARGET_PIXELS,
) -> NDArray[np.float64]:
    """
    Rasterize N points with source-raster neighbourhoods into a (height, width) image (the paper's eq. 7).

    Args:
        x: (N,) target-image column of each point, pixels, continuous (pixel centres at integers).
        y: (N,) target-image row of each point.
        v: (N,) value of each point (depth, intensity, ...); the min/max filter compares it.
        rx: (N,) integer source-raster column of each point (origin arbitrary).
        ry: (N,) integer source-raster row of each point.
        height: target rows.
        width: target columns.
        filter: ``min`` (default, the reference's), ``max`` or ``none``.
        max_target_pixels: refuse larger targets.

    Returns:
        (height, width) float64, NaN where no triangle covers a pixel.

    Raises:
        InputError: mismatched lengths, non-integer or duplicate raster indices, a raster smaller than 2x2, a bad
            filter name or target size.
    """
    mode = filter_code(filter)
    check_target_size(height, width, max_target_pixels)
    arrays = []
    for name, arr in (('x', x), ('y', y), ('v', v), ('rx', rx), ('ry', ry)):
        a = np.asarray(arr)
        if a.ndim != 1:
            msg = f'{name} must be one-dimensional, got shape {a.shape}'
            raise InputError(msg)
        if not (np.issubdtype(a.dtype, np.number) or a.dtype == np.bool_) or np.iscomplexobj(a):
            msg = f'{name} must be real numbers, got dtype {a.dtype}'
            raise InputError(msg)
        arrays.append(a)
    n = arrays[0].shape[0]
    if any(a.shape[0] != n for a in arrays):
        msg = f'x, y, v, rx, ry must have one length, got {[a.shape[0] for a in arrays]}'
        raise InputError(msg)
    xs, ys, vs = (a.astype(np.float64) for a in arrays[:3])
    raster = []
    for name, a in (('rx', arrays[3]), ('ry', arrays[4])):
        if np.issubdtype(a.dtype, np.floating):
            if not np.all(np.isfinite(a)) or np.any(a != np.round(a)):
                msg = f'{name} must hold integers, got non-integer values'
                raise InputError(msg)
            if np.any(np.abs(a) > 2**62):
                msg = f'{name} values must fit in int64'
                raise InputError(msg)
        raster.append(a.astype(np.int64))
    rxs, rys = raster
    keep = np.isfinite(xs) & np.isfinite(ys) & np.isfinite(vs)
    out = np.full((height, width), np.nan)
    if n == 0:
        msg = 'no points given; the source raster must span at least 2x2'
        raise InputError(msg)
    rx0, ry0 = int(rxs.min()), int(rys.min())
    wr = int(rxs.max()) - rx0 + 1
    hr = int(rys.max()) - ry0 + 1
    if wr < 2 or hr < 2:
        msg = f'the source raster must span at least 2x2 cells, got {wr}x{hr}'
        raise InputError(msg)
    if wr * hr > 4 * max_target_pixels:
        msg = f'the source raster spans {wr}x{hr} cells, more than this function is meant for'
        raise InputError(msg)
    flat = (rys - ry0) * wr + (rxs - rx0)
    if np.unique(flat).size != flat.size:
        dup = flat[np.argsort(flat)]
        first = int(dup[np.flatnonzero(np.diff(dup) == 0)[0]])
        msg = f'raster index (rx={first % wr + rx0}, ry={first // wr + ry0}) occurs more than once'
        raise InputError(msg)
    grid_u = np.full(hr * wr, np.nan)
    grid_v = np.full(hr * wr, np.nan)
    vals = np.zeros((1, hr * wr))
    grid_u[flat[keep]] = xs[keep]
    grid_v[flat[keep]] = ys[keep]
    vals[0, flat[keep]] = vs[keep]
    scratch = TmrpScratch(1, max(1, numba.get_num_threads()))
    scratch.run(
        grid_u.reshape(hr, wr),
        grid_v.reshape(hr, wr),
        vals.reshape(1, hr, wr),
        mode,
        out.reshape(1, height, width),
        np.empty((0, 0), np.int32),
    )
    return out
