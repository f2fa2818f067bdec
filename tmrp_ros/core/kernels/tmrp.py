# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
TMRP's lane pass over tiles of the target: the paper's eq. 7 with the reference's semantics.

Every contribution is summed in vector lanes, the pixels the min/max filter can change are re-done exactly, and the
tiles are written out (the method and its semantics: :mod:`tmrp_ros.core.tmrp`).

Layout of tiles, lane-pass state and scratch: :mod:`.tmrp_setup`; a tile's reset, marks and output:
:mod:`.tmrp_tiles`; mesh, edge and band conventions: :mod:`._edges`.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from tmrp_ros.core.kernels._claim import claim
from tmrp_ros.core.kernels._edges import BLOCK, FILTER_MAX, FILTER_MIN, _block_ranges
from tmrp_ros.core.kernels._jit import BORROWING
from tmrp_ros.core.kernels._select import opaque, select
from tmrp_ros.core.kernels.tmrp_block import (
    QB_FIELDS,
    QB_KIND,
    QB_X0,
    QB_X1,
    QB_YA,
    QB_YB,
    QUAD_LANES,
    QUAD_ROWS,
    _block_quad_rows,
    _tmrp_block,
)
from tmrp_ros.core.kernels.tmrp_setup import (
    _F_BV,
    _F_BW,
    _F_CELL,
    _F_MARK,
    _F_N,
    _F_RI,
    _F_RJ,
    _F_RV,
    _KEEP,
    _RB,
    _REFERENCE,
    _STRIDE,
    _SUM_ALL,
    _TSLOT,
    LANE_FIELDS,
    LANE_PLANE,
    MARK_COLS,
    MARK_ROWS,
    TMRP_ROWS,
    TMRP_TILE_COLS,
    VCODE_MASK,
    VCODE_SHIFT,
    _tmrp_corners,
    _tmrp_quad,
    _tmrp_rows,
    _tmrp_setup,
    _valid_corners,
)
from tmrp_ros.core.kernels.tmrp_tiles import _finish_lanes, _lane_reset, _mark


@njit(cache=True, nogil=True, inline='always')
def _lane(
    fk: float, fx: float, lo: float, hi: float, ca: float, ba: float, cb: float, bb: float, cc: float, bc: float
) -> tuple[bool, float, float, float, float]:
    """One lane of one triangle: (inside, la, lb, lc, w = max lambda) at column fx (lane fk of the row)."""
    la = ca + ba * fx
    lb = cb + bb * fx
    lc = cc + bc * fx
    return (fk >= lo) & (fk <= hi), la, lb, lc, max(la, lb, lc)


@njit(cache=True, nogil=True, inline='always')
def _lane_sum(ins: bool, w: float, val: float, sw: float, sv: float, n: float) -> tuple[float, float, float]:
    """Add one lane's contribution (when inside) to Σw, Σw·val and the count."""
    return sw + (w if ins else 0.0), sv + (w * val if ins else 0.0), n + (1.0 if ins else 0.0)


@njit(cache=True, nogil=True, inline='always')
def _lane_best(
    ins: bool, la: float, lb: float, lc: float, fa: float, fb: float, fc: float, bw: float, bv: float
) -> tuple[float, float]:
    """Keep the heaviest contribution (first of equals) and its dominant vertex (ties to the higher corner)."""
    w = la
    d = fa
    w, d = (lb, fb) if lb >= w else (w, d)
    w, d = (lc, fc) if lc >= w else (w, d)
    heavier = ins & (w > bw)
    return (w if heavier else bw), (d if heavier else bv)


@njit(cache=True, nogil=True, inline='always')
def _lane_ref(
    ins: bool, la: float, lb: float, lc: float, key: float, k: tuple[float, ...], rv: float, ri: float, rj: float
) -> tuple[float, float, float]:
    """Keep the first min of key (V times the filter's sign) and its dominant vertex's column and row."""
    better = ins & (key < rv)
    di = _lane_dom(la, lb, lc, k[3], k[4], k[5])
    dj = _lane_dom(la, lb, lc, k[0], k[1], k[2])
    return (key if better else rv), (di if better else ri), (dj if better else rj)


@njit(cache=True, nogil=True, inline='always')
def _lane_keep(
    ins: bool, w: float, val: float, sw: float, sv: float, sg: float, n: float
) -> tuple[float, float, float, float]:
    """Add a kept contribution to Σw, Σw·val, the first kept value and the count."""
    return (
        sw + (w if ins else 0.0),
        sv + (w * val if ins else 0.0),
        val if ins & (n == 0.0) else sg,
        n + (1.0 if ins else 0.0),
    )


