"""The flat buffers of the compiled loop, from a :class:`~funnel_mj.engine.setup.Setup`.

``W`` (float64: parameters, state, scratch and per-sample tables), ``L`` (int64: the header of
offsets and flags of :mod:`funnel_mj.engine._kernels`, plant addresses) and ``T`` (the traces, whose
arrays in the :class:`~funnel_mj.engine.traces.Traces` become views of it). Everything that needs a
transcendental function is evaluated here with numpy (see :mod:`funnel_mj.engine.run`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..controllers.compiled_law import CompiledLaw
from ..controllers.references import QuinticPTPReference, StepSequenceReference
from ..controllers.twins import compiled_step
from ..plants.disturbances import fault_mask, hold_mask
from ..plants.protocol import (
    SERVO_SLOTS,
    TRACE_SLOTS,
    AxisLayout,
    ServoLayout,
    axis_layout,
    servo_layout,
    state_layout,
)
from ..plants.sensors import Sensor
from . import _native
from ._acc92 import SLOTS as STATE_SLOTS
from ._acc92 import put_state_plant, reference_table
from ._kernels import (
    H_ACT,
    H_EXPL,
    H_FAULT,
    H_FDOF,
    H_FTAB,
    H_HOLD,
    H_LAW,
    H_LIM,
    H_LIMV,
    H_LQ,
    H_ML,
    H_MQ,
    H_MV,
    H_N,
    H_NOISE,
    H_NREF,
    H_NW,
    H_NZ0,
    H_QNT,
    H_REF,
    H_SAT,
    H_SC,
    H_SCR,
    H_SENS,
    H_SENSF,
    H_XTR,
    N_HEADER,
    N_SC,
    N_SCRATCH,
    O_APP,
    O_CMD,
    O_EL,
    O_EM,
    O_FRC,
    O_PL,
    O_PM,
    O_REF,
    O_SAT,
    O_VEL,
    S_ABL,
    S_COEF,
    S_D,
    S_GR,
    S_MNF,
    S_MNF0,
    S_SHARP,
    S_TLIM,
    S_TWO,
    SENS_DIFF,
    SENS_FAULT,
    SENS_HOLD,
    SENS_QUANT,
    FloatArray,
    IntArray,
    _ptp_table,
    _quintic_table,
)  # fmt: skip
from ._loop import LAW_PYTHON
from ._user import put_user
from .layout import plant_kind

if TYPE_CHECKING:
    from .setup import Setup
    from .traces import Traces

# an axis plant's (plants.protocol) traces by the slot it names
_AXIS_SLOTS = dict(zip(TRACE_SLOTS, (O_REF, O_PM, O_PL, O_EM, O_EL, O_VEL, O_FRC), strict=True))
_POW = np.array([2.0, 3.0])  # exponents as data: math.pow(x, 2.0) must stay pow, not x*x
# the servo's (plants.protocol) traces by the slot it names
_SERVO = dict(zip(SERVO_SLOTS, (O_REF, O_PM, O_PL, O_EM, O_EL), strict=True))
_COMMON = {"input/command": O_CMD, "input/applied": O_APP, "input/saturated": O_SAT}


class _Arena:
    def __init__(self) -> None:
        self.f: list[FloatArray] = []
        self.i: list[IntArray] = []
        self.nf = 0
        self.ni = N_HEADER
        self.head = np.zeros(N_HEADER, dtype=np.int64)

    def put_f(self, h: int, values: Any) -> None:
        a = np.array(values, dtype=np.float64).reshape(-1)
        self.head[h] = self.nf
        self.f.append(a)
        self.nf += a.size

    def put_i(self, h: int, values: Any) -> None:
        a = np.array(values, dtype=np.int64).reshape(-1)
        self.head[h] = self.ni
        self.i.append(a)
        self.ni += a.size

    def arrays(self) -> tuple[FloatArray, IntArray]:
        W = np.concatenate([*self.f, np.zeros(1)])
        return W, np.concatenate([self.head, *self.i])


def _reference_table(ref: Any, t: FloatArray, arm: bool) -> FloatArray:
    if isinstance(ref, StepSequenceReference):
        pos = ref.values[np.maximum(np.searchsorted(ref.times, t, side="right") - 1, 0)]
        return np.hstack([pos, np.zeros_like(pos)]) if arm else pos
    dq = ref.end - ref.start
    if isinstance(ref, QuinticPTPReference):
        tab = _quintic_table(t, ref.start, dq, ref.duration, ref.start_time, _POW)
    else:
        tab = _ptp_table(t, ref.start, dq, np.array(ref._profile()), ref.start_time, _POW)
    return tab if arm else tab[:, : ref.n]


def prepare(
    s: Setup, tr: Traces, every: int, *, python_law: bool = False, k0: int = 0
) -> tuple[FloatArray, IntArray, FloatArray, CompiledLaw | None]:
    """The buffers ``W``, ``L``, ``T`` of a run (module docstring) and the compiled-protocol law
    the loop calls (the law itself or its twin; None: a Python law);
    fills ``tr.time``/``step``.

    ``python_law``: only the plant layer (the law runs in Python, ``L[H_LAW] = LAW_PYTHON``; no
    noise table, ``T`` unused). ``k0``: the plant-layer time of step 0, in steps (a settle
    phase: ``-s.n_steps``).
    """
    law, plant = s.law, s.plant
    n, n_rows = law.n_channels, len(tr)
    ax = axis_layout(plant)
    arm = ax is not None
    sl = state_layout(plant)  # the acc92 plant
    sv = servo_layout(plant)  # the two-mass servo
    if python_law:
        return (*_plant_only(s, k0), None)
    a = _Arena()
    a.head[H_N] = n
    sc = np.zeros(N_SC)
    sc[S_TWO] = 2.0  # the exponent of the implicit friction slope, as data (engine.run docstring)
    a.put_f(H_SAT, np.zeros(n))
    a.put_f(H_SCR, np.zeros(N_SCRATCH * n))
    # per-sample tables: time, reference, law tables, noise
    t = np.asarray((np.arange(n_rows, dtype=np.int64) * every) * s.dt, dtype=np.float64)
    tr.time[:] = t
    tr.step[:] = np.arange(n_rows, dtype=np.int64) * every
    tab = _reference_table(s.reference, t, arm) if sl is None else reference_table(s.reference, t)
    a.put_f(H_REF, tab)
    a.head[H_NREF] = tab.shape[1]
    outputs: list[tuple[str, int, int]] = []  # a compiled-protocol law's traced outputs
    kind = plant_kind(plant)
    assert kind is not None  # why_python admits no other plant
    step = compiled_step(law, kind, (_native.EXP_LOOP, _native.EXP_DATA))  # why_python(s) is None
    outputs = put_user(a, sc, step, kind == "state")  # called by address (engine._user)
    if sl is not None:  # its addresses, limit, sensors and noise
        put_state_plant(a, sl, n_rows)
    else:
        src = ax if ax is not None else sv
        assert src is not None  # why_python admits no other plant
        _sensor_noise(a, src.sensors, arm, n, n_rows)
    if ax is not None:
        a.head[H_LIM] = ax.input_limit is not None
        a.put_f(H_LIMV, ax.input_limit if ax.input_limit is not None else np.zeros(n))
        for h, v in ((H_MQ, ax.motor_qadr), (H_MV, ax.motor_vadr)):
            a.put_i(h, v)
        a.put_i(H_LQ, ax.link_qadr)
        a.put_i(H_ACT, ax.act_ids)
        steps = tr.step + k0
        _arm_sensing(
            a, ax, n, hold_mask(s.disturbances, steps, s.dt),
            fault_mask(s.disturbances, steps, s.dt, n),
        )  # fmt: skip
        _axis_extras(a, ax, s.dt, s.n_steps, k0)
    elif sv is not None:
        _servo_plant(a, sc, sv, s.dt, s.n_steps, k0)
    a.put_f(H_SC, sc)
    W, L = a.arrays()
    # the trace arrays become views of one block the kernels write
    names = dict(_COMMON)
    if ax is not None:
        names.update({k: _AXIS_SLOTS[slot] for k, (slot, _) in ax.traces.items()})
    elif sl is not None:
        names.update(dict(zip(sl.traces, STATE_SLOTS, strict=True)))
    elif sv is not None:
        names.update({k: _SERVO[slot] for k, (slot, _) in sv.traces.items()})
    names.update({k: slot for k, slot, _ in outputs})
    size = sum(v.size for k, v in tr.signals.items() if k in names)
    # an axis plant's slots it does not trace are written to a tail of T that no trace views
    mapped = {names[k] for k in tr.signals if k in names}
    unused = [h for h in _AXIS_SLOTS.values() if h not in mapped] if arm else []
    T = np.full(size + (n_rows * n if unused else 0), np.nan)
    L[unused] = size
    off = 0
    for name, arr in tr.signals.items():
        if name not in names:  # written by the caller (the disturbance channels)
            continue
        L[names[name]] = off
        tr.signals[name] = T[off : off + arr.size].reshape(arr.shape)
        off += arr.size
    return W, L, T, step


def _sensor_noise(a: _Arena, sensors: dict[str, Sensor], arm: bool, n: int, n_rows: int) -> None:
    """The arm's or the servo's sensor groups: quanta, noise columns and the noise of all
    samples, drawn up front in the order the per-sample calls draw it."""
    groups = ("pos", "vel") if arm else ("omega_m", "twist", "omega_a")
    width = n if arm else 1
    scales: list[float] = []
    a.put_f(H_QNT, [sensors[k].spec.quantum for k in groups])
    for j, k in enumerate(groups):
        std = sensors[k].spec.noise_std
        a.head[H_NZ0 + j] = len(scales) if std > 0 else -1
        scales += [std] * (width if std > 0 else 0)
    a.head[H_NW] = len(scales)
    noise = np.zeros((n_rows, 0))
    if scales:
        noise = sensors[groups[0]].rng.normal(0.0, np.array(scales), size=(n_rows, len(scales)))
    a.put_f(H_NOISE, noise)


def _arm_sensing(a: _Arena, ax: AxisLayout, n: int, hold: Any, fault: Any) -> None:
    """The encoder, dropout and sensor faults of :func:`~funnel_mj.engine._kernels._arm_measure`."""
    q, dt = ax.encoder_quantum, ax.encoder_dt
    a.head[H_SENSF] = (
        (SENS_QUANT if q is not None else 0) | (SENS_DIFF if dt is not None else 0)
        | (SENS_HOLD if hold.any() else 0) | (SENS_FAULT if fault.any() else 0)
    )  # fmt: skip
    block = np.zeros(2 + 4 * n)
    block[0] = dt if dt is not None else 1.0
    block[2 + 3 * n :] = q if q is not None else 1.0
    a.put_f(H_SENS, block)
    a.put_f(H_HOLD, hold.astype(np.float64))
    a.put_f(H_FAULT, fault.astype(np.float64) if fault.any() else np.zeros(0))


def _axis_extras(a: _Arena, ax: AxisLayout, dt: float, n_steps: int, k0: int) -> None:
    """An axis plant's force table (one value per physics step) and extra traces
    (:func:`~funnel_mj.engine._kernels._axis_traces`)."""
    extra = ax.force is not None or ax.trace("velocity") is not None
    a.head[[H_XTR, H_FDOF]] = extra, ax.force_dof if ax.force is not None else -1
    ts = np.asarray((np.arange(n_steps, dtype=np.int64) + k0) * dt, dtype=np.float64)
    # ts: the t of plant.before_step(t) at each step
    a.put_f(H_FTAB, ax.force(ts) if ax.force is not None else np.zeros(0))


def _servo_plant(
    a: _Arena, sc: FloatArray, sv: ServoLayout, dt: float, n_steps: int, k0: int
) -> None:
    """The two-mass plant layer: parameters, addresses and the load torque of every step."""
    sc[[S_COEF, S_GR]] = sv.coef_m, sv.gr
    sc[[S_TLIM, S_MNF0, S_MNF, S_D, S_ABL, S_SHARP]] = (
        sv.torque_limit or 0.0, sv.m_nf0, sv.m_nf, sv.d, sv.a_bl, sv.sharpness,
    )  # fmt: skip
    a.head[H_LIM] = sv.torque_limit is not None
    a.head[H_EXPL] = not sv.implicit_friction
    a.put_f(H_LIMV, np.zeros(1))
    a.put_i(H_MQ, [sv.qpos_motor, sv.qpos_load, sv.qvel_motor, sv.qvel_load, sv.tendon])
    a.put_i(H_ACT, [sv.act_id])
    ts = np.asarray((np.arange(n_steps, dtype=np.int64) + k0) * dt, dtype=np.float64)
    a.put_f(H_ML, sv.load_torque(ts))  # ts: the t of plant.before_step(t) at each step


def _plant_only(s: Setup, k0: int) -> tuple[FloatArray, IntArray, FloatArray]:
    """``W``, ``L`` of the plant layer alone, for a law that runs in Python."""
    a = _Arena()
    a.head[H_N] = s.plant.n_channels
    a.head[H_LAW] = LAW_PYTHON
    sc = np.zeros(N_SC)
    sc[S_TWO] = 2.0
    sv = servo_layout(s.plant)
    if sv is not None:
        _servo_plant(a, sc, sv, s.dt, s.n_steps, k0)
    a.put_f(H_SC, sc)
    W, L = a.arrays()
    return W, L, np.zeros(1)
