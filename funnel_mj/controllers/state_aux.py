"""Auxiliary output ``y' = kᵀx`` on the full state of the ACC benchmark plant (relative degree 1).

Like the paper's two-mass output (32): y' has relative degree one and stable zero dynamics for every
spring and pair of masses iff ``k3 > 0, k1 > 0, k1 + k2 > 0, k3 + k4 > 0, k1·k4 > k2·k3``
(derivation in ``docs/acc92.md``), so the plain FC applies to the relative-degree-4 plant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._checks import finite
from ..errors import FunnelMjError
from .base import Signals

FloatArray = NDArray[np.float64]
KEYS = ("x1", "x2", "v1", "v2")


def zero_dynamics_polynomial(
    k_vec: tuple[float, float, float, float], k: float, m2: float
) -> FloatArray:
    """Coefficients of N(s) (highest power first) for spring ``k`` [N/m] and mass ``m2`` [kg]."""
    k1, k2, k3, k4 = k_vec
    return np.array([m2 * k3, m2 * k1, k * (k3 + k4), k * (k1 + k2)], dtype=np.float64)


@dataclass(frozen=True)
class StateAuxOutput:
    """``y' = k1·x1 + k2·x2 + k3·v1 + k4·v2`` with reference ``y'* = (k1 + k2)·x2*``.

    Attributes:
        k: (k1 [1/m·…], k2, k3, k4): the weights of x1, x2 [m] and v1, v2 [m/s]; y' is in N-free
            units of "m/s" when k3 = 1.

    Raises:
        FunnelMjError: k not 4 finite numbers, or it violates k3 > 0, k1 > 0, k1 + k2 > 0,
            k3 + k4 > 0, k1·k4 > k2·k3 (the message names the broken inequality).
    """

    k: tuple[float, float, float, float] = (1.0, 0.0, 1.0, 0.0)

    def __post_init__(self) -> None:
        arr = finite("aux.k", self.k)
        if arr.shape != (4,):
            raise FunnelMjError(f"aux.k: expected 4 values [k1, k2, k3, k4], got shape {arr.shape}")
        k1, k2, k3, k4 = (float(v) for v in arr)
        rules = (
            (k3 > 0, f"aux.k[2] = {k3!r}: relative degree one needs k3 > 0"),
            (k1 > 0, f"aux.k[0] = {k1!r}: stable zero dynamics need k1 > 0"),
            (k1 + k2 > 0, f"aux.k[1] = {k2!r}: stable zero dynamics need k2 > -k1 = {-k1!r}"),
            (k3 + k4 > 0, f"aux.k[3] = {k4!r}: stable zero dynamics need k4 > -k3 = {-k3!r}"),
            (
                k1 * k4 > k2 * k3,
                f"aux.k = {[k1, k2, k3, k4]!r}: stable zero dynamics need k1*k4 > k2*k3 "
                f"({k1 * k4!r} <= {k2 * k3!r})",
            ),
        )
        for ok, msg in rules:
            if not ok:
                raise FunnelMjError(msg)
        object.__setattr__(self, "k", (k1, k2, k3, k4))

    @property
    def n(self) -> int:
        """One channel."""
        return 1

    def output(self, meas: Signals) -> FloatArray:
        """y' (nsim, 1), summed in the fixed order x1, x2, v1, v2."""
        out = self.k[0] * np.asarray(meas[KEYS[0]], float)
        for w, key in zip(self.k[1:], KEYS[1:], strict=True):
            out = out + w * np.asarray(meas[key], float)
        return np.asarray(out)

    def error(self, meas: Signals, ref: Signals) -> FloatArray:
        """``y'* − y'``, shape (nsim, 1)."""
        y_ref = (self.k[0] + self.k[1]) * np.asarray(ref["x2"], float)
        return np.asarray(y_ref - self.output(meas))
