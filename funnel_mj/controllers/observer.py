"""A state observer on the measured output, for laws that need the full state from fewer sensors.

Steady-state discrete Kalman filter in current-estimator form on the *nominal* linear model (ZOH at
the controller period): correct with ``y``, the law reads ``x̂(k|k)``, predict with the clipped
applied input. It starts at ``x̂ = 0``. A law that uses it is model-based and its outputs say so.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._checks import finite
from ..errors import FunnelMjError
from ._common import _matvec
from .base import BoolArray, ControlLaw, FloatArray, Signals
from .laws import FunnelLaw


class KalmanObserver:
    """Batch steady-state Kalman filter (see the module docstring).

    Args:
        a_d, b_d: discrete model (n, n), (n, 1). c: output row (1, n).
        g_w: how the process noise enters (n, p); w_var: its variances (p,) per sample.
        v_var: measurement noise variance > 0.
        state_keys: names of the n estimated states (what the wrapped law reads).
        output_key: the measured signal y.
        input_limit: the actuator's |u| limit (the prediction uses the clipped input).
    """

    def __init__(
        self,
        a_d: ArrayLike,
        b_d: ArrayLike,
        c: ArrayLike,
        g_w: ArrayLike,
        w_var: Sequence[float],
        v_var: float,
        state_keys: Sequence[str],
        output_key: str,
        input_limit: float,
    ) -> None:
        self.a_d, self.b_d, self.c = (finite(n, v) for n, v in (("A", a_d), ("B", b_d), ("C", c)))
        gw, w = finite("observer.g_w", g_w), finite("observer.w_var", list(w_var))
        if np.any(w < 0) or not (np.isfinite(v_var) and v_var > 0):
            raise FunnelMjError(
                f"observer: w_var = {list(w_var)!r} must be >= 0 and v_var = {v_var!r} > 0"
            )
        import scipy.linalg  # here, not at import: scipy.linalg is slow to import

        q = gw @ np.diag(w) @ gw.T
        try:
            p = scipy.linalg.solve_discrete_are(self.a_d.T, self.c.T, q, np.array([[v_var]]))
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise FunnelMjError(f"observer: filter Riccati equation unsolvable: {exc}") from None
        self.l = p @ self.c.T / float((self.c @ p @ self.c.T)[0, 0] + v_var)  # (n, 1)
        self.keys, self.output_key = tuple(state_keys), output_key
        self.input_limit = float(input_limit)
        self.reset()

    def reset(self, nsim: int = 1) -> None:
        """x̂ = 0 for ``nsim`` simulations."""
        self.x_pred = np.zeros((nsim, self.a_d.shape[0]))

    def correct(self, meas: Signals) -> dict[str, FloatArray]:
        """x̂(k|k) from y(k); returns it as the named (nsim, 1) states."""
        y = np.asarray(meas[self.output_key], dtype=np.float64)
        innovation = y - _matvec(self.c, self.x_pred)
        self.x_filt = self.x_pred + innovation * self.l[:, 0]
        return {k: self.x_filt[:, i : i + 1].copy() for i, k in enumerate(self.keys)}

    def predict(self, u: FloatArray) -> None:
        """x̂(k+1|k) with the clipped command ``u`` (nsim, 1)."""
        applied = np.clip(u, -self.input_limit, self.input_limit)
        self.x_pred = _matvec(self.a_d, self.x_filt) + applied * self.b_d[:, 0]


class ObservedLaw(ControlLaw):
    """``inner`` fed with the observer's estimate instead of the measured state.

    Signals: the inner law's, plus ``"x_hat"`` (nsim, n). Model-based (the observer's model).
    """

    model_based = True

    def __init__(self, inner: ControlLaw, observer: KalmanObserver) -> None:
        super().__init__(inner.n_channels, inner.dt)
        self.inner, self.observer = inner, observer

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh inner law and x̂ = 0."""
        self.nsim = int(nsim)
        self.inner.reset(nsim, u0)
        self.observer.reset(nsim)
        self.signals = {}

    def step(
        self, t: float, meas: Signals, ref: Signals, saturated: BoolArray | None = None
    ) -> FloatArray:
        """Correct, run the inner law on x̂, predict; returns the command (nsim, 1)."""
        u = self.inner.step(t, self.observer.correct(meas), ref, saturated)
        self.observer.predict(u)
        self.signals = dict(self.inner.signals) | {"x_hat": self.observer.x_filt.copy()}
        return u


class ObservedFunnelLaw(FunnelLaw):
    """:class:`FunnelLaw` on the observer's estimate (funnel signals and violations as usual).

    Args:
        observer: the state observer.
        *args, **kwargs: as :class:`FunnelLaw`.

    Model-based: the observer runs the nominal plant model (``model_based`` is True).
    """

    model_based = True

    def __init__(self, observer: KalmanObserver, *args: Any, **kwargs: Any) -> None:
        self.observer = observer
        super().__init__(*args, **kwargs)

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh funnel law and x̂ = 0."""
        super().reset(nsim, u0)
        self.observer.reset(self.nsim)

    def check_initial(
        self,
        meas: Signals,
        ref: Signals,
        key: str = "controller.boundary.f0",
        si_per_unit: float = 1.0,
    ) -> None:
        """The funnel must contain the initial error of the *estimate* (x̂ = 0 at the start)."""
        saved = self.observer.x_pred.copy()
        super().check_initial(self.observer.correct(meas), ref, key, si_per_unit)
        self.observer.x_pred = saved

    def step(
        self, t: float, meas: Signals, ref: Signals, saturated: BoolArray | None = None
    ) -> FloatArray:
        """Correct, one funnel sample on x̂, predict; returns the command (nsim, 1)."""
        u = super().step(t, self.observer.correct(meas), ref, saturated)
        self.observer.predict(u)
        self.signals["x_hat"] = self.observer.x_filt.copy()
        return u
