"""The acc92 benchmark's packaged laws as compiled-protocol steps (:mod:`.compiled_law`).

:func:`compiled_twin` builds, from a numpy law, a :class:`~.compiled_law.CompiledLaw` that runs
the same arithmetic in the same order on the acc92 measurement ``y = [x1, x2, v1, v2, a2]``, so
the traces are the class's bit for bit: the :class:`~.linear.LinearCompensator` (static LQ gain
or dynamic compensator) and the FC on the state auxiliary output (:class:`~.laws.FunnelLaw` with
a :class:`~.state_aux.StateAuxOutput`), each alone or on the :class:`~.observer.KalmanObserver`'s
estimate (:class:`~.observer.ObservedLaw`, :class:`~.observer.ObservedFunnelLaw`), and BIR21
(:class:`~.family_step.CompiledFamily` on the acc92 layout). Products are
the fixed-order sums of ``_common._matvec``; the funnel's ``exp`` is numpy's float64 loop, called
by address. After a run, the twin's ``leave`` leaves the numpy law as its class would.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import carray, cfunc, njit

from .._ccall import ufunc_loop
from ..errors import FunnelMjError
from ._common import not_finite
from .base import ControlLaw, FloatArray
from .boundaries import ExponentialBoundary
from .compiled_law import ACC92_R, ACC92_Y, STEP_SIGNATURE, CompiledLaw, state_fields
from .family_step import CompiledFamily
from .family_step import why_not as family_why_not
from .funnel import FunnelController, ViolationLog
from .funnel_kernels import fc_norm, fc_output
from .laws import FunnelLaw
from .linear import LinearCompensator
from .observer import KalmanObserver, ObservedFunnelLaw, ObservedLaw
from .reldeg import FamilyLaw
from .rules import RESTART_TOL
from .state_aux import StateAuxOutput

_NY, _NC, _OBS, _NX, _LIM, _YOUT = range(6)
_HEAD = 6  # then idx, ridx, D (ny each), C (nc), A (nc²), B (nc·ny); observed: c, l, A_d, b_d
_CODE_NOT_FINITE = 2


def why_not(law: ControlLaw) -> str | None:
    """Why ``law`` has no compiled twin on the acc92 plant, or None."""
    if isinstance(law, FunnelLaw):
        return _funnel_why_not(law)
    if isinstance(law, FamilyLaw):
        return family_why_not(law, "acc92")
    inner = law.inner if isinstance(law, ObservedLaw) else law
    if type(inner) is not LinearCompensator:
        return f"control law {type(law).__name__} on the acc92 plant"
    if isinstance(law, ObservedLaw) and tuple(law.observer.keys) != ACC92_Y[:4]:
        return f"an observer of the states {law.observer.keys}"
    return None


@njit(cache=True)
def _offsets(ny: int, nc: int, nx: int) -> tuple[int, ...]:
    """Parameter block offsets: idx, ridx, D, C, A, B, c, l, A_d, b_d, end."""
    oi = _HEAD
    orr, od = oi + ny, oi + 2 * ny
    oc = od + ny
    oa = oc + nc
    ob = oa + nc * nc
    ocy = ob + nc * ny
    ol, oad = ocy + nx, ocy + 2 * nx
    obd = oad + nx * nx
    return oi, orr, od, oc, oa, ob, ocy, ol, oad, obd, obd + nx


@njit(cache=True)
def _correct(P: Any, o: int, nx: int, y: float, X: Any, xp: int) -> None:
    """KalmanObserver.correct: x̂(k|k) = x̂(k|k−1) + (y − c·x̂(k|k−1))·l into X[xp+nx:], with
    the observer's block c, l, A_d, b_d at P[o:] and x̂(k|k−1) at X[xp:]."""
    s = X[xp] * P[o]
    for j in range(1, nx):
        s = s + X[xp + j] * P[o + j]
    inn = y - s
    for i in range(nx):
        X[xp + nx + i] = X[xp + i] + inn * P[o + nx + i]


