"""Seeded sensor model: additive Gaussian noise, quantisation and a delay of whole samples.

MuJoCo's own sensor ``noise`` attribute does nothing in simulation, so measured signals pass
through this model instead. All operations are batch-vectorised over a leading simulation axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import positive
from ..errors import FunnelMjError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SensorSpec:
    """One measured channel group.

    Attributes:
        noise_std: standard deviation of additive white Gaussian noise (signal unit), ≥ 0.
        quantum: quantisation step (signal unit), ≥ 0 (0 = none); applied after the noise.
        delay_samples: pure delay in controller samples, ≥ 0.
    """

    noise_std: float = 0.0
    quantum: float = 0.0
    delay_samples: int = 0

    def __post_init__(self) -> None:
        positive("sensor.noise_std", self.noise_std, allow_zero=True)
        positive("sensor.quantum", self.quantum, allow_zero=True)
        if int(self.delay_samples) != self.delay_samples or self.delay_samples < 0:
            raise FunnelMjError(
                f"sensor.delay_samples = {self.delay_samples!r}: allowed values are integers >= 0"
            )

    @property
    def ideal(self) -> bool:
        """True when the sensor passes the signal unchanged."""
        return self.noise_std == 0 and self.quantum == 0 and self.delay_samples == 0


class Sensor:
    """Stateful, seeded realisation of a :class:`SensorSpec` for a (nsim, k) signal.

    Args:
        spec: noise, quantisation and delay.
        rng: the generator that draws the noise (one per run, seeded by the scenario).
    """

    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self._buffer: list[FloatArray] = []

    def reset(self) -> None:
        """Empty the delay line (it refills with the first measurement)."""
        self._buffer = []

    def __call__(self, x: ArrayLike) -> FloatArray:
        """Measure the true signal ``x``; returns a fresh array of the same shape."""
        y = np.array(x, dtype=np.float64, copy=True)
        s = self.spec
        if s.ideal:
            return y
        if s.noise_std > 0:
            y += self.rng.normal(0.0, s.noise_std, size=y.shape)
        if s.quantum > 0:
            y = np.round(y / s.quantum) * s.quantum
        if s.delay_samples > 0:
            if not self._buffer:
                self._buffer = [y.copy() for _ in range(s.delay_samples)]
            self._buffer.append(y)
            y = self._buffer.pop(0)
        return y
