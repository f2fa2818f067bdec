# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""``python -m tmrp_ros.e2e_bench`` (named in the README) keeps working: the code lives in :mod:`tmrp_ros.bench.e2e`."""

from __future__ import annotations

from tmrp_ros.bench.e2e import main

__all__ = ['main']

if __name__ == '__main__':
    import sys

    sys.exit(main())
