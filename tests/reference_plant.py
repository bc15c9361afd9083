"""The two-mass servo's plant-layer terms written out in numpy: the oracle of the package's one
compiled definition (``funnel_mj.plants.two_mass_terms.plant_terms``), equations (25)-(27)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from funnel_mj.plants.arm import TwoMassPlant
from funnel_mj.plants.two_mass import FRICTION_SHARPNESS, TwoMassParams

FloatArray = NDArray[np.float64]


def explicit_forces(
    params: TwoMassParams, omega_m: ArrayLike, twist: ArrayLike, omega_a: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Generalised forces the MuJoCo model lacks, for fully explicit integration.

    These are the gap-aware shaft damping ``d dBL/dt`` and ``arctan(1000 Omega_A) M_NF0``;
    the spring, the inertias and ``m_NF`` are native. Works element-wise on arrays of any
    common shape, e.g. ``(nsim,)`` for a batched sweep.

    Args:
        params: plant parameters.
        omega_m: motor speed Omega_M [rad/s].
        twist: shaft twist dphi = phi_M/gr - phi_A [rad].
        omega_a: load speed Omega_A [rad/s].

    Returns:
        ``(tau_motor, tau_load)`` [N m] on the motor and load joints, fresh float64 arrays.
    """
    w_m, x, w_a = np.broadcast_arrays(
        np.asarray(omega_m, dtype=np.float64),
        np.asarray(twist, dtype=np.float64),
        np.asarray(omega_a, dtype=np.float64),
    )
    # d/dt BL(dphi) = d(dphi)/dt outside the gap and 0 inside it
    f_shaft = np.where(np.abs(x) >= params.a_bl, params.d * (w_m / params.gr - w_a), 0.0)
    tau_motor = -f_shaft / params.gr
    tau_load = f_shaft - np.arctan(FRICTION_SHARPNESS * w_a) * params.m_nf0
    return np.array(tau_motor, dtype=np.float64), np.array(tau_load, dtype=np.float64)


def implicit_split(
    params: TwoMassParams, twist: ArrayLike, omega_a: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Split of the plant-layer terms for ``implicit_friction`` mode, element-wise on arrays.

    The local arctan slope ``s = 1000 M_NF0 / (1 + (1000 Omega_A)^2)`` joins ``m_NF`` as load
    joint damping and the shaft damping ``d`` becomes tendon damping outside the gap, so that
    ``implicitfast`` treats both implicitly; only the remainder
    ``NF(Omega_A) - (m_NF + s) Omega_A`` is applied explicitly, on the load joint.

    Args:
        params: plant parameters.
        twist: shaft twist dphi [rad].
        omega_a: load speed Omega_A [rad/s].

    Returns:
        ``(tau_load, load_damping, shaft_damping)``: explicit load torque [N m], the value for
        the load joint's ``dof_damping`` and for the shaft's ``tendon_damping`` [N m s/rad].
    """
    x, w_a = np.broadcast_arrays(
        np.asarray(twist, dtype=np.float64), np.asarray(omega_a, dtype=np.float64)
    )
    k = FRICTION_SHARPNESS
    s = k * params.m_nf0 / (1.0 + (k * w_a) ** 2)
    tau_load = -(np.arctan(k * w_a) * params.m_nf0 - s * w_a)
    load_damping = params.m_nf + s
    shaft_damping = np.where(np.abs(x) >= params.a_bl, params.d, 0.0)
    return (
        np.array(tau_load, dtype=np.float64),
        np.array(load_damping, dtype=np.float64),
        np.array(shaft_damping, dtype=np.float64),
    )


def before_step(plant: TwoMassPlant, t: float) -> None:
    """``TwoMassPlant.before_step`` with the numpy terms: the load torque of the step starting
    at ``t`` [s] and the explicit (or implicit-split) plant-layer terms."""
    k = int(np.searchsorted(plant._ml_t, t, side="right"))
    m_l = float(plant._ml_v[k - 1]) if k > 0 else 0.0
    plant.load_torque_now = m_l
    fo, d = plant.forces, plant.data
    w_m, x, w_a = fo.state(d)
    if fo.implicit_friction:
        tau_l, damp_l, damp_s = implicit_split(plant.params, x, w_a)
        fo.model.dof_damping[fo._vl] = damp_l
        fo.model.tendon_damping[fo._tendon] = damp_s
        d.qfrc_applied[fo._vm] = 0.0
        d.qfrc_applied[fo._vl] = tau_l - m_l
    else:
        tau_m, tau_l = explicit_forces(plant.params, w_m, x, w_a)
        d.qfrc_applied[fo._vm] = tau_m
        d.qfrc_applied[fo._vl] = tau_l - m_l
