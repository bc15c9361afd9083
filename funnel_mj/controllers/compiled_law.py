"""The compiled control-law protocol: a user law the compiled loop calls at full speed.

A compiled law is a :class:`CompiledLaw` subclass whose ``compiled_step`` is a numba ``@cfunc``
with the fixed C signature :data:`STEP_SIGNATURE`::

    int64 step(float64 t, float64 dt, int64 n,
               const float64 *y, const float64 *r, const float64 *sat,
               const float64 *p, float64 *x, float64 *u)

called once per control sample with

* ``t`` — time since the start of the run [s]; ``dt`` — the control period [s]; ``n`` — channels;
* ``y`` — the measurement through the scenario's sensors: arm ``[pos_1..pos_n, vel_1..vel_n]``
  (motor side, link units, [rad], [rad/s]); two-mass servo ``[Ω_M, Δφ, Ω_A]`` ([rad/s], [rad],
  [rad/s]; n = 1); acc92 benchmark ``[x1, x2, v1, v2, a2]`` ([m], [m/s], a2 [m/s²]; n = 1);
* ``r`` — the reference: arm ``[pos_1..pos_n, vel_1..vel_n]``; two-mass ``[Ω_A*]``; acc92
  ``[x2*, ẋ2*, ẍ2*]``;
* ``sat`` — 1.0 for each channel the previous sample clipped at the limit, else 0.0;
* ``p`` — the law's parameters (``self.params``, 1-D, read only);
* ``x`` — the law's state (one row of ``self.state``), read and written in place;
* ``u`` — the n commands to write: motor currents [A] (arm), the motor torque [N·m] (servo) or
  the force on mass 1 [N] (acc92).

It returns 0, or a nonzero code that stops the run with a one-line error naming the code and t.
The state row is laid out by name (:func:`state_fields`); a law declares trace signals of its own
in ``outputs`` (signal name → slice of the state row, which the step writes), and the engine copies
each slice into that signal's trace row after every step.
The engine does everything else as for the packaged laws: sensors, the current/torque limit,
``ctrl``, traces, zero-order hold. The step is called by address, so the engine is not
recompiled per law; ``@cfunc(STEP_SIGNATURE, cache=True)`` keeps the law's own compile on disk.

The same machine code also runs outside the engine's kernel (as a Python law, sweeps): the base
class's :meth:`CompiledLaw.step` packs the batch and calls ``compiled_step`` once per simulation
row from a compiled loop, so every path gives the same numbers bit for bit. The subclass keeps
parameters and state in numpy: ``__init__(n_channels, dt, *, anti_windup, **params)`` sets
``self.params``; ``reset(nsim, u0)`` sets ``self.state`` (nsim, n_state). Example:
``docs/my_pid_compiled.py``.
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
#: the acc92 plant's measured and reference signals, in y's and r's order (module docstring)
ACC92_Y, ACC92_R = ("x1", "x2", "v1", "v2", "a2"), ("x2", "v2", "a2")
STEP_SIGNATURE = types.int64(types.float64, types.float64, types.int64, _P, _P, _P, _P, _P, _P)
"""The C signature of ``compiled_step`` (see the module docstring)."""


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
    """Base class of a user law written to the compiled protocol (module docstring).

    Subclasses set the class attribute ``compiled_step`` (a ``@cfunc(STEP_SIGNATURE)``), and
    ``self.params`` (1-D float64) in ``__init__`` and ``self.state`` ((nsim, n_state) float64)
    in ``reset``.
    """

    compiled_step: ClassVar[Any] = None
    params: FloatArray
    state: FloatArray
    #: trace signal → slice of the state row the step writes (see the module docstring)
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
        else:  # the two-mass servo
            y = _stack(meas, ("omega_m", "twist", "omega_a"), nsim)
            r = _stack(ref, ("omega_a",), nsim)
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
