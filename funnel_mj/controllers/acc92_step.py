"""The acc92 benchmark's packaged laws as compiled-protocol steps (:mod:`.compiled_law`).

:func:`compiled_twin` builds, from a numpy law, a :class:`~.compiled_law.CompiledLaw` that runs
the same arithmetic in the same order on the acc92 measurement ``y = [x1, x2, v1, v2, a2]``, so
the traces are the class's bit for bit: the :class:`~.linear.LinearCompensator` (static LQ gain
or dynamic compensator), alone or on the :class:`~.observer.KalmanObserver`'s estimate
(:class:`~.observer.ObservedLaw`). The products are the fixed-order sums of ``_common._matvec``.
After a run, :meth:`CompiledLinear.leave` leaves the numpy law's state as its class would.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import carray, cfunc, njit

from ..errors import FunnelMjError
from ._common import not_finite
from .base import ControlLaw, FloatArray
from .compiled_law import ACC92_R, ACC92_Y, STEP_SIGNATURE, CompiledLaw, state_fields
from .linear import LinearCompensator
from .observer import KalmanObserver, ObservedLaw

_NY, _NC, _OBS, _NX, _LIM, _YOUT = range(6)
_HEAD = 6  # then idx, ridx, D (ny each), C (nc), A (nc²), B (nc·ny); observed: c, l, A_d, b_d
_CODE_NOT_FINITE = 2


def why_not(law: ControlLaw) -> str | None:
    """Why ``law`` has no compiled twin on the acc92 plant, or None."""
    inner = law.inner if type(law) is ObservedLaw else law
    if type(inner) is not LinearCompensator:
        return f"control law {type(law).__name__} on the acc92 plant"
    if type(law) is ObservedLaw and tuple(law.observer.keys) != ACC92_Y[:4]:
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


def _fields(ny: int, nc: int, nx: int) -> dict[str, slice]:
    """The state row: ξ, x̂(k|k−1), x̂(k|k), then work: the inputs y, the new ξ, the command."""
    return state_fields(xi=nc, x_pred=nx, x_filt=nx, y=ny, xi_new=nc, u=1)


@cfunc(STEP_SIGNATURE, cache=True)
def _linear_step(t, dt, n, y, r, sat, p, x, u):
    """One sample of the (observed) linear compensator (module docstring); 2: u not finite."""
    ny, nc, nx = int(p[_NY]), int(p[_NC]), int(p[_NX])
    obs = p[_OBS] != 0.0
    oi, orr, od, oc, oa, ob, ocy, ol, oad, obd, end = _offsets(ny, nc, nx)
    P = carray(p, (end,))
    Y, R, U = carray(y, (5,)), carray(r, (3,)), carray(u, (1,))
    xi, xp, xf = 0, nc, nc + nx  # the offsets of _fields
    v = xf + nx
    xn = v + ny
    uo = xn + nc
    X = carray(x, (uo + 1,))
    if obs:  # KalmanObserver.correct: x̂(k|k) = x̂(k|k−1) + (y − c·x̂(k|k−1))·l
        s = X[xp] * P[ocy]
        for j in range(1, nx):
            s = s + X[xp + j] * P[ocy + j]
        inn = Y[int(P[_YOUT])] - s
        for i in range(nx):
            X[xf + i] = X[xp + i] + inn * P[ol + i]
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
    if obs:  # KalmanObserver.predict with the clipped command
        a = min(max(c, -P[_LIM]), P[_LIM])
        for i in range(nx):
            s = X[xf] * P[oad + i * nx]
            for j in range(1, nx):
                s = s + X[xf + j] * P[oad + i * nx + j]
            X[xp + i] = s + a * P[obd + i]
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
            blocks += [ob.c, ob.l[:, 0], ob.a_d, ob.b_d[:, 0]]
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

    def leave(self) -> None:
        """Leave the numpy law as its class is after the run that ended in ``self.state``."""
        law, x = self._law, self.state
        lin = law.inner if isinstance(law, ObservedLaw) else law
        assert isinstance(lin, LinearCompensator)
        lin.xi = x[:, self._f["xi"]].copy()
        if isinstance(law, ObservedLaw):
            law.observer.x_pred = x[:, self._f["x_pred"]].copy()
            law.observer.x_filt = x[:, self._f["x_filt"]].copy()

    def failed(self, code: int, t: float) -> FunnelMjError:
        """The numpy law's error for the sample that returned ``code`` at ``t`` [s]."""
        law = self._law
        lin = law.inner if isinstance(law, ObservedLaw) else law
        return not_finite(lin, t, self.state[:, self._f["u"]].copy())


def compiled_twin(law: ControlLaw) -> CompiledLinear | None:
    """``law``'s compiled twin on the acc92 plant, or None (:func:`why_not` says why)."""
    if why_not(law) is not None:
        return None
    assert isinstance(law, LinearCompensator | ObservedLaw)
    return CompiledLinear(law)