@njit(cache=True)
def _predict(P: Any, o: int, nx: int, lim: float, u: float, X: Any, xp: int) -> None:
    """KalmanObserver.predict: x̂(k+1|k) = A_d·x̂(k|k) + clip(u)·b_d (layout of :func:`_correct`)."""
    a = min(max(u, -lim), lim)
    oad, obd, xf = o + 2 * nx, o + 2 * nx + nx * nx, xp + nx
    for i in range(nx):
        s = X[xf] * P[oad + i * nx]
        for j in range(1, nx):
            s = s + X[xf + j] * P[oad + i * nx + j]
        X[xp + i] = s + a * P[obd + i]


def _observer_block(ob: KalmanObserver) -> list[Any]:
    """The observer's c, l, A_d, b_d (the layout of :func:`_correct`)."""
    return [ob.c, ob.l[:, 0], ob.a_d, ob.b_d[:, 0]]


def _fields(ny: int, nc: int, nx: int) -> dict[str, slice]:
    """The state row: ξ, x̂(k|k−1), x̂(k|k), then work: the inputs y, the new ξ, the command."""
    return state_fields(xi=nc, x_pred=nx, x_filt=nx, y=ny, xi_new=nc, u=1)


@cfunc(STEP_SIGNATURE, cache=True)
def _linear_step(t, dt, n, y, r, sat, p, x, u):
    """One sample of the (observed) linear compensator (module docstring); 2: u not finite."""
    ny, nc, nx = int(p[_NY]), int(p[_NC]), int(p[_NX])
    obs = p[_OBS] != 0.0
    o = _offsets(ny, nc, nx)
    oi, orr, od, oc, oa, ob, ocy, end = o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[10]
    P = carray(p, (end,))
    Y, R, U = carray(y, (5,)), carray(r, (3,)), carray(u, (1,))
    xi, xp, xf = 0, nc, nc + nx  # the offsets of _fields
    v = xf + nx
    xn = v + ny
    uo = xn + nc
    X = carray(x, (uo + 1,))
    if obs:
        _correct(P, ocy, nx, Y[int(P[_YOUT])], X, xp)
    for j in range(ny):  # LinearCompensator.inputs: the measurement (or x̂) minus its reference
        m = X[xf + int(P[oi + j])] if obs else Y[int(P[oi + j])]
        k = int(P[orr + j])
        X[v + j] = m if k < 0 else m - R[k]
    c = X[v] * P[od]  # LinearCompensator.step: u = D·y (+ C·ξ); ξ ← A·ξ + B·y
    for j in range(1, ny):
        c = c + X[v + j] * P[od + j]
    if nc:
        s = X[xi] * P[oc]
        for j in range(1, nc):
            s = s + X[xi + j] * P[oc + j]
        c = c + s
        for i in range(nc):
            s = X[xi] * P[oa + i * nc]
            for j in range(1, nc):
                s = s + X[xi + j] * P[oa + i * nc + j]
            b = X[v] * P[ob + i * ny]
            for j in range(1, ny):
                b = b + X[v + j] * P[ob + i * ny + j]
            X[xn + i] = s + b
        for i in range(nc):
            X[xi + i] = X[xn + i]
    X[uo] = c
    U[0] = c
    if not np.isfinite(c):
        return _CODE_NOT_FINITE
    if obs:
        _predict(P, ocy, nx, P[_LIM], c, X, xp)
    return 0


