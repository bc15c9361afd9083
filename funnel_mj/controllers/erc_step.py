"""Error Reference Control (:class:`~.laws.FunnelLaw` with an :class:`~.erc.ErcController`) as a
compiled-protocol step (:mod:`.compiled_law`) on the axis plants and the two-mass servo.

:class:`CompiledERC` runs the auxiliary output, the restarts of e*, ERC
(:func:`~.kernels.erc_output`), the PI extension and active damping in the classes' order, so the
traces are the classes' bit for bit; ``exp(−τ/T_exp)`` and κ̄(τ), κ̲(τ) use numpy's float64 ``exp``
loop called by address, as :class:`~.funnel_step.CompiledFC` does.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np
from numba import carray, cfunc, njit

from .._ccall import f64_ptr, ufunc_loop
from ..errors import FunnelMjError
from .base import ControlLaw, FloatArray
from .compiled_law import STEP_SIGNATURE, CompiledLaw
from .erc import ErcController
from .funnel import ViolationLog
from .funnel_step import _v, aux_error, aux_params, blocks_why_not, pi_command
from .kernels import erc_output
from .laws import FunnelLaw
from .pi import PIExtension
from .rules import RESTART_TOL, tube_margin

# parameters: header, then the 7 per-channel blocks of ErcController.channel_params (n each),
# T_I (n), K_P, K_D (n² each), the restarts' thresholds t_r − tol and times t_r (nr each)
(_EXP, _EXPD, _SERVO, _PI, _AW, _DAMP, _FLOOR, _AMAX, _DTPI, _NR) = range(10)
(_K1, _K2, _K3, _CREF, _KDAMP, _DGR, _AU, _TU, _AL, _TL) = range(10, 20)
_HEAD = 20
_CODE_NOT_FINITE = 1


class ErcParams(NamedTuple):
    """Offsets of the parameter blocks (:func:`param_offsets`)."""

    chan: int
    ti: int
    kp: int
    kd: int
    thr: int
    rt: int
    end: int


@njit(cache=True)
def param_offsets(n: int, nr: int) -> ErcParams:
    """The parameter vector's layout for ``n`` channels and ``nr`` restarts."""
    ti = _HEAD + 7 * n
    kp = ti + n
    thr = kp + 2 * n * n
    return ErcParams(_HEAD, ti, kp, kp + n * n, thr, thr + nr, thr + 2 * nr)


class ErcRow(NamedTuple):
    """Offsets in the state row (:func:`row_offsets`): the traced signals, state, then work."""

    err: int  # funnel/error, error_reference, boundary_upper, boundary_lower, gain, psi
    es: int
    bu: int
    bl: int
    gain: int
    psi: int
    uf: int  # input/u_funnel, input/u_pi
    upi: int
    e0: int  # state: e(0), the derivative filter, the PI integral (n each), time origin,
    filt: int  # restarts done, e(0) pending
    integral: int
    t0: int
    done: int
    pending: int
    prod: int  # work: products (n), exp's values (n + 2), κ̄, κ̲ per channel (n each),
    ee: int  # exp's argument block (5), the damping torque (1)
    ku: int
    kl: int
    blk: int
    ud: int
    end: int


@njit(cache=True)
def row_offsets(n: int) -> ErcRow:
    """The state row's layout for ``n`` channels: the one definition of the step, of the traced
    outputs and of ``leave``."""
    t0 = 11 * n
    ee = t0 + 3 + n
    blk = ee + n + 2 + 2 * n
    return ErcRow(
        0, n, 2 * n, 3 * n, 4 * n, 5 * n, 6 * n, 7 * n, 8 * n, 9 * n, 10 * n, t0, t0 + 1,
        t0 + 2, t0 + 3, ee, ee + n + 2, ee + 2 * n + 2, blk, blk + 5, blk + 6,
    )  # fmt: skip


_TRACED = {  # trace signal → (its ErcRow field, the next field)
    "funnel/error": ("err", "es"), "funnel/error_reference": ("es", "bu"),
    "funnel/boundary_upper": ("bu", "bl"), "funnel/boundary_lower": ("bl", "gain"),
    "funnel/gain": ("gain", "psi"), "funnel/psi": ("psi", "uf"),
    "input/u_funnel": ("uf", "upi"), "input/u_pi": ("upi", "e0"),
}  # fmt: skip


