"""Baselines: the Modelica RobotR3 P-PI cascade and a PID (the LQ regulator is in ``lqi``).

Integrators use the forward rectangle rule ``I[k+1] = I[k] + dt·e[k]``. Optional conditional
anti-windup freezes an integral while its channel saturated at the previous sample and integrating
would drive it deeper. Products are fixed-order sums, so a batch equals its single runs bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._checks import finite, positive
from ..errors import FunnelMjError
from ._common import _pos, _saturated, not_finite
from .base import BoolArray, ControlLaw, FloatArray, Signals


@dataclass(frozen=True, kw_only=True, eq=False)
class PPICascadeParams:
    """Gains of the Modelica RobotR3 axis controller (manutec_r3.md §3.5), all axes alike.

    Attributes:
        kp: position gain > 0 [1/s].
        ks: speed-loop gain > 0 [A·s/rad] (per rad/s of *motor* speed).
        ts: integral time Ts of the speed PI > 0 [s].
        gear_ratio: per-axis |i| > 0 [-], shape (n_axes,), stored as a read-only float64 copy.
        anti_windup: conditional anti-windup of the speed integral (the Modelica model has none).
    """

    kp: float = 5.0
    ks: float = 0.5
    ts: float = 0.05
    gear_ratio: ArrayLike
    anti_windup: bool = False

    def __post_init__(self) -> None:
        for name in ("kp", "ks", "ts"):
            object.__setattr__(self, name, _pos(f"ppi.{name}", getattr(self, name)))
        gear = finite("ppi.gear_ratio", self.gear_ratio)
        if gear.ndim != 1 or gear.size == 0:
            raise FunnelMjError(f"ppi.gear_ratio: expected shape (n_axes,), got shape {gear.shape}")
        if not np.all(gear > 0):
            raise FunnelMjError(
                f"ppi.gear_ratio = {gear.tolist()!r}: allowed range is > 0 (pass |i|; the model "
                "absorbs the gear sign)"
            )
        gear.setflags(write=False)
        object.__setattr__(self, "gear_ratio", gear)


class PPICascade(ControlLaw):
    """Motor-side P-PI cascade of the Modelica RobotR3 axes, in link units.

    Per axis, θ and θ̇ being the rotor angle [rad] and speed [rad/s] expressed in link units::

        w_cmd = q̇_ref + kp·(q_ref − θ),  e = w_cmd − θ̇,  current = ks·|i|·(e + (1/Ts)·∫e dt)  [A]

    |i|: the Modelica controller works in motor units (speed error i·e, current ks·i·(e + …)); here
    θ is in link units and the model absorbs the gear sign. The link-referred gains are those of
    §3.5: D = K, P = K·(kp + 1/Ts), I = K·kp/Ts with K = k_m·ks·i².

    meas and ref keys ``"pos"``, ``"vel"``. Signals: ``"error"`` q_ref − θ [rad],
    ``"speed_error"`` e [rad/s], ``"integral"`` ∫e dt [rad] (value this output used), ``"u"`` [A].

    Args:
        params: gains and gear ratios (n_channels = len(gear_ratio)).
        dt: controller sample period [s].
    """

    def __init__(self, params: PPICascadeParams, dt: float) -> None:
        self.params = params
        gear = np.array(params.gear_ratio, dtype=np.float64)
        super().__init__(gear.shape[0], dt)
        self._gain = params.ks * gear  # A per link-referred rad/s of speed error
        from . import kernels  # numba: compiled (or loaded from its cache) only where used

        self._kernels = kernels
        self.reset()

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh run; the integral starts where the output at zero error is ``u0`` [A]."""
        self.nsim = int(nsim)
        self.integral = self._u0(self.nsim, u0) * self.params.ts / self._gain
        self.signals = {}

    def step(
        self, t: float, meas: Signals, ref: Signals, saturated: BoolArray | None = None
    ) -> FloatArray:
        """One sample (class docstring); returns the current reference (nsim, n) [A]."""
        p, k = self.params, self._kernels
        r_pos, r_vel = self._get(ref, "pos", "ref"), self._get(ref, "vel", "ref")
        y_pos, y_vel = self._get(meas, "pos", "meas"), self._get(meas, "vel", "meas")
        i_now = np.array(self.integral, dtype=np.float64)
        e_q, e, u = (np.empty_like(i_now) for _ in range(3))
        c = np.ascontiguousarray
        if not k.ppi_batch(
            p.kp, p.ts, self._gain, c(r_pos), c(r_vel), c(y_pos), c(y_vel), i_now, e_q, e, u
        ):
            raise not_finite(self, t, u)
        sat = _saturated(self, saturated)
        self.signals = {"error": e_q, "speed_error": e, "integral": i_now.copy(), "u": u.copy()}
        k.integrate_batch(self.dt, p.anti_windup, u, e, sat, i_now)
        self.integral = i_now
        return u


