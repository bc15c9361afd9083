"""The funnel controller (:class:`~.laws.FunnelLaw` with a :class:`~.funnel.FunnelController`)
as a compiled-protocol step (:mod:`.compiled_law`) on the axis plants and the two-mass servo.

:class:`CompiledFC` runs the robot auxiliary output (arm, slide: y = [pos, vel]) or the two-mass
auxiliary output (+ active damping; y = [Ω_M, Δφ, Ω_A]), the FC (MIMO/SISO, restarts at the
reference steps, a re-chosen ∂F0), the saturation-aware FC's widening and the PI extension
(anti-windup) with the row kernels of :mod:`.funnel_kernels`, in the classes' order, so the
traces are the classes' bit for bit. The boundary's ``exp`` is numpy's float64 loop called by
address on ``-(t − t_start)/T_E``.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np
from numba import carray, cfunc, njit

from .._ccall import f64_ptr, ufunc_loop
from ..errors import FunnelMjError
from .auxiliary import ActiveDamping, RobotAuxOutput, TwoMassAuxOutput
from .base import ControlLaw, FloatArray
from .boundaries import ExponentialBoundary
from .compiled_law import STEP_SIGNATURE, CompiledLaw
from .funnel import FunnelController, ViolationLog
from .funnel_kernels import (
    active_damping,
    fc_norm,
    fc_output,
    pi_output,
    restart_f0,
    robot_aux_error,
    row_sum,
    two_mass_aux_error,
)
from .laws import FunnelLaw
from .pi import PIExtension
from .rules import RESTART_TOL
from .saturation import SNAP_FRACTION, SaturationFunnelController, SaturationFunnelLaw

# parameters: header, then psi, f_inf, T_E (g each), T_I, limit (n each), K_P, K_D (n² each),
# the restarts' thresholds t_r − tol and times t_r (nr each)
(_EXP, _EXPD, _MIMO, _G, _PI, _AW, _FACTOR, _SAT, _SERVO, _DAMP, _FLOOR, _AMAX) = range(12)
(_DTPI, _NR, _K1, _K2, _K3, _CREF, _KDAMP, _DGR, _DECAY, _WGAIN, _SNAP) = range(12, 23)
_HEAD = 23
_CODE_NOT_FINITE = 1


class FcParams(NamedTuple):
    """Offsets of the parameter blocks (:func:`param_offsets`)."""

    psi: int
    finf: int
    te: int
    ti: int
    limit: int
    kp: int
    kd: int
    thr: int
    rt: int
    end: int


@njit(cache=True)
def param_offsets(n: int, g: int, nr: int) -> FcParams:
    """The parameter vector's layout for ``n`` channels, ``g`` gains and ``nr`` restarts."""
    fi = _HEAD + g
    te = fi + g
    ti = te + g
    kp = ti + 2 * n
    thr = kp + 2 * n * n
    return FcParams(_HEAD, fi, te, ti, ti + n, kp, kp + n * n, thr, thr + nr, thr + 2 * nr)


class FcRow(NamedTuple):
    """Offsets in the state row (:func:`row_offsets`): the traced signals, state, then work."""

    err: int  # funnel/error: e per channel (+ ‖e‖ MIMO)
    bu: int  # funnel/boundary_upper, boundary_lower, gain, psi: g each
    bl: int
    gain: int
    psi: int
    uf: int  # input/u_funnel, input/u_pi: n each
    upi: int
    bc: int  # funnel/boundary_customer (g; the saturation-aware FC's ∂F_des)
    f0: int  # state: ∂F0 (g), the PI integral (n), time origin, restarts done, ∂F0 pending
    integral: int
    t0: int
    done: int
    pending: int
    have_prev: int  # widening: a command was set, the largest w, the widened samples,
    max_w: int
    n_widened: int
    f_prev: int  # ∂F_des(t_prev), w, its growth (g each), the previous command, its excess (n)
    w: int
    growth: int
    v_prev: int
    excess: int
    nrm: int  # work: ‖e‖ (g), products (n), the exp argument (g), exp's argument block (5),
    prod: int  # the damping torque (1)
    arg: int
    blk: int
    ud: int
    end: int


