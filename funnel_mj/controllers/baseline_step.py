"""The P-PI cascade, the PID and the LQ+I regulator as compiled steps (:mod:`.compiled_law`).

:func:`twin` builds a compiled-protocol law from a :class:`~.baselines.PPICascade`,
:class:`~.baselines.PID` or :class:`~.lqi.LQIController`: its step calls the row kernels of
:mod:`.kernels` that the class's batch step calls, in the same order, so the engine's traces are
the class's bit for bit. Each step is compiled (or loaded from numba's cache) when a run first
needs it. The state row starts with the law's integral, which the twin's ``leave`` hands back to
the class after a run; a command that is not finite returns :data:`CODE_NOT_FINITE`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import carray, cfunc, njit

from .._ccall import f64_ptr
from ..errors import FunnelMjError
from ._common import not_finite
from .base import ControlLaw, FloatArray
from .baselines import PID, PPICascade
from .compiled_law import STEP_SIGNATURE, CompiledLaw
from .kernels import integrate, integrate_all, lqi_output, pid_output, ppi_output
from .lqi import LQIController

CODE_NOT_FINITE = 2


def _ppi(t, dt, n, y, r, sat, p, x, u):
    """P-PI: p = [kp, Ts, anti-windup, ks·|i| (n)], x = [∫e (n), e_q (n), e (n)]."""
    P, X = carray(p, (3 + n,)), carray(x, (3, n))
    Y, R, S, U = carray(y, (2, n)), carray(r, (2, n)), carray(sat, (1, n)), carray(u, (1, n))
    i_, e = X[0:1], X[2:3]
    if not ppi_output(0, P[0], P[1], P[3:], R[0:1], R[1:2], Y[0:1], Y[1:2], i_, X[1:2], e, U):
        return CODE_NOT_FINITE
    integrate(0, dt, P[2] != 0.0, U, e, S, i_)
    return 0


def _pid(t, dt, n, y, r, sat, p, x, u):
    """PID: p = [anti-windup, use kd, kp, ki, kd (n each)], x = [∫e (n), bias (n), e (n)]."""
    P, X = carray(p, (2 + 3 * n,)), carray(x, (3, n))
    Y, R, S, U = carray(y, (2, n)), carray(r, (2, n)), carray(sat, (1, n)), carray(u, (1, n))
    i_, e = X[0:1], X[2:3]
    kp, ki, kd = P[2 : 2 + n], P[2 + n : 2 + 2 * n], P[2 + 2 * n :]
    use_kd = P[1] != 0.0
    if not pid_output(0, kp, ki, kd, use_kd, X[1:2], R[0:1], R[1:2], Y[0:1], Y[1:2], i_, e, U):
        return CODE_NOT_FINITE
    integrate(0, dt, P[0] != 0.0, U, e, S, i_)
    return 0


@njit(cache=True, inline="always")
def _at(addr: int, offset: int, rows: int, cols: int) -> Any:
    """The (rows, cols) float64 block at ``offset`` values past address ``addr`` (a view with
    no reference count: a slice-and-reshape would cost a C call per view)."""
    return carray(f64_ptr(addr + 8 * offset), (rows, cols))


def _lqi(t, dt, n, y, r, sat, p, x, u):
    """LQ+I, m = n inputs, k states: p = [anti-windup, k, C, N_u, K_x, N_x, K_i] (row-major),
    x = [z, e, u_ss, push (m each), x − N_x·r (k), scratch (max(k, m))]."""
    P = carray(p, (2,))
    k, pa, xa = int(P[1]), P.ctypes.data, carray(x, (1,)).ctypes.data
    nu = 2 + n * k
    kx = nu + n * n
    nx = kx + n * k
    ki = nx + k * n
    z, e, push = _at(xa, 0, 1, n), _at(xa, n, 1, n), _at(xa, 3 * n, 1, n)
    Y, R, S, U = carray(y, (1, k)), carray(r, (1, n)), carray(sat, (1, n)), carray(u, (1, n))
    ok = lqi_output(
        0, _at(pa, 2, n, k), _at(pa, nu, n, n), _at(pa, kx, n, k), _at(pa, nx, k, n),
        _at(pa, ki, n, n), Y, R, z, e, _at(xa, 2 * n, 1, n), U, push, _at(xa, 4 * n, 1, k),
        _at(xa, 4 * n + k, 1, max(k, n)),
    )  # fmt: skip
    if not ok:
        return CODE_NOT_FINITE
    integrate_all(0, dt, P[0] != 0.0, U, push, S, z, e)
    return 0


_STEPS: dict[type, Callable[..., int]] = {PPICascade: _ppi, PID: _pid, LQIController: _lqi}


class _Twin(CompiledLaw):
    """A baseline law's compiled step with its parameters and row-0 state (module docstring)."""

    def __init__(self, law: ControlLaw, params: list[Any], row: list[Any]) -> None:
        ControlLaw.__init__(self, law.n_channels, law.dt)
        self.params = np.concatenate([np.asarray(v, np.float64).reshape(-1) for v in params])
        self._row = np.concatenate([np.asarray(v, np.float64).reshape(-1) for v in row])
        self._law = law
        self.reset()

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Every simulation row starts from the state the law had when the twin was built."""
        self.nsim = int(nsim)
        self.state = np.tile(self._row, (self.nsim, 1))

    def leave(self, tr: Any) -> None:
        """Hand the integral the run ended with back to the numpy law."""
        self._law.integral = self.state[:, : self.n_channels].copy()  # type: ignore[attr-defined]

    def failed(self, code: int, t: float, u: FloatArray) -> FunnelMjError:
        """The numpy law's error for the command ``u`` that is not finite at ``t`` [s]."""
        return not_finite(self._law, t, u)


