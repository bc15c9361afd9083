"""The compiled loop's kernels of a plant with a :class:`~funnel_mj.plants.protocol.StateLayout`
(the acc92 benchmark): its sensors, its actuator and its trace row, as ``Acc92Plant`` and
:class:`~funnel_mj.engine._pysample.PythonSample` do them.

Header blocks (:mod:`funnel_mj.engine._kernels`) of such a plant: ``H_MQ`` the ``qpos`` addresses
of x1, x2 and the ``qvel`` addresses of v1, v2; ``H_MV`` each sensor's column in a noise row (−1:
no noise); ``H_QNT`` the five quanta; ``H_LIMV`` [|u| limit, k, m2]; ``H_ACT`` the actuator.
The measurement ``[x1, x2, v1, v2, a2]`` is scratch block 0..4, the command scratch 8.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from ..controllers.references import StepSequenceReference
from ..plants.acc92 import accel
from ..plants.protocol import StateLayout
from ._kernels import (
    H_ACT,
    H_LIMV,
    H_MQ,
    H_MV,
    H_NOISE,
    H_NREF,
    H_NW,
    H_QNT,
    H_REF,
    H_SAT,
    H_SCR,
    O_APP,
    O_CMD,
    O_EL,
    O_EM,
    O_PL,
    O_PM,
    O_REF,
    O_SAT,
    FloatArray,
    IntArray,
)

if TYPE_CHECKING:
    from ._prep import _Arena

#: the trace slots of the reference and of x1, x2, v1, v2 (StateLayout.traces, in order)
SLOTS = (O_REF, O_PM, O_PL, O_EM, O_EL)
_accel = njit(cache=True)(accel)  # a2: the plant's own formula, compiled


def reference_table(ref: Any, t: FloatArray) -> FloatArray:
    """Rows [x2*, ẋ2*, ẍ2*] at the sample times ``t`` [s], as ``ref.evaluate`` gives them: a
    step sequence's (value, 0, 0) at once, any other reference evaluated per row."""
    if isinstance(ref, StepSequenceReference):
        k = np.maximum(np.searchsorted(ref.times, t, side="right") - 1, 0)
        return np.hstack([ref.values[k].reshape(t.size, 1), np.zeros((t.size, 2))])
    return np.array([np.concatenate(ref.evaluate(float(x))) for x in t]).reshape(t.size, 3)


def put_state_plant(a: _Arena, sl: StateLayout, n_rows: int) -> None:
    """The plant's addresses, limit, sensors and the noise of all ``n_rows`` samples.

    The noise is drawn up front from the sensors' generator in the order ``measure`` draws it
    per sample: each noisy sensor in turn.
    """
    a.put_i(H_MQ, np.concatenate([sl.qadr, sl.vadr]))
    a.put_i(H_ACT, [sl.act_id])
    a.put_f(H_LIMV, [sl.input_limit, *sl.spring])
    a.put_f(H_QNT, [s.spec.quantum for s in sl.sensors])
    stds = [s.spec.noise_std for s in sl.sensors]
    cols = np.cumsum([x > 0 for x in stds]) - 1
    a.put_i(H_MV, np.where(np.array(stds) > 0, cols, -1))
    scales = np.array([x for x in stds if x > 0])
    a.head[H_NW] = scales.size
    noise = np.zeros((n_rows, 0))
    if scales.size:
        noise = sl.sensors[0].rng.normal(0.0, scales, size=(n_rows, scales.size))
    a.put_f(H_NOISE, noise)


@njit(cache=True)
def _sense(W: FloatArray, L: IntArray, row: int, j: int, x: float) -> float:
    """Sensor ``j``'s reading of ``x`` at sample ``row``: noise, then the quantum (Sensor)."""
    col = L[L[H_MV] + j]
    y = x
    if col >= 0:
        y = y + W[L[H_NOISE] + row * L[H_NW] + col]
    q = W[L[H_QNT] + j]
    if q > 0.0:
        y = np.rint(y / q) * q
    return y


@njit(cache=True)
def state_measure(row: int, qpos: FloatArray, qvel: FloatArray, W: FloatArray, L: IntArray) -> None:
    """Acc92Plant.measure: the measured [x1, x2, v1, v2, a2] into scratch 0..4."""
    ix, scr, lim = L[H_MQ], L[H_SCR], L[H_LIMV]
    x1, x2 = qpos[L[ix]], qpos[L[ix + 1]]
    W[scr] = _sense(W, L, row, 0, x1)
    W[scr + 1] = _sense(W, L, row, 1, x2)
    W[scr + 2] = _sense(W, L, row, 2, qvel[L[ix + 2]])
    W[scr + 3] = _sense(W, L, row, 3, qvel[L[ix + 3]])
    W[scr + 4] = _sense(W, L, row, 4, _accel(W[lim + 1], W[lim + 2], x1, x2))


@njit(cache=True)
def state_actuate(
    row: int, cmd: int, qpos: FloatArray, qvel: FloatArray, ctrl: FloatArray, W: FloatArray,
    L: IntArray, T: FloatArray,
) -> None:  # fmt: skip
    """Acc92Plant.actuate of W[cmd] (|u| limit, saturation flag) and the sample's trace row."""
    ix, a, sat = L[H_MQ], L[L[H_ACT]], L[H_SAT]
    c, lim = W[cmd], W[L[H_LIMV]]
    if abs(c) > lim:
        ctrl[a] = np.sign(c) * lim
        W[sat] = 1.0
    else:
        ctrl[a] = c
        W[sat] = 0.0
    T[L[O_REF] + row] = W[L[H_REF] + row * L[H_NREF]]
    T[L[O_PM] + row], T[L[O_PL] + row] = qpos[L[ix]], qpos[L[ix + 1]]
    T[L[O_EM] + row], T[L[O_EL] + row] = qvel[L[ix + 2]], qvel[L[ix + 3]]
    T[L[O_CMD] + row], T[L[O_APP] + row], T[L[O_SAT] + row] = c, ctrl[a], W[sat]
