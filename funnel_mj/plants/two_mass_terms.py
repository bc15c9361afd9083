"""The two-mass servo's plant-layer terms of one physics step, compiled (numba).

The one definition: the compiled loop (:mod:`funnel_mj.plants.servo_kind`) and
:meth:`funnel_mj.plants.two_mass.TwoMassForces.apply` both call :func:`plant_terms`. Kept apart
from :mod:`.two_mass` so that reading a scenario does not import numba.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def plant_terms(
    implicit: bool, coef_m: float, gr: float, d: float, a_bl: float, m_nf: float, m_nf0: float,
    sharp: float, two: float, q_m: float, q_l: float, w_m: float, w_a: float, atan: float,
    m_l: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """The plant-layer terms of one physics step: ``(τ_motor, τ_load, load damping, shaft
    damping)`` [N·m, N·m, N·m·s/rad, N·m·s/rad] for ``qfrc_applied``, the load joint's
    ``dof_damping`` and the shaft's ``tendon_damping``.

    Explicit: the gap-aware shaft damping ``d·dBL/dt`` (0 inside the gap) and the arctan friction
    ``arctan(1000 Ω_A)·M_NF0``; the damping entries are returned unchanged (``m_NF``, 0).
    Implicit (``implicit``): the local arctan slope ``s = 1000 M_NF0/(1 + (1000 Ω_A)²)`` joins
    ``m_NF`` as load damping and ``d`` becomes tendon damping outside the gap, so that
    ``implicitfast`` treats both implicitly; only ``NF(Ω_A) − (m_NF + s)·Ω_A`` is applied.
    ``sharp`` is the arctan's 1000 [s/rad], ``atan`` = ``arctan(1000 Ω_A)`` (numpy's, evaluated by
    the caller), ``m_l`` the load torque M_L [N·m] (subtracted on the load), ``two`` the exponent
    2.0 as data (``math.pow``, as numpy's ``x**2`` of a scalar).
    """
    x = coef_m * q_m - q_l  # shaft twist Δφ = φ_M/gr − φ_A [rad]
    if not implicit:
        f_shaft = d * (w_m / gr - w_a) if abs(x) >= a_bl else 0.0
        return -f_shaft / gr, (f_shaft - atan * m_nf0) - m_l, m_nf, 0.0
    s = sharp * m_nf0 / (1.0 + math.pow(sharp * w_a, two))
    return 0.0, -(atan * m_nf0 - s * w_a) - m_l, m_nf + s, d if abs(x) >= a_bl else 0.0
