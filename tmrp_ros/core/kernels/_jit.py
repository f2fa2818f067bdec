# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The compile options of kernel helpers that allocate nothing.

numba compiles a function with NRT (its reference-counted memory) on: each call of a non-inlined helper takes and
drops a reference to every array argument, an atomic add on the array's count, and the two threads contend for the
count of the arrays they share (the source's u, v, z and values). A helper called per block or per cell that
allocates nothing needs none of it: its arrays are the caller's, borrowed for the call. BORROWING is the option that
compiles it without NRT (numba refuses to compile a helper that allocates with it, so a misuse fails at once).

Measured (AMD Zen 3, one process, the helpers with and without it, the same bits): TMRP at #1 0.95x on one thread and
0.90x on two, the z-buffer 0.97-0.99x.
"""

from __future__ import annotations

from typing import Any

__all__ = ['BORROWING']

#: ``@njit(..., **BORROWING)``: no NRT, so no reference counting of the array arguments (see the module docstring).
#: A dict, because numba's type stubs do not list the option.
BORROWING: dict[str, Any] = {'_nrt': False}
