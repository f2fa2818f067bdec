# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Every method's output, bit for bit, as the kernels gave it before they moved into a module per method.

data/output_digests.json holds SHA-256 digests (dtype, shape, bytes) of the outputs of the session that started the
restructure (commit 1ab2328), for the bench scene #1 (320x288 -> 2560x1440, distorted) and a small 200x150 ->
640x480 pair: zbuffer (guard on and off), tmrp (filters min, max, none), splat and k4a, uint16 and float32 depth,
with no channel, IR, and IR + nearest labels (zbuffer without edge completion: the mesh). A change of any kernel's arithmetic or order fails it.
The zbuffer's linear channels were re-recorded when they moved to float32 c/Z planes (each within 2.2e-7 relative of
the float64 evaluation before; a uint16 IR image differs in at most 25 of 3.7 M pixels, by 1); their depth and
labels kept their digests. All zbuffer outputs were re-recorded when its triangle set-up moved to float32
(kernels.setup32): against the float64 set-up, at #1 with the guard 204 of 3.7 M depth pixels differ in mm (all but
one by 1 mm; one pixel at a silhouette, where a triangle's depth range lies at the guard's ratio within float32
rounding, changed surface), float32 metres by at most 10 ulp, IR in 39 pixels, labels in 1-5; no pixel's coverage
changed but that one.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from tmrp_ros.core import Registration
from tmrp_ros.core.synthetic import camera_pair, render_frame

DIGESTS = json.loads((Path(__file__).parent / 'data' / 'output_digests.json').read_text())
SIZES = {'320x288': ((320, 288), (2560, 1440)), '200x150': ((200, 150), (640, 480))}
CASES = [
    ('zbuffer', 0.05, 'min'),
    ('zbuffer', np.inf, 'min'),
    ('tmrp', 0.05, 'min'),
    ('tmrp', 0.05, 'max'),
    ('tmrp', 0.05, 'none'),
    ('splat', 0.05, 'min'),
    ('k4a', 0.05, 'min'),
]


def _digest(arr: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(f'{arr.dtype.str}{arr.shape}'.encode())
    h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()[:32]


@pytest.mark.parametrize('size', sorted(SIZES))
@pytest.mark.parametrize(('method', 'ratio', 'filt'), CASES, ids=[f'{m}-{r}-{f}' for m, r, f in CASES])
def test_outputs_equal_the_kernels_before_the_move(size: str, method: str, ratio: float, filt: str) -> None:
    src, dst, t = camera_pair(*SIZES[size], distorted=True)
    frame = render_frame(src, t=0.7)
    labels = (frame.depth_mm // 300).astype(np.uint8)
    # the mesh as it was: edge completion (on by default) adds footprints after it, tested in test_footprints
    kw = {'discontinuity_ratio': ratio, 'edge_completion': False} if method == 'zbuffer' else {}
    reg = Registration(src, dst, t, method, filt, channel_interpolation={'labels': 'nearest'}, **kw)  # type: ignore[arg-type]
    checked = 0
    channel_sets: dict[str, dict[str, np.ndarray]] = {
        'none': {},
        'ir': {'ir': frame.ir},
        'irlab': {'ir': frame.ir, 'labels': labels},
    }
    for dname, depth in (('mm', frame.depth_mm), ('m', frame.depth_m)):
        for cname, chans in channel_sets.items():
            res = reg.register(depth, chans)
            key = f'{SIZES[size][0]}_{method}_{ratio}_{filt}_{dname}_{cname}'
            got = {'depth': res.depth, **res.channels}
            for name, arr in got.items():
                assert _digest(arr) == DIGESTS[f'{key}_{name}'], f'{key}_{name}'
                checked += 1
    assert checked == 12
