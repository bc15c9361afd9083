"""Numba kernels of the two-mass servo: plant-layer forces, sensors, actuation.

Part of the compiled loop (:mod:`funnel_mj.engine.run`); the layout is
:mod:`funnel_mj.engine._kernels`'.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..plants.two_mass_terms import plant_terms
from ._kernels import (
    H_ACT,
    H_EXPL,
    H_LIM,
    H_ML,
    H_MQ,
    H_NREF,
    H_REF,
    H_SAT,
    H_SC,
    O_APP,
    O_CMD,
    O_EL,
    O_EM,
    O_PL,
    O_PM,
    O_REF,
    O_SAT,
    S_ABL,
    S_COEF,
    S_D,
    S_GR,
    S_MNF,
    S_MNF0,
    S_SHARP,
    S_TLIM,
    S_TWO,
    FloatArray,
    IntArray,
    _sense,
)  # fmt: skip


@njit(cache=True)
def _servo_forces(
    k: int, atan: float, qpos: FloatArray, qvel: FloatArray, qfrc: FloatArray,
    dof_damping: FloatArray, tendon_damping: FloatArray, W: FloatArray, L: IntArray,
) -> None:  # fmt: skip
    """The servo's ``before_step``: load torque and the plant-layer terms (before mj_step1)."""
    sc, ix = L[H_SC], L[H_MQ]
    implicit = not L[H_EXPL]
    tau_m, tau_l, damp_l, damp_s = plant_terms(
        implicit, W[sc + S_COEF], W[sc + S_GR], W[sc + S_D], W[sc + S_ABL], W[sc + S_MNF],
        W[sc + S_MNF0], W[sc + S_SHARP], W[sc + S_TWO], qpos[L[ix]], qpos[L[ix + 1]],
        qvel[L[ix + 2]], qvel[L[ix + 3]], atan, W[L[H_ML] + k],
    )  # fmt: skip
    if implicit:
        dof_damping[L[ix + 3]] = damp_l
        tendon_damping[L[ix + 4]] = damp_s
    qfrc[L[ix + 2]] = tau_m
    qfrc[L[ix + 3]] = tau_l


@njit(cache=True)
def _servo_measure(
    row: int, qpos: FloatArray, qvel: FloatArray, W: FloatArray, L: IntArray, out: int
) -> None:
    """The servo's sensors: measured (Ω_M, Δφ, Ω_A) into W[out:out+3]."""
    sc, ix = L[H_SC], L[H_MQ]
    w_m, x, w_a = qvel[L[ix + 2]], W[sc + S_COEF] * qpos[L[ix]] - qpos[L[ix + 1]], qvel[L[ix + 3]]
    W[out], W[out + 1] = _sense(W, L, row, 0, 0, w_m), _sense(W, L, row, 1, 0, x)
    W[out + 2] = _sense(W, L, row, 2, 0, w_a)


@njit(cache=True)
def _servo_actuate(
    k: int, row: int, c: float, qpos: FloatArray, qvel: FloatArray, ctrl: FloatArray,
    W: FloatArray, L: IntArray, T: FloatArray,
) -> None:  # fmt: skip
    """The servo's ``actuate`` of the command ``c`` (torque limit) and the servo traces."""
    sc, ix = L[H_SC], L[H_MQ]
    w_m, x, w_a = qvel[L[ix + 2]], W[sc + S_COEF] * qpos[L[ix]] - qpos[L[ix + 1]], qvel[L[ix + 3]]
    r = W[L[H_REF] + row * L[H_NREF]]
    a, sat = L[L[H_ACT]], L[H_SAT]
    lim = W[sc + S_TLIM]
    if L[H_LIM] and abs(c) > lim:
        ctrl[a] = np.sign(c) * lim
        W[sat] = 1.0
    else:
        ctrl[a] = c
        W[sat] = 0.0
    T[L[O_REF] + row], T[L[O_PM] + row], T[L[O_PL] + row] = r, w_m, w_a
    T[L[O_EM] + row], T[L[O_EL] + row] = x, W[L[H_ML] + k]
    T[L[O_CMD] + row], T[L[O_APP] + row], T[L[O_SAT] + row] = c, ctrl[a], W[sat]
