"""The BIR21 and sampled-data funnel laws (:mod:`.reldeg`, :mod:`.sampled`) as compiled steps.

:class:`CompiledFamily` runs a :class:`~funnel_mj.controllers.reldeg.FamilyLaw` through the
compiled protocol (:mod:`.compiled_law`) on the arm (motor position and speed measured, r ≤ 2) or
on the acc92 plant (x2, v2, a2 measured, the jerk by the law's DT1 estimate from a2, r ≤ 4): the
same arithmetic as the numpy classes, in their order, so the traces are theirs bit for bit. ψ's
``exp`` is numpy's float64 loop, called by address (its address comes from the caller: the
engine's checked native calls); the DT1's ``exp(−dt/T)`` and ``T^k`` are evaluated once, in
Python, as the class evaluates them. Each sample's funnel signals are state fields the engine
traces.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import carray, cfunc, njit

from .._ccall import ufunc_loop
from ..errors import FunnelMjError
from .base import ControlLaw, FloatArray
from .boundaries import ExponentialBoundary
from .compiled_law import ACC92_R, ACC92_Y, STEP_SIGNATURE, CompiledLaw
from .funnel import ViolationLog
from .funnel_kernels import row_sum
from .reldeg import ARM_SIGNALS, FamilyLaw, RelDegFunnelLaw
from .sampled import SampledFunnelLaw

_EXP, _EXP_DATA, _MIMO, _R, _G, _NE, _T, _FLOOR, _KU, _SAMPLED, _LAM, _BETA, _T0 = range(13)
_EST, _Q, _QDT, _NYS, _NRS = range(13, 18)  # DT1 estimate, its q and q/dt, len(y), len(r)
_HEAD = 18  # then (f0 − f∞), f∞, T_E: g values each; per k < r: y's offset, r's offset, T^k
_CODE_NOT_FINITE = 1


#: the measured signals of y and r per plant (compiled_law's layouts) and those a law may read
_LAYOUTS = {"arm": (ARM_SIGNALS, ARM_SIGNALS), "acc92": (ACC92_Y, ACC92_R)}


def why_not(law: FamilyLaw, plant: str = "arm") -> str | None:
    """Why ``law`` has no compiled step on the ``plant`` ("arm" or "acc92"), or None."""
    if not isinstance(law, RelDegFunnelLaw | SampledFunnelLaw):
        return f"funnel family law {type(law).__name__} (BIR21 and the sampled-data FC compile)"
    ys, rs = _LAYOUTS[plant]
    est = plant == "acc92" or law.derivative_tc is None  # the arm compiles measured ones only
    if not (set(law.keys) <= set(ys) & set(rs) and est):
        return f"BIR21 on the signals {list(law.keys)} (the arm's pos, vel compile)"
    if law.pi is not None or len(law.restart_times) or law.f0_factor is not None:
        return "BIR21 / sampled-data FC with a PI block, restarts or a re-chosen ∂F0"
    if type(law._template) is not ExponentialBoundary:
        return f"boundary {type(law._template).__name__} (only ExponentialBoundary is compiled)"
    return None


class FamilyRow(NamedTuple):
    """Offsets in the state row (:func:`row_offsets`): the traced signals, then work arrays."""

    err: int  # funnel/error: e per channel (+ ‖e‖ MIMO)
    bu: int  # funnel/boundary_upper, boundary_lower, gain, psi: g each
    bl: int
    gain: int
    psi: int
    ek: int  # funnel/e_k_norm: ‖e_k‖, r·g
    uf: int  # input/u_funnel, input/u_pi: n each
    upi: int
    e: int  # work: e_k (r·n), α(‖e_k‖²) (r·g), squares (n), exp argument / output factor (g)
    a: int
    sq: int
    arg: int
    filt: int  # the DT1 filter state (n) and 1.0 once it holds a measurement
    started: int
    end: int


@njit(cache=True)
def row_offsets(n: int, g: int, r: int, mimo: bool) -> FamilyRow:
    """The state row's layout for ``n`` channels, ``g`` gains and relative degree ``r``: the one
    definition of the step and of the traced outputs."""
    bu = n + 1 if mimo else n
    ek = bu + 4 * g
    uf = ek + r * g
    e = uf + 2 * n
    a = e + r * n
    sq = a + r * g
    filt = sq + n + g
    return FamilyRow(0, bu, bu + g, bu + 2 * g, bu + 3 * g, ek, uf, uf + n, e, a, sq, sq + n,
                     filt, filt + n, filt + n + 1)  # fmt: skip


_TRACED = {  # trace signal → (its FamilyRow field, the next field)
    "funnel/error": ("err", "bu"), "funnel/boundary_upper": ("bu", "bl"),
    "funnel/boundary_lower": ("bl", "gain"), "funnel/gain": ("gain", "psi"),
    "funnel/psi": ("psi", "ek"), "funnel/e_k_norm": ("ek", "uf"),
    "input/u_funnel": ("uf", "upi"), "input/u_pi": ("upi", "e"),
}  # fmt: skip


@cfunc(STEP_SIGNATURE, cache=True)
def _family_step(t, dt, n, y, r, sat, p, x, u):
    """One sample of the BIR21 / sampled-data law (module docstring); 1: e_k not finite."""
    mimo, rd, g, ne = p[_MIMO] != 0.0, int(p[_R]), int(p[_G]), int(p[_NE])
    est = p[_EST] != 0.0
    P = carray(p, (_HEAD + 3 * g + 3 * rd,))
    A = P[:2].view(np.int64)
    o = row_offsets(n, g, rd, mimo)
    o_bu, o_bl, o_gain, o_psi, o_ek = o.bu, o.bl, o.gain, o.psi, o.ek
    o_uf, o_upi, o_e, o_a, o_sq, o_arg = o.uf, o.upi, o.e, o.a, o.sq, o.arg
    X = carray(x, (o.end,))
    Y, R, U = carray(y, (int(P[_NYS]),)), carray(r, (int(P[_NRS]),)), carray(u, (n,))
    fd, fi, te = _HEAD, _HEAD + g, _HEAD + 2 * g
    yo, ro, tp = _HEAD + 3 * g, _HEAD + 3 * g + rd, _HEAD + 3 * g + 2 * rd
    tt = t - P[_T0]
    for j in range(ne):  # ExponentialBoundary.value: (f0 − f∞)·exp(−τ/T_E) + f∞
        X[o_arg + j] = -tt / P[te + j]
    a0 = X.ctypes.data + 8 * o_arg
    ufunc_loop(A[0], A[1], np.empty(5, dtype=np.int64), a0, a0, ne)
    for j in range(g):
        X[o_bu + j] = P[fd + j] * X[o_arg + (j if ne > 1 else 0)] + P[fi + j]
    ok = True
    for k in range(rd):  # error_variables: e_1 = φ e, e_{k+1} = φ (T^k e^{(k)}) + α(‖e_k‖²) e_k
        tk = P[tp + k]  # time_unit**k
        dt1 = est and k == rd - 1  # FamilyLaw._variables' DT1 estimate of the last derivative
        for i in range(n):
            gi = 0 if mimo else i
            phi = 1.0 / X[o_bu + gi]
            if dt1:
                yv = Y[int(P[yo + k - 1]) + i]
                f = X[o.filt + i] if X[o.started] != 0.0 else yv
                d = (yv - f) * P[_QDT]
            else:
                d = Y[int(P[yo + k]) + i] - R[int(P[ro + k]) + i]
            e = phi * (tk * d)
            if k > 0:
                e = e + X[o_a + (k - 1) * g + gi] * X[o_e + (k - 1) * n + i]
            X[o_e + k * n + i] = e
            ok = ok and math.isfinite(e)
        if mimo:
            for i in range(n):
                ek = X[o_e + k * n + i]
                X[o_sq + i] = ek * ek
            X[o_ek + k * g] = math.sqrt(row_sum(X[o_sq : o_sq + n].reshape((1, n)), 0, n))
        else:
            for i in range(n):
                X[o_ek + k * g + i] = abs(X[o_e + k * n + i])
        for j in range(g):
            s = X[o_ek + k * g + j] * X[o_ek + k * g + j]
            X[o_a + k * g + j] = 1.0 / (1.0 - min(s, 1.0 - P[_FLOOR]))
    if est:  # FamilyLaw.step's DT1 update: filt ← filt + (y − filt)·q
        for i in range(n):
            yv = Y[int(P[yo + rd - 2]) + i]
            f = X[o.filt + i] if X[o.started] != 0.0 else yv
            X[o.filt + i] = f + (yv - f) * P[_Q]
        X[o.started] = 1.0
    if not ok:
        return _CODE_NOT_FINITE
    last = rd - 1
    for j in range(g):
        psi = X[o_bu + j]
        X[o_bl + j] = -psi
        if P[_SAMPLED] != 0.0:  # SampledFunnelLaw._raw_output
            n_r = X[o_ek + last * g + j]
            n_c = max(n_r, P[_LAM])
            scale = P[_BETA] / (n_c * min(n_c, 1.0)) if n_r >= P[_LAM] else 0.0
            coef = X[o_a + j] if rd > 1 else 1.0
            X[o_gain + j] = scale * coef / psi
            X[o_arg + j] = -scale  # the factor on e_r
        else:  # RelDegFunnelLaw._raw_output
            prod = X[o_a + j]
            for k in range(1, rd):
                prod = prod * X[o_a + k * g + j]
            X[o_gain + j] = P[_KU] * prod / psi
            X[o_arg + j] = -P[_KU] * X[o_a + last * g + j]
        X[o_psi + j] = P[_KU]
    for i in range(n):
        gi = 0 if mimo else i
        psi = X[o_bu + gi]
        X[i] = -X[o_e + i] * psi  # e = ref − y [rad]
        ui = X[o_arg + gi] * X[o_e + last * n + i]
        X[o_uf + i], X[o_upi + i], U[i] = ui, ui, ui
    if mimo:
        X[n] = X[o_ek] * X[o_bu]
    return 0


class CompiledFamily(CompiledLaw):
    """A BIR21 / sampled-data law (:func:`why_not` is None) as a compiled-protocol law.

    Args:
        law: the numpy law; its parameters, boundary, time origin and filter are read once.
        exp_loop: the address of numpy's float64 ``exp`` loop and its data argument.
        plant: the plant's y and r layout, "arm" or "acc92" (:mod:`.compiled_law`).
    """

    compiled_step = _family_step

    def __init__(self, law: FamilyLaw, exp_loop: tuple[int, int], plant: str = "arm") -> None:
        ControlLaw.__init__(self, law.n_channels, law.dt)
        b = law._template
        assert isinstance(b, ExponentialBoundary)
        p, g = law.params, law.n_gains
        lam, beta = (law.lam, law.beta) if isinstance(law, SampledFunnelLaw) else (0.0, 0.0)
        sampled = isinstance(law, SampledFunnelLaw)
        r = p.relative_degree
        o = row_offsets(law.n_channels, g, r, law.mimo)
        self.outputs = {k: slice(getattr(o, a), getattr(o, b)) for k, (a, b) in _TRACED.items()}
        self._width = o.end
        head = np.zeros(_HEAD)
        head[:2] = np.array(exp_loop, dtype=np.int64).view(np.float64)
        n, (ys, rs) = law.n_channels, _LAYOUTS[plant]
        tc = law.derivative_tc
        q = 1.0 - np.exp(-law.dt / tc) if tc is not None else 0.0  # FamilyLaw's DT1 factor
        head[2:] = (
            law.mimo, r, g, b.t_e.size, p.time_unit_s, p.floor, p.gain_a, sampled,
            lam, beta, law._t0, tc is not None, q, q / law.dt if tc is not None else 0.0,
            len(ys) * n, len(rs) * n,
        )  # fmt: skip
        keys = list(law.keys)
        y_at = [ys.index(k) * n for k in keys] + [0] * (r - len(keys))
        r_at = [rs.index(k) * n for k in keys] + [0] * (r - len(keys))
        t_pow = [p.time_unit_s**k for k in range(r)]  # error_variables' time_unit**k
        fdiff = np.broadcast_to(b.f0 - b.f_inf, (g,))
        self.params = np.concatenate(
            [head, fdiff, np.broadcast_to(b.f_inf, (g,)), np.broadcast_to(b.t_e, (g,)),
             y_at, r_at, t_pow]
        )  # fmt: skip
        self._law, self._o = law, o
        self.reset(law.nsim)
        if law._filt is not None:
            self.state[:, o.filt : o.filt + n] = law._filt
            self.state[:, o.started] = 1.0

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh state rows for ``nsim`` simulations (an empty DT1 filter)."""
        self.nsim = int(nsim)
        self.state = np.zeros((self.nsim, self._width))

    def leave(self, tr: Any) -> None:
        """Leave the numpy law as its class is after the run whose traces are ``tr``
        (:func:`leave`, and the DT1 filter with its placeholder sample)."""
        law, o, n = self._law, self._o, self.n_channels
        if law.derivative_tc is not None and len(tr):
            if law._filt is None:  # the run's first sample: the estimate was a placeholder 0
                law.estimate_placeholders.append(float(tr.time[0]))
            law._filt = self.state[:, o.filt : o.filt + n].copy()
        leave(law, tr)

    def failed(self, code: int, t: float, u: FloatArray) -> FunnelMjError:
        """FamilyLaw.step's error for the sample that returned ``code`` at ``t`` [s]."""
        return FunnelMjError(f"funnel error variables at t = {t:.6g} s are not finite")


def leave(law: FamilyLaw, tr: Any) -> None:
    """Leave ``law`` as its class is after the run whose traces are ``tr``: the violation log,
    the samples with ‖e_k‖ ≥ 1 (k ≥ 2), the first sample's ‖e_k‖ and the last ψ."""
    if not len(tr):
        return
    g, r = law.n_gains, law.params.relative_degree
    law.violations = ViolationLog.from_traces(tr, law.mimo)
    ek = tr["funnel/e_k_norm"]
    law.intermediate_exits = law.intermediate_exits + int(np.any(ek[:, g:] >= 1.0, axis=1).sum())
    if law.initial_norms is None:
        law.initial_norms = [ek[0, k * g : (k + 1) * g][None].copy() for k in range(r)]
    law._psi_now = tr["funnel/boundary_upper"][-1][None].copy()
    law._pending = False