class CompiledLinear(CompiledLaw):
    """A :class:`~.linear.LinearCompensator`, alone or in an :class:`~.observer.ObservedLaw`
    (:func:`why_not` is None), as a compiled-protocol law on the acc92 plant.

    Args:
        law: the numpy law; its matrices and its state are read once.
    """

    compiled_step = _linear_step

    def __init__(self, law: LinearCompensator | ObservedLaw) -> None:
        ControlLaw.__init__(self, law.n_channels, law.dt)
        lin = law.inner if isinstance(law, ObservedLaw) else law
        assert isinstance(lin, LinearCompensator)
        ob: KalmanObserver | None = law.observer if isinstance(law, ObservedLaw) else None
        prm = lin.params
        ny, nc = len(prm.input_keys), lin.a_d.shape[0]
        nx = 0 if ob is None else ob.a_d.shape[0]
        names = ACC92_Y[:4] if ob is not None else ACC92_Y
        idx = [names.index(k) for k in prm.input_keys]
        ridx = [-1 if k is None else ACC92_R.index(k) for k in prm.ref_keys]
        head = [ny, nc, ob is not None, nx, ob.input_limit if ob is not None else 0.0]
        head.append(ACC92_Y.index(ob.output_key) if ob is not None else 0)
        blocks: list[Any] = [head, idx, ridx, lin.d_d, lin.c_d, lin.a_d, lin.b_d]
        if ob is not None:
            blocks += _observer_block(ob)
        self.params = np.concatenate([np.asarray(b, dtype=np.float64).reshape(-1) for b in blocks])
        self._f = _fields(ny, nc, nx)
        self.nsim = 1
        self.state = np.zeros((1, self._f["u"].stop))
        self.state[0, self._f["xi"]] = lin.xi[0]
        if ob is not None:
            self.state[0, self._f["x_pred"]] = ob.x_pred[0]
            if hasattr(ob, "x_filt"):
                self.state[0, self._f["x_filt"]] = ob.x_filt[0]
        self._law = law

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """ξ = 0 and x̂ = 0 (as the numpy law's reset)."""
        self.nsim = int(nsim)
        self.state = np.zeros((self.nsim, self._f["u"].stop))

    def leave(self, tr: Any) -> None:
        """Leave the numpy law as its class is after the run that ended in ``self.state``."""
        law, x = self._law, self.state
        lin = law.inner if isinstance(law, ObservedLaw) else law
        assert isinstance(lin, LinearCompensator)
        lin.xi = x[:, self._f["xi"]].copy()
        if isinstance(law, ObservedLaw):
            law.observer.x_pred = x[:, self._f["x_pred"]].copy()
            law.observer.x_filt = x[:, self._f["x_filt"]].copy()

    def failed(self, code: int, t: float, u: FloatArray) -> FunnelMjError:
        """The numpy law's error for the sample that returned ``code`` at ``t`` [s]."""
        law = self._law
        lin = law.inner if isinstance(law, ObservedLaw) else law
        return not_finite(lin, t, self.state[:, self._f["u"]].copy())


def _funnel_why_not(law: FunnelLaw) -> str | None:
    core = law.core
    if type(core) is not FunnelController or type(law.aux) is not StateAuxOutput:
        return f"funnel core {type(core).__name__} / auxiliary output {type(law.aux).__name__}"
    if law.pi is not None or law.damping is not None:
        return "the acc92 funnel law with a PI block or damping"
    b = core._template
    if type(b) is not ExponentialBoundary or core.boundary is not b:
        return f"boundary {type(b).__name__} (an ExponentialBoundary, no re-chosen ∂F0, compiles)"
    if core.params.restart_f0_factor is not None or core._pending_restart:
        return "a re-chosen ∂F0 (boundary.f0_factor)"
    return None


# the funnel step's parameters: header, then (observed) the observer block of _correct
(_FOBS, _FNX, _FLIM, _FYOUT, _FK1, _FK2, _FK3, _FK4, _FMIMO) = range(9)
(_FD, _FI, _FTE, _FT0, _FPSI, _FFLOOR, _FAMAX, _FEXP, _FEXPD, _FNR) = range(9, 19)
_FHEAD = 19  # then the observer block, then the restarts' thresholds and times (_FNR each)
_CODE_E_NOT_FINITE = 1
_FUNNEL_TRACED = {  # trace signal → state field (the order of the state row)
    "funnel/error": "err", "funnel/boundary_upper": "bu", "funnel/boundary_lower": "bl",
    "funnel/gain": "gain", "funnel/psi": "psi", "input/u_funnel": "uf", "input/u_pi": "upi",
}  # fmt: skip


