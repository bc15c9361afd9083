"""Numba kernels of the two-mass servo: plant-layer forces, sensors, actuation.

Part of the compiled loop (:mod:`funnel_mj.engine.run`); the layout is
:class:`funnel_mj.engine._kernels.Head`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..plants.two_mass_terms import plant_terms
from ._kernels import FloatArray, Head, IntArray, _sense


@njit(cache=True)
def _servo_forces(
    k: int, atan: float, qpos: FloatArray, qvel: FloatArray, qfrc: FloatArray,
    dof_damping: FloatArray, tendon_damping: FloatArray, W: FloatArray, L: IntArray, h: Head,
) -> None:  # fmt: skip
    """The servo's ``before_step``: load torque and the plant-layer terms (before mj_step1)."""
    ix = h.mq
    implicit = not h.expl
    tau_m, tau_l, damp_l, damp_s = plant_terms(
        implicit, h.coef, h.gr, h.d, h.abl, h.mnf, h.mnf0, h.sharp, h.two, qpos[L[ix]],
        qpos[L[ix + 1]], qvel[L[ix + 2]], qvel[L[ix + 3]], atan, W[h.ml + k],
    )  # fmt: skip
    if implicit:
        dof_damping[L[ix + 3]] = damp_l
        tendon_damping[L[ix + 4]] = damp_s
    qfrc[L[ix + 2]] = tau_m
    qfrc[L[ix + 3]] = tau_l


@njit(cache=True)
def _servo_measure(
    row: int, qpos: FloatArray, qvel: FloatArray, W: FloatArray, L: IntArray, h: Head, out: int
) -> None:
    """The servo's sensors: measured (Ω_M, Δφ, Ω_A) into W[out:out+3]."""
    ix = h.mq
    w_m, x, w_a = qvel[L[ix + 2]], h.coef * qpos[L[ix]] - qpos[L[ix + 1]], qvel[L[ix + 3]]
    W[out], W[out + 1] = _sense(W, L, h, row, 0, 0, w_m), _sense(W, L, h, row, 1, 0, x)
    W[out + 2] = _sense(W, L, h, row, 2, 0, w_a)


@njit(cache=True)
def _servo_actuate(
    k: int, row: int, c: float, qpos: FloatArray, qvel: FloatArray, ctrl: FloatArray,
    W: FloatArray, L: IntArray, h: Head, T: FloatArray,
) -> None:  # fmt: skip
    """The servo's ``actuate`` of the command ``c`` (torque limit) and the servo traces."""
    ix = h.mq
    w_m, x, w_a = qvel[L[ix + 2]], h.coef * qpos[L[ix]] - qpos[L[ix + 1]], qvel[L[ix + 3]]
    r = W[h.ref + row * h.nref]
    a, sat = L[h.act], h.sat
    lim = h.tlim
    if h.lim and abs(c) > lim:
        ctrl[a] = np.sign(c) * lim
        W[sat] = 1.0
    else:
        ctrl[a] = c
        W[sat] = 0.0
    T[h.t_ref + row], T[h.t_pos + row], T[h.t_link + row] = r, w_m, w_a
    T[h.t_err + row], T[h.t_errl + row] = x, W[h.ml + k]
    T[h.t_cmd + row], T[h.t_app + row], T[h.t_sat + row] = c, ctrl[a], W[sat]
