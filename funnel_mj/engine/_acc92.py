"""The compiled loop's kernels of a plant with a :class:`~funnel_mj.plants.protocol.StateLayout`
(the acc92 benchmark): its sensors, its actuator and its trace row, as ``Acc92Plant`` and
:class:`~funnel_mj.engine._pysample.PythonSample` do them.

Its blocks (:class:`funnel_mj.engine._kernels.Head`): ``mq`` the ``qpos`` addresses of x1, x2
and the ``qvel`` addresses of v1, v2; ``ncol`` each sensor's column in a noise row (−1: no
noise); ``qnt`` the five quanta; ``limv`` [|u| limit, k, m2]; ``act`` the actuator. The
measurement ``[x1, x2, v1, v2, a2]`` is scratch block 0..4, the command scratch 8.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from ..controllers.references import StepSequenceReference
from ..plants.acc92 import accel
from ..plants.protocol import StateLayout
from ._kernels import FloatArray, Head, IntArray, _sense

if TYPE_CHECKING:
    from ._prep import _Arena

#: the Head trace fields of the reference and of x1, x2, v1, v2 (StateLayout.traces, in order)
SLOTS = ("t_ref", "t_pos", "t_link", "t_err", "t_errl")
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
    a.put_i("mq", np.concatenate([sl.qadr, sl.vadr]))
    a.put_i("act", [sl.act_id])
    a.put_f("limv", [sl.input_limit, *sl.spring])
    a.put_f("qnt", [s.spec.quantum for s in sl.sensors])
    stds = [s.spec.noise_std for s in sl.sensors]
    cols = np.cumsum([x > 0 for x in stds]) - 1
    a.put_i("ncol", np.where(np.array(stds) > 0, cols, -1))
    scales = np.array([x for x in stds if x > 0])
    a.head["nw"] = scales.size
    noise = np.zeros((n_rows, 0))
    if scales.size:
        noise = sl.sensors[0].rng.normal(0.0, scales, size=(n_rows, scales.size))
    a.put_f("noise", noise)


@njit(cache=True)
def state_measure(
    row: int, qpos: FloatArray, qvel: FloatArray, W: FloatArray, L: IntArray, h: Head
) -> None:
    """Acc92Plant.measure: the measured [x1, x2, v1, v2, a2] into scratch 0..4 (sensor j is
    noise group j)."""
    ix, scr, lim = h.mq, h.scr, h.limv
    x1, x2 = qpos[L[ix]], qpos[L[ix + 1]]
    W[scr] = _sense(W, L, h, row, 0, 0, x1)
    W[scr + 1] = _sense(W, L, h, row, 1, 0, x2)
    W[scr + 2] = _sense(W, L, h, row, 2, 0, qvel[L[ix + 2]])
    W[scr + 3] = _sense(W, L, h, row, 3, 0, qvel[L[ix + 3]])
    W[scr + 4] = _sense(W, L, h, row, 4, 0, _accel(W[lim + 1], W[lim + 2], x1, x2))


@njit(cache=True)
def state_actuate(
    row: int, cmd: int, qpos: FloatArray, qvel: FloatArray, ctrl: FloatArray, W: FloatArray,
    L: IntArray, h: Head, T: FloatArray,
) -> None:  # fmt: skip
    """Acc92Plant.actuate of W[cmd] (|u| limit, saturation flag) and the sample's trace row."""
    ix, a, sat = h.mq, L[h.act], h.sat
    c, lim = W[cmd], W[h.limv]
    if abs(c) > lim:
        ctrl[a] = np.sign(c) * lim
        W[sat] = 1.0
    else:
        ctrl[a] = c
        W[sat] = 0.0
    T[h.t_ref + row] = W[h.ref + row * h.nref]
    T[h.t_pos + row], T[h.t_link + row] = qpos[L[ix]], qpos[L[ix + 1]]
    T[h.t_err + row], T[h.t_errl + row] = qvel[L[ix + 2]], qvel[L[ix + 3]]
    T[h.t_cmd + row], T[h.t_app + row], T[h.t_sat + row] = c, ctrl[a], W[sat]
