"""The compiled control-law protocol: a law whose step the compiled loop calls by address.

A :class:`CompiledLaw` keeps its parameters (``params``, 1-D) and state (``state``, a row per
simulation) in numpy; its ``compiled_step`` is a numba ``@cfunc`` of :data:`STEP_SIGNATURE`,
``step(t, dt, n, y, r, sat, p, x, u) -> 0 | code``. The same machine code runs in the engine's
loop and, through :meth:`CompiledLaw.step`, from Python, so both agree bit for bit. What ``y``,
``r`` and ``u`` hold per plant, and an example: ``docs/howto/controller.md``.
"""

from __future__ import annotations

import inspect
from typing import Any, ClassVar

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core.ccallback import CFunc
from numba.extending import intrinsic

from ..errors import FunnelMjError
from .base import BoolArray, ControlLaw, FloatArray, Signals

_P = types.CPointer(types.float64)
#: the acc92 plant's measured and reference signals, in y's and r's order
ACC92_Y, ACC92_R = ("x1", "x2", "v1", "v2", "a2"), ("x2", "v2", "a2")
STEP_SIGNATURE = types.int64(types.float64, types.float64, types.int64, _P, _P, _P, _P, _P, _P)
"""The C signature of ``compiled_step``: (t, dt, n, y, r, sat, p, x, u) -> int64."""


def state_fields(**widths: int) -> dict[str, slice]:
    """Consecutive named slices of a state row, in the order given (``x[f["name"]]``)."""
    out, o = {}, 0
    for name, w in widths.items():
        out[name] = slice(o, o + int(w))
        o += int(w)
    return out


