# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
numba kernels, a module per method.

:mod:`.vertices` (the vertex pass all methods but k4a share), :mod:`.zbuffer` (with :mod:`.zbuffer_block`,
:mod:`.zbuffer_cell`, :mod:`.zbuffer_channels` and :mod:`.channel_stores`), :mod:`.splat`, :mod:`.tmrp_setup`,
:mod:`.tmrp_block`, :mod:`.tmrp_tiles` and :mod:`.tmrp` (TMRP), :mod:`.k4a` (the Azure Kinect SDK's algorithm), :mod:`._edges`, what the rasterizers
share (mesh, edge functions, row bounds, bands, finishing), :mod:`._select`, the selects that keep their stores plain,
and :mod:`._claim`, how the band kernels' threads share out the bands (each takes the next one in turn).

Kernels take contiguous arrays and scalars, allocate nothing of image size, and raise nothing; the backends in
:mod:`tmrp_ros.core.registration` and :mod:`tmrp_ros.core.tmrp` validate and allocate. Conventions (see
:mod:`tmrp_ros.core.camera`): pixel centres at integer coordinates, (H, W) row-major. The kernels import nothing of
the package but :mod:`tmrp_ros.core._lens` (the lens models) and each other.

Helpers called per block or per cell that allocate nothing are compiled without reference counting of their
arrays (:mod:`._jit`). Integers become floats in lane loops through int32 (``float(np.int32(k))``), and rounding stays
in floats (``np.floor``/``np.ceil``, not ``math``'s int64): AVX2 converts int32 vectors in one instruction and int64
ones not at all, so an int64 index or round trip was done one lane at a time (the same values for any index or
coordinate below 2**31; measured on AMD Zen 3: TMRP 0.93x on one thread, an IR channel 0.91x, the vertex pass 0.64x).
"""
