"""Integer addresses as C pointers inside compiled code, for engines bound to a C library.

An engine whose step is a C function (MuJoCo's ``mj_step``, ODE's
``dWorldStep``) passes its C objects to the compiled loop as integer
addresses in its kernel's ``params``; these intrinsics turn them back into
pointers in the generated code, at no cost.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["f64ptr", "i64ptr", "voidptr"]


@intrinsic
def voidptr(typingctx, address):
    """An integer address as ``void *``."""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


def _typed_pointer(element):
    def typer(typingctx, address):
        sig = types.CPointer(element)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(element)))

        return sig, codegen

    return typer


#: An integer address as ``double *``.
f64ptr = intrinsic(_typed_pointer(types.float64))
#: An integer address as ``int64 *``.
i64ptr = intrinsic(_typed_pointer(types.int64))
