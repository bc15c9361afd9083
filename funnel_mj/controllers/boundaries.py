"""Funnel boundaries and the ERC tube, vectorised over the batch and channel axes and over time.

Equation numbers refer to Hackl, Endisch, Schröder (``shared/spec/funnel-control.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import finite, positive
from ..errors import FunnelMjError

FloatArray = NDArray[np.float64]


@runtime_checkable
class Boundary(Protocol):
    """A funnel boundary ∂F(t) = 1/φ(t) > 0 with its time derivative."""

    def value(self, t: ArrayLike) -> FloatArray:
        """∂F(t), broadcast against the boundary's parameters."""
        ...

    def derivative(self, t: ArrayLike) -> FloatArray:
        """d∂F/dt at ``t``."""
        ...

    def initial(self) -> FloatArray:
        """∂F(0) (may be infinite)."""
        ...


@dataclass(frozen=True)
class ExponentialBoundary:
    """Exponential boundary (8): ``∂F(t) = (∂F0 − ∂F∞)·exp(−t/T_E) + ∂F∞``.

    Args:
        f0: initial width ∂F0 (same unit as the error), > f_inf.
        f_inf: final width ∂F∞ > 0.
        t_e: time constant T_E [s] > 0.
    """

    f0: FloatArray
    f_inf: FloatArray
    t_e: FloatArray

    def __init__(self, f0: ArrayLike, f_inf: ArrayLike, t_e: ArrayLike) -> None:
        f0_a = positive("boundary.f0", f0)
        f_inf_a = positive("boundary.f_inf", f_inf)
        t_e_a = positive("boundary.t_e", t_e)
        if np.any(f0_a < f_inf_a):
            raise FunnelMjError(
                f"boundary.f0 = {f0!r}: must be >= boundary.f_inf = {f_inf!r} (a funnel that "
                "widens is not allowed)"
            )
        object.__setattr__(self, "f0", f0_a)
        object.__setattr__(self, "f_inf", f_inf_a)
        object.__setattr__(self, "t_e", t_e_a)

    @classmethod
    def from_specs(
        cls, delta: ArrayLike, tau_delta: ArrayLike, mu: ArrayLike, f0: ArrayLike
    ) -> ExponentialBoundary:
        """Boundary from customer specifications (Fig. 3).

        Accuracy ``delta`` reached at ``tau_delta`` [s], final accuracy ``mu``, initial width
        ``f0``; requires ``f0 > delta > mu > 0``. Then ``∂F∞ = μ`` and
        ``T_E = τ_δ / ln((∂F0 − μ)/(δ − μ))``.
        """
        d = positive("boundary.delta", delta)
        tau = positive("boundary.tau_delta", tau_delta)
        m = positive("boundary.mu", mu)
        f = positive("boundary.f0", f0)
        if np.any(d <= m):
            raise FunnelMjError(
                f"boundary.delta = {delta!r}: must be > boundary.mu = {mu!r} (delta > mu > 0)"
            )
        if np.any(f <= d):
            raise FunnelMjError(
                f"boundary.f0 = {f0!r}: must be > boundary.delta = {delta!r} (f0 > delta > mu)"
            )
        t_e = tau / np.log((f - m) / (d - m))
        return cls(f, m, t_e)

    def value(self, t: ArrayLike) -> FloatArray:
        """∂F(t)."""
        tt = np.asarray(t, dtype=np.float64)
        return np.asarray((self.f0 - self.f_inf) * np.exp(-tt / self.t_e) + self.f_inf)

    def derivative(self, t: ArrayLike) -> FloatArray:
        """d∂F/dt = −(∂F0 − ∂F∞)/T_E · exp(−t/T_E)."""
        tt = np.asarray(t, dtype=np.float64)
        return np.asarray(-(self.f0 - self.f_inf) / self.t_e * np.exp(-tt / self.t_e))

    def initial(self) -> FloatArray:
        """∂F(0) = ∂F0."""
        return np.asarray(self.f0, dtype=np.float64).copy()

    def with_f0(self, f0: ArrayLike) -> ExponentialBoundary:
        """The same shape restarted with a new initial width (T_E and ∂F∞ kept)."""
        return ExponentialBoundary(
            np.maximum(finite("boundary.f0", f0), self.f_inf), self.f_inf, self.t_e
        )


