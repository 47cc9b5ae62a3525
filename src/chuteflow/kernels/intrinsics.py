"""What the compiled kernel needs from LLVM beyond Numba's language: integer atomics (add,
fetch-add, acquire load), a bit cast, and the compile options of the kernel's functions.

Moved out of :mod:`chuteflow.kernels.compiled` unchanged (issue 14): the physics
(:mod:`chuteflow.kernels.physics`) and the CPU schedule (:mod:`chuteflow.kernels.compiled`) use
them; a GPU backend would bring its own.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.core.options import DefaultOptions
from numba.extending import intrinsic


#: the two entry points (called from Python: their array arguments come from the interpreter)
_ENTRY_OPTS = dict(cache=True, nogil=True, error_model="numpy")
#: everything they call: no NRT reference counting. None of these functions allocates, and with
#: NRT on, Numba increfs and decrefs every array argument of a call it cannot prune (one atomic
#: add each): the full rule of one cell took 100 ns for that, against 23 without. ``_nrt`` is a
#: developer option of Numba's; without it the kernel runs with NRT, slower, with the same results
_OPTS = dict(_ENTRY_OPTS, **({"_nrt": False} if hasattr(DefaultOptions, "_nrt") else {}))


def _emit_atomic_add(context, builder, signature, args, ordering):
    """LLVM ``atomicrmw add`` on ``arr[idx]`` (1-D int64, no bounds check); returns the old value."""
    aryty, idxty, valty = signature.args
    ary = context.make_array(aryty)(context, builder, args[0])
    i = context.cast(builder, args[1], idxty, types.intp)
    v = context.cast(builder, args[2], valty, types.int64)
    ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [i], wraparound=False)
    return builder.atomic_rmw("add", ptr, v, ordering)


def _is_int64_vector(ty) -> bool:
    """Typing check of the atomic intrinsics: they take 1-D int64 arrays only."""
    return isinstance(ty, types.Array) and ty.ndim == 1 and ty.dtype == types.int64


@intrinsic
def _atomic_add(typingctx, arr, idx, val):
    """``arr[idx] += val`` as one atomic integer add (1-D int64 array, no bounds check)."""
    if not _is_int64_vector(arr):
        return None
    sig = types.void(arr, idx, val)

    def codegen(context, builder, signature, args):
        _emit_atomic_add(context, builder, signature, args, "monotonic")
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _fetch_add(typingctx, arr, idx, val):
    """Atomically ``old = arr[idx]; arr[idx] += val``; returns ``old`` (sequentially consistent)."""
    if not _is_int64_vector(arr):
        return None
    sig = types.int64(arr, idx, val)

    def codegen(context, builder, signature, args):
        return _emit_atomic_add(context, builder, signature, args, "seq_cst")

    return sig, codegen


@intrinsic
def _load_acquire(typingctx, arr, idx):
    """``arr[idx]`` as an atomic load with acquire ordering (for spin waits)."""
    if not _is_int64_vector(arr):
        return None
    sig = types.int64(arr, idx)

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        i = context.cast(builder, args[1], idxty, types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [i], wraparound=False)
        return builder.load_atomic(ptr, "acquire", 8)

    return sig, codegen


@intrinsic
def _as_f64(typingctx, x):
    """The float64 whose bits are the uint64 ``x``."""
    if x != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], context.get_value_type(types.float64))

    return types.float64(x), codegen