@njit(cache=True)
def row_offsets(n: int, g: int, mimo: bool) -> FcRow:
    """The state row's layout for ``n`` channels and ``g`` gains: the one definition of the
    step, of the traced outputs and of ``leave``."""
    bu = n + 1 if mimo else n
    uf = bu + 4 * g
    bc = uf + 2 * n
    f0 = bc + g
    t0 = f0 + g + n
    hp = t0 + 3
    fp = hp + 3
    vp = fp + 3 * g
    nrm = vp + 2 * n
    prod = nrm + g
    arg = prod + n
    blk = arg + g
    return FcRow(
        0, bu, bu + g, bu + 2 * g, bu + 3 * g, uf, uf + n, bc, f0, f0 + g, t0, t0 + 1, t0 + 2,
        hp, hp + 1, hp + 2, fp, fp + g, fp + 2 * g, vp, vp + n, nrm, prod, arg, blk, blk + 5,
        blk + 6,
    )  # fmt: skip


_TRACED = {  # trace signal → (its FcRow field, the next field)
    "funnel/error": ("err", "bu"), "funnel/boundary_upper": ("bu", "bl"),
    "funnel/boundary_lower": ("bl", "gain"), "funnel/gain": ("gain", "psi"),
    "funnel/psi": ("psi", "uf"), "input/u_funnel": ("uf", "upi"), "input/u_pi": ("upi", "bc"),
}  # fmt: skip


@njit(cache=True, inline="always")
def _v(a: int, off: int, w: int) -> Any:
    """The ``w`` float64 at address ``a`` + 8·``off`` as a (1, w) array: a view without a
    reshape call or a reference count."""
    return carray(f64_ptr(a + 8 * off), (1, w))


@njit(cache=True, inline="always")
def aux_error(
    servo: bool, k: Any, n: int, y: Any, r: Any, kp: Any, kd: Any, prod: Any, err: Any
) -> None:
    """The auxiliary output's error into ``err`` (1, n): the two-mass one (``k`` = k1, k2, k3,
    k1·gr + k3; y = [Ω_M, Δφ, Ω_A], r = [Ω_A*]) or the robot one (y, r = [pos, vel])."""
    if servo:
        ya = carray(y, (3,)).ctypes.data
        two_mass_aux_error(
            0, k[0], k[1], k[2], k[3], _v(ya, 0, 1), _v(ya, 1, 1), _v(ya, 2, 1),
            carray(r, (1, 1)), err,
        )  # fmt: skip
    else:
        ya, ra = carray(y, (2 * n,)).ctypes.data, carray(r, (2 * n,)).ctypes.data
        robot_aux_error(
            0, kp, kd, _v(ra, 0, n), _v(ra, n, n), _v(ya, 0, n), _v(ya, n, n), prod, err
        )  # fmt: skip


@njit(cache=True, inline="always")
def pi_command(
    pi: Any,
    ti: Any,
    n: int,
    sat: Any,
    uf: Any,
    integral: Any,
    upi: Any,
    u: Any,
    damp: Any,
    y: Any,
    ud: Any,
) -> None:
    """PIExtension.step of ``uf`` into ``upi`` (``pi`` = on, anti-windup, dt; off: a copy), the
    command ``u`` = u_pi, plus the two-mass active damping when ``damp`` = (on, k_d, gr) is on."""
    if pi[0] != 0.0:
        pi_output(0, pi[2], pi[1] != 0.0, ti, uf, carray(sat, (1, n)), integral, upi)
    else:
        for i in range(n):
            upi[0, i] = uf[0, i]
    for i in range(n):
        u[i] = upi[0, i]
    if damp[0] != 0.0:  # TwoMassPlant's command: u_pi + u_D
        ya = carray(y, (3,)).ctypes.data
        active_damping(0, damp[1], damp[2], _v(ya, 0, 1), _v(ya, 2, 1), ud)
        u[0] = u[0] + ud[0, 0]


def aux_params(law: FunnelLaw) -> tuple[Any, Any, FloatArray, FloatArray]:
    """What :func:`aux_error` and :func:`pi_command` read of ``law``: the two-mass output's
    (k1, k2, k3, k1·gr + k3), the damping's (k_d, gr) (zeros where absent) and the robot output's
    K_P, K_D ((n, n) zeros on the servo)."""
    aux, damp, n = law.aux, law.damping, law.n_channels
    k = (0.0, 0.0, 0.0, 0.0)
    if isinstance(aux, TwoMassAuxOutput):
        k1, k2, k3 = aux.k
        k = (k1, k2, k3, k1 * aux.gr + k3)
    d = (damp.k_d, damp.gr) if damp is not None else (0.0, 0.0)
    kp = aux.k_p if isinstance(aux, RobotAuxOutput) else np.zeros((n, n))
    kd = aux.k_d if isinstance(aux, RobotAuxOutput) else np.zeros((n, n))
    return k, d, kp, kd


