"""Compiled physics steps with the command held: how the dm_env environment steps between actions.

:func:`hold_steps` runs physics steps ``st[0] .. k1 - 1`` in compiled code, each as the engine
(:mod:`funnel_mj.engine._loop`) runs a step of a single run: the plant kind's ``pre_step`` →
``mj_step1`` → ``mj_step2`` → the MuJoCo warning counters; it stops after the step that sets one
(``RC_WARNING``). The command is written to ``ctrl`` before the first step: ``mj_step1`` does not
read ``ctrl`` (actuation is ``mj_step2``'s), so this equals
:func:`~funnel_mj.runner.simulation.simulate`'s actuation after ``mj_step1``.

:class:`HeldSteps` builds the buffers once per plant: the native addresses and what the kind's
``pre_step`` reads (the servo's header and load torque per step).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from .._ccall import call2
from ..buffers import Arena, Head, MjArrays, mj_arrays
from ..plants.protocol import Run
from . import _native
from ._loop import (
    P_D,
    P_M,
    P_STEP1,
    P_STEP2,
    RC_DONE,
    RC_WARNING,
    for_kind,
    kind_tag,
    native_block,
    pre_step,
)
from .layout import plant_kind
from .mjwarnings import warning_flags

if TYPE_CHECKING:
    from .setup import AnyPlant


@njit(cache=True, nogil=True)
def hold_steps(
    tag: Any, st: Any, k1: int, P: Any, W: Any, L: Any, h: Head, p: Any, mj: MjArrays
) -> int:
    """Physics steps ``st[0] .. k1 - 1`` with ``ctrl`` held; returns ``RC_DONE`` or
    ``RC_WARNING`` (``st[0]`` is then the number of steps done)."""
    k = st[0]
    while k < k1:
        pre_step(tag, k, mj, W, L, h, p)
        call2(P[P_STEP1], P[P_M], P[P_D])
        call2(P[P_STEP2], P[P_M], P[P_D])
        k += 1
        for w in range(mj.warning.shape[0]):
            if mj.warning[w] != 0:
                st[0] = k
                return RC_WARNING
    st[0] = k
    return RC_DONE


class HeldSteps:
    """The compiled stepping of one plant, its buffers built once.

    Args:
        plant: the plant (its model and data are stepped in place), stepped as its kind
            (:mod:`funnel_mj.plants.kinds`) steps it: the servo with its plant-layer forces.

    Raises:
        FunnelMjError: the native calls failed their import check (:mod:`funnel_mj.engine._native`).
    """

    def __init__(self, plant: AnyPlant) -> None:
        self.plant = plant
        m, d = plant.model, plant.data
        self.kind, self.layout = plant_kind(plant)
        self.tag, self.loop = kind_tag(self.kind), for_kind(hold_steps, self.kind)
        # the engine's native block (raises as the engine does: no second loop to fall back on)
        self.P = native_block(m, d)
        self.mj = mj_arrays(m, d, np.asarray(warning_flags(d)))
        self.st = np.zeros(1, dtype=np.int64)
        self.n_table = -1
        self._buffers(4096)

    def _buffers(self, n_steps: int) -> None:
        """W, L, h, p for steps 0 .. n_steps - 1 (the servo's load torque is a per-step table)."""
        a = Arena()
        dt = float(self.plant.model.opt.timestep)
        run = Run(self.plant.n_channels, 0, dt, n_steps, 0, np.zeros(0, dtype=np.int64), (),
                  (_native.ATAN_LOOP, _native.ATAN_DATA))  # fmt: skip
        self.kind.pack_steps(a, self.layout, run)
        self.W, self.L, self.h, self.p = a.arrays(self.kind.header)
        self.n_table = n_steps

    def run(self, k0: int, nstep: int) -> None:
        """Physics steps ``k0 .. k0 + nstep - 1`` (plant time k·dt); stops after a warning."""
        if k0 + nstep > self.n_table:
            self._buffers(max(2 * self.n_table, k0 + nstep))
        self.st[0] = k0
        self.loop(self.tag, self.st, k0 + nstep, self.P, self.W, self.L, self.h, self.p, self.mj)
        if self.st[0] > k0:  # the plant as its own steps leave it (the servo's M_L)
            self.kind.finish(self.layout, self.plant, self.W, self.p, int(self.st[0]) - 1, None)