@dataclass(frozen=True)
class InfiniteStartBoundary:
    """Boundary with infinite initial width: ``∂F(t) = 1/φ(t)``, ``φ(t) = min(t/T, 1/μ)``.

    The gain starts at zero (φ(0) = 0) and the funnel reaches its final width μ at ``t = T/μ``.

    Args:
        t_ramp: T [s·(error unit)] > 0, the slope of φ is 1/T.
        mu: final width μ > 0.
    """

    t_ramp: FloatArray
    mu: FloatArray

    def __init__(self, t_ramp: ArrayLike, mu: ArrayLike) -> None:
        object.__setattr__(self, "t_ramp", positive("boundary.t_ramp", t_ramp))
        object.__setattr__(self, "mu", positive("boundary.mu", mu))

    def _phi(self, t: FloatArray) -> FloatArray:
        return np.asarray(np.minimum(np.maximum(t, 0.0) / self.t_ramp, 1.0 / self.mu))

    def value(self, t: ArrayLike) -> FloatArray:
        """∂F(t) (infinite at t = 0)."""
        phi = self._phi(np.asarray(t, dtype=np.float64))
        with np.errstate(divide="ignore"):
            return np.asarray(np.where(phi > 0, 1.0 / np.where(phi > 0, phi, 1.0), np.inf))

    def derivative(self, t: ArrayLike) -> FloatArray:
        """d∂F/dt = −T/t² while φ ramps, 0 once ∂F = μ (−inf at t = 0)."""
        tt = np.asarray(t, dtype=np.float64)
        ramping = tt < self.t_ramp / self.mu
        with np.errstate(divide="ignore"):
            d = -self.t_ramp / np.where(tt > 0, tt, 0.0) ** 2
        return np.asarray(np.where(ramping, d, 0.0))

    def initial(self) -> FloatArray:
        """∂F(0) = ∞."""
        return np.asarray(np.full(np.broadcast(self.t_ramp, self.mu).shape, np.inf))


@dataclass(frozen=True)
class Decay:
    """Design function ``κ(t) = amplitude·exp(−t/time_constant)`` (≥ 0, → 0)."""

    amplitude: float = 0.0
    time_constant: float = 1.0

    def __post_init__(self) -> None:
        positive("kappa.amplitude", self.amplitude, allow_zero=True)
        positive("kappa.time_constant", self.time_constant)

    def value(self, t: ArrayLike) -> FloatArray:
        """κ(t)."""
        return np.asarray(self.amplitude * np.exp(-np.asarray(t, float) / self.time_constant))


@dataclass(frozen=True)
class ErcTube:
    """ERC tube (22)/(23): limits ``e*(t) + μ(1 + κ̄(t))`` and ``e*(t) − μ(1 + κ̲(t))``.

    Args:
        mu: tube half-width μ > 0 (error unit), scalar or per channel.
        kappa_upper: κ̄ for the upper limit.
        kappa_lower: κ̲ for the lower limit.
    """

    mu: FloatArray
    kappa_upper: Decay
    kappa_lower: Decay

    def __init__(
        self, mu: ArrayLike, kappa_upper: Decay | None = None, kappa_lower: Decay | None = None
    ) -> None:
        object.__setattr__(self, "mu", positive("tube.mu", mu))
        object.__setattr__(self, "kappa_upper", kappa_upper or Decay())
        object.__setattr__(self, "kappa_lower", kappa_lower or Decay())

    def limits(self, t: ArrayLike, e_star: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(upper, lower) tube limits around the error reference ``e_star`` at ``t``."""
        es = np.asarray(e_star, dtype=np.float64)
        upper = es + self.mu * (1.0 + self.kappa_upper.value(t))
        lower = es - self.mu * (1.0 + self.kappa_lower.value(t))
        return np.asarray(upper), np.asarray(lower)
