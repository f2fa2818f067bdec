# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The tools behind the console scripts that are neither the node nor the bag tool.

:mod:`.demo` (the README's main job: the synthetic scene through the live node, with pictures), :mod:`.k4a` (Azure
Kinect calibration files and MKV registration), :mod:`.precompile` (every kernel into numba's cache).
"""
