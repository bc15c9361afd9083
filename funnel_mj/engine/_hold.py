"""Compiled physics steps with the command held: how the dm_env environment steps between actions.

:func:`hold_steps` runs physics steps ``st[0] .. k1 - 1`` in compiled code, each as the engine
(:mod:`funnel_mj.engine._loop`) runs a step of a single run: the two-mass plant-layer forces (its
own kernel, with numpy's arctan loop) → ``mj_step1`` → ``mj_step2`` → the MuJoCo warning
counters; it stops after the step that sets one (``RC_WARNING``). The command is written to
``ctrl`` before the first step: ``mj_step1`` does not read ``ctrl`` (actuation is ``mj_step2``'s),
so this equals :func:`~funnel_mj.runner.simulation.simulate`'s actuation after ``mj_step1``.

:class:`HeldSteps` builds the buffers once per plant: the native addresses and, for the servo,
the header and load torque per step that :func:`~funnel_mj.engine._servo._servo_forces` reads.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from .._ccall import call2, call4
from ..plants.protocol import servo_layout
from ._kernels import Head
from ._loop import (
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
    native_block,
)  # fmt: skip
from ._prep import _Arena, _servo_plant
from ._servo import _servo_forces
from .mjwarnings import warning_flags

if TYPE_CHECKING:
    from .setup import AnyPlant


@njit(cache=True, nogil=True)
def hold_steps(
    st: Any, k1: int, arm: bool, P: Any, W: Any, L: Any, h: Head, qpos: Any, qvel: Any,
    qfrc: Any, dofd: Any, tend: Any, warn: Any, A: Any,
) -> int:  # fmt: skip
    """Physics steps ``st[0] .. k1 - 1`` with ``ctrl`` held; returns ``RC_DONE`` or
    ``RC_WARNING`` (``st[0]`` is then the number of steps done)."""
    k = st[0]
    vl = 0 if arm else L[h.mq + 3]
    sharp = h.sharp
    while k < k1:
        if not arm:  # the servo's plant.before_step, with numpy's own arctan loop
            A[0] = sharp * qvel[vl]
            call4(P[P_ATAN], P[P_ARGS], P[P_DIMS], P[P_STEPS], P[P_ATAN_DATA])
            _servo_forces(k, A[1], qpos, qvel, qfrc, dofd, tend, W, L, h)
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
    """The compiled stepping of one plant, its buffers built once.

    Args:
        plant: the plant (its model and data are stepped in place); one with a servo layout
            (:mod:`funnel_mj.plants.protocol`) gets its plant-layer forces, any other none.

    Raises:
        FunnelMjError: the native calls failed their import check (:mod:`funnel_mj.engine._native`).
    """

    def __init__(self, plant: AnyPlant) -> None:
        self.plant = plant
        m, d = plant.model, plant.data
        self.servo = servo_layout(plant)
        self.arm = self.servo is None
        # the engine's native block (raises as the engine does: no second loop to fall back on)
        self.P, self.A, self._U = native_block(m, d)
        self.warn = np.asarray(warning_flags(d))
        self.st = np.zeros(1, dtype=np.int64)
        self.n_table = -1
        self._buffers(4096)

    def _buffers(self, n_steps: int) -> None:
        """W, L, h for steps 0 .. n_steps - 1 (the servo's load torque is a per-step table)."""
        sv, a = self.servo, _Arena()
        if sv is not None:  # the run's own plant-layer table (engine._prep)
            _servo_plant(a, sv, float(self.plant.model.opt.timestep), n_steps, 0)
        self.W, self.L, self.h = a.arrays()
        self.n_table = n_steps

    def run(self, k0: int, nstep: int) -> None:
        """Physics steps ``k0 .. k0 + nstep - 1`` (plant time k·dt); stops after a warning."""
        m, d = self.plant.model, self.plant.data
        if not self.arm and k0 + nstep > self.n_table:
            self._buffers(max(2 * self.n_table, k0 + nstep))
        self.st[0] = k0
        hold_steps(
            self.st, k0 + nstep, self.arm, self.P, self.W, self.L, self.h, d.qpos, d.qvel,
            d.qfrc_applied, m.dof_damping, m.tendon_damping, self.warn, self.A,
        )  # fmt: skip
        if self.servo is not None and self.st[0] > k0:
            self.servo.report_load_torque(float(self.W[self.h.ml + self.st[0] - 1]))
