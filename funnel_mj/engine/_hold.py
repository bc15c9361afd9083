"""Compiled physics steps with the command held: how the dm_env environment steps between actions.

:func:`hold_steps` runs physics steps ``st[0] .. k1 - 1`` in compiled code, each as the engine
(:mod:`funnel_mj.engine._loop`) runs a step of a single run: the two-mass plant-layer forces (its
own kernel, with numpy's arctan loop) → ``mj_step1`` → ``mj_step2`` → the MuJoCo warning
counters; it stops after the step that sets one (``RC_WARNING``). The command is written to
``ctrl`` before the first step: ``mj_step1`` does not read ``ctrl`` (actuation is ``mj_step2``'s),
so this equals :func:`~funnel_mj.engine.simulate.simulate`'s actuation after ``mj_step1``.

:class:`HeldSteps` builds the buffers once per plant: the native addresses and, for the servo,
the parameters :func:`~funnel_mj.engine._servo._servo_forces` reads and its load torque per step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from ..errors import FunnelMjError
from ..plants.arm import ArmPlant, TwoMassPlant
from ..plants.two_mass import FRICTION_SHARPNESS
from . import _native
from ._kernels import (
    H_EXPL,
    H_ML,
    H_MQ,
    H_SC,
    N_SC,
    S_ABL,
    S_COEF,
    S_D,
    S_GR,
    S_MNF,
    S_MNF0,
    S_SHARP,
    S_TWO,
)
from ._loop import (
    N_P,
    P_ARGS,
    P_ATAN,
    P_ATAN_DATA,
    P_D,
    P_DIMS,
    P_M,
    P_STEP1,
    P_STEP2,
    P_STEPS,
    RC_DONE,
    RC_WARNING,
)
from ._native import call2, call4
from ._prep import _Arena
from ._servo import _servo_forces
from .mjwarnings import warning_flags


@njit(cache=True, nogil=True)
def hold_steps(
    st: Any, k1: int, arm: bool, P: Any, W: Any, L: Any, qpos: Any, qvel: Any, qfrc: Any,
    dofd: Any, tend: Any, warn: Any, A: Any,
) -> int:  # fmt: skip
    """Physics steps ``st[0] .. k1 - 1`` with ``ctrl`` held; returns ``RC_DONE`` or
    ``RC_WARNING`` (``st[0]`` is then the number of steps done)."""
    k = st[0]
    vl = 0 if arm else L[L[H_MQ] + 3]
    sharp = W[L[H_SC] + S_SHARP]
    while k < k1:
        if not arm:  # TwoMassPlant.before_step, with numpy's own arctan loop
            A[0] = sharp * qvel[vl]
            call4(P[P_ATAN], P[P_ARGS], P[P_DIMS], P[P_STEPS], P[P_ATAN_DATA])
            _servo_forces(k, A[1], qpos, qvel, qfrc, dofd, tend, W, L)
        call2(P[P_STEP1], P[P_M], P[P_D])
        call2(P[P_STEP2], P[P_M], P[P_D])
        k += 1
        for w in range(warn.shape[0]):
            if warn[w] != 0:
                st[0] = k
                return RC_WARNING
    st[0] = k
    return RC_DONE


class HeldSteps:
    """The compiled stepping of one plant (arm or two-mass servo), its buffers built once.

    Args:
        plant: the plant (its model and data are stepped in place).

    Raises:
        FunnelMjError: the native calls failed their import check (:mod:`funnel_mj.engine._native`).
    """

    def __init__(self, plant: ArmPlant | TwoMassPlant) -> None:
        if _native.UNAVAILABLE is not None:  # as the engine: no second loop to fall back on
            raise FunnelMjError(
                f"{_native.UNAVAILABLE}; funnel_mj's closed loop cannot run with this "
                "MuJoCo/numpy install (reinstall the versions pinned in pyproject.toml)"
            )
        self.plant = plant
        m, d = plant.model, plant.data
        self.arm = isinstance(plant, ArmPlant)
        self.A = np.zeros(2)  # arctan argument and result; U: its (args, dims, steps) block
        self._U = np.array([self.A.ctypes.data, self.A.ctypes.data + 8, 1, 8, 8], dtype=np.int64)
        U = self._U
        self.P = np.zeros(N_P, dtype=np.int64)
        self.P[[P_M, P_D, P_STEP1, P_STEP2]] = m._address, d._address, _native.STEP1, _native.STEP2
        self.P[[P_ATAN, P_ATAN_DATA]] = _native.ATAN_LOOP, _native.ATAN_DATA
        self.P[[P_ARGS, P_DIMS, P_STEPS]] = U.ctypes.data, U.ctypes.data + 16, U.ctypes.data + 24
        self.warn = np.asarray(warning_flags(d))
        self.st = np.zeros(1, dtype=np.int64)
        self.n_table = -1
        self._buffers(4096)

    def _buffers(self, n_steps: int) -> None:
        """W, L for steps 0 .. n_steps - 1 (the servo's load torque is a per-step table)."""
        plant, a, sc = self.plant, _Arena(), np.zeros(N_SC)
        if isinstance(plant, TwoMassPlant):  # what _servo_forces reads, as _fastprep.prepare
            p, fo = plant.params, plant.forces
            sc[[S_COEF, S_GR, S_MNF0, S_MNF]] = fo._coef_m, p.gr, p.m_nf0, p.m_nf
            sc[[S_D, S_ABL, S_SHARP, S_TWO]] = p.d, p.a_bl, FRICTION_SHARPNESS, 2.0
            a.head[H_EXPL] = not fo.implicit_friction
            a.put_i(H_MQ, [fo._qm, fo._ql, fo._vm, fo._vl, fo._tendon])
            ts = np.arange(n_steps, dtype=np.int64) * float(plant.model.opt.timestep)
            seg = np.searchsorted(plant._ml_t, ts, side="right")
            ml = plant._ml_v[np.maximum(seg - 1, 0)] if plant._ml_v.size else np.zeros(ts.size)
            a.put_f(H_ML, np.where(seg > 0, ml, 0.0))
        else:
            a.put_i(H_MQ, [0])
        a.put_f(H_SC, sc)
        self.W, self.L = a.arrays()
        self.n_table = n_steps

    def run(self, k0: int, nstep: int) -> None:
        """Physics steps ``k0 .. k0 + nstep - 1`` (plant time k·dt); stops after a warning."""
        p, m, d = self.plant, self.plant.model, self.plant.data
        if not self.arm and k0 + nstep > self.n_table:
            self._buffers(max(2 * self.n_table, k0 + nstep))
        self.st[0] = k0
        hold_steps(
            self.st, k0 + nstep, self.arm, self.P, self.W, self.L, d.qpos, d.qvel,
            d.qfrc_applied, m.dof_damping, m.tendon_damping, self.warn, self.A,
        )  # fmt: skip
        if isinstance(p, TwoMassPlant) and self.st[0] > k0:
            p.load_torque_now = float(self.W[self.L[H_ML] + self.st[0] - 1])
