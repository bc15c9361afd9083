"""Saturation-aware funnel control: a funnel that widens while the input saturates, and returns.

Source and what was verified (see ``docs/saturation.md``):

* T. Berger, "An improved input-constrained funnel controller for nonlinear systems",
  arXiv:2506.18417 (https://arxiv.org/html/2506.18417v1), problem statement read in the arXiv
  introduction: the plant input is ``u = sat(v)`` with ``sat(v) = v`` for ``‖v‖ ≤ θ`` and a
  known, bounded ``sat``; the error must stay in the *desired* funnel ``ψ_des = a·e^{−bt} + c``
  while the saturation is inactive, and the actual funnel ``ψ`` may widen dynamically while it is
  active. Hopfe, Ilchmann & Ryan, "Funnel control with saturation: linear MIMO systems", IEEE TAC
  55(2) 2010 (catalogue abstract): a saturating error feedback with a gain that precludes contact
  with the funnel boundary, under a feasibility condition.
* **Not verified:** Berger's ψ-dynamics, his control law and parameter rules, and Hopfe et al.'s
  feasibility inequality (only abstracts and the problem statement could be read). The widening
  rule below is therefore *this project's own* discrete-time design with the verified objective,
  not a published law.

The law (per gain: MIMO one widening for ‖e‖, SISO one per channel), at controller sample k with
desired (customer) funnel ``∂F_des(t)``, widening ``w_k ≥ 0`` and ``σ_k`` = "the input saturated at
the previous sample" (MIMO: any channel; SISO: that channel)::

    need_k = ‖e_k‖ / (1 − m) − ∂F_des(t_k)                    keep the distance m·∂F to the error
    w_k = max(w_{k−1}, need_k)                                 while σ_k (widen, never narrow)
    w_k = max(w_{k−1}·exp(−Δt/T_w), need_k)    while not σ_k and w_{k−1} > 0 (return, but never
                                               closer to the error than m·∂F)
    w_k = 0                                    while not σ_k and w_{k−1} = 0
    w_k = 0   if it fell below 1e-3·∂F_des and need_k ≤ 0    (snap: back in the customer funnel)
    ∂F_k = ∂F_des(t_k) + w_k;  α_k = Ψ/(∂F_k − ‖e_k‖);  u_k = α_k·e_k    (plain FC, (5) and (7))

Properties (tests: ``tests/test_saturation.py``):

* w never becomes positive without saturation, so with an input that never saturates ``w ≡ 0`` and
  ``∂F_k = ∂F_des + 0.0`` — the output equals the plain :class:`FunnelController` bit for bit.
* While the input saturates (and while w > 0) the error keeps the distance ``m·∂F_k`` at every
  sample, so no sample leaves the widened funnel; the funnel part of the command is then bounded,
  ``‖u‖ ≤ Ψ(1 − m)/m`` (m = 1/2: ``‖u‖ ≤ Ψ``).
* After the saturation ends, w decays with time constant ``T_w`` (no faster than the error comes
  back) and snaps to 0: the run is back in the customer funnel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import batch, scalar
from ..errors import FunnelMjError
from .base import BoolArray, ControlLaw, Signals
from .boundaries import Boundary
from .funnel import FunnelController, FunnelParams
from .laws import FunnelLaw

FloatArray = NDArray[np.float64]
SNAP_FRACTION = 1e-3
"""A widening below this fraction of ∂F_des is set to 0 (the run is back in the customer funnel)."""


@dataclass(frozen=True)
class WideningParams:
    """Parameters of the funnel widening.

    Attributes:
        margin: m ∈ (0, 1), the distance kept between the error and the widened boundary while
            the input saturates, as a fraction of the widened boundary.
        recover_time_s: T_w > 0 [s], time constant of the return to the customer funnel.
    """

    margin: float = 0.1
    recover_time_s: float = 0.05

    def __post_init__(self) -> None:
        m = scalar("controller.saturation.margin", self.margin)
        if not 0 < m < 1:
            raise FunnelMjError(
                f"controller.saturation.margin = {self.margin!r}: allowed range is (0, 1)"
            )
        tw = scalar("controller.saturation.recover_time_s", self.recover_time_s)
        if not tw > 0:
            raise FunnelMjError(
                f"controller.saturation.recover_time_s = {self.recover_time_s!r}: allowed "
                "range is > 0"
            )


class SaturationFunnelController(FunnelController):
    """:class:`FunnelController` whose boundary widens while the input saturates.

    Args:
        params: the funnel parameters (as for the plain controller).
        widening: the widening parameters.
        boundary: the customer funnel ∂F_des.
        n_channels: number of error channels m.
        dt: controller sample period [s].
    """

    def __init__(
        self,
        params: FunnelParams,
        widening: WideningParams,
        boundary: Boundary,
        n_channels: int,
        dt: float,
    ) -> None:
        if params.restart_f0_factor is not None:
            raise FunnelMjError("controller.saturation: not available with boundary.f0_factor")
        self.widening = widening
        self.dt = float(dt)
        self._decay = math.exp(-self.dt / widening.recover_time_s)
        super().__init__(params, boundary, n_channels)

    def reset(self, nsim: int = 1) -> None:
        """Fresh state: no widening, no saturation seen, statistics cleared."""
        super().reset(nsim)
        self.w = np.zeros((self.nsim, self.n_gains))
        self.sat_prev = np.zeros((self.nsim, self.n_gains), dtype=np.bool_)
        self.max_widening = np.zeros(self.nsim)
        self.widened_samples = np.zeros(self.nsim, dtype=np.int64)

    def set_saturation(self, saturated: BoolArray | None) -> None:
        """Per-channel saturation flags of the previous sample (None: none saturated)."""
        if saturated is None:
            self.sat_prev[:] = False
            return
        s = np.asarray(saturated, dtype=np.bool_).reshape(self.nsim, self.n_channels)
        flags = s.any(axis=1, keepdims=True) if self.params.mode == "mimo" else s.copy()
        self.sat_prev = np.asarray(flags, dtype=np.bool_)

    def step(self, t: float, e: ArrayLike) -> FloatArray:
        """Widen / recover, then the plain FC step on the widened funnel; returns u (nsim, m)."""
        err = batch("funnel error", e, self.nsim, self.n_channels)
        if not np.all(np.isfinite(err)):
            raise FunnelMjError(f"funnel error at t = {t:.6g} s is not finite: {err!r}")
        n = self.norm(err)
        f_des = np.broadcast_to(self.boundary.value(t - self.t_start), n.shape)
        need = n / (1.0 - self.widening.margin) - f_des
        w = self.w
        if np.any(self.sat_prev) or np.any(w > 0.0):  # else w stays exactly 0 (plain FC)
            widen = np.maximum(w, need)
            back = np.where(w > 0.0, np.maximum(w * self._decay, need), 0.0)
            back = np.where((back < SNAP_FRACTION * f_des) & (need <= 0.0), 0.0, back)
            w = np.where(self.sat_prev, widen, back)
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

    The saturation flags the runner passes to ``step`` (previous sample, per channel) drive the
    widening; everything else (auxiliary output, PI, anti-windup) is the plain law's.
    """

    core: SaturationFunnelController

    def step(
        self,
        t: float,
        meas: Signals,
        ref: Signals,
        saturated: BoolArray | None = None,
    ) -> FloatArray:
        """One sample: widening from the saturation flags, then the plain law."""
        self.core.set_saturation(saturated)
        return FunnelLaw.step(self, t, meas, ref, saturated)


def widening_stats(law: ControlLaw) -> dict[str, FloatArray] | None:
    """The widening statistics of ``law`` (None for a law without widening)."""
    core = getattr(law, "core", None)
    return core.widening_stats() if isinstance(core, SaturationFunnelController) else None
