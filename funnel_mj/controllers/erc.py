"""Error Reference Control (ERC), SISO (spec §6).

Error reference (18) ``e*(t) = e(0)·exp(−t/T_exp)``, tube (22)/(23), gain (21), law (19)
``u = α·(e − e*)`` and damping scaling (24) with ė from a first-order filtered derivative. The
exponentials are evaluated here with numpy, the rest in
:func:`funnel_mj.controllers.kernels.erc_output`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import batch, positive
from ..errors import FunnelMjError
from .boundaries import Decay, ErcTube
from .funnel import ViolationLog
from .rules import tube_margin

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ErcParams:
    """ERC parameters (scalars or per channel).

    Attributes:
        t_exp: error-reference time constant T_exp [s] > 0.
        psi_0: minimal scaling Ψ_0 ≥ 1 (output unit).
        psi_d: damping-scaling factor Ψ_D ≥ 0.
        psi_d_max: saturation Ψ_D,max ≥ 0 of the damping term (output unit).
        derivative_tc: time constant of the filter that gives ė [s] > 0.
        alpha_max: gain cap > 0.
        floor_fraction: distance floor as a fraction of the tube half-width, in (0, 1).
    """

    t_exp: float = 0.3
    psi_0: float = 10.0
    psi_d: float = 0.0
    psi_d_max: float = 0.0
    derivative_tc: float = 0.005
    alpha_max: float = np.inf
    floor_fraction: float = 1e-3

    def __post_init__(self) -> None:
        positive("erc.t_exp", self.t_exp)
        psi0 = positive("erc.psi_0", self.psi_0)
        if np.any(psi0 < 1):
            raise FunnelMjError(f"erc.psi_0 = {self.psi_0!r}: allowed range is >= 1 (spec (24))")
        positive("erc.psi_d", self.psi_d, allow_zero=True)
        positive("erc.psi_d_max", self.psi_d_max, allow_zero=True)
        positive("erc.derivative_tc", self.derivative_tc)
        if not self.alpha_max > 0:
            raise FunnelMjError(f"erc.alpha_max = {self.alpha_max!r}: allowed range is > 0")
        if not 0 < self.floor_fraction < 1:
            raise FunnelMjError(
                f"erc.floor_fraction = {self.floor_fraction!r}: allowed range is (0, 1)"
            )


def damping_scaling(
    psi_0: ArrayLike, psi_d: ArrayLike, psi_d_max: ArrayLike, dev: ArrayLike, dev_rate: ArrayLike
) -> FloatArray:
    """(24): ``clip(Ψ_D·dev·dev_rate, 0, Ψ_D,max) + Ψ_0`` with dev = e − e*, dev_rate = ė − ė*."""
    raw = np.asarray(psi_d, float) * np.asarray(dev, float) * np.asarray(dev_rate, float)
    return np.asarray(np.clip(raw, 0.0, psi_d_max) + psi_0)


class ErcController:
    """Batch-vectorised SISO ERC on ``n_channels`` independent channels.

    Args:
        params: ERC parameters.
        tube: the tube around e*.
        n_channels: number of channels.
        dt: controller sample period [s] (for the derivative filter).
    """

    def __init__(self, params: ErcParams, tube: ErcTube, n_channels: int, dt: float) -> None:
        self.params = params
        self.tube = tube
        self.n_channels = int(n_channels)
        self.dt = float(positive("dt", dt))
        shape = (self.n_channels,)
        try:
            self._t_exp = np.broadcast_to(np.asarray(params.t_exp, float), shape).copy()
            self._psi0 = np.broadcast_to(np.asarray(params.psi_0, float), shape).copy()
            self._mu = np.broadcast_to(tube.mu, shape).copy()
        except ValueError:
            raise FunnelMjError(
                f"erc: t_exp, psi_0 and tube.mu must be scalars or shape {shape}"
            ) from None
        from . import kernels  # numba: compiled (or loaded from its cache) only where used

        self._kernels = kernels
        self._channel = self.channel_params()
        self.reset()

    def channel_params(self) -> tuple[FloatArray, ...]:
        """Per-channel (n,) T_exp, Ψ_0, μ, Ψ_D, Ψ_D,max, T_f and 1 − exp(−dt/T_f) (the kernel's)."""
        p, shape = self.params, (self.n_channels,)
        c_filt = 1.0 - np.exp(-self.dt / np.asarray(p.derivative_tc, float))
        extra = (p.psi_d, p.psi_d_max, p.derivative_tc, c_filt)
        per_channel = (np.broadcast_to(np.asarray(v, float), shape).copy() for v in extra)
        return (self._t_exp, self._psi0, self._mu, *per_channel)

    def decays(self) -> tuple[Decay, Decay]:
        """The tube's κ̄ and κ̲."""
        return self.tube.kappa_upper, self.tube.kappa_lower

    def reset(self, nsim: int = 1) -> None:
        """Fresh state; e(0) is taken from the first sample after reset or restart."""
        self.nsim = int(nsim)
        self.t_start = np.zeros((self.nsim, 1))
        self.e0 = np.zeros((self.nsim, self.n_channels))
        self._filt = np.zeros((self.nsim, self.n_channels))
        self._pending = True
        self.violations = ViolationLog()
        self.signals: dict[str, FloatArray] = {}

    def carry_on(self, elapsed: float) -> None:
        """Keep the tube (e(0), filter, its time origin moved back by ``elapsed`` [s]) for a run
        that starts ``elapsed`` after it; fresh violation log."""
        self.t_start -= elapsed
        self.violations = ViolationLog()
        self.signals = {}

    def restart(self, t: float) -> None:
        """Restart e* at run time ``t`` from the error measured at the next sample."""
        self.t_start[:] = t
        self._pending = True

    def step(self, t: float, e: ArrayLike) -> FloatArray:
        """Output ``u = α(e − e*)`` for error ``e`` (nsim, m) at run time ``t`` [s]."""
        err = batch("erc error", e, self.nsim, self.n_channels)
        if not np.all(np.isfinite(err)):
            raise FunnelMjError(f"erc error at t = {t:.6g} s is not finite: {err!r}")
        p, k = self.params, self._kernels
        tau = t - self.t_start
        E = np.broadcast_to(np.exp(-tau / self._t_exp), err.shape)
        KU, KL = (np.broadcast_to(d.value(tau), err.shape) for d in self.decays())
        c = np.ascontiguousarray
        e_star, upper, lower, alpha, psi, u = (np.empty_like(err) for _ in range(6))
        k.erc_batch(
            *self._channel, p.floor_fraction, p.alpha_max, self._pending, c(E), c(KU),
            c(KL), c(err), self.e0, self._filt, e_star, upper, lower, alpha, psi, u,
        )  # fmt: skip
        self._pending = False
        margin = tube_margin(err, upper, lower)
        if np.any(margin <= 0.0):
            self.violations.record(t, margin, None)
        self.signals = {
            "error": err.copy(),
            "error_reference": e_star,
            "boundary_upper": upper,
            "boundary_lower": lower,
            "distance": margin,
            "gain": alpha,
            "psi": psi,
            "u": u,
        }
        return np.asarray(u.copy())
