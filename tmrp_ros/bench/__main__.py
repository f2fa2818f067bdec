# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``python -m tmrp_ros.bench``: the core benchmark (:mod:`.core`)."""

from __future__ import annotations

import sys

from tmrp_ros.bench.core import main

sys.exit(main())
