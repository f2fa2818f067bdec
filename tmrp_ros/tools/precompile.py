# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
tmrp_ros_precompile: compile every registration kernel into numba's cache, so the first ``ros2 run`` starts warm.

The set-up (``scripts/setup_venv.sh``) runs it once after installing; run it again after upgrading numba or
tmrp_ros. With an empty cache it takes about 78 s for zbuffer (depth alone and with channels are two kernels), 43 s
for tmrp, 2 s for splat and 30 s for k4a (about 155 s in all) on a 2-core machine; with a full one, a second or
two. numba keeps the cache beside the installed modules,
or in the user's cache folder when those are read-only (an apt install); ``NUMBA_CACHE_DIR`` moves it.
"""

from __future__ import annotations

import sys
import time

from tmrp_ros.process.cli import ArgumentParser, comma_list
from tmrp_ros.process.threads import configure_threading

__all__ = ['main']


def main(argv: list[str] | None = None) -> int:
    """Compile the chosen methods' kernels (all by default), printing progress."""
    from tmrp_ros.core.registration import METHODS

    parser = ArgumentParser(prog='tmrp_ros_precompile', description=__doc__)
    parser.add_argument(
        '--methods', type=comma_list(METHODS), default=list(METHODS), help=f'comma-separated: {", ".join(METHODS)}'
    )
    args = parser.parse_args(argv)
    print(f'tmrp_ros_precompile: {configure_threading()}', flush=True)
    from tmrp_ros.core import warm_up

    t0 = time.monotonic()
    for method in args.methods:
        warm_up(
            (method,),
            progress=lambda line: print(f'tmrp_ros_precompile: {line}', flush=True),
            guide=method == 'zbuffer',
        )
    from tmrp_ros.ros.points import warm_up_points
    from tmrp_ros.ros.rvl import warm_up_rvl

    warm_up_rvl()  # the compressedDepth RVL codec (a second or two cold)
    warm_up_points()  # depth_registered/points (a few seconds cold)
    from tmrp_ros.process.pinning import FramePinning

    FramePinning().prepare()  # the node's per-frame pinning finds its kernel threads with a small parallel kernel
    print(f'tmrp_ros_precompile: {", ".join(args.methods)} ready in {time.monotonic() - t0:.1f} s', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