def _funnel_fields(mimo: bool, nx: int) -> dict[str, slice]:
    """The funnel step's state row: the traced signals, x̂(k|k−1), x̂(k|k), then work."""
    return state_fields(
        err=2 if mimo else 1, bu=1, bl=1, gain=1, psi=1, uf=1, upi=1, x_pred=nx, x_filt=nx,
        nrm=1, prod=1, arg=1, restarts=1,
    )  # fmt: skip


@cfunc(STEP_SIGNATURE, cache=True)
def _funnel_step(t, dt, n, y, r, sat, p, x, u):
    """One FC sample on y' = k·x (or on x̂): StateAuxOutput.error → FunnelController.step
    (ψ's exp by address) → (observer) predict; 1: e not finite."""
    mimo, obs, nx, nr = p[_FMIMO] != 0.0, p[_FOBS] != 0.0, int(p[_FNX]), int(p[_FNR])
    orst = _FHEAD + 3 * nx + nx * nx
    P = carray(p, (orst + 2 * nr,))
    A = P[_FEXP : _FEXPD + 1].view(np.int64)
    Y, R, U = carray(y, (5,)), carray(r, (3,)), carray(u, (1,))
    ne = 2 if mimo else 1
    bu, bl, gain, psi, uf, upi = ne, ne + 1, ne + 2, ne + 3, ne + 4, ne + 5
    xp = ne + 6
    xf = xp + nx
    nrm = xf + nx
    prod, arg, done = nrm + 1, nrm + 2, nrm + 3
    X = carray(x, (done + 1,))
    c = int(X[done])  # FunnelLaw.step's restarts: rules.restarts_done on the thresholds t_r − tol
    while c < nr and P[orst + c] <= t:
        c += 1
    X[done] = c
    t0 = P[orst + nr + c - 1] if c > 0 else P[_FT0]  # FunnelController.restart's time origin
    if obs:
        _correct(P, _FHEAD, nx, Y[int(P[_FYOUT])], X, xp)
        s0, s1, s2, s3 = X[xf], X[xf + 1], X[xf + 2], X[xf + 3]
    else:
        s0, s1, s2, s3 = Y[0], Y[1], Y[2], Y[3]
    out = P[_FK1] * s0  # StateAuxOutput.error: (k1 + k2)·x2* − y', y' summed x1, x2, v1, v2
    out = out + P[_FK2] * s1
    out = out + P[_FK3] * s2
    out = out + P[_FK4] * s3
    X[0] = (P[_FK1] + P[_FK2]) * R[0] - out
    E = X[0:1].reshape((1, 1))
    NRM = X[nrm : nrm + 1].reshape((1, 1))
    if not fc_norm(0, mimo, E, X[prod : prod + 1].reshape((1, 1)), NRM):
        return _CODE_E_NOT_FINITE
    X[arg] = -(t - t0) / P[_FTE]  # ExponentialBoundary.value: (f0 − f∞)·exp(−τ/T_E) + f∞
    a0 = X.ctypes.data + 8 * arg
    ufunc_loop(A[0], A[1], np.empty(5, dtype=np.int64), a0, a0, 1)
    X[bu] = P[_FD] * X[arg] + P[_FI]
    X[bl] = -X[bu]
    X[psi] = P[_FPSI]
    fc_output(
        0, mimo, P[_FPSI : _FPSI + 1], P[_FFLOOR], P[_FAMAX], X[bu : bu + 1].reshape((1, 1)), NRM,
        E, X[gain : gain + 1].reshape((1, 1)), X[uf : uf + 1].reshape((1, 1)),
    )  # fmt: skip
    if mimo:
        X[1] = X[nrm]
    X[upi] = X[uf]
    U[0] = X[uf]
    if obs:
        _predict(P, _FHEAD, nx, P[_FLIM], U[0], X, xp)
    return 0


