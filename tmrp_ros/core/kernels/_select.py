# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Selects that stay plain vector stores: :func:`select` and :func:`opaque`.

A lane loop that stores back either a new value or the one it loaded from the same place (``x[i] = b if b > x[i]
else x[i]``, the z-buffer's test) is compiled by LLVM's x86 back end into a masked store (``vmaskmovps`` /
``vmaskmovpd``: it folds "store (select m, new, load p), p" into "store new to p where m"). With AVX-512 that is one
cheap instruction; on AVX2 it is microcoded on AMD before Zen 4: a max-into-array loop took 0.51-0.78 ns
an element with it and 0.07-0.09 without it, on an AMD EPYC (Zen 3) host (measured). ``select(m, new,
opaque(old))`` keeps the store plain: :func:`opaque` passes the loaded value through ``llvm.canonicalize``, which
returns the same bits for every float but a signalling NaN (it quiets it), is vectorized with the loop, and is not
a load, so the fold does not apply. :func:`select` is ``a if cond else b`` as one LLVM ``select``: numba lowers a
ternary to a branch, and several ternaries on one condition can stay branches that the vectorizer then masks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

if TYPE_CHECKING:
    from collections.abc import Callable


def _select_typing(typingctx: Any, cond: Any, a: Any, b: Any) -> Any:
    """``a if cond else b`` without a branch; cond a bool, a and b numbers (the result: their unified type)."""
    if not isinstance(cond, types.Boolean):
        return None
    res = typingctx.unify_pairs(a, b)
    if not isinstance(res, types.Number):
        return None

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        c, x, y = args
        x = context.cast(builder, x, sig.args[1], res)
        y = context.cast(builder, y, sig.args[2], res)
        return builder.select(c, x, y)

    return res(types.boolean, a, b), codegen


#: ``select(cond, a, b)``: a if cond else b, one LLVM select (kernels only; its typing: _select_typing).
select: Callable[[bool, float, float], float] = intrinsic(_select_typing)  # type: ignore[assignment]


def _opaque_typing(typingctx: Any, x: Any) -> Any:
    """X (float32 or float64), the same bits (a signalling NaN quieted), as a value the back end cannot see loaded."""
    if not isinstance(x, types.Float):
        return None

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        lty = context.get_value_type(sig.return_type)
        name = 'llvm.canonicalize.f32' if lty == ir.FloatType() else 'llvm.canonicalize.f64'
        fn = builder.module.globals.get(name) or ir.Function(builder.module, ir.FunctionType(lty, [lty]), name)
        return builder.call(fn, args)

    return x(x), codegen


#: ``opaque(x)``: x, through llvm.canonicalize (kernels only; its typing: _opaque_typing).
opaque: Callable[[float], float] = intrinsic(_opaque_typing)  # type: ignore[assignment]


@njit(cache=True, nogil=True, inline='always')
def _fmin(a: float, b: float) -> float:
    """min(a, b) as Python's (a unless b < a), as a select: numba's min stays a call that blocks vectorization."""
    return select(b < a, b, a)


@njit(cache=True, nogil=True, inline='always')
def _fmax(a: float, b: float) -> float:
    """max(a, b) as Python's (a unless b > a), as a select."""
    return select(b > a, b, a)