@njit(cache=True, nogil=True, inline='always')
def _lane_dom(la: float, lb: float, lc: float, fa: float, fb: float, fc: float) -> float:
    """The dominant corner's fa, fb or fc: argmax lambda, ties to the later corner."""
    w = la
    d = fa
    w, d = (lb, fb) if lb >= w else (w, d)
    return fc if lc >= w else d


@njit(cache=True, nogil=True, inline='always')
def _lane_kept(
    ins: bool, marked: bool, filtered: bool, la: float, lb: float, lc: float, ri: float, rj: float, t: tuple[float, ...]
) -> bool:
    """Whether a marked pixel keeps a contribution: inside, and its dominant vertex in the reference's window."""
    di = _lane_dom(la, lb, lc, t[3], t[4], t[5])
    dj = _lane_dom(la, lb, lc, t[0], t[1], t[2])
    return ins & marked & ((not filtered) | ((abs(di - ri) <= 1.0) & (abs(dj - rj) <= 1.0)))


@njit(cache=True, nogil=True, inline='always')
def _f(base: np.uint64, k: int) -> np.uint64:
    """
    Index of field k of a record at base in t or rb (fields QUAD_LANES apart: the block's layout).

    Unsigned, so no negative-index fix-ups: signed, they were re-done for every lane of the lane loops.
    """
    return base + np.uint64(k * QUAD_LANES)


@njit(cache=True, nogil=True, inline='always')
def _records(lane: int, r: int) -> tuple[np.uint64, np.uint64, np.uint64, np.uint64]:
    """Where the four slots' records of row r of lane ``lane`` begin in rb (unsigned, see _f)."""
    rg = np.uint64(lane + r * 4 * _RB * QUAD_LANES)
    return rg, _f(rg, _RB), _f(rg, 2 * _RB), _f(rg, 3 * _RB)