@njit(cache=True, inline="always")
def _widen(P: Any, q: FcParams, X: Any, o: FcRow, n: int, g: int, mimo: bool) -> None:
    """SaturationFunnelController.set_command + step's widening (its numpy arithmetic, in its
    order): ∂F_des at ``X[o.bu:]`` becomes ∂F_des + w; ∂F_des goes to ``X[o.bc:]``."""
    x = o.excess
    grows = False
    if X[o.have_prev] != 0.0:  # set_command: the previous command's normalised excess
        for i in range(n):
            li = P[q.limit + i]
            if math.isfinite(li):
                a = abs(X[o.v_prev + i]) - li
                X[x + i] = (a if a >= 0.0 else 0.0) / li  # np.maximum(a, 0.0) / û
            else:
                X[x + i] = 0.0
        if mimo:
            for i in range(n):
                X[x + i] = X[x + i] * X[x + i]
            X[x] = math.sqrt(row_sum(_v(X.ctypes.data, x, n), 0, n))
        for k in range(g):
            grows = grows or X[x + k] > 0.0
    anyw = False
    for k in range(g):
        X[o.growth + k] = P[_WGAIN] * X[o.f_prev + k] * X[x + k] if grows else 0.0
        anyw = anyw or X[o.growth + k] > 0.0 or X[o.w + k] > 0.0
    wmax = -math.inf
    for k in range(g):
        fd = X[o.bu + k]
        if anyw:
            wk = X[o.w + k] * P[_DECAY] + X[o.growth + k]
            X[o.w + k] = 0.0 if (wk < P[_SNAP] * fd and X[o.growth + k] <= 0.0) else wk
        X[o.bc + k] = fd
        X[o.f_prev + k] = fd  # the next sample's ∂F_des(t_prev)
        X[o.bu + k] = fd + X[o.w + k]
        wmax = max(wmax, X[o.w + k])
    X[o.max_w] = max(X[o.max_w], wmax)
    X[o.n_widened] += 1.0 if wmax > 0.0 else 0.0


def _fc_step(t, dt, n, y, r, sat, p, x, u):
    """One FC sample (module docstring): auxiliary output → restarts → ‖e‖ → (re-chosen ∂F0)
    → ∂F (exp by address) → (widening) → gain, u → PI → (+ damping); 1: e not finite."""
    g, nr, mimo = int(p[_G]), int(p[_NR]), p[_MIMO] != 0.0
    q = param_offsets(n, g, nr)
    o = row_offsets(n, g, mimo)
    P = carray(p, (q.end,))
    X = carray(x, (o.end,))
    U = carray(u, (n,))
    pa, xa = P.ctypes.data, X.ctypes.data
    E, PROD = _v(xa, o.err, n), _v(xa, o.prod, n)
    servo = P[_SERVO] != 0.0
    kp = carray(f64_ptr(pa + 8 * q.kp), (n, n))
    kd = carray(f64_ptr(pa + 8 * q.kd), (n, n))
    aux_error(servo, P[_K1 : _CREF + 1], n, y, r, kp, kd, PROD, E)
    c0 = int(X[o.done])  # FunnelLaw.step's restarts (rules.restarts_done: t ≥ t_r − tol)
    c = c0
    while c < nr and P[q.thr + c] <= t:
        c += 1
    if c > c0:
        X[o.done] = c
        X[o.t0] = P[q.rt + c - 1]
        if P[_FACTOR] > 0.0:
            X[o.pending] = 1.0
    NRM = _v(xa, o.nrm, g)
    if not fc_norm(0, mimo, E, PROD, NRM):
        return _CODE_NOT_FINITE
    if P[_FACTOR] > 0.0 and X[o.pending] != 0.0:  # ∂F0 re-chosen at reset and restarts
        restart_f0(0, P[_FACTOR], NRM, _v(pa, q.finf, g), _v(xa, o.f0, g))
        X[o.pending] = 0.0
    tt = t - X[o.t0]  # ExponentialBoundary.value: (f0 − f∞)·exp(−τ/T_E) + f∞
    for k in range(g):
        X[o.arg + k] = -tt / P[q.te + k]
    A, a0 = P[_EXP : _EXPD + 1].view(np.int64), xa + 8 * o.arg
    ufunc_loop(A[0], A[1], X[o.blk : o.blk + 5].view(np.int64), a0, a0, g)
    for k in range(g):
        X[o.bu + k] = (X[o.f0 + k] - P[q.finf + k]) * X[o.arg + k] + P[q.finf + k]
    if P[_SAT] != 0.0:
        _widen(P, q, X, o, n, g, mimo)
    UF = _v(xa, o.uf, n)
    fc_output(
        0, mimo, P[q.psi : q.psi + g], P[_FLOOR], P[_AMAX], _v(xa, o.bu, g), NRM, E,
        _v(xa, o.gain, g), UF,
    )  # fmt: skip
    for k in range(g):
        X[o.bl + k] = -X[o.bu + k]
        X[o.psi + k] = P[q.psi + k]
    if mimo:
        X[o.err + n] = X[o.nrm]
    damp = (P[_DAMP] if servo else 0.0, P[_KDAMP], P[_DGR])
    pi_command(
        (P[_PI], P[_AW], P[_DTPI]), P[q.ti : q.ti + n], n, sat, UF, _v(xa, o.integral, n),
        _v(xa, o.upi, n), U, damp, y, _v(xa, o.ud, 1),
    )  # fmt: skip
    if P[_SAT] != 0.0:  # the command drives the next sample's widening
        for i in range(n):
            X[o.v_prev + i] = U[i]
        X[o.have_prev] = 1.0
    return 0


