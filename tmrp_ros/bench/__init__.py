# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmarks, each printing medians and ratios against a baseline run in the same process.

:mod:`.core` (per-frame time of each method, ``python -m tmrp_ros.bench``), :mod:`.bag` (the bag tool's
throughput), :mod:`.e2e` (publisher -> node -> subscriber), :mod:`.soak` (minutes of that, RSS and latency over
time) and :mod:`.profile` (where a frame's time goes, by numba function, with perf).
"""
