"""PI-like extension (spec §5): ``u'(t) = u(t) + (1/T_I)·∫₀ᵗ u(τ) dτ`` per channel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import batch, positive

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class PIParams:
    """Parameters of the PI-like extension.

    Attributes:
        t_i: integral time T_I [s] > 0, scalar or per channel.
        anti_windup: conditional integration — a channel stops integrating while its actuator
            saturates and the new input would push it further into saturation (off by default,
            as in the paper).
    """

    t_i: float | tuple[float, ...] = 0.1
    anti_windup: bool = False

    def __post_init__(self) -> None:
        positive("pi.t_i", self.t_i)


class PIExtension:
    """Batch-vectorised PI block after a funnel (or ERC) controller.

    The integral is updated with the current sample before the output is formed (backward
    Euler), so ``u' = u + I/T_I`` with ``I ← I + dt·u``; the arithmetic is
    :func:`~funnel_mj.controllers.funnel_kernels.pi_output`.

    Args:
        params: PI parameters.
        n_channels: number of channels.
        dt: controller sample period [s].
    """

    def __init__(self, params: PIParams, n_channels: int, dt: float) -> None:
        self.params = params
        self.n_channels = int(n_channels)
        self.dt = float(positive("dt", dt))
        self._t_i = np.broadcast_to(np.asarray(params.t_i, float), (self.n_channels,)).copy()
        from . import funnel_kernels  # numba: compiled (or loaded from its cache) only where used

        self._k = funnel_kernels
        self.reset()

    def reset(self, nsim: int = 1, u0: ArrayLike | None = None) -> None:
        """Fresh integral; with ``u0`` (nsim, m) the output at u = 0 equals ``u0`` at t = 0."""
        self.nsim = int(nsim)
        if u0 is None:
            self.integral = np.zeros((self.nsim, self.n_channels))
        else:
            self.integral = batch("u0", u0, self.nsim, self.n_channels) * self._t_i

    def step(self, u: ArrayLike, saturated: BoolArray | None = None) -> FloatArray:
        """u' for this sample's funnel output ``u`` (nsim, m); ``saturated``: the previous
        sample's flags (anti-windup; None: none saturated)."""
        uu = np.ascontiguousarray(batch("pi input", u, self.nsim, self.n_channels))
        aw = self.params.anti_windup and saturated is not None
        sat = np.zeros(uu.shape) if saturated is None else np.asarray(saturated, dtype=np.float64)
        sat = np.ascontiguousarray(np.broadcast_to(sat, uu.shape))
        integral, out = np.array(self.integral, dtype=np.float64), np.empty_like(uu)
        self._k.pi_batch(self.dt, aw, self._t_i, uu, sat, integral, out)
        self.integral = integral
        return out
