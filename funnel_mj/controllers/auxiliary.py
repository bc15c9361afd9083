"""Auxiliary outputs for relative-degree reduction (spec §4).

Robot (13): ``y' = K_P q + K_D q̇``; two-mass servo (32): ``y' = kᵀx`` with ``x = [Ω_M, Δφ, Ω_A]``.
Each returns the auxiliary *error* ``y'* − y'`` the funnel controller works on.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import finite, positive
from ..errors import FunnelMjError
from .base import Signals
from .rules import MAX_CHANNELS

FloatArray = NDArray[np.float64]


def _rows(*arrays: ArrayLike) -> list[FloatArray]:
    """The signals as C-contiguous float64 arrays of one broadcast (nsim, width) shape."""
    arrs = [np.asarray(a, dtype=np.float64) for a in arrays]
    shape = arrs[0].shape
    if all(a.shape == shape and a.flags.c_contiguous for a in arrs) and len(shape) == 2:
        return arrs  # the loop's case: nothing to broadcast or copy
    shape = np.broadcast_shapes(*(a.shape for a in arrs))
    if len(shape) != 2:
        raise FunnelMjError(f"auxiliary output: expected (nsim, n) signals, got shape {shape}")
    return [np.ascontiguousarray(np.broadcast_to(a, shape)) for a in arrs]


def _kernels() -> ModuleType:
    from . import funnel_kernels  # numba: compiled (or loaded from its cache) only where used

    return funnel_kernels


def _matrix(name: str, value: ArrayLike, n: int | None) -> FloatArray:
    arr = finite(name, value)
    if arr.ndim == 1:
        arr = np.diag(arr)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or (n is not None and arr.shape[0] != n):
        want = f"({n}, {n})" if n is not None else "(n, n)"
        raise FunnelMjError(f"{name}: expected shape {want} or a diagonal, got shape {arr.shape}")
    return arr


class RobotAuxOutput:
    """``y' = K_P q + K_D q̇`` on the motor-side joint angles (link units).

    Args:
        k_p: K_P, (n, n) or its diagonal.
        k_d: K_D, symmetric positive definite, (n, n) or its diagonal.

    Raises:
        FunnelMjError: K_D not symmetric positive definite, or ``−K_D⁻¹K_P`` not Hurwitz (the
            zero dynamics (17) would be unstable).
    """

    def __init__(self, k_p: ArrayLike, k_d: ArrayLike) -> None:
        kp = _matrix("aux.k_p", k_p, None)
        if kp.shape[0] > MAX_CHANNELS:
            raise FunnelMjError(
                f"aux.k_p: {kp.shape[0]} joints, at most {MAX_CHANNELS} are supported"
            )
        kd = _matrix("aux.k_d", k_d, kp.shape[0])
        if not np.allclose(kd, kd.T, rtol=1e-12, atol=1e-12):
            raise FunnelMjError(f"aux.k_d = {kd.tolist()}: must be symmetric positive definite")
        eig_d = np.linalg.eigvalsh(kd)
        if np.min(eig_d) <= 0:
            raise FunnelMjError(
                f"aux.k_d = {kd.tolist()}: must be positive definite (eigenvalues "
                f"{eig_d.tolist()}, allowed > 0)"
            )
        q = -np.linalg.solve(kd, kp)
        eig_q = np.linalg.eigvals(q)
        if np.max(eig_q.real) >= 0:
            raise FunnelMjError(
                f"aux.k_p = {kp.tolist()}: -K_D^-1 K_P must be Hurwitz (eigenvalues "
                f"{np.round(eig_q, 6).tolist()}, allowed real part < 0)"
            )
        self.k_p = kp
        self.k_d = kd
        self.n = kp.shape[0]
        self.zero_dynamics_eigenvalues = eig_q

    def error(self, meas: Signals, ref: Signals) -> FloatArray:
        """``K_P (q* − q) + K_D (q̇* − q̇)``, shape (nsim, n)."""
        # row-wise products summed pairwise (not BLAS), so a batch equals its single runs bit for
        # bit: funnel_kernels.robot_aux_error
        r_pos, r_vel, y_pos, y_vel = _rows(ref["pos"], ref["vel"], meas["pos"], meas["vel"])
        e = np.empty_like(r_pos)
        _kernels().robot_aux_batch(self.k_p, self.k_d, r_pos, r_vel, y_pos, y_vel, e)
        return e


@dataclass(frozen=True)
class TwoMassAuxOutput:
    """``y' = k1·Ω_M + k2·Δφ + k3·Ω_A`` with reference ``y'* = (k1·gr + k3)·Ω_A*``.

    The reference is the auxiliary output at the steady state of the reference (Ω_M = gr·Ω_A,
    zero twist), so with ``k2 = 0`` the load speed tracks exactly in steady state for any gear
    ratio (the paper's ``k1 + k3 = 1`` for gr = 1).

    Condition (32) for any gear ratio (the paper states gr = 1): with k1 > 0 the zero dynamics
    in (Δφ, Ω_A) are stable iff ``k3 > −gr·k1`` and ``k2 > −(d/Θ_A)(gr·k1 + k3)``, from the
    determinant and trace of their 2×2 matrix (``tests/test_auxiliary.py`` checks it against the
    transfer function's zeros). State the worst case of the structure bounds (smallest d/Θ_A).

    Attributes:
        k: (k1, k2, k3).
        gr: gear ratio > 0.
        theta_a: stated load inertia Θ_A [kg·m²] > 0.
        d: stated shaft damping d [N·m·s/rad] > 0.

    Defaults are the two-mass bench's values (``models/two_mass/README.md``).
    """

    k: tuple[float, float, float] = (0.5, 0.0, 0.5)
    gr: float = 1.0
    theta_a: float = 0.333
    d: float = 0.5

    def __post_init__(self) -> None:
        k = finite("aux.k", self.k)
        if k.shape != (3,):
            raise FunnelMjError(f"aux.k: expected shape (3,), got shape {k.shape}")
        positive("aux.gr", self.gr)
        positive("aux.theta_a", self.theta_a)
        positive("aux.d", self.d)
        k1, k2, k3 = (float(v) for v in k)
        gr = float(self.gr)
        if not k1 > 0:
            raise FunnelMjError(f"aux.k[0] = {k1!r}: (32) requires k1 > 0")
        if not k3 > -gr * k1:
            raise FunnelMjError(
                f"aux.k[2] = {k3!r}: (32) for gear ratio gr = {gr!r} requires k3 > -gr*k1 = "
                f"{-gr * k1!r} (else the zero dynamics are unstable: non-minimum phase)"
            )
        bound = -(self.d / self.theta_a) * (gr * k1 + k3)
        if not k2 > bound:
            raise FunnelMjError(
                f"aux.k[1] = {k2!r}: (32) for gear ratio gr = {gr!r} requires "
                f"k2 > -(d/theta_a)(gr*k1 + k3) = {bound!r} (else the zero dynamics are unstable)"
            )

    def error(self, meas: Signals, ref: Signals) -> FloatArray:
        """``y'* − y'``, shape (nsim, 1) (``funnel_kernels.two_mass_aux_error``)."""
        k1, k2, k3 = (float(v) for v in self.k)
        w_m, x, w_a, r = _rows(meas["omega_m"], meas["twist"], meas["omega_a"], ref["omega_a"])
        e = np.empty_like(r)
        _kernels().two_mass_aux_batch(k1, k2, k3, k1 * float(self.gr) + k3, w_m, x, w_a, r, e)
        return e


@dataclass(frozen=True)
class ActiveDamping:
    """Active damping (28): ``u_D = −k_D·(Ω_M/gr − Ω_A)``, k_D ≥ 0 [N·m·s/rad]."""

    k_d: float = 0.0
    gr: float = 1.0

    def __post_init__(self) -> None:
        positive("damping.k_d", self.k_d, allow_zero=True)
        positive("damping.gr", self.gr)

    def torque(self, meas: Signals) -> FloatArray:
        """u_D (nsim, 1) (``funnel_kernels.active_damping``)."""
        w_m, w_a = _rows(meas["omega_m"], meas["omega_a"])
        u_d = np.empty_like(w_m)
        _kernels().active_damping_batch(float(self.k_d), float(self.gr), w_m, w_a, u_d)
        return u_d
