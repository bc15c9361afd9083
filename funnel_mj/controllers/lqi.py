"""LQ state feedback with integral action (discrete Riccati design), and the two-mass model it uses.

The integrator is the forward rectangle rule ``z[k+1] = z[k] + dt·(r − y)``, exactly the one in the
design model. Products are fixed-order sums, so a batch equals its single runs bit for bit; the
per-sample arithmetic is :mod:`funnel_mj.controllers.kernels`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._checks import batch, finite, positive, shaped
from ..errors import FunnelMjError
from ._common import _matvec, _pos, _saturated, not_finite
from .base import BoolArray, ControlLaw, FloatArray, Signals

Q_INT_DEFAULT = 1.0e4
"""Default two-mass LQI weight on ∫(r − y)dt; see ``two_mass_weights``."""


def two_mass_linear_model(
    theta_m: float = 0.166,
    theta_a: float = 0.333,
    c: float = 1000.0,
    d: float = 0.5,
    gr: float = 1.0,
    m_nf: float = 0.02,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Nominal linear two-mass servo: spec §7 without backlash, friction linearised to m_nf.

    x = [Ω_M [rad/s], Δφ [rad], Ω_A [rad/s]], u = motor torque [N·m], y = Ω_A::

        Θ_M Ω̇_M = u − (d·Δφ̇ + c·Δφ)/gr,  Δφ̇ = Ω_M/gr − Ω_A,  Θ_A Ω̇_A = d·Δφ̇ + c·Δφ − m_nf·Ω_A

    Args:
        theta_m: motor inertia Θ_M > 0 [kg·m²].
        theta_a: load inertia Θ_A > 0 [kg·m²].
        c: shaft stiffness > 0 [N·m/rad].
        d: shaft damping ≥ 0 [N·m·s/rad].
        gr: gear ratio > 0 [-].
        m_nf: viscous friction ≥ 0 [N·m·s/rad].

    Returns:
        A (3, 3), B (3, 1), C (1, 3): fresh float64 arrays.
    """
    tm, ta, k, g = (
        _pos(n, v)
        for n, v in zip(("theta_m", "theta_a", "c", "gr"), (theta_m, theta_a, c, gr), strict=True)
    )
    dd, nf = (float(positive(n, v, allow_zero=True)) for n, v in (("d", d), ("m_nf", m_nf)))
    a = [[-dd / (g * g * tm), -k / (g * tm), dd / (g * tm)], [1.0 / g, 0.0, -1.0]]
    a.append([dd / (g * ta), k / ta, -(dd + nf) / ta])
    return np.array(a), np.array([[1.0 / tm], [0.0], [0.0]]), np.array([[0.0, 0.0, 1.0]])


def two_mass_weights(q_int: float = Q_INT_DEFAULT) -> tuple[FloatArray, FloatArray]:
    """Default two-mass LQI weights (models/two_mass/README.md): Q = diag(1, 0, 100, q_int), R=0.01.

    q_int = 1e4 on the integral ∫(r − y)dt [rad] puts the integral pole near −10 rad/s (the load
    step is rejected well within the 1 s between profile events) and leaves the mechanical poles
    of diag(1, 0, 100) practically unchanged.

    Returns:
        Q (4, 4), R (1, 1): fresh float64 arrays.
    """
    return np.diag([1.0, 0.0, 100.0, _pos("q_int", q_int)]), np.array([[0.01]])


def _symmetric(name: str, m: FloatArray, *, definite: bool) -> None:
    scale = max(1.0, float(np.max(np.abs(m))))
    if not np.allclose(m, m.T, rtol=0.0, atol=1e-12 * scale):
        raise FunnelMjError(f"{name} = {m.tolist()!r}: must be symmetric")
    low = float(np.min(np.linalg.eigvalsh(m)))
    if low < -1e-12 * scale or (definite and not low > 0):
        kind = "positive definite" if definite else "positive semi-definite"
        raise FunnelMjError(
            f"{name} = {m.tolist()!r}: must be {kind}; smallest eigenvalue {low:.3g}"
        )


@dataclass(frozen=True, kw_only=True, eq=False)
class LQIParams:
    """Nominal model, weights and signal names of an LQ regulator with integral action.

    Attributes:
        a: A (n, n). b: B (n, m). c: C (m, n) (as many outputs as inputs).
        q: weight (n + m, n + m) on the augmented state [x, ∫(r − y)dt], symmetric PSD.
        r: weight (m, m) on u, symmetric PD; a scalar means r·I.
        state_keys: the n meas keys forming x in order, one (nsim, 1) column each.
        output_key: the ref key of the reference r (nsim, m) for y = C·x.
        anti_windup: conditional anti-windup of the integral (freezes all of a run's integrals).
    """

    a: ArrayLike
    b: ArrayLike
    c: ArrayLike
    q: ArrayLike
    r: ArrayLike
    state_keys: tuple[str, ...] = ("omega_m", "twist", "omega_a")
    output_key: str = "omega_a"
    anti_windup: bool = False

    def __post_init__(self) -> None:
        a = finite("lqi.A", self.a)
        if a.ndim != 2 or a.shape[0] != a.shape[1] or a.size == 0:
            raise FunnelMjError(f"lqi.A: expected a square (n, n) matrix, got shape {a.shape}")
        n = a.shape[0]
        b = finite("lqi.B", self.b)
        if b.ndim != 2 or b.shape[0] != n or b.shape[1] == 0:
            raise FunnelMjError(f"lqi.B: expected shape ({n}, m), got shape {b.shape}")
        m = b.shape[1]
        c, q = shaped("lqi.C", self.c, (m, n)), shaped("lqi.Q", self.q, (n + m, n + m))
        r = finite("lqi.R", self.r)
        r = r * np.eye(m) if r.ndim == 0 else shaped("lqi.R", r, (m, m))
        _symmetric("lqi.Q", q, definite=False)
        _symmetric("lqi.R", r, definite=True)
        keys = tuple(self.state_keys)
        if len(keys) != n or not all(isinstance(k, str) for k in keys):
            raise FunnelMjError(f"lqi.state_keys = {keys!r}: expected {n} names, one per state")
        for name, arr in (("a", a), ("b", b), ("c", c), ("q", q), ("r", r)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "state_keys", keys)


