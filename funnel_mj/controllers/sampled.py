"""Sampled-data (zero-order hold) funnel control with a guaranteed sampling time (Lanza et al.).

At each sample ``u_k = 0`` if ``‖e_r(t_k)‖ < λ``, else ``−β e_r/‖e_r‖²`` (``−β e_r/‖e_r‖`` beyond
1, a discrete-time guard), held until the next sample. The sampling-time bound τ* uses plant bounds
(model knowledge) only for the bound, never in the law. Source, what was checked and the
constants: ``docs/funnel_family.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import positive, scalar
from ..errors import FunnelMjError
from .base import FloatArray
from .reldeg import FamilyLaw, RelDegParams


def _eps_hat(p: float) -> float:
    """Positive root of p ε² + ε − 1 = 0 (the code's ``hat_ve``)."""
    return (math.sqrt(1.0 + 4.0 * p) - 1.0) / (2.0 * p)


def _alpha(s: float) -> float:
    return 1.0 / (1.0 - s)


def _dalpha(s: float) -> float:
    return 1.0 / (1.0 - s) ** 2


@dataclass(frozen=True)
class PlantBounds:
    """Plant-class constants for the sampling-time bound (time in the law's time unit).

    Attributes:
        f_max: bound of the drift ‖f‖ of y^{(r)} on the reachable set.
        g_min: lower bound of the high-frequency gain (⟨v, Γv⟩ ≥ g_min‖v‖²), > 0.
        g_max: upper bound ‖Γ‖.
        yref_r_max: ‖y_ref^{(r)}‖∞.
    """

    f_max: float
    g_min: float
    g_max: float
    yref_r_max: float


def sampling_time_bound(
    r: int,
    lam: float,
    phi_sup: float,
    phi_inf: float,
    dphi_rel: float,
    e0_norms: list[float],
    plant: PlantBounds,
) -> dict[str, float]:
    """β and τ* of the sampled-data funnel controller (MassOnCarZoH.m / estimate_tau.m).

    Args:
        r: relative degree, 1 or 2.
        lam: threshold λ ∈ (0, 1).
        phi_sup: ‖φ‖∞; phi_inf: inf φ > 0; dphi_rel: L = sup φ̇/φ ≥ 0.
        e0_norms: ‖e_k(0)‖, k = 1 … r.
        plant: the plant-class constants.

    Returns:
        ``beta`` (the certified input level), ``u_max`` = β/λ, ``kappa_0``, ``kappa_1``,
        ``tau_star`` and the ε's used (all in the law's time unit).
    """
    lam = scalar("lam", lam)
    if not 0 < lam < 1:
        raise FunnelMjError(f"controller.lam = {lam!r}: allowed range is (0, 1)")
    if plant.g_min <= 0:
        raise FunnelMjError(f"g_min = {plant.g_min!r}: the high-frequency gain must be > 0")
    L = float(dphi_rel)
    out: dict[str, float] = {}
    if r == 1:  # estimate_tau.m with φ̇ ≠ 0 folded in as in the r = 2 code: |φ̇ e| ≤ L
        k0 = L + phi_sup * (plant.f_max + plant.yref_r_max)
    elif r == 2:
        eps1 = max(e0_norms[0], _eps_hat(L + 1.0))
        a1 = _alpha(eps1**2)
        mu1 = L + 1.0 + a1 * eps1
        gam1 = 2.0 * _dalpha(eps1**2) * eps1**2 * mu1 + a1 * mu1
        eps2 = max(e0_norms[1], _eps_hat(L * (1.0 + a1 * eps1) + gam1))
        k0 = L * (1.0 + a1 * eps1) + phi_sup * (plant.f_max + plant.yref_r_max) + gam1
        out |= {"eps_1": eps1, "eps_2": eps2, "gamma_1": gam1}
    else:
        raise FunnelMjError(f"controller.relative_degree = {r}: the bound is implemented for 1, 2")
    beta = 2.0 * k0 / (plant.g_min * phi_inf)
    k1 = k0 + phi_sup * plant.g_max * beta / lam
    tau = min(k0 / k1**2, (1.0 - lam) / k0)
    return out | {"beta": beta, "u_max": beta / lam, "kappa_0": k0, "kappa_1": k1, "tau_star": tau}


class SampledFunnelLaw(FamilyLaw):
    """Zero-order-hold funnel controller: 0 inside ‖e_r‖ < λ, −β e_r/‖e_r‖² outside.

    Args:
        params: relative degree, mode, time unit (``gain_a`` is unused here).
        lam: threshold λ ∈ (0, 1).
        beta: input level β > 0 (output unit); ‖u‖ ≤ β/λ.
        **kwargs: as :class:`~funnel_mj.controllers.reldeg.FamilyLaw` (without PI).
    """

    def __init__(
        self, params: RelDegParams, *args: object, lam: float, beta: float, **kwargs: object
    ) -> None:
        lam_f = scalar("controller.lam", lam)
        if not 0 < lam_f < 1:
            raise FunnelMjError(f"controller.lam = {lam!r}: allowed range is (0, 1)")
        self.lam = lam_f
        self.beta = float(positive("controller.beta_a", beta))
        super().__init__(params, *args, **kwargs)  # type: ignore[arg-type]

    def _raw_output(
        self, es: list[FloatArray], norms: list[FloatArray], alphas: list[FloatArray]
    ) -> tuple[FloatArray, FloatArray]:
        e_r, n_r = es[-1], norms[-1]
        active = n_r >= self.lam
        # guard (not in the source, which keeps ‖e_r‖ < 1): outside the unit ball the input keeps
        # the magnitude β it has on the ball's surface instead of fading like β/‖e_r‖
        n_c = np.clip(n_r, self.lam, None)
        scale = np.where(active, self.beta / (n_c * np.minimum(n_c, 1.0)), 0.0)
        u = -scale * e_r
        coef = np.prod(np.stack(alphas[:-1]), axis=0) if len(alphas) > 1 else np.ones_like(n_r)
        gain = scale * coef / self._psi_now
        return np.asarray(u), np.asarray(gain)
