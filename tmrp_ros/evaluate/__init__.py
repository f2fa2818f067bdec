# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The quality evaluation: ray-cast scenes with truth, real recordings, a report with pictures."""