def why_not(law: FunnelLaw, plant: str) -> str | None:
    """Why the FC ``law`` has no compiled step on ``plant`` ("axis" or "servo"), or None."""
    core = law.core
    sat = isinstance(law, SaturationFunnelLaw)
    if sat and (plant != "axis" or len(law.restart_times)):
        return (
            "the saturation-aware FC on a plant without the axis layout (arm, slide), or "
            "with restarts"
        )
    if type(core) is not (SaturationFunnelController if sat else FunnelController):
        return f"funnel core {type(core).__name__} (FunnelController, ErcController are compiled)"
    b = core._template
    if type(b) is not ExponentialBoundary:
        return f"boundary {type(b).__name__} (only ExponentialBoundary is compiled)"
    for name in ("f0", "f_inf", "t_e"):
        if np.size(getattr(b, name)) not in (1, core.n_gains):
            return f"boundary.{name} of shape {np.shape(getattr(b, name))}"
    return blocks_why_not(law, plant)


def blocks_why_not(law: FunnelLaw, plant: str) -> str | None:
    """Why the PI block, auxiliary output or damping of the FC or ERC ``law`` has no compiled
    version on ``plant`` ("axis" or "servo"), or None (the FC and ERC twins' rule)."""
    if law.pi is not None and type(law.pi) is not PIExtension:
        return f"PI block {type(law.pi).__name__}"
    if plant == "axis":
        if type(law.aux) is not RobotAuxOutput or law.damping is not None:
            return "axis plant (arm, slide) without the robot auxiliary output, or with damping"
    elif type(law.aux) is not TwoMassAuxOutput:
        return "two-mass plant without the two-mass auxiliary output"
    elif law.damping is not None and type(law.damping) is not ActiveDamping:
        return f"damping {type(law.damping).__name__}"
    return None


@functools.cache
def _compiled_step() -> Any:
    """:func:`_fc_step` compiled (or loaded from numba's cache) where an FC runs first."""
    return cfunc(STEP_SIGNATURE, cache=True)(_fc_step)


