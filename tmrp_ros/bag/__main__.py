# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``python -m tmrp_ros.bag``: the ``tmrp_bag`` command line."""

from __future__ import annotations

import sys

from tmrp_ros.bag.cli import main

sys.exit(main())
