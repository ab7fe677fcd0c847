"""Math primitives for the generated kernels that numba does not offer.

``sincos(x)`` -> (sin x, cos x) in one call of the C library's ``sincos``: one argument
reduction instead of two. glibc computes sincos with the same reduction and polynomials
as its sin and cos, so the values are the same bits as ``math.sin``/``math.cos``
(test/test_model_codegen.py compares the generated kernels with the generic one, which
calls sin and cos, to 1e-12 and checks this function against math.sin/math.cos).

``tanh_`` is ``math.tanh`` with the saturated range answered without the call: for
|x| >= 22 the C library returns +-(1 - tiny), which rounds to +-1.0 exactly; a road load
regularised over a small speed sits there all the time.
"""
from __future__ import annotations

import math

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from gear_dynamics.model.jit import jit_kernel

TANH_SATURATED = 22.0


@intrinsic
def _sincos(typingctx, x):
    if not isinstance(x, types.Float):
        return None
    sig = types.UniTuple(types.float64, 2)(types.float64)

    def codegen(context, builder, signature, args):
        dbl = ir.DoubleType()
        fnty = ir.FunctionType(ir.VoidType(), [dbl, dbl.as_pointer(), dbl.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "sincos")
        ps = cgutils.alloca_once(builder, dbl)
        pc = cgutils.alloca_once(builder, dbl)
        builder.call(fn, [args[0], ps, pc])
        return context.make_tuple(builder, signature.return_type, [builder.load(ps), builder.load(pc)])
    return sig, codegen


@jit_kernel(inline="always")
def sincos(x):
    """(sin x, cos x) of a float."""
    return _sincos(x)


@jit_kernel(inline="always")
def tanh_(x):
    """math.tanh(x), without the call where it is +-1.0 in double precision."""
    if x >= TANH_SATURATED:
        return 1.0
    if x <= -TANH_SATURATED:
        return -1.0
    return math.tanh(x)
