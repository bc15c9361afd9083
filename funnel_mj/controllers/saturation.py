"""Saturation-aware funnel control: the funnel widens with the command's saturation excess.

The widening ``ẇ = −w/T_w + ∂F_des(t)·x(t)/T_g`` (x: the normalised excess of the previous
command) returns by itself; it is this project's own rule with Berger's objective, not a published
law (sources, discretisation and properties: ``docs/saturation.md``). With an input inside its
limit the law is the plain :class:`FunnelController` bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import batch, positive_scalar
from ..errors import FunnelMjError
from .base import BoolArray, ControlLaw, Signals
from .boundaries import Boundary
from .funnel import FunnelController, FunnelParams
from .laws import FunnelLaw

FloatArray = NDArray[np.float64]
SNAP_FRACTION = 1e-3
"""A widening below this fraction of ∂F_des, with no excess, is set to 0 (customer funnel)."""


@dataclass(frozen=True)
class WideningParams:
    """Parameters of the funnel widening.

    Attributes:
        recover_time_s: T_w > 0 [s], time constant of the return to the customer funnel.
        growth_time_s: T_g > 0 [s]: an excess of the whole limit (x = 1) held for T_g widens the
            funnel by about ∂F_des (for T_g ≪ T_w).
    """

    recover_time_s: float = 0.05
    growth_time_s: float = 0.01

    def __post_init__(self) -> None:
        for key, raw in (
            ("recover_time_s", self.recover_time_s),
            ("growth_time_s", self.growth_time_s),
        ):
            positive_scalar(f"controller.saturation.{key}", raw)


class SaturationFunnelController(FunnelController):
    """:class:`FunnelController` whose boundary widens with the saturation excess of the command.

    Args:
        params: the funnel parameters (as for the plain controller).
        widening: the widening parameters.
        boundary: the customer funnel ∂F_des.
        n_channels: number of error channels m.
        dt: controller sample period [s].
        limit: |input| limit û per channel (scalar or (m,)); None or inf: no limit (w ≡ 0).
    """

    customer_funnel = True

    def __init__(
        self,
        params: FunnelParams,
        widening: WideningParams,
        boundary: Boundary,
        n_channels: int,
        dt: float,
        limit: ArrayLike | None = None,
    ) -> None:
        if params.restart_f0_factor is not None:
            raise FunnelMjError("controller.saturation: not available with boundary.f0_factor")
        self.widening = widening
        self.dt = float(dt)
        self._decay = math.exp(-self.dt / widening.recover_time_s)
        self._gain = (1.0 - self._decay) * widening.recover_time_s / widening.growth_time_s
        lim = np.inf if limit is None else limit
        self.limit = np.broadcast_to(np.asarray(lim, dtype=np.float64), (n_channels,)).copy()
        super().__init__(params, boundary, n_channels)

    def reset(self, nsim: int = 1) -> None:
        """Fresh state: no widening, no excess seen, statistics cleared."""
        super().reset(nsim)
        self.w = np.zeros((self.nsim, self.n_gains))
        self.growth = np.zeros((self.nsim, self.n_gains))
        self.max_widening = np.zeros(self.nsim)
        self.widened_samples = np.zeros(self.nsim, dtype=np.int64)

    def excess(self, v: ArrayLike) -> FloatArray:
        """Normalised saturation excess ``‖(v − sat(v))/û‖`` per gain of command ``v`` (nsim, m)."""
        cmd = np.asarray(v, dtype=np.float64).reshape(self.nsim, self.n_channels)
        x = np.maximum(np.abs(cmd) - self.limit, 0.0) / self.limit
        x = np.where(np.isfinite(self.limit), x, 0.0)
        if self.params.mode == "mimo":
            return np.asarray(np.sqrt((x * x).sum(axis=1, keepdims=True)), dtype=np.float64)
        return np.asarray(x, dtype=np.float64)

    def set_command(self, v: ArrayLike | None, t_prev: float) -> None:
        """The previous sample's command ``v`` (nsim, m), issued at ``t_prev`` [s] (None: none)."""
        if v is None:
            self.growth = np.zeros((self.nsim, self.n_gains))
            return
        x = self.excess(v)
        if not np.any(x > 0.0):
            self.growth = np.zeros((self.nsim, self.n_gains))
            return
        f_prev = np.broadcast_to(self.boundary.value(t_prev - self.t_start), x.shape)
        self.growth = self._gain * f_prev * x

    def step(self, t: float, e: ArrayLike) -> FloatArray:
        """Widen / return, then the plain FC step on the widened funnel; returns u (nsim, m)."""
        err = batch("funnel error", e, self.nsim, self.n_channels)
        if not np.all(np.isfinite(err)):
            raise FunnelMjError(f"funnel error at t = {t:.6g} s is not finite: {err!r}")
        n = self.norm(err)
        f_des = np.broadcast_to(self.boundary.value(t - self.t_start), n.shape)
        w = self.w
        g = self.growth
        if np.any(g > 0.0) or np.any(w > 0.0):  # else w stays exactly 0 (plain FC)
            w = w * self._decay + g
            w = np.where((w < SNAP_FRACTION * f_des) & (g <= 0.0), 0.0, w)
            self.w = w
        f = f_des + w
        u = self._feedback(t, f, n, err)
        wmax = w.max(axis=1)
        np.maximum(self.max_widening, wmax, out=self.max_widening)
        self.widened_samples += wmax > 0.0
        self.signals["boundary_customer"] = np.array(f_des, dtype=np.float64)
        self.signals["widening"] = w.copy()
        return u

    def widening_stats(self) -> dict[str, FloatArray]:
        """Per simulation: ``max_funnel_widening`` (error unit, SI) and ``widened_s`` [s]."""
        return {
            "max_funnel_widening": self.max_widening.copy(),
            "widened_s": np.asarray(self.widened_samples * self.dt, dtype=np.float64),
        }


class SaturationFunnelLaw(FunnelLaw):
    """:class:`FunnelLaw` with a :class:`SaturationFunnelController` core.

    The law's own previous command (its output, before the plant's limit) drives the widening;
    everything else (auxiliary output, PI, anti-windup) is the plain law's.
    """

    core: SaturationFunnelController

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh state (no previous command)."""
        super().reset(nsim, u0)
        self._v_prev: FloatArray | None = None
        self._t_prev = 0.0

    def restart_clock(self) -> None:
        """Fresh core and restart schedule; the previous command is forgotten."""
        super().restart_clock()
        self._v_prev = None

    def step(
        self,
        t: float,
        meas: Signals,
        ref: Signals,
        saturated: BoolArray | None = None,
    ) -> FloatArray:
        """One sample: widening from the previous command's excess, then the plain law."""
        self.core.set_command(self._v_prev, self._t_prev)
        v = FunnelLaw.step(self, t, meas, ref, saturated)
        self._v_prev, self._t_prev = v.copy(), float(t)
        return v


def widening_stats(law: ControlLaw) -> dict[str, FloatArray] | None:
    """The widening statistics of ``law`` (None for a law without widening)."""
    core = getattr(law, "core", None)
    return core.widening_stats() if isinstance(core, SaturationFunnelController) else None