@dataclass(frozen=True, kw_only=True, eq=False)
class PIDParams:
    """PID gains: scalars (broadcast to the channels) or per channel, finite and ≥ 0.

    Attributes:
        kp: proportional gain [u per error unit].
        ki: integral gain [u per error unit and s].
        kd: derivative gain [u·s per error unit]; > 0 needs ``meas["vel"]``.
        anti_windup: conditional anti-windup of the integral.
    """

    kp: ArrayLike = 1.0
    ki: ArrayLike = 0.0
    kd: ArrayLike = 0.0
    anti_windup: bool = False

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            arr = positive(f"pid.{name}", getattr(self, name), allow_zero=True)
            if arr.ndim > 1:
                raise FunnelMjError(f"pid.{name}: expected a scalar or shape (n,), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


class PID(ControlLaw):
    """Per-channel PID ``u = kp·e + ki·∫e dt + kd·ė`` on ``e = ref["pos"] − meas["pos"]``.

    ė = ``ref["vel"] − meas["vel"]`` (``ref["vel"]`` taken as 0 when absent), never a finite
    difference. Signals: ``"error"`` e, ``"integral"`` ∫e dt (the value this output used), ``"u"``.

    Args:
        params: gains.
        n_channels: number of channels.
        dt: controller sample period [s].
    """

    def __init__(self, params: PIDParams, n_channels: int, dt: float) -> None:
        super().__init__(n_channels, dt)
        self.params = params
        gains = []
        for name in ("kp", "ki", "kd"):
            g = np.asarray(getattr(params, name), dtype=np.float64)
            if g.ndim == 1 and g.shape[0] != self.n_channels:
                raise FunnelMjError(
                    f"pid.{name}: expected a scalar or shape ({self.n_channels},), got {g.shape}"
                )
            gains.append(np.broadcast_to(g, (self.n_channels,)).copy())
        self._kp, self._ki, self._kd = gains
        from . import kernels  # numba: compiled (or loaded from its cache) only where used

        self._kernels = kernels
        self.reset()

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh run; at zero error the output is ``u0`` (a fixed offset where ki = 0)."""
        self.nsim = int(nsim)
        u, has_i = self._u0(self.nsim, u0), self._ki > 0
        self.integral = np.where(has_i, u / np.where(has_i, self._ki, 1.0), 0.0)
        self._bias = np.ascontiguousarray(np.where(has_i, 0.0, u))
        self.signals = {}

    def step(
        self, t: float, meas: Signals, ref: Signals, saturated: BoolArray | None = None
    ) -> FloatArray:
        """One sample; returns u (nsim, n_channels) (arithmetic: ``kernels.pid_output``)."""
        k, c = self._kernels, np.ascontiguousarray
        r_pos, y_pos = self._get(ref, "pos", "ref"), self._get(meas, "pos", "meas")
        use_kd = bool(np.any(self._kd > 0))
        r_vel = y_vel = np.zeros_like(r_pos)
        if use_kd:
            if "vel" not in meas:
                raise FunnelMjError(
                    f"pid.kd = {self._kd.tolist()!r} needs meas['vel'] (no finite differences); "
                    f"meas has {sorted(meas)}"
                )
            y_vel = self._get(meas, "vel", "meas")
            if "vel" in ref:
                r_vel = self._get(ref, "vel", "ref")
        i_now = np.array(self.integral, dtype=np.float64)
        e, u = np.empty_like(i_now), np.empty_like(i_now)
        if not k.pid_batch(
            self._kp, self._ki, self._kd, use_kd, self._bias, c(r_pos), c(r_vel), c(y_pos),
            c(y_vel), i_now, e, u,
        ):  # fmt: skip
            raise not_finite(self, t, u)
        sat = _saturated(self, saturated)
        self.signals = {"error": e, "integral": i_now.copy(), "u": u.copy()}
        k.integrate_batch(self.dt, self.params.anti_windup, u, e, sat, i_now)
        self.integral = i_now
        return u
