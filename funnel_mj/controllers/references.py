"""Reference trajectories with exact derivatives.

* :class:`PTPReference` — synchronised point-to-point move with a trapezoidal velocity profile in
  the style of the MSL ``KinematicPTP2`` block (per-axis speed and acceleration limits).
* :class:`QuinticPTPReference` — the smooth (C²) variant: a quintic ``10τ³ − 15τ⁴ + 6τ⁵`` path
  parameter, zero speed and acceleration at both ends, for the paper's "smooth" references.
* :class:`StepSequenceReference` — piecewise-constant set-points (two-mass speed steps and
  reversals); derivatives are zero between steps.

``evaluate(t)`` returns ``(pos, vel, acc)``, each of shape (n,), for a scalar time ``t`` [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import finite, per_axis, positive
from ..errors import FunnelMjError

FloatArray = NDArray[np.float64]


class Reference(Protocol):
    """A reference signal with exact first and second derivatives."""

    @property
    def n(self) -> int:
        """Number of channels."""
        ...

    def evaluate(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(value, first derivative, second derivative) at time ``t`` [s], each (n,)."""
        ...


def _endpoints(start: ArrayLike, end: ArrayLike) -> tuple[FloatArray, FloatArray]:
    q0 = finite("reference.start", start).reshape(-1)
    q1 = finite("reference.end", end).reshape(-1)
    if q0.shape != q1.shape:
        raise FunnelMjError(
            f"reference.end: expected shape {q0.shape} (as reference.start), got {q1.shape}"
        )
    return q0, q1