@njit(cache=True, inline="always")
def _c(a: int, off: int, w: int) -> Any:
    """The same as a (w,) array."""
    return carray(f64_ptr(a + 8 * off), (w,))


def _erc_step(t, dt, n, y, r, sat, p, x, u):
    """One ERC sample (module docstring): auxiliary output → restarts → e finite? → exp(−τ/T_exp),
    κ̄, κ̲ (exp by address) → ERC → PI → (+ damping); 1: e not finite."""
    nr = int(carray(p, (_HEAD,))[_NR])
    q = param_offsets(n, nr)
    o = row_offsets(n)
    P = carray(p, (q.end,))
    X = carray(x, (o.end,))
    U = carray(u, (n,))
    pa, xa = P.ctypes.data, X.ctypes.data
    c0 = int(X[o.done])  # FunnelLaw.step's restarts (rules.restarts_done: t ≥ t_r − tol)
    c = c0
    while c < nr and P[q.thr + c] <= t:
        c += 1
    if c > c0:  # ErcController.restart(t_r): e(0) from this sample
        X[o.done] = c
        X[o.t0] = P[q.rt + c - 1]
        X[o.pending] = 1.0
    E = _v(xa, o.err, n)
    servo = P[_SERVO] != 0.0
    kp = carray(f64_ptr(pa + 8 * q.kp), (n, n))
    kd = carray(f64_ptr(pa + 8 * q.kd), (n, n))
    aux_error(servo, P[_K1 : _CREF + 1], n, y, r, kp, kd, _v(xa, o.prod, n), E)
    for i in range(n):
        if not math.isfinite(X[o.err + i]):
            return _CODE_NOT_FINITE
    tau = t - X[o.t0]  # exp(−τ/T_exp) per channel, then κ̄(τ), κ̲(τ) (Decay.value)
    ch = q.chan
    for i in range(n):
        X[o.ee + i] = -tau / P[ch + i]
    X[o.ee + n], X[o.ee + n + 1] = -tau / P[_TU], -tau / P[_TL]
    A, a0 = P[_EXP : _EXPD + 1].view(np.int64), xa + 8 * o.ee
    ufunc_loop(A[0], A[1], X[o.blk : o.blk + 5].view(np.int64), a0, a0, n + 2)
    ku, kl = P[_AU] * X[o.ee + n], P[_AL] * X[o.ee + n + 1]
    for i in range(n):
        X[o.ku + i], X[o.kl + i] = ku, kl
    UF = _v(xa, o.uf, n)
    erc_output(
        0, _c(pa, ch, n), _c(pa, ch + n, n), _c(pa, ch + 2 * n, n), _c(pa, ch + 3 * n, n),
        _c(pa, ch + 4 * n, n), _c(pa, ch + 5 * n, n), _c(pa, ch + 6 * n, n), P[_FLOOR],
        P[_AMAX], X[o.pending] != 0.0, _v(xa, o.ee, n), _v(xa, o.ku, n), _v(xa, o.kl, n), E,
        _v(xa, o.e0, n), _v(xa, o.filt, n), _v(xa, o.es, n), _v(xa, o.bu, n), _v(xa, o.bl, n),
        _v(xa, o.gain, n), _v(xa, o.psi, n), UF,
    )  # fmt: skip
    X[o.pending] = 0.0
    damp = (P[_DAMP] if servo else 0.0, P[_KDAMP], P[_DGR])
    pi_command(
        (P[_PI], P[_AW], P[_DTPI]), _c(pa, q.ti, n), n, sat, UF, _v(xa, o.integral, n),
        _v(xa, o.upi, n), U, damp, y, _v(xa, o.ud, 1),
    )  # fmt: skip
    return 0


def why_not(law: FunnelLaw, plant: str) -> str | None:
    """Why the ERC ``law`` has no compiled step on ``plant`` ("axis" or "servo"), or None."""
    if type(law.core) is not ErcController:
        name = type(law.core).__name__
        return f"funnel core {name} (FunnelController, ErcController are compiled)"
    return blocks_why_not(law, plant)


@functools.cache
def _compiled_step() -> Any:
    """:func:`_erc_step` compiled (or loaded from numba's cache) where an ERC runs first."""
    return cfunc(STEP_SIGNATURE, cache=True)(_erc_step)