@njit(cache=True, nogil=True, error_model='numpy', **BORROWING)
def _tmrp_lanes(
    t: np.ndarray,
    lane: int,
    x0: int,
    x1: int,
    ya: int,
    yb: int,
    y0: int,
    xt0: int,
    cell: float,
    step: int,
    sgn: float,
    track_best: bool,
    st: np.ndarray,
    rb: np.ndarray,
    marks: np.ndarray,
) -> None:
    """
    One step of the lane pass for one cell: its four triangle slots (lane constants in t, rows in rb).

    t and rb are in the block's layout (see _tmrp_block): slot s's field k (see _TSLOT) at lane + (s * tw + k) *
    QUAD_LANES, row r's field f (see _RB) at lane + (r * 4 * _RB + f) * QUAD_LANES; lane c of _tmrp_block's scratch,
    or lane 0 of a cell's own.

    The cell's union is x0..x1, ya..yb. st is the thread's lane-pass state (see LANE_PLANE; row 0 = target row y0, column 0 = target column xt0).
    Row y of a triangle covers the integer x with lo <= x <= hi, lo and hi its edges' crossings (closed edges,
    crack-free), and at x the barycentrics are la = ca(y) + ba * x, .... Steps (see TMRP_ROWS): _SUM_ALL every
    contribution; _REFERENCE the first min (sgn = 1) or max (sgn = -1) of V of each marked pixel; _KEEP the
    contributions of marked pixels in their reference's window (all without a filter, sgn = 0), with the
    single-contribution value. The later two visit only the lanes between the row's first and last marked pixel
    (marks, see _mark): only marked pixels change there.
    """
    tw = t.shape[0] // (4 * QUAD_LANES)
    slot = tw * QUAD_LANES  # each slot's field 0 in t at lane + s * slot
    b0, b1, b2, b3 = np.uint64(lane), np.uint64(lane + slot), np.uint64(lane + 2 * slot), np.uint64(lane + 3 * slot)
    n_ch = (tw - _TSLOT) // 3
    fx0 = float(x0)
    n_lanes = ((x1 - x0) // 4 + 1) * 4
    ba0, bb0, bc0 = t[_f(b0, 28)], t[_f(b0, 29)], t[_f(b0, 30)]
    ba1, bb1, bc1 = t[_f(b1, 28)], t[_f(b1, 29)], t[_f(b1, 30)]
    ba2, bb2, bc2 = t[_f(b2, 28)], t[_f(b2, 29)], t[_f(b2, 30)]
    ba3, bb3, bc3 = t[_f(b3, 28)], t[_f(b3, 29)], t[_f(b3, 30)]
    # corner rows and columns of each slot (for the reference's window)
    k0 = (t[_f(b0, 34)], t[_f(b0, 35)], t[_f(b0, 36)],
          t[_f(b0, 37)], t[_f(b0, 38)], t[_f(b0, 39)])  # fmt: skip
    k1 = (t[_f(b1, 34)], t[_f(b1, 35)], t[_f(b1, 36)],
          t[_f(b1, 37)], t[_f(b1, 38)], t[_f(b1, 39)])  # fmt: skip
    k2 = (t[_f(b2, 34)], t[_f(b2, 35)], t[_f(b2, 36)],
          t[_f(b2, 37)], t[_f(b2, 38)], t[_f(b2, 39)])  # fmt: skip
    k3 = (t[_f(b3, 34)], t[_f(b3, 35)], t[_f(b3, 36)],
          t[_f(b3, 37)], t[_f(b3, 38)], t[_f(b3, 39)])  # fmt: skip
    filtered = sgn != 0.0
    # Each lane loop below loads its row's bounds and offsets from rb into locals itself: a helper taking rb
    # inlined per row costs a reference-count pair per row (measured), and loads inside the lane loop would be
    # re-done per lane (the compiler cannot prove rb and st apart).
    f_n = np.uint64(_F_N * LANE_PLANE)
    f_mark = np.uint64(_F_MARK * LANE_PLANE)
    f_ri = np.uint64(_F_RI * LANE_PLANE)
    f_rj = np.uint64(_F_RJ * LANE_PLANE)
    xo = x0 - xt0  # lane k is tile column xo + k
    if step == _REFERENCE:
        va0, vb0, vc0 = t[_f(b0, _TSLOT)] * sgn, t[_f(b0, _TSLOT + 1)] * sgn, t[_f(b0, _TSLOT + 2)] * sgn
        va1, vb1, vc1 = t[_f(b1, _TSLOT)] * sgn, t[_f(b1, _TSLOT + 1)] * sgn, t[_f(b1, _TSLOT + 2)] * sgn
        va2, vb2, vc2 = t[_f(b2, _TSLOT)] * sgn, t[_f(b2, _TSLOT + 1)] * sgn, t[_f(b2, _TSLOT + 2)] * sgn
        va3, vb3, vc3 = t[_f(b3, _TSLOT)] * sgn, t[_f(b3, _TSLOT + 1)] * sgn, t[_f(b3, _TSLOT + 2)] * sgn
        f_rv = np.uint64(_F_RV * LANE_PLANE)
        for r in range(yb - ya + 1):
            ka, kb = _marked_lanes(marks, ya + r - y0, xo, n_lanes)
            if ka >= kb:
                continue
            rg, e1, e2, e3 = _records(lane, r)
            lo0, hi0, ca0, cb0, cc0 = rb[rg], rb[_f(rg, 1)], rb[_f(rg, 2)], rb[_f(rg, 3)], rb[_f(rg, 4)]
            lo1, hi1, ca1, cb1, cc1 = rb[e1], rb[_f(e1, 1)], rb[_f(e1, 2)], rb[_f(e1, 3)], rb[_f(e1, 4)]
            lo2, hi2, ca2, cb2, cc2 = rb[e2], rb[_f(e2, 1)], rb[_f(e2, 2)], rb[_f(e2, 3)], rb[_f(e2, 4)]
            lo3, hi3, ca3, cb3, cc3 = rb[e3], rb[_f(e3, 1)], rb[_f(e3, 2)], rb[_f(e3, 3)], rb[_f(e3, 4)]
            base = np.uint64((ya + r - y0) * _STRIDE + x0 - xt0)
            for k in range(ka, kb):
                fk = float(np.int32(k))  # int32: see the kernels package
                fx = fx0 + fk
                p = base + np.uint64(k)
                marked = st[f_mark + p] > 0.0
                rv = opaque(st[f_rv + p])  # opaque: plain stores where a value may be stored back, see _select
                ri = opaque(st[f_ri + p])
                rj = opaque(st[f_rj + p])
                # V * sgn (exact): the first min of it is the first min (max) of V
                i0, la, lb, lc, _ = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
                rv, ri, rj = _lane_ref(i0 & marked, la, lb, lc, la * va0 + lb * vb0 + lc * vc0, k0, rv, ri, rj)
                i1, la, lb, lc, _ = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
                rv, ri, rj = _lane_ref(i1 & marked, la, lb, lc, la * va1 + lb * vb1 + lc * vc1, k1, rv, ri, rj)
                i2, la, lb, lc, _ = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
                rv, ri, rj = _lane_ref(i2 & marked, la, lb, lc, la * va2 + lb * vb2 + lc * vc2, k2, rv, ri, rj)
                i3, la, lb, lc, _ = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
                rv, ri, rj = _lane_ref(i3 & marked, la, lb, lc, la * va3 + lb * vb3 + lc * vc3, k3, rv, ri, rj)
                st[f_rv + p] = rv
                st[f_ri + p] = ri
                st[f_rj + p] = rj
        return
    # channel 0 last: it keeps the count, which the other channels' single values read first
    for cc in range(n_ch):
        c = (cc + 1) % n_ch
        q = _TSLOT + 3 * c
        va0, vb0, vc0 = t[_f(b0, q)], t[_f(b0, q + 1)], t[_f(b0, q + 2)]
        va1, vb1, vc1 = t[_f(b1, q)], t[_f(b1, q + 1)], t[_f(b1, q + 2)]
        va2, vb2, vc2 = t[_f(b2, q)], t[_f(b2, q + 1)], t[_f(b2, q + 2)]
        va3, vb3, vc3 = t[_f(b3, q)], t[_f(b3, q + 1)], t[_f(b3, q + 2)]
        sv_at = np.uint64((LANE_FIELDS + c) * LANE_PLANE)
        sg_at = np.uint64((LANE_FIELDS + n_ch + c) * LANE_PLANE)
        for r in range(yb - ya + 1):
            ka, kb = (0, n_lanes) if step == _SUM_ALL else _marked_lanes(marks, ya + r - y0, xo, n_lanes)
            if ka >= kb:
                continue
            rg, e1, e2, e3 = _records(lane, r)
            lo0, hi0, ca0, cb0, cc0 = rb[rg], rb[_f(rg, 1)], rb[_f(rg, 2)], rb[_f(rg, 3)], rb[_f(rg, 4)]
            lo1, hi1, ca1, cb1, cc1 = rb[e1], rb[_f(e1, 1)], rb[_f(e1, 2)], rb[_f(e1, 3)], rb[_f(e1, 4)]
            lo2, hi2, ca2, cb2, cc2 = rb[e2], rb[_f(e2, 1)], rb[_f(e2, 2)], rb[_f(e2, 3)], rb[_f(e2, 4)]
            lo3, hi3, ca3, cb3, cc3 = rb[e3], rb[_f(e3, 1)], rb[_f(e3, 2)], rb[_f(e3, 3)], rb[_f(e3, 4)]
            base = np.uint64((ya + r - y0) * _STRIDE + x0 - xt0)
            if step == _SUM_ALL and c == 0:
                # V also keeps Σw, the count and the cells
                for k in range(n_lanes):
                    fk = float(np.int32(k))
                    fx = fx0 + fk
                    p = base + np.uint64(k)
                    sw = st[p]
                    n = st[f_n + p]
                    sv = st[sv_at + p]
                    i0, la, lb, lc, w = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
                    sw, sv, n = _lane_sum(i0, w, la * va0 + lb * vb0 + lc * vc0, sw, sv, n)
                    i1, la, lb, lc, w = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
                    sw, sv, n = _lane_sum(i1, w, la * va1 + lb * vb1 + lc * vc1, sw, sv, n)
                    i2, la, lb, lc, w = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
                    sw, sv, n = _lane_sum(i2, w, la * va2 + lb * vb2 + lc * vc2, sw, sv, n)
                    i3, la, lb, lc, w = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
                    sw, sv, n = _lane_sum(i3, w, la * va3 + lb * vb3 + lc * vc3, sw, sv, n)
                    fc = opaque(st[np.uint64(_F_CELL * LANE_PLANE) + p])
                    seen = (fc == cell) | (fc == -1.0)
                    fc = select(i0 | i1 | i2 | i3, select(seen, cell, -2.0), fc)
                    st[p] = sw
                    st[f_n + p] = n
                    st[np.uint64(_F_CELL * LANE_PLANE) + p] = fc
                    st[sv_at + p] = sv
            elif step == _SUM_ALL:
                for k in range(n_lanes):
                    fk = float(np.int32(k))
                    fx = fx0 + fk
                    p = base + np.uint64(k)
                    sv = st[sv_at + p]
                    i0, la, lb, lc, w = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
                    _, sv, _ = _lane_sum(i0, w, la * va0 + lb * vb0 + lc * vc0, 0.0, sv, 0.0)
                    i1, la, lb, lc, w = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
                    _, sv, _ = _lane_sum(i1, w, la * va1 + lb * vb1 + lc * vc1, 0.0, sv, 0.0)
                    i2, la, lb, lc, w = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
                    _, sv, _ = _lane_sum(i2, w, la * va2 + lb * vb2 + lc * vc2, 0.0, sv, 0.0)
                    i3, la, lb, lc, w = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
                    _, sv, _ = _lane_sum(i3, w, la * va3 + lb * vb3 + lc * vc3, 0.0, sv, 0.0)
                    st[sv_at + p] = sv
            else:
                # _KEEP: Σw and the count only with channel 0 (the last); the others count locally
                last = c == 0
                for k in range(ka, kb):
                    fk = float(np.int32(k))
                    fx = fx0 + fk
                    p = base + np.uint64(k)
                    marked = st[f_mark + p] > 0.0
                    ri = st[f_ri + p]
                    rj = st[f_rj + p]
                    sw0 = opaque(st[p])
                    n0 = opaque(st[f_n + p])
                    sw = sw0
                    n = n0
                    sv = st[sv_at + p]
                    sg = opaque(st[sg_at + p])
                    i0, la, lb, lc, w = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
                    i0 = _lane_kept(i0, marked, filtered, la, lb, lc, ri, rj, k0)
                    sw, sv, sg, n = _lane_keep(i0, w, la * va0 + lb * vb0 + lc * vc0, sw, sv, sg, n)
                    i1, la, lb, lc, w = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
                    i1 = _lane_kept(i1, marked, filtered, la, lb, lc, ri, rj, k1)
                    sw, sv, sg, n = _lane_keep(i1, w, la * va1 + lb * vb1 + lc * vc1, sw, sv, sg, n)
                    i2, la, lb, lc, w = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
                    i2 = _lane_kept(i2, marked, filtered, la, lb, lc, ri, rj, k2)
                    sw, sv, sg, n = _lane_keep(i2, w, la * va2 + lb * vb2 + lc * vc2, sw, sv, sg, n)
                    i3, la, lb, lc, w = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
                    i3 = _lane_kept(i3, marked, filtered, la, lb, lc, ri, rj, k3)
                    sw, sv, sg, n = _lane_keep(i3, w, la * va3 + lb * vb3 + lc * vc3, sw, sv, sg, n)
                    st[sv_at + p] = sv
                    st[sg_at + p] = sg
                    st[p] = select(last, sw, sw0)  # a select, not a store under c == 0: see _select
                    st[f_n + p] = select(last, n, n0)
    if not track_best:
        return
    fa0, fb0, fc0 = t[_f(b0, 31)], t[_f(b0, 32)], t[_f(b0, 33)]
    fa1, fb1, fc1 = t[_f(b1, 31)], t[_f(b1, 32)], t[_f(b1, 33)]
    fa2, fb2, fc2 = t[_f(b2, 31)], t[_f(b2, 32)], t[_f(b2, 33)]
    fa3, fb3, fc3 = t[_f(b3, 31)], t[_f(b3, 32)], t[_f(b3, 33)]
    keep = step == _KEEP
    for r in range(yb - ya + 1):
        ka, kb = _marked_lanes(marks, ya + r - y0, xo, n_lanes) if keep else (0, n_lanes)
        if ka >= kb:
            continue
        rg, e1, e2, e3 = _records(lane, r)
        lo0, hi0, ca0, cb0, cc0 = rb[rg], rb[_f(rg, 1)], rb[_f(rg, 2)], rb[_f(rg, 3)], rb[_f(rg, 4)]
        lo1, hi1, ca1, cb1, cc1 = rb[e1], rb[_f(e1, 1)], rb[_f(e1, 2)], rb[_f(e1, 3)], rb[_f(e1, 4)]
        lo2, hi2, ca2, cb2, cc2 = rb[e2], rb[_f(e2, 1)], rb[_f(e2, 2)], rb[_f(e2, 3)], rb[_f(e2, 4)]
        lo3, hi3, ca3, cb3, cc3 = rb[e3], rb[_f(e3, 1)], rb[_f(e3, 2)], rb[_f(e3, 3)], rb[_f(e3, 4)]
        base = np.uint64((ya + r - y0) * _STRIDE + x0 - xt0)
        for k in range(ka, kb):
            fk = float(np.int32(k))
            fx = fx0 + fk
            p = base + np.uint64(k)
            bw = opaque(st[np.uint64(_F_BW * LANE_PLANE) + p])
            bv = opaque(st[np.uint64(_F_BV * LANE_PLANE) + p])
            marked = (st[f_mark + p] > 0.0) | (not keep)
            ri = st[f_ri + p]
            rj = st[f_rj + p]
            f_k = filtered & keep
            i0, la, lb, lc, _ = _lane(fk, fx, lo0, hi0, ca0, ba0, cb0, bb0, cc0, bc0)
            i0 = _lane_kept(i0, marked, f_k, la, lb, lc, ri, rj, k0)
            bw, bv = _lane_best(i0, la, lb, lc, fa0, fb0, fc0, bw, bv)
            i1, la, lb, lc, _ = _lane(fk, fx, lo1, hi1, ca1, ba1, cb1, bb1, cc1, bc1)
            i1 = _lane_kept(i1, marked, f_k, la, lb, lc, ri, rj, k1)
            bw, bv = _lane_best(i1, la, lb, lc, fa1, fb1, fc1, bw, bv)
            i2, la, lb, lc, _ = _lane(fk, fx, lo2, hi2, ca2, ba2, cb2, bb2, cc2, bc2)
            i2 = _lane_kept(i2, marked, f_k, la, lb, lc, ri, rj, k2)
            bw, bv = _lane_best(i2, la, lb, lc, fa2, fb2, fc2, bw, bv)
            i3, la, lb, lc, _ = _lane(fk, fx, lo3, hi3, ca3, ba3, cb3, bb3, cc3, bc3)
            i3 = _lane_kept(i3, marked, f_k, la, lb, lc, ri, rj, k3)
            bw, bv = _lane_best(i3, la, lb, lc, fa3, fb3, fc3, bw, bv)
            st[np.uint64(_F_BW * LANE_PLANE) + p] = bw
            st[np.uint64(_F_BV * LANE_PLANE) + p] = bv


@njit(cache=True, nogil=True, inline='always')
def _marked_lanes(marks: np.ndarray, tr: int, xo: int, n_lanes: int) -> tuple[int, int]:
    """The lanes ka <= k < kb of tile row tr that hold its marked pixels, for a cell whose lane k is column xo + k."""
    return max(0, marks[tr] - xo), min(n_lanes, marks[TMRP_ROWS + tr] - xo + 1)


@njit(cache=True, nogil=True, inline='always')
def _any_marked(
    groups: np.ndarray, xa: float, xb: float, ya: float, yb: float, xt0: int, xt1: int, y0: int, y1: int
) -> bool:
    """Whether any group of the tile (columns xt0..xt1, rows y0..y1) within xa..xb, ya..yb holds a marked pixel."""
    if not (xa <= xb):  # NaN: no range known
        xa = float(xt0)
        xb = float(xt1)
    if not (ya <= yb):
        ya = float(y0)
        yb = float(y1)
    if xb < xt0 or xa > xt1 or yb < y0 or ya > y1:
        return False
    # clipped to the tile before any conversion to int (a range may reach far beyond the image)
    qa = (int(max(xa, float(xt0))) - xt0) // MARK_COLS
    qb = (int(min(xb, float(xt1))) - xt0) // MARK_COLS
    ra = (int(max(ya, float(y0))) - y0) // MARK_ROWS
    rb = (int(min(yb, float(y1))) - y0) // MARK_ROWS
    found = False
    for gr in range(ra, rb + 1):
        for q in range(qa, qb + 1):
            found |= groups[gr, q]
    return found


@njit(cache=True, nogil=True)
def _tmrp_ranges(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """
    Target ranges of the cells of each source row, per block of BLOCK cells and for the whole row.

    Returns (4, Hs - 1, n_blocks + 1): v min, v max, u min, u max; column n_blocks is the whole row.
    """
    lo, hi = _block_ranges(v, 2)
    ulo, uhi = _block_ranges(u, 2)
    n_rows, n_blocks = lo.shape
    ranges = np.empty((4, n_rows, n_blocks + 1))
    for j in range(n_rows):
        for blk in range(n_blocks):
            ranges[0, j, blk] = lo[j, blk]
            ranges[1, j, blk] = hi[j, blk]
            ranges[2, j, blk] = ulo[j, blk]
            ranges[3, j, blk] = uhi[j, blk]
        ranges[0, j, n_blocks] = lo[j].min() if n_blocks > 0 else np.inf
        ranges[1, j, n_blocks] = hi[j].max() if n_blocks > 0 else -np.inf
        ranges[2, j, n_blocks] = ulo[j].min() if n_blocks > 0 else np.inf
        ranges[3, j, n_blocks] = uhi[j].max() if n_blocks > 0 else -np.inf
    return ranges


@njit(cache=True, nogil=True, inline='always')
def _reaches(ranges: np.ndarray, j: int, blk: int, xt0: int, xt1: int, y0: int, y1: int) -> bool:
    """Whether block blk (the whole row: blk = n_blocks) of source row j may reach the tile (NaN: it may)."""
    return not (ranges[1, j, blk] < y0 or ranges[0, j, blk] > y1 or ranges[3, j, blk] < xt0 or ranges[2, j, blk] > xt1)


@njit(cache=True, nogil=True)
def _tmrp_lane_pass(
    u: np.ndarray,
    v: np.ndarray,
    vals: np.ndarray,
    ranges: np.ndarray,
    y0: int,
    y1: int,
    xt0: int,
    xt1: int,
    step: int,
    sgn: float,
    track_best: bool,
    st: np.ndarray,
    groups: np.ndarray,
    marks: np.ndarray,
) -> None:
    """
    One step of the lane pass (see TMRP_ROWS) for every cell reaching the tile, in row-major order.

    The steps after _SUM_ALL only visit cells that may reach a group holding a marked pixel. _SUM_ALL sets up the
    full cells QUAD_LANES at a time (:mod:`.tmrp_block`), the others cell by cell as the later steps do.
    """
    hs, ws = u.shape
    n_ch = vals.shape[0]
    # a cell set up alone lies in lane 0 of scratch shaped as the block's, so that _tmrp_lanes compiles once
    t_flat = np.empty(4 * (_TSLOT + 3 * n_ch) * QUAD_LANES)
    t = t_flat.reshape((4, _TSLOT + 3 * n_ch, QUAD_LANES))[:, :, 0]
    ti = np.empty((4, 4), np.int64)
    rb_flat = np.empty(TMRP_ROWS * 4 * _RB * QUAD_LANES)
    rb = rb_flat.reshape((TMRP_ROWS * 4 * _RB, QUAD_LANES))[:, 0]
    lane0 = np.int64(0)  # not a literal 0: that would compile _tmrp_lanes apart
    qb = np.empty(QB_FIELDS * QUAD_LANES)
    tb = np.zeros(4 * (_TSLOT + 3 * n_ch) * QUAD_LANES)
    rbb = np.empty(QUAD_ROWS * 4 * _RB * QUAD_LANES)
    idx = np.empty(4, np.int64)
    n_blocks = ranges.shape[2] - 1
    culled = step != _SUM_ALL
    for j in range(hs - 1):
        if not _reaches(ranges, j, n_blocks, xt0, xt1, y0, y1):
            continue
        for blk in range(n_blocks):
            if not _reaches(ranges, j, blk, xt0, xt1, y0, y1):
                continue
            if culled and not _any_marked(
                groups, ranges[2, j, blk], ranges[3, j, blk], ranges[0, j, blk], ranges[1, j, blk], xt0, xt1, y0, y1
            ):
                continue
            ib0 = blk * BLOCK
            ib1 = min(ws - 1, (blk + 1) * BLOCK)
            for i in range(ib0, ib1):
                if not culled:  # full cells of at most QUAD_ROWS rows are set up QUAD_LANES at a time (kind 1)
                    c = (i - ib0) % QUAD_LANES
                    if c == 0:
                        n_run = min(QUAD_LANES, ib1 - i)
                        _tmrp_block(u, v, vals, j, i, n_run, xt0, xt1, y0, y1, track_best, qb, tb, rbb)
                        _block_quad_rows(qb, n_run, rbb)
                    kind = qb[QB_KIND * QUAD_LANES + c]
                    if kind == 0.0:
                        continue
                    if kind == 1.0:
                        _tmrp_lanes(
                            tb, c, int(qb[QB_X0 * QUAD_LANES + c]), int(qb[QB_X1 * QUAD_LANES + c]),
                            int(qb[QB_YA * QUAD_LANES + c]), int(qb[QB_YB * QUAD_LANES + c]), y0, xt0, float(j * ws + i),
                            step, sgn, track_best, st, rbb, marks,
                        )  # fmt: skip
                        continue
                n, cu0, cu1 = _valid_corners(u, j, i, idx)
                if n < 3 or cu1 < xt0 or cu0 > xt1:
                    continue
                if culled:
                    cv0 = min(v[j, i], v[j, i + 1], v[j + 1, i], v[j + 1, i + 1])  # NaN: no range known
                    cv1 = max(v[j, i], v[j, i + 1], v[j + 1, i], v[j + 1, i + 1])
                    if not _any_marked(groups, cu0, cu1, cv0, cv1, xt0, xt1, y0, y1):
                        continue
                cell = float(j * ws + i)
                if n == 4:
                    x0, x1, ya, yb = _tmrp_quad(u, v, vals, j, i, xt0, xt1, y0, y1, t, rb)
                    if x0 <= x1:
                        _tmrp_lanes(
                            t_flat, lane0, x0, x1, ya, yb, y0, xt0, cell, step, sgn, track_best, st, rb_flat, marks,
                        )  # fmt: skip
                    continue
                n_tri = 0
                for tr in range(1 if n == 3 else 4):
                    pa, pb, pc = _tmrp_corners(idx, n, tr)
                    ja, ia = pa >> VCODE_SHIFT, pa & VCODE_MASK
                    jb, ib = pb >> VCODE_SHIFT, pb & VCODE_MASK
                    jc, ic = pc >> VCODE_SHIFT, pc & VCODE_MASK
                    if _tmrp_setup(
                        u[ja, ia], v[ja, ia], ja, ia, u[jb, ib], v[jb, ib], jb, ib, u[jc, ic], v[jc, ic], jc, ic,
                        vals, xt0, xt1, y0, y1, t, ti, n_tri,
                    ):  # fmt: skip
                        n_tri += 1
                if n_tri == 0:
                    continue
                x0 = ti[0, 0]
                x1 = ti[0, 1]
                ya = ti[0, 2]
                yb = ti[0, 3]
                for s in range(1, n_tri):
                    x0 = min(x0, ti[s, 0])
                    x1 = max(x1, ti[s, 1])
                    ya = min(ya, ti[s, 2])
                    yb = max(yb, ti[s, 3])
                _tmrp_rows(t, ti, n_tri, x0, ya, yb, n_ch, rb)
                _tmrp_lanes(
                    t_flat, lane0, x0, x1, ya, yb, y0, xt0, cell, step, sgn, track_best, st, rb_flat, marks,
                )  # fmt: skip


@njit(cache=True, nogil=True, parallel=True)
def raster_tmrp(
    u: np.ndarray,
    v: np.ndarray,
    vals: np.ndarray,
    filter_mode: int,
    s_state: np.ndarray,
    s_groups: np.ndarray,
    s_marks: np.ndarray,
    out: np.ndarray,
    best_vertex: np.ndarray,
    plane0: np.ndarray,
    conv: np.ndarray,
) -> None:
    """
    The paper's eq. 7 on a source-raster grid of target positions (u, v) and values vals (C, Hs, Ws).

    Channel 0 is V, the value the min/max reference filter compares; every channel is blended with the same
    contributions. out (C, H, W) float64 gets NaN where no contribution survives. best_vertex (H, W) int32 gets
    the flat source index of the dominant vertex of the heaviest surviving contribution (-1 where empty), or is
    (0, 0) and then not tracked. plane0 (H, W) of any numeric dtype, unless (0, 0), takes channel 0 instead of out[0],
    converted as finish_plane converts with conv = (scale, round (0 or 1), lo, hi, fill). Per-thread tile scratch, allocated once by the caller: s_state (threads,
    (LANE_FIELDS + 2 C) * LANE_PLANE) float64 and s_groups (threads, TMRP_ROWS // MARK_ROWS, TMRP_TILE_COLS //
    MARK_COLS) bool and s_marks (threads, 2 * TMRP_ROWS) int64.
    """
    height = out.shape[1]
    width = out.shape[2]
    n_ch = vals.shape[0]
    track_best = best_vertex.shape[0] > 0
    sgn = 1.0 if filter_mode == FILTER_MIN else (-1.0 if filter_mode == FILTER_MAX else 0.0)
    ranges = _tmrp_ranges(u, v)
    n_bands = (height + TMRP_ROWS - 1) // TMRP_ROWS
    n_tiles = (width + TMRP_TILE_COLS - 1) // TMRP_TILE_COLS
    n_items = n_bands * n_tiles
    counter = np.zeros(1, np.int64)
    for _ in prange(s_state.shape[0]):  # each thread takes the tiles it claims (see _claim)
        tid = numba.get_thread_id()  # type: ignore[attr-defined]
        st = s_state[tid]
        groups = s_groups[tid]
        marks = s_marks[tid]
        while True:
            item = claim(counter)
            if item >= n_items:
                break
            band = item // n_tiles
            y0 = np.int64(band * TMRP_ROWS)
            y1 = np.int64(min(height, y0 + TMRP_ROWS) - 1)
            xt0 = np.int64((item % n_tiles) * TMRP_TILE_COLS)
            xt1 = np.int64(min(width, xt0 + TMRP_TILE_COLS) - 1)
            rows = y1 - y0 + 1
            cols = xt1 - xt0 + 1
            _lane_reset(st, rows, cols, n_ch, track_best)
            # the step as a plain int64, not a literal: one compiled lane pass instead of three (tmrp compiled in 65 s,
            # now 41 s), the same speed (measured in one process: within 3 % either way at #1 and #2)
            _tmrp_lane_pass(
                u, v, vals, ranges, y0, y1, xt0, xt1, np.int64(_SUM_ALL), sgn, track_best, st, groups, marks
            )
            if _mark(st, rows, cols, n_ch, sgn != 0.0, groups, marks):
                if sgn != 0.0:
                    _tmrp_lane_pass(
                        u, v, vals, ranges, y0, y1, xt0, xt1, np.int64(_REFERENCE), sgn, track_best, st, groups, marks
                    )
                _tmrp_lane_pass(
                    u, v, vals, ranges, y0, y1, xt0, xt1, np.int64(_KEEP), sgn, track_best, st, groups, marks
                )
            _finish_lanes(st, rows, cols, y0, xt0, track_best, out, best_vertex, plane0, conv)