class CompiledFunnel(CompiledLaw):
    """A :class:`~.laws.FunnelLaw` (or :class:`~.observer.ObservedFunnelLaw`) with the state
    auxiliary output (:func:`why_not` is None) as a compiled-protocol law on the acc92 plant.

    Args:
        law: the numpy law; its parameters, boundary, time origin and observer state are read
            once.
        exp_loop: the address of numpy's float64 ``exp`` loop and its data argument.
    """

    compiled_step = _funnel_step

    def __init__(self, law: FunnelLaw, exp_loop: tuple[int, int]) -> None:
        ControlLaw.__init__(self, law.n_channels, law.dt)
        core, aux = law.core, law.aux
        assert isinstance(core, FunnelController) and isinstance(aux, StateAuxOutput)
        b = core._template
        assert isinstance(b, ExponentialBoundary)
        ob = law.observer if isinstance(law, ObservedFunnelLaw) else None
        mimo = core.params.mode == "mimo"
        nx = 0 if ob is None else ob.a_d.shape[0]
        head = np.zeros(_FHEAD)
        head[[_FOBS, _FNX, _FLIM, _FYOUT]] = (
            ob is not None, nx, ob.input_limit if ob is not None else 0.0,
            ACC92_Y.index(ob.output_key) if ob is not None else 0,
        )  # fmt: skip
        head[_FK1 : _FK4 + 1] = aux.k
        head[[_FMIMO, _FD, _FI, _FTE, _FT0, _FPSI]] = (
            mimo, float(b.f0 - b.f_inf), float(b.f_inf), float(b.t_e), float(core.t_start[0, 0]),
            float(core._psi[0]),
        )  # fmt: skip
        head[[_FFLOOR, _FAMAX]] = core.params.floor_fraction, core.params.alpha_max
        head[_FEXP : _FEXPD + 1] = np.array(exp_loop, dtype=np.int64).view(np.float64)
        rt = law.restart_times
        head[_FNR] = rt.size
        blocks = [head, *(_observer_block(ob) if ob is not None else []), rt - RESTART_TOL, rt]
        self.params = np.concatenate([np.asarray(x, dtype=np.float64).reshape(-1) for x in blocks])
        self._f = _funnel_fields(mimo, nx)
        self.outputs = {k: self._f[f] for k, f in _FUNNEL_TRACED.items()}
        self.nsim = 1
        self.state = np.zeros((1, self._f["restarts"].stop))
        self.state[0, self._f["restarts"]] = law._next_restart
        if ob is not None:
            self.state[0, self._f["x_pred"]] = ob.x_pred[0]
        self._law, self._mimo = law, mimo

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh state rows (x̂ = 0)."""
        self.nsim = int(nsim)
        self.state = np.zeros((self.nsim, self._f["restarts"].stop))

    def leave(self, tr: Any) -> None:
        """Leave the numpy law as its class is after the run whose traces are ``tr``: the
        violation log (recomputed with the controller's margin), the restarts done and the
        observer's state."""
        law, x = self._law, self.state
        if len(tr):
            law.core.violations = ViolationLog.from_traces(tr, self._mimo)
        count = int(x[0, self._f["restarts"]][0])
        law._next_restart = count
        if count:
            law.core.t_start[:] = float(law.restart_times[count - 1])
        if isinstance(law, ObservedFunnelLaw):
            law.observer.x_pred = x[:, self._f["x_pred"]].copy()
            law.observer.x_filt = x[:, self._f["x_filt"]].copy()

    def failed(self, code: int, t: float, u: FloatArray) -> FunnelMjError:
        """FunnelController.step's error for the sample that returned ``code`` at ``t`` [s]."""
        err = self.state[:, self._f["err"]][:, :1].copy()
        return FunnelMjError(f"funnel error at t = {t:.6g} s is not finite: {err!r}")


def compiled_twin(
    law: ControlLaw, exp_loop: tuple[int, int]
) -> CompiledLinear | CompiledFunnel | CompiledFamily:
    """``law``'s compiled twin on the acc92 plant (:func:`why_not` is None); ``exp_loop``: numpy's
    float64 ``exp`` loop and its data argument (the engine's checked native calls)."""
    if isinstance(law, FunnelLaw):
        return CompiledFunnel(law, exp_loop)
    if isinstance(law, FamilyLaw):
        return CompiledFamily(law, exp_loop, "acc92")
    assert isinstance(law, LinearCompensator | ObservedLaw)
    return CompiledLinear(law)