def _call_law(
    typingctx: Any, fn: Any, t: Any, dt: Any, n: Any, y: Any, r: Any, s: Any, p: Any, x: Any,
    u: Any,
) -> Any:  # fmt: skip
    """Call the law step at address ``fn`` (int64) with ``t``, ``dt``, ``n`` and six pointers
    given as int64 addresses; returns its int64 code."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        f64, i64, p = ir.DoubleType(), ir.IntType(64), ir.DoubleType().as_pointer()
        fty = ir.FunctionType(i64, [f64, f64, i64, *[p] * 6])
        f = builder.inttoptr(args[0], fty.as_pointer())
        return builder.call(f, [*args[1:4], *[builder.inttoptr(a, p) for a in args[4:]]])

    sig = types.int64(types.int64, types.float64, types.float64, types.int64, *[types.int64] * 6)
    return sig, codegen


call_law: Any = intrinsic(_call_law)


@njit(cache=True)
def _rows(fn: int, t: float, dt: float, Y: Any, R: Any, S: Any, p: Any, X: Any, U: Any) -> Any:
    """``compiled_step`` for every simulation row; returns (first nonzero code, its row)."""
    n = U.shape[1]
    for i in range(U.shape[0]):
        code = call_law(
            fn, t, dt, n, Y[i].ctypes.data, R[i].ctypes.data, S[i].ctypes.data, p.ctypes.data,
            X[i].ctypes.data, U[i].ctypes.data,
        )  # fmt: skip
        if code != 0:
            return code, i
    return 0, -1


def _stack(d: Signals, keys: tuple[str, ...], nsim: int) -> FloatArray:
    """The signals ``keys`` side by side in a fresh C-order (nsim, width) array (rows are
    passed by address); a (1, k) signal is shared by every row."""
    arrs = [np.asarray(d[k], dtype=np.float64) for k in keys]
    widths = [a.shape[-1] if a.ndim else 1 for a in arrs]
    out = np.empty((nsim, sum(widths)))
    o = 0
    for a, w in zip(arrs, widths, strict=True):
        out[:, o : o + w] = a
        o += w
    return out


def _ok(a: Any, ndim: int) -> bool:
    """``a`` is a C-contiguous float64 array of ``ndim`` dimensions (passed by address)."""
    return (
        isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == ndim
        and a.flags.c_contiguous
    )  # fmt: skip


class CompiledLaw(ControlLaw):
    """Base class of a law written to the compiled protocol (docs/howto/controller.md).

    Subclasses set the class attribute ``compiled_step`` (a ``@cfunc(STEP_SIGNATURE)``), and
    ``self.params`` (1-D float64) in ``__init__`` and ``self.state`` ((nsim, n_state) float64)
    in ``reset``.
    """

    compiled_step: ClassVar[Any] = None
    params: FloatArray
    state: FloatArray
    #: trace signal → slice of the state row the step writes (:func:`state_fields`)
    outputs: dict[str, slice] = {}  # noqa: RUF012 (read only; a law sets its own)

    def step(
        self, t: float, meas: Signals, ref: Signals, saturated: BoolArray | None = None
    ) -> FloatArray:
        """One control sample of every simulation row through ``compiled_step``."""
        nsim, n = self.nsim, self.n_channels
        if not (_ok(self.params, 1) and _ok(self.state, 2) and self.state.shape[0] == nsim):
            self.check()  # raises the one-line error
        if "pos" in meas:  # the arm
            y, r = _stack(meas, ("pos", "vel"), nsim), _stack(ref, ("pos", "vel"), nsim)
        elif "x1" in meas:  # the acc92 plant
            y, r = _stack(meas, ACC92_Y, nsim), _stack(ref, ACC92_R, nsim)
        elif "omega_m" in meas:  # the two-mass servo
            y = _stack(meas, ("omega_m", "twist", "omega_a"), nsim)
            r = _stack(ref, ("omega_a",), nsim)
        else:  # another plant kind: its signals in the order its measure and reference give them
            y, r = _stack(meas, tuple(meas), nsim), _stack(ref, tuple(ref), nsim)
        s = np.zeros((nsim, n))
        if saturated is not None:
            s[:] = saturated
        u = np.zeros((nsim, n))
        fn = self.compiled_step.address
        code, i = _rows(fn, float(t), self.dt, y, r, s, self.params, self.state, u)
        if code != 0:
            raise self.step_failed(int(code), float(t), int(i))
        return u

    def leave(self, tr: Any) -> None:
        """After a run whose traces are ``tr`` and whose last state the engine has written to
        ``state``: nothing to do for a law of this protocol; a packaged law's compiled twin
        (:mod:`.twins`) leaves its numpy law as that class would be."""

    def failed(self, code: int, t: float, u: FloatArray) -> FunnelMjError:
        """The error for the step's nonzero return ``code`` at ``t`` [s] (``u``: the command it
        wrote, (1, n)); a twin raises its numpy law's own."""
        return self.step_failed(code, t)

    def step_failed(self, code: int, t: float, sim: int = 0) -> FunnelMjError:
        """The one-line error for a nonzero return ``code`` of ``compiled_step`` at ``t``."""
        name = type(self).__name__
        return FunnelMjError(
            f"{name}.compiled_step returned {code} at t = {t:.6g} s (simulation {sim}); "
            "0 means success"
        )

    def check(self) -> None:
        """Check what the engine relies on: the step's signature, params and state arrays.

        Raises:
            FunnelMjError: one line naming what is wrong and what is allowed.
        """
        name = type(self).__name__
        f = inspect.getattr_static(self, "compiled_step", None)  # a function, not its method
        sig = getattr(f, "_sig", None)  # numba's CFunc keeps its signature there (no public name)
        if not isinstance(f, CFunc) or sig != STEP_SIGNATURE:
            got = f"a cfunc {sig}" if isinstance(f, CFunc) else type(f).__name__
            raise FunnelMjError(
                f"{name}.compiled_step = {got}: expected a numba @cfunc(STEP_SIGNATURE) from "
                f"funnel_mj.controllers.compiled_law, i.e. {STEP_SIGNATURE}"
            )
        for key, ndim in (("params", 1), ("state", 2)):
            a = getattr(self, key, None)
            if not _ok(a, ndim) or (ndim == 2 and a.shape[0] != self.nsim):  # type: ignore[union-attr]
                want = "1-D" if ndim == 1 else f"({self.nsim}, n_state)"
                raise FunnelMjError(
                    f"{name}.{key}: expected a C-contiguous {want} float64 numpy array, got "
                    f"{type(a).__name__} {getattr(a, 'dtype', '')} {getattr(a, 'shape', '')}"
                )