@functools.cache
def _twin_class(kind: type) -> type[_Twin]:
    """The twin class of law class ``kind``: its step compiled (or loaded from numba's cache)."""
    step = cfunc(STEP_SIGNATURE, cache=True)(_STEPS[kind])
    return type(f"Compiled{kind.__name__}", (_Twin,), {"compiled_step": step})


def why_not(law: ControlLaw) -> str | None:
    """Why the P-PI, PID or LQ+I ``law`` has no compiled twin, or None."""
    if not isinstance(law, LQIController):
        return None
    if law.k_x.shape != (1, 3):  # the servo's measurement: [Ω_M, Δφ, Ω_A], one input
        return "an LQ+I law other than the two-mass servo's (3 states, 1 input)"
    p = law.params
    if p.state_keys != ("omega_m", "twist", "omega_a") or p.output_key != "omega_a":
        return f"LQ+I state keys {p.state_keys} / output {p.output_key!r}"
    return None


def twin(law: ControlLaw, exp: tuple[int, int] = (0, 0)) -> CompiledLaw:
    """The compiled-protocol twin of ``law`` (:func:`why_not` is None; simulation row 0 of its
    state); ``exp`` is unused (the builders' signature, :mod:`.twins`)."""
    n = law.n_channels
    if isinstance(law, PPICascade):
        pp = law.params
        prm = [pp.kp, pp.ts, pp.anti_windup, law._gain]
        return _twin_class(PPICascade)(law, prm, [law.integral[0], np.zeros(2 * n)])
    if isinstance(law, PID):
        prm = [law.params.anti_windup, np.any(law._kd > 0), law._kp, law._ki, law._kd]
        return _twin_class(PID)(law, prm, [law.integral[0], law._bias[0], np.zeros(n)])
    assert isinstance(law, LQIController)
    p, k = law.params, law.k_x.shape[1]
    prm = [p.anti_windup, k, law._c, law._n_u, law.k_x, law._n_x, law.k_i]
    return _twin_class(LQIController)(law, prm, [law.integral[0], np.zeros(3 * n + k + max(k, n))])
