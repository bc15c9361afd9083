"""Calls of C functions by address from numba code (MuJoCo's and numpy's, read at run time).

Addresses are int64; the engine's :mod:`funnel_mj.engine._native` finds and checks them.
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


def _ptr(builder: Any, value: Any) -> Any:
    return builder.inttoptr(value, ir.IntType(8).as_pointer())


def _call2(typingctx: Any, fn: Any, a: Any, b: Any) -> Any:
    """Call ``void fn(void *a, void *b)`` at address ``fn`` (all int64)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        p = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [p, p]).as_pointer())
        builder.call(f, [_ptr(builder, args[1]), _ptr(builder, args[2])])
        return context.get_dummy_value()

    return types.void(types.int64, types.int64, types.int64), codegen


def _call4(typingctx: Any, fn: Any, a: Any, b: Any, c: Any, e: Any) -> Any:
    """Call ``void fn(void *a, void *b, void *c, void *e)`` at address ``fn`` (all int64)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        p = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [p] * 4).as_pointer())
        builder.call(f, [_ptr(builder, x) for x in args[1:]])
        return context.get_dummy_value()

    return types.void(*[types.int64] * 5), codegen


def _f64_ptr(typingctx: Any, addr: Any) -> Any:
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


call2: Any = intrinsic(_call2)
call4: Any = intrinsic(_call4)
#: an int64 address as a float64 pointer (for ``numba.carray``)
f64_ptr: Any = intrinsic(_f64_ptr)


@njit(cache=True, inline="always")
def ufunc_loop_at(loop: int, data: int, blk: Any, off: int, src: int, dst: int, n: int) -> None:
    """numpy's float64 unary ufunc inner loop at address ``loop`` (with its ``data`` argument) on
    the ``n`` contiguous float64 at address ``src``, into ``dst`` (may be ``src``): what the ufunc
    gives, bit for bit. ``blk[off:off + 5]``: int64 scratch for the loop's args, dims and steps."""
    blk[off], blk[off + 1], blk[off + 2], blk[off + 3], blk[off + 4] = src, dst, n, 8, 8
    b = blk.ctypes.data + 8 * off
    call4(loop, b, b + 16, b + 24, data)


@njit(cache=True, inline="always")
def ufunc_loop(loop: int, data: int, blk: Any, src: int, dst: int, n: int) -> None:
    """:func:`ufunc_loop_at` with the scratch ``blk[0:5]``."""
    ufunc_loop_at(loop, data, blk, 0, src, dst, n)
