# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
What the executables do to their own process, and only they; importing the library changes no process setting.

:mod:`.threads` (numba's OpenMP threads sleep when idle), :mod:`.memory` (image-sized buffers stay in the heap),
:mod:`.cli` (one-line usage errors, exit status 2).
"""