class CompiledERC(CompiledLaw):
    """A :class:`~.laws.FunnelLaw` with an ERC core (:func:`why_not` is None) as a
    compiled-protocol law.

    Args:
        law: the numpy law; its parameters and its state are read once.
        exp_loop: the address of numpy's float64 ``exp`` loop and its data argument.
        plant: "axis" (robot auxiliary output) or "servo" (two-mass auxiliary output).
    """

    def __init__(self, law: FunnelLaw, exp_loop: tuple[int, int], plant: str) -> None:
        ControlLaw.__init__(self, law.n_channels, law.dt)
        CompiledERC.compiled_step = _compiled_step()
        core = law.core
        assert isinstance(core, ErcController)
        n, pi, damp = law.n_channels, law.pi, law.damping
        ku, kl = core.decays()
        head = np.zeros(_HEAD)
        head[_EXP : _EXPD + 1] = np.array(exp_loop, dtype=np.int64).view(np.float64)
        head[[_SERVO, _PI, _AW, _DAMP, _FLOOR, _AMAX, _DTPI, _NR]] = (
            plant == "servo", pi is not None, pi is not None and pi.params.anti_windup,
            damp is not None, core.params.floor_fraction, core.params.alpha_max,
            pi.dt if pi is not None else 0.0, law.restart_times.size,
        )  # fmt: skip
        head[[_AU, _TU, _AL, _TL]] = ku.amplitude, ku.time_constant, kl.amplitude, kl.time_constant
        k, d, kp, kd = aux_params(law)
        head[[_K1, _K2, _K3, _CREF]] = k
        head[[_KDAMP, _DGR]] = d
        rt = law.restart_times
        blocks: list[Any] = [
            head, *core.channel_params(), pi._t_i if isinstance(pi, PIExtension) else np.ones(n),
            kp, kd, rt - RESTART_TOL, rt,
        ]  # fmt: skip
        self.params = np.concatenate([np.asarray(v, dtype=np.float64).reshape(-1) for v in blocks])
        o = row_offsets(n)
        self.outputs = {k: slice(getattr(o, a), getattr(o, z)) for k, (a, z) in _TRACED.items()}
        self._law, self._o = law, o
        self.nsim = 1
        x = np.zeros((1, o.end))
        x[0, o.e0 : o.e0 + n], x[0, o.filt : o.filt + n] = core.e0[0], core._filt[0]
        if pi is not None:
            x[0, o.integral : o.integral + n] = pi.integral[0]
        x[0, [o.t0, o.done, o.pending]] = core.t_start[0, 0], law._next_restart, core._pending
        self.state = x

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh state rows: e(0) from the first sample, no restart done."""
        self.nsim = int(nsim)
        self.state = np.zeros((self.nsim, self._o.end))
        self.state[:, self._o.pending] = 1.0

    def leave(self, tr: Any) -> None:
        """Leave the numpy law as its class is after the run whose traces are ``tr``: the tube
        violations (recomputed with the controller's margin), the PI integral, the restarts done
        and their time origin, e(0) and the derivative filter."""
        law, o, x = self._law, self._o, self.state[0]
        core, n = law.core, law.n_channels
        assert isinstance(core, ErcController)
        if len(tr):
            e = tr["funnel/error"]
            margin = tube_margin(e, tr["funnel/boundary_upper"], tr["funnel/boundary_lower"])
            core.violations = ViolationLog.from_margins(tr.time, margin)
        if law.pi is not None:
            law.pi.integral = x[o.integral : o.integral + n][None].copy()
        law._next_restart = int(x[o.done])
        core.t_start[:] = x[o.t0]
        core.e0 = x[o.e0 : o.e0 + n][None].copy()
        core._filt = x[o.filt : o.filt + n][None].copy()
        core._pending = bool(x[o.pending])

    def failed(self, code: int, t: float, u: FloatArray) -> FunnelMjError:
        """ErcController.step's error for the sample that returned ``code`` at ``t`` [s]."""
        err = self.state[:, self._o.err : self._o.err + self.n_channels].copy()
        return FunnelMjError(f"erc error at t = {t:.6g} s is not finite: {err!r}")