class CompiledFC(CompiledLaw):
    """A :class:`~.laws.FunnelLaw` / :class:`~.saturation.SaturationFunnelLaw` with a funnel
    controller (:func:`why_not` is None) as a compiled-protocol law.

    Args:
        law: the numpy law; its parameters and its state are read once.
        exp_loop: the address of numpy's float64 ``exp`` loop and its data argument.
        plant: "axis" (robot auxiliary output) or "servo" (two-mass auxiliary output).
    """

    def __init__(self, law: FunnelLaw, exp_loop: tuple[int, int], plant: str) -> None:
        ControlLaw.__init__(self, law.n_channels, law.dt)
        CompiledFC.compiled_step = _compiled_step()
        core = law.core
        assert isinstance(core, FunnelController)
        b = core._template
        assert isinstance(b, ExponentialBoundary)
        n, g, mimo = law.n_channels, core.n_gains, core.params.mode == "mimo"
        sat = isinstance(core, SaturationFunnelController)
        factor = core.params.restart_f0_factor
        pi, damp = law.pi, law.damping
        head = np.zeros(_HEAD)
        head[_EXP : _EXPD + 1] = np.array(exp_loop, dtype=np.int64).view(np.float64)
        head[[_MIMO, _G, _PI, _AW, _FACTOR, _SAT, _SERVO, _DAMP]] = (
            mimo, g, pi is not None, pi is not None and pi.params.anti_windup, factor or 0.0,
            sat, plant == "servo", damp is not None,
        )  # fmt: skip
        head[[_FLOOR, _AMAX, _DTPI, _NR]] = (
            core.params.floor_fraction, core.params.alpha_max, pi.dt if pi is not None else 0.0,
            law.restart_times.size,
        )  # fmt: skip
        k, d, kp, kd = aux_params(law)
        head[[_K1, _K2, _K3, _CREF]] = k
        head[[_KDAMP, _DGR]] = d
        lim = np.zeros(n)
        if isinstance(core, SaturationFunnelController):
            head[[_DECAY, _WGAIN, _SNAP]] = core._decay, core._gain, SNAP_FRACTION
            lim = core.limit
        rt = law.restart_times
        blocks: list[Any] = [
            head, core._psi, np.broadcast_to(b.f_inf.reshape(-1), (g,)),
            np.broadcast_to(b.t_e.reshape(-1), (g,)),
            pi._t_i if pi is not None else np.ones(n),
            lim, kp, kd, rt - RESTART_TOL, rt,
        ]  # fmt: skip
        self.params = np.concatenate([np.asarray(v, dtype=np.float64).reshape(-1) for v in blocks])
        o = row_offsets(n, g, mimo)
        self.outputs = {k: slice(getattr(o, a), getattr(o, z)) for k, (a, z) in _TRACED.items()}
        if sat:
            self.outputs["funnel/boundary_customer"] = slice(o.bc, o.bc + g)
        self._law, self._o, self._mimo = law, o, mimo
        self.nsim = 1
        x = np.zeros((1, o.end))
        f0 = core.boundary.f0 if isinstance(core.boundary, ExponentialBoundary) else b.f0
        x[0, o.f0 : o.f0 + g] = np.broadcast_to(f0.reshape(-1), (g,))  # a re-chosen ∂F0 kept
        if pi is not None:
            x[0, o.integral : o.integral + n] = pi.integral[0]
        x[0, [o.t0, o.done, o.pending]] = (
            core.t_start[0, 0], law._next_restart, core._pending_restart and factor is not None,
        )  # fmt: skip
        if isinstance(law, SaturationFunnelLaw):
            assert isinstance(core, SaturationFunnelController)
            v = law._v_prev
            x[0, [o.have_prev, o.max_w, o.n_widened]] = (
                v is not None, core.max_widening[0], core.widened_samples[0],
            )  # fmt: skip
            if v is not None:  # SaturationFunnelController.set_command's ∂F_des(t_prev)
                f_prev = core.boundary.value(law._t_prev - core.t_start)
                x[0, o.f_prev : o.f_prev + g] = np.broadcast_to(f_prev, (1, g))[0]
                x[0, o.v_prev : o.v_prev + n] = v[0]
            x[0, o.w : o.w + g] = core.w[0]
        self.state = x

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh state rows (the numpy law's own reset decides the engine's state)."""
        self.nsim = int(nsim)
        self.state = np.zeros((self.nsim, self._o.end))

    def leave(self, tr: Any) -> None:
        """Leave the numpy law as its class is after the run whose traces are ``tr``: the
        violation log (recomputed with the controller's margin), the PI integral, the restarts
        done and their time origin, the re-chosen ∂F0 and the widening's state."""
        law, o, x = self._law, self._o, self.state[0]
        core, n = law.core, law.n_channels
        assert isinstance(core, FunnelController)
        g = core.n_gains
        if len(tr):
            core.violations = ViolationLog.from_traces(tr, self._mimo)
        if law.pi is not None:
            law.pi.integral = x[o.integral : o.integral + n][None].copy()
        law._next_restart = int(x[o.done])
        core.t_start[:] = x[o.t0]
        if core.params.restart_f0_factor is not None and isinstance(core._exp, ExponentialBoundary):
            core.boundary = core._exp.with_f0(x[o.f0 : o.f0 + g][None].copy())
            core._pending_restart = bool(x[o.pending])
        if isinstance(law, SaturationFunnelLaw):
            c = law.core
            c.max_widening[0], c.widened_samples[0] = x[o.max_w], int(x[o.n_widened])
            c.w = x[o.w : o.w + g][None].copy()
            c.growth = x[o.growth : o.growth + g][None].copy()
            if x[o.have_prev]:
                law._v_prev = x[o.v_prev : o.v_prev + n][None].copy()
                law._t_prev = float(tr.time[-1])

    def failed(self, code: int, t: float, u: FloatArray) -> FunnelMjError:
        """FunnelController.step's error for the sample that returned ``code`` at ``t`` [s]."""
        err = self.state[:, self._o.err : self._o.err + self.n_channels].copy()
        return FunnelMjError(f"funnel error at t = {t:.6g} s is not finite: {err!r}")