class LQIController(ControlLaw):
    """LQ state feedback with integral action, designed in discrete time for the sample period dt.

    ``u = u_ss − K_x·(x − x_ss) + K_i·z``, ``z[k+1] = z[k] + dt·(r − C·x)``, where
    [[A, B], [C, 0]]·[x_ss; u_ss] = [0; r]. [K_x, −K_i] solves the discrete Riccati equation of
    the ZOH model augmented with that integrator: exact for the sampled loop, so nominal stability
    holds at any dt, not only for dt ≪ the closed-loop time constants.

    Signals: ``"error"`` r − y, ``"integral"`` z (the value this output used), ``"u"``, ``"u_ss"``.

    Args:
        params: model, weights, keys.
        dt: controller sample period [s].

    Attributes:
        k_x, k_i: gains (m, n) and (m, m).
        poles: continuous-equivalent closed-loop poles ln(z)/dt [1/s] of the design model.
    """

    def __init__(self, params: LQIParams, dt: float) -> None:
        a, b, c, q, r = (np.array(getattr(params, k), dtype=np.float64) for k in "abcqr")
        n, m = b.shape
        super().__init__(m, dt)
        self.params = params
        from scipy.signal import cont2discrete  # imported here: scipy.signal is slow to import

        ad, bd, *_ = cont2discrete((a, b, c, np.zeros((m, m))), self.dt, method="zoh")
        aa = np.block([[ad, np.zeros((n, m))], [-self.dt * c, np.eye(m)]])
        ba = np.vstack([bd, np.zeros((m, m))])
        big = np.block([[a, b], [c, np.zeros((m, m))]])
        if np.linalg.matrix_rank(big) < n + m:
            raise FunnelMjError(
                f"lqi: [[A, B], [C, 0]] = {big.tolist()!r} is singular (the plant has a zero at "
                "s = 0): no steady state tracks a constant reference; it must be regular"
            )
        ss = np.linalg.solve(big, np.vstack([np.zeros((n, m)), np.eye(m)]))
        try:
            import scipy.linalg  # imported here: only an LQ design needs it (slow to import)

            p = scipy.linalg.solve_discrete_are(aa, ba, q, r)
            k = np.linalg.solve(r + ba.T @ p @ ba, ba.T @ p @ aa)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise FunnelMjError(
                f"lqi: Riccati equation unsolvable at dt = {self.dt!r} (eig A = "
                f"{np.round(np.linalg.eigvals(a), 6).tolist()}): (A, B) must be stabilisable and "
                f"(Q, A) detectable: {exc}"
            ) from exc
        z = np.linalg.eigvals(aa - ba @ k).astype(np.complex128)
        rho = float(np.max(np.abs(z))) if np.all(np.isfinite(k)) else np.inf
        if not rho < 1.0:
            raise FunnelMjError(
                f"lqi: closed loop not stable at dt = {self.dt!r}: spectral radius {rho:.6g}, "
                "allowed < 1 (continuous-equivalent poles with Re < 0)"
            )
        self.poles = np.log(z) / self.dt
        self.k_x, self.k_i = k[:, :n].copy(), -k[:, n:]
        self._k_i_inv = np.linalg.inv(self.k_i)  # regular: a stable loop has no mode K_i·z = 0
        self._n_x, self._n_u, self._c = ss[:n].copy(), ss[n:].copy(), c
        from . import kernels  # numba: compiled (or loaded from its cache) only where used

        self._kernels = kernels
        self.reset()

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh run; the integral starts where K_i·z = ``u0`` (zero when None)."""
        self.nsim = int(nsim)
        self.integral = _matvec(self._k_i_inv, self._u0(self.nsim, u0))
        self.signals = {}

    def state(self, meas: Signals) -> FloatArray:
        """The state x (nsim, n) gathered from ``meas[state_keys]``."""
        missing = [k for k in self.params.state_keys if k not in meas]
        if missing:
            raise FunnelMjError(f"LQIController: meas has no signal {missing}; got {sorted(meas)}")
        return np.hstack(
            [batch(f"meas[{k!r}]", meas[k], self.nsim, 1) for k in self.params.state_keys]
        )

    def step(
        self, t: float, meas: Signals, ref: Signals, saturated: BoolArray | None = None
    ) -> FloatArray:
        """One sample; returns the command (nsim, m)."""
        x, r = self.state(meas), self._get(ref, self.params.output_key, "ref")
        k, z = self._kernels, np.array(self.integral, dtype=np.float64)
        e, u_ss, u, push = (np.empty((self.nsim, self.n_channels)) for _ in range(4))
        c = np.ascontiguousarray
        if not k.lqi_batch(
            self._c, self._n_u, self.k_x, self._n_x, self.k_i, c(x), c(r), z, e, u_ss, u, push
        ):
            raise not_finite(self, t, u)
        sat = _saturated(self, saturated)
        self.signals = {"error": e, "integral": z.copy(), "u": u.copy(), "u_ss": u_ss}
        k.integrate_all_batch(self.dt, self.params.anti_windup, u, push, sat, z, e)
        self.integral = z
        return u
