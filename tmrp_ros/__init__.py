# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_ros: register low-resolution depth (and IR, thermal, labels) into a high-resolution camera by TMRP."""

__version__ = '0.1.0'
