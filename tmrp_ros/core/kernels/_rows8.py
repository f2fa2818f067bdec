# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
One z-buffer row of a narrow cell as one 8-lane vector: :func:`row_max8`.

The block pass draws a cell's row as a lane loop of constant width (:mod:`.zbuffer_block`). LLVM vectorizes the
CELL_LANES-wide loop (16: two AVX2 vectors), but fully unrolls an 8-wide one into scalar code before its loop
vectorizer runs, and its SLP vectorizer leaves it scalar (measured: the depth kernel 1.45-1.5x slower with it); with
a runtime lane count it vectorizes for 16 per iteration and runs an 8-lane row in its scalar remainder. Most cells
at #2 and many at #1 are at most 8 columns wide, and then the upper vector of the 16-lane row draws nothing. So
the 8-lane row is written here as vector code in LLVM IR (``<8 x float>``): the same operations, in the same order
and precision, as the lane loop's :func:`.zbuffer_cell._lane_p` and the z-test with :func:`._select.opaque`, so the
same bits (tested against the lane loop).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

#: The lanes of row_max8.
ROW8_LANES = 8


def _splat(builder: Any, value: Any, vec_ty: ir.VectorType) -> Any:
    """A vector of vec_ty with every lane value."""
    undef = ir.Constant(vec_ty, ir.Undefined)
    one = builder.insert_element(undef, value, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(one, undef, ir.Constant(ir.VectorType(ir.IntType(32), vec_ty.count), None))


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
    if not (isinstance(izbuf, types.Array) and izbuf.dtype == types.float32 and izbuf.ndim == 2):
        return None
    if izbuf.layout != 'C' or uy != types.uint64 or ux != types.uint64:
        return None
    scalars = (g1, e1, gx1, d1, lo1, hi1, g2, e2, gx2, d2, lo2, hi2)
    if any(s != types.float32 for s in scalars):
        return None
    sig = types.none(izbuf, uy, ux, *scalars)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        width = builder.extract_value(ary.shape, 1)  # C-contiguous: izbuf[uy, ux] is element uy * W + ux
        ptr = builder.gep(ary.data, [builder.add(builder.mul(args[1], width), args[2])], inbounds=True)
        f32 = ir.FloatType()
        vec_ty = ir.VectorType(f32, ROW8_LANES)
        vptr = builder.bitcast(ptr, vec_ty.as_pointer())
        fk = ir.Constant(vec_ty, [float(k) for k in range(ROW8_LANES)])
        zero = ir.Constant(vec_ty, [0.0] * ROW8_LANES)

        def lane_p(g: Any, e: Any, gx: Any, d: Any, lo: Any, hi: Any) -> Any:
            t = builder.fadd(fk, _splat(builder, d, vec_ty))
            t = builder.fmul(_splat(builder, gx, vec_ty), t)
            t = builder.fadd(_splat(builder, e, vec_ty), t)
            t = builder.fadd(_splat(builder, g, vec_ty), t)
            inside = builder.and_(
                builder.fcmp_ordered('>=', fk, _splat(builder, lo, vec_ty)),
                builder.fcmp_ordered('<=', fk, _splat(builder, hi, vec_ty)),
            )
            return builder.select(inside, t, zero)

        p1 = lane_p(*args[3:9])
        p2 = lane_p(*args[9:15])
        best = builder.select(builder.fcmp_ordered('>', p2, p1), p2, p1)
        name = 'llvm.canonicalize.v8f32'
        fn = builder.module.globals.get(name) or ir.Function(builder.module, ir.FunctionType(vec_ty, [vec_ty]), name)
        old = builder.call(fn, [builder.load(vptr, align=4)])
        builder.store(builder.select(builder.fcmp_ordered('>', best, old), best, old), vptr, align=4)
        return context.get_dummy_value()

    return sig, codegen


if TYPE_CHECKING:
    import numpy as np

    def row_max8(
        izbuf: np.ndarray,
        uy: int,
        ux: int,
        g1: float, e1: float, gx1: float, d1: float, lo1: float, hi1: float,
        g2: float, e2: float, gx2: float, d2: float, lo2: float, hi2: float,
    ) -> None:  # fmt: skip
        """One narrow row into izbuf (see _row_max8): what numba compiles the call to, as mypy sees it."""
        ...

else:
    row_max8 = _row_max8
