# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
One z-buffer row of a narrow cell as one 8-lane vector: row_max8 (depth), channel_row8, value_row8 (channels).

:func:`row_max8` draws depth, :func:`channel_row8` a linear channel and :func:`value_row8` a nearest channel where
each triangle has one value (a label's inside).

The block pass draws a cell's row as a lane loop of constant width (:mod:`.zbuffer_block`). LLVM vectorizes the
CELL_LANES-wide loop (16: two AVX2 vectors), but fully unrolls an 8-wide one into scalar code before its loop
vectorizer runs, and its SLP vectorizer leaves it scalar (measured: the depth kernel 1.45-1.5x slower with it); with
a runtime lane count it vectorizes for 16 per iteration and runs an 8-lane row in its scalar remainder. Most cells
at #2 and many at #1 are at most 8 columns wide, and then the upper vector of the 16-lane row draws nothing. So
the 8-lane row is written here as vector code in LLVM IR (``<8 x float>``): the same operations, in the same order
and precision, as the lane loops' :func:`.zbuffer_cell._lane_p`, c/Z planes and selects with :func:`._select.opaque`,
so the same bits (tested against the lane loops). The channel kernel's narrow rows had a runtime lane count.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

if TYPE_CHECKING:
    from collections.abc import Callable

#: The lanes of row_max8.
ROW8_LANES = 8


def _splat(builder: Any, value: Any, vec_ty: ir.VectorType) -> Any:
    """A vector of vec_ty with every lane value."""
    undef = ir.Constant(vec_ty, ir.Undefined)
    one = builder.insert_element(undef, value, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(one, undef, ir.Constant(ir.VectorType(ir.IntType(32), vec_ty.count), None))


class _Row8:
    """The IR of one 8-lane row: lane columns k = 0..7 as float32, and the lane loop's operations on them."""

    def __init__(self, builder: Any) -> None:
        self.builder = builder
        self.vec_ty = ir.VectorType(ir.FloatType(), ROW8_LANES)
        self.fk = ir.Constant(self.vec_ty, [float(k) for k in range(ROW8_LANES)])
        self.zero = ir.Constant(self.vec_ty, [0.0] * ROW8_LANES)

    def splat(self, value: Any) -> Any:
        return _splat(self.builder, value, self.vec_ty)

    def plane(self, g: Any, e: Any, gx: Any, d: Any) -> Any:
        """The split row plane g + (e + gx * (k + d)) in float32, in that order (as the lane loops)."""
        b = self.builder
        t = b.fadd(self.fk, self.splat(d))
        t = b.fmul(self.splat(gx), t)
        return b.fadd(self.splat(g), b.fadd(self.splat(e), t))

    def lane_p(self, g: Any, e: Any, gx: Any, d: Any, lo: Any, hi: Any) -> Any:
        """_lane_p: the plane where lo <= k <= hi, else 0."""
        b = self.builder
        inside = b.and_(b.fcmp_ordered('>=', self.fk, self.splat(lo)), b.fcmp_ordered('<=', self.fk, self.splat(hi)))
        return b.select(inside, self.plane(g, e, gx, d), self.zero)

    def gt_select(self, a: Any, b_: Any, then: Any, other: Any) -> Any:
        """select(a > b, then, other), lane by lane."""
        return self.builder.select(self.builder.fcmp_ordered('>', a, b_), then, other)

    def opaque(self, value: Any) -> Any:
        """The value through llvm.canonicalize, as _select.opaque: the same bits, no masked-store fold."""
        module = self.builder.module
        name = 'llvm.canonicalize.v8f32'
        fn = module.globals.get(name) or ir.Function(module, ir.FunctionType(self.vec_ty, [self.vec_ty]), name)
        return self.builder.call(fn, [value])

    def pointer(self, context: Any, aryty: Any, ary_value: Any, indices: list[Any]) -> Any:
        """The <8 x float> at a C-contiguous array's element indices (unsigned, unchecked)."""
        b = self.builder
        ary = context.make_array(aryty)(context, b, ary_value)
        flat = indices[0]
        for axis in range(1, len(indices)):
            flat = b.add(b.mul(flat, b.extract_value(ary.shape, axis)), indices[axis])
        return b.bitcast(b.gep(ary.data, [flat], inbounds=True), self.vec_ty.as_pointer())


def _is_plane(ary: Any, ndim: int) -> bool:
    return isinstance(ary, types.Array) and ary.dtype == types.float32 and ary.ndim == ndim and ary.layout == 'C'


def _typed_as_rows(planes: tuple[tuple[Any, int], ...], indices: tuple[Any, ...], scalars: tuple[Any, ...]) -> bool:
    """Whether an intrinsic's arguments are C-contiguous float32 planes, uint64 indices and float32 scalars."""
    return (
        all(_is_plane(ary, ndim) for ary, ndim in planes)
        and all(i == types.uint64 for i in indices)
        and all(s == types.float32 for s in scalars)
    )


@intrinsic
def _row_max8(
    typingctx: Any,
    izbuf: Any,
    uy: Any,
    ux: Any,
    g1: Any, e1: Any, gx1: Any, d1: Any, lo1: Any, hi1: Any,
    g2: Any, e2: Any, gx2: Any, d2: Any, lo2: Any, hi2: Any,
) -> Any:  # fmt: skip
    """
    izbuf[uy, ux + k] = max(izbuf[uy, ux + k], p1(k), p2(k)) for lanes k < 8, as the block pass's lane loop.

    izbuf (H, W) C-contiguous float32, uy and ux uint64 (no bounds check: ux + 8 <= W is the caller's); the other
    arguments float32: each triangle's row as _lane_p takes it, p(k) = g + (e + gx * (k + d)) where lo <= k <= hi,
    else 0; max as _fmax (select(b > a, b, a)), the loaded value through llvm.canonicalize as opaque does.
    """
    scalars = (g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2)
    if not _typed_as_rows(((izbuf, 2),), (uy, ux), scalars):
        return None
    sig = types.none(izbuf, uy, ux, *scalars)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        row = _Row8(builder)
        p1 = row.lane_p(*args[3:9])
        p2 = row.lane_p(*args[9:15])
        best = row.gt_select(p2, p1, p2, p1)
        at = row.pointer(context, signature.args[0], args[0], [args[1], args[2]])
        old = row.opaque(builder.load(at, align=4))
        builder.store(row.gt_select(best, old, best, old), at, align=4)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _channel_row8(
    typingctx: Any,
    izbuf: Any,
    cbuf: Any,
    uch: Any,
    uy: Any,
    ux: Any,
    g1: Any, e1: Any, gx1: Any, d1: Any, lo1: Any, hi1: Any,
    g2: Any, e2: Any, gx2: Any, d2: Any, lo2: Any, hi2: Any,
    qg1: Any, qe1: Any, qx1: Any, qg2: Any, qe2: Any, qx2: Any,
    last: Any,
) -> Any:  # fmt: skip
    """
    One linear channel's 8-lane row of the channel kernel's block pass (zbuffer_channels), and with last the 1/Z.

    cbuf[uch, uy, ux + k] takes triangle a's c/Z plane q1(k) = qg1 + (qe1 + qx1 * (k + d1)) where p1 beats the
    pixel's 1/Z, then b's q2(k) where p2 beats the better of the two (the first writer wins ties); with last (a
    literal bool) izbuf[uy, ux + k] also takes max(old, p1, p2), as the lane loops of _draw_block_channels. izbuf
    (H, W) and cbuf (C, H, W) C-contiguous float32, uch, uy, ux uint64 (unchecked), the rest float32.
    """
    scalars = (g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2, qg1, qe1, qx1, qg2, qe2, qx2)
    if not _typed_as_rows(((izbuf, 2), (cbuf, 3)), (uch, uy, ux), scalars) or not isinstance(
        last, types.BooleanLiteral
    ):
        return None
    sig = types.none(izbuf, cbuf, uch, uy, ux, *scalars, last)
    update_izbuf = last.literal_value

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        row = _Row8(builder)
        p1 = row.lane_p(*args[5:11])
        p2 = row.lane_p(*args[11:17])
        at_z = row.pointer(context, signature.args[0], args[0], [args[3], args[4]])
        at_c = row.pointer(context, signature.args[1], args[1], [args[2], args[3], args[4]])
        old = builder.load(at_z, align=4)
        if update_izbuf:
            old = row.opaque(old)
        best = row.gt_select(p1, old, p1, old)
        q1 = row.plane(args[17], args[18], args[19], args[8])
        q2 = row.plane(args[20], args[21], args[22], args[14])
        cur = row.gt_select(p1, old, q1, row.opaque(builder.load(at_c, align=4)))
        builder.store(row.gt_select(p2, best, q2, cur), at_c, align=4)
        if update_izbuf:
            builder.store(row.gt_select(p2, best, p2, best), at_z, align=4)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _value_row8(
    typingctx: Any,
    izbuf: Any,
    cbuf: Any,
    uch: Any,
    uy: Any,
    ux: Any,
    g1: Any, e1: Any, gx1: Any, d1: Any, lo1: Any, hi1: Any,
    g2: Any, e2: Any, gx2: Any, d2: Any, lo2: Any, hi2: Any,
    va: Any,
    vb: Any,
) -> Any:  # fmt: skip
    """
    A nearest channel's 8-lane row where each triangle has one value (a label's inside), and the row's 1/Z.

    cbuf[uch, uy, ux + k] takes triangle a's value va where p1 beats the pixel's 1/Z, then b's vb where p2 beats the
    better of the two (the first writer wins ties), and izbuf[uy, ux + k] max(old, p1, p2), as the one-value lane
    loop of zbuffer_channels. izbuf (H, W) and cbuf (C, H, W) C-contiguous float32, uch, uy, ux uint64 (unchecked),
    the rest float32.
    """
    scalars = (g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2, va, vb)
    if not _typed_as_rows(((izbuf, 2), (cbuf, 3)), (uch, uy, ux), scalars):
        return None
    sig = types.none(izbuf, cbuf, uch, uy, ux, *scalars)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        row = _Row8(builder)
        p1 = row.lane_p(*args[5:11])
        p2 = row.lane_p(*args[11:17])
        at_z = row.pointer(context, signature.args[0], args[0], [args[3], args[4]])
        at_c = row.pointer(context, signature.args[1], args[1], [args[2], args[3], args[4]])
        old = row.opaque(builder.load(at_z, align=4))
        best = row.gt_select(p1, old, p1, old)
        cur = row.gt_select(p1, old, row.splat(args[17]), row.opaque(builder.load(at_c, align=4)))
        builder.store(row.gt_select(p2, best, row.splat(args[18]), cur), at_c, align=4)
        builder.store(row.gt_select(p2, best, p2, best), at_z, align=4)
        return context.get_dummy_value()

    return sig, codegen


#: ``row_max8(izbuf, uy, ux, g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2)`` (kernels only; see _row_max8).
row_max8: Callable[..., None] = _row_max8
#: ``channel_row8(izbuf, cbuf, uch, uy, ux, <the 12 of row_max8>, qg1, qe1, qx1, qg2, qe2, qx2, last)`` (kernels
#: only; see _channel_row8).
channel_row8: Callable[..., None] = _channel_row8
#: ``value_row8(izbuf, cbuf, uch, uy, ux, <the 12 of row_max8>, va, vb)`` (kernels only; see _value_row8).
value_row8: Callable[..., None] = _value_row8
