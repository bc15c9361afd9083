"""The compiled loop's buffers: the run header :class:`Head`, the :class:`Arena` that lays out
``W`` (float64) and ``L`` (int64) block by block, and the sensor read the plant hooks share.

Below the engine and the plants: the engine lays out the law's blocks, each plant kind
(:mod:`funnel_mj.plants.kinds`) its own, and its hooks read both headers by field name.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Head.law of a law with a compiled step, and of one without (the loop returns to Python at
#: its samples)
LAW_COMPILED, LAW_PYTHON = 1, -1
# scratch W[h.scr + j*n ...]: the measurement y (blocks 0..7) and the law's command u (block 8)
N_SCRATCH = 9


class Head(NamedTuple):
    """The engine's part of a run's layout, read by field name: sizes, the law's blocks and
    the traces every plant writes (a plant kind's own fields are its header's)."""

    n: int = 0  # channels
    law: int = 0  # LAW_COMPILED or LAW_PYTHON
    nref: int = 0  # reference row width
    step: int = 0  # the compiled law's step (address), its number of traced outputs
    nout: int = 0
    # offsets in W
    sat: int = 0  # saturation flags (n)
    scr: int = 0  # scratch (N_SCRATCH blocks of n)
    ref: int = 0  # reference rows
    params: int = 0  # the compiled law's parameters, state row and last return code
    state: int = 0
    code: int = 0
    # offsets in L
    outs: int = 0  # the compiled law's traced outputs (engine._user)
    # offsets in T, one (rows, k) block per signal
    t_ref: int = 0
    t_cmd: int = 0
    t_app: int = 0
    t_sat: int = 0
    dtc: float = 0.0  # the control period [s]


class MjArrays(NamedTuple):
    """The MuJoCo arrays the loop and the plant hooks read and write: live views of the run's
    ``MjData`` and ``MjModel`` (``warning``: the checked warnings' counters)."""

    qpos: FloatArray
    qvel: FloatArray
    ctrl: FloatArray
    qfrc_applied: FloatArray
    dof_damping: FloatArray
    tendon_damping: FloatArray
    xpos: FloatArray
    xquat: FloatArray
    warning: Any


def mj_arrays(m: Any, d: Any, warning: Any) -> MjArrays:
    """The :class:`MjArrays` of model ``m`` and data ``d``."""
    return MjArrays(
        d.qpos, d.qvel, d.ctrl, d.qfrc_applied, m.dof_damping, m.tendon_damping, d.xpos, d.xquat,
        warning,
    )  # fmt: skip


class Arena:
    """``W`` and ``L`` built block by block, and the header fields that name them."""

    def __init__(self) -> None:
        self.f: list[FloatArray] = []
        self.i: list[IntArray] = []
        self.nf = self.ni = 0
        self.head: dict[str, Any] = {}

    def put_f(self, field: str, values: Any) -> None:
        a = np.array(values, dtype=np.float64).reshape(-1)
        self.head[field] = self.nf
        self.f.append(a)
        self.nf += a.size

    def put_i(self, field: str, values: Any) -> None:
        a = np.array(values, dtype=np.int64).reshape(-1)
        self.head[field] = self.ni
        self.i.append(a)
        self.ni += a.size

    def arrays(self, plant: type[Any]) -> tuple[FloatArray, IntArray, Head, Any]:
        """``W``, ``L``, the :class:`Head` and the ``plant`` header (a NamedTuple class), each
        field of its default's type, so that every run has one numba type per plant kind."""
        W = np.concatenate([*self.f, np.zeros(1)])
        L = np.concatenate([*self.i, np.zeros(1, dtype=np.int64)])
        extra = set(self.head) - set(Head._fields) - set(plant._fields)
        assert not extra, f"fields of neither header: {sorted(extra)}"

        def typed(cls: type[Any]) -> Any:
            d = cls._field_defaults
            return cls(**{k: type(d[k])(v) for k, v in self.head.items() if k in d})

        return W, L, typed(Head), typed(plant)


@njit(cache=True)
def sense(W: FloatArray, L: IntArray, p: Any, row: int, group: int, j: int, x: float) -> float:
    """Channel ``j`` of sensor group ``group`` reading ``x`` at sample ``row``: noise, then the
    group's quantum (:class:`~funnel_mj.plants.sensors.Sensor`). ``p``: a plant header with
    ``ncol`` (each group's column in a noise row, −1: none), ``noise``, ``nw`` and ``qnt``."""
    col = L[p.ncol + group]
    y = x
    if col >= 0:
        y = y + W[p.noise + row * p.nw + col + j]
    q = W[p.qnt + group]
    if q > 0.0:
        y = np.rint(y / q) * q
    return y


def put_sensors(a: Arena, sensors: list[Any], width: int, n_rows: int) -> None:
    """Sensor groups of ``width`` channels each (read by :func:`sense`): their quanta, noise
    columns and the noise of all ``n_rows`` samples, drawn up front from the first group's
    generator in the order the per-sample calls draw it."""
    scales: list[float] = []
    cols = []
    for s in sensors:
        std = s.spec.noise_std
        cols.append(len(scales) if std > 0 else -1)
        scales += [std] * (width if std > 0 else 0)
    a.put_f("qnt", [s.spec.quantum for s in sensors])
    a.put_i("ncol", cols)
    a.head["nw"] = len(scales)
    noise = np.zeros((n_rows, 0))
    if scales:
        noise = sensors[0].rng.normal(0.0, np.array(scales), size=(n_rows, len(scales)))
    a.put_f("noise", noise)