@dataclass(frozen=True)
class PTPReference:
    """Synchronised trapezoidal point-to-point move (MSL KinematicPTP2).

    Every axis follows ``q0 + Δq·s(t)`` with one path parameter s: accelerate at s̈_max,
    cruise at ṡ_max, decelerate; triangular when the cruise phase vanishes.

    Args:
        start: start angles [rad], (n,).
        end: end angles [rad], (n,).
        speed_max: per-axis speed limits [rad/s] > 0.
        acc_max: per-axis acceleration limits [rad/s²] > 0.
        start_time: time the move starts [s] ≥ 0.
    """

    start: FloatArray
    end: FloatArray
    speed_max: FloatArray
    acc_max: FloatArray
    start_time: float = 0.0

    def __init__(
        self,
        start: ArrayLike,
        end: ArrayLike,
        speed_max: ArrayLike,
        acc_max: ArrayLike,
        start_time: float = 0.0,
    ) -> None:
        q0, q1 = _endpoints(start, end)
        vmax = per_axis(
            "reference.speed_max_rad_s",
            positive("reference.speed_max", speed_max),
            q0.size,
            single_list=False,
        )
        amax = per_axis(
            "reference.acc_max_rad_s2",
            positive("reference.acc_max", acc_max),
            q0.size,
            single_list=False,
        )
        object.__setattr__(self, "start", q0)
        object.__setattr__(self, "end", q1)
        object.__setattr__(self, "speed_max", vmax)
        object.__setattr__(self, "acc_max", amax)
        object.__setattr__(
            self, "start_time", float(positive("reference.start_time", start_time, allow_zero=True))
        )

    @property
    def n(self) -> int:
        """Number of axes."""
        return int(self.start.shape[0])

    def _profile(self) -> tuple[float, float, float, float]:
        """(ṡ_max, s̈_max, T_a, T_e): path limits, acceleration time, move duration."""
        dq = np.abs(self.end - self.start)
        moving = dq > 0
        if not np.any(moving):
            return 0.0, 0.0, 0.0, 0.0
        sd = float(np.min(self.speed_max[moving] / dq[moving]))
        sdd = float(np.min(self.acc_max[moving] / dq[moving]))
        ta = sd / sdd
        if ta >= math.sqrt(1.0 / sdd):  # triangular
            ta = math.sqrt(1.0 / sdd)
            return sdd * ta, sdd, ta, 2.0 * ta
        return sd, sdd, ta, 1.0 / sd + ta

    @property
    def end_time(self) -> float:
        """Time the move ends [s]."""
        return self.start_time + self._profile()[3]

    def evaluate(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q, q̇, q̈) at ``t``."""
        sd, sdd, ta, te = self._profile()
        tau = t - self.start_time
        if te == 0.0 or tau <= 0.0:
            s, v, a = 0.0, 0.0, 0.0
        elif tau < ta:
            s, v, a = 0.5 * sdd * tau**2, sdd * tau, sdd
        elif tau < te - ta:
            s, v, a = 0.5 * sdd * ta**2 + sd * (tau - ta), sd, 0.0
        elif tau < te:
            r = te - tau
            s, v, a = 1.0 - 0.5 * sdd * r**2, sdd * r, -sdd
        else:
            s, v, a = 1.0, 0.0, 0.0
        dq = self.end - self.start
        return self.start + dq * s, dq * v, dq * a


@dataclass(frozen=True)
class QuinticPTPReference:
    """Smooth (C²) synchronised move: ``q0 + Δq·(10τ³ − 15τ⁴ + 6τ⁵)``, ``τ = (t − t0)/T``.

    Args:
        start: start angles, (n,).
        end: end angles, (n,).
        duration: move time T [s] > 0.
        start_time: t0 [s] ≥ 0.
    """

    start: FloatArray
    end: FloatArray
    duration: float
    start_time: float = 0.0

    def __init__(
        self, start: ArrayLike, end: ArrayLike, duration: float, start_time: float = 0.0
    ) -> None:
        q0, q1 = _endpoints(start, end)
        object.__setattr__(self, "start", q0)
        object.__setattr__(self, "end", q1)
        object.__setattr__(self, "duration", float(positive("reference.duration_s", duration)))
        object.__setattr__(
            self,
            "start_time",
            float(positive("reference.start_time_s", start_time, allow_zero=True)),
        )

    @property
    def n(self) -> int:
        """Number of axes."""
        return int(self.start.shape[0])

    @property
    def end_time(self) -> float:
        """Time the move ends [s]."""
        return self.start_time + self.duration

    def peak_speed(self) -> FloatArray:
        """Per-axis peak speed 1.875·|Δq|/T."""
        return np.asarray(1.875 * np.abs(self.end - self.start) / self.duration)

    def evaluate(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q, q̇, q̈) at ``t``."""
        T = self.duration
        tau = min(max((t - self.start_time) / T, 0.0), 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        v = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        a = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
        dq = self.end - self.start
        return self.start + dq * s, dq * v, dq * a


@dataclass(frozen=True)
class StepSequenceReference:
    """Piecewise-constant set-points: ``values[k]`` from ``times[k]`` on (``times[0]`` = 0).

    Args:
        times: switching times [s], starting at 0, strictly increasing.
        values: set-point per segment, shape (len(times),) or (len(times), n).
    """

    times: FloatArray
    values: FloatArray

    def __init__(self, times: ArrayLike, values: ArrayLike) -> None:
        tt = finite("reference.times_s", times).reshape(-1)
        vv = finite("reference.values", values)
        vv = vv.reshape(tt.shape[0], -1) if vv.ndim <= 1 else vv
        if tt.size == 0 or tt[0] != 0.0 or np.any(np.diff(tt) <= 0):
            raise FunnelMjError(
                f"reference.times_s = {tt.tolist()}: must start at 0 and strictly increase"
            )
        if vv.shape[0] != tt.shape[0]:
            raise FunnelMjError(
                f"reference.values: expected {tt.shape[0]} rows (one per time), got {vv.shape[0]}"
            )
        object.__setattr__(self, "times", tt)
        object.__setattr__(self, "values", vv)

    @property
    def n(self) -> int:
        """Number of channels."""
        return int(self.values.shape[1])

    @property
    def step_times(self) -> list[float]:
        """Switching times after t = 0 [s]."""
        return [float(x) for x in self.times[1:]]

    def evaluate(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(value, 0, 0) at ``t``."""
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        zero = np.zeros(self.n)
        return self.values[max(k, 0)].copy(), zero, zero.copy()
