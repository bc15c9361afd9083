"""The flat buffers of the compiled loop, from a :class:`~funnel_mj.engine.setup.Setup`.

``W`` (float64: parameters, state, scratch and per-sample tables), ``L`` (int64: plant addresses,
the law's block), ``T`` (the traces, whose arrays in the :class:`~funnel_mj.engine.traces.Traces`
become views of it) and the :class:`~funnel_mj.engine._kernels.Head` that names their blocks.
Everything that needs a transcendental function is evaluated here with numpy (see
:mod:`funnel_mj.engine.run`).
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
from ._kernels import N_SCRATCH, FloatArray, Head, IntArray, _ptp_table, _quintic_table
from ._loop import LAW_PYTHON
from ._user import put_user
from .layout import plant_kind

if TYPE_CHECKING:
    from .setup import Setup
    from .traces import Traces

_TRACE = ("t_ref", "t_pos", "t_link", "t_err", "t_errl")  # Head's trace fields, in slot order
# an axis plant's (plants.protocol) traces by the slot it names
_AXIS_SLOTS = dict(zip(TRACE_SLOTS, (*_TRACE, "t_vel", "t_frc"), strict=True))
_POW = np.array([2.0, 3.0])  # exponents as data: math.pow(x, 2.0) must stay pow, not x*x
# the servo's (plants.protocol) traces by the slot it names
_SERVO = dict(zip(SERVO_SLOTS, _TRACE, strict=True))
_COMMON = {"input/command": "t_cmd", "input/applied": "t_app", "input/saturated": "t_sat"}


class _Arena:
    """``W`` and ``L`` built block by block, and the :class:`Head` fields that name them."""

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

    def arrays(self) -> tuple[FloatArray, IntArray, Head]:
        """``W``, ``L`` and the header (each field of its default's type: one numba type)."""
        W = np.concatenate([*self.f, np.zeros(1)])
        L = np.concatenate([*self.i, np.zeros(1, dtype=np.int64)])
        d = Head._field_defaults
        return W, L, Head(**{k: type(d[k])(v) for k, v in self.head.items()})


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
) -> tuple[FloatArray, IntArray, Head, FloatArray, CompiledLaw | None]:
    """The buffers ``W``, ``L``, ``T`` and header ``h`` of a run (module docstring) and the
    compiled-protocol law the loop calls (the law itself or its twin; None: a Python law); fills
    ``tr.time``/``step``.

    ``python_law``: only the plant layer (the law runs in Python, ``h.law = LAW_PYTHON``; no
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
    a.head["n"] = n
    a.put_f("sat", np.zeros(n))
    a.put_f("scr", np.zeros(N_SCRATCH * n))
    # per-sample tables: time, reference, noise
    t = np.asarray((np.arange(n_rows, dtype=np.int64) * every) * s.dt, dtype=np.float64)
    tr.time[:] = t
    tr.step[:] = np.arange(n_rows, dtype=np.int64) * every
    tab = _reference_table(s.reference, t, arm) if sl is None else reference_table(s.reference, t)
    a.put_f("ref", tab)
    a.head["nref"] = tab.shape[1]
    kind = plant_kind(plant)
    assert kind is not None  # why_python admits no other plant
    step = compiled_step(law, kind, (_native.EXP_LOOP, _native.EXP_DATA))  # why_python(s) is None
    outputs = put_user(a, step, kind == "state")  # its traced outputs; called by address
    if sl is not None:  # its addresses, limit, sensors and noise
        put_state_plant(a, sl, n_rows)
    else:
        src = ax if ax is not None else sv
        assert src is not None  # why_python admits no other plant
        _sensor_noise(a, src.sensors, arm, n, n_rows)
    if ax is not None:
        a.head["lim"] = ax.input_limit is not None
        a.put_f("limv", ax.input_limit if ax.input_limit is not None else np.zeros(n))
        for field, v in (("mq", ax.motor_qadr), ("mv", ax.motor_vadr), ("lq", ax.link_qadr)):
            a.put_i(field, v)
        a.put_i("act", ax.act_ids)
        steps = tr.step + k0
        _arm_sensing(
            a, ax, n, hold_mask(s.disturbances, steps, s.dt),
            fault_mask(s.disturbances, steps, s.dt, n),
        )  # fmt: skip
        _axis_extras(a, ax, s.dt, s.n_steps, k0)
    elif sv is not None:
        _servo_plant(a, sv, s.dt, s.n_steps, k0)
    # the trace arrays become views of one block the kernels write
    names: dict[str, str | int] = dict(_COMMON)  # a Head field, or a slot of the law's block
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
    a.head.update(dict.fromkeys(unused, size))
    law_slots, off = {}, 0
    for name, arr in tr.signals.items():
        if name not in names:  # written by the caller (the disturbance channels)
            continue
        slot = names[name]
        if isinstance(slot, str):
            a.head[slot] = off
        else:
            law_slots[slot] = off
        tr.signals[name] = T[off : off + arr.size].reshape(arr.shape)
        off += arr.size
    W, L, h = a.arrays()
    L[list(law_slots)] = list(law_slots.values())
    return W, L, h, T, step


def _sensor_noise(a: _Arena, sensors: dict[str, Sensor], arm: bool, n: int, n_rows: int) -> None:
    """The arm's or the servo's sensor groups: quanta, noise columns and the noise of all
    samples, drawn up front in the order the per-sample calls draw it."""
    groups = ("pos", "vel") if arm else ("omega_m", "twist", "omega_a")
    width = n if arm else 1
    scales: list[float] = []
    a.put_f("qnt", [sensors[k].spec.quantum for k in groups])
    cols = []
    for k in groups:
        std = sensors[k].spec.noise_std
        cols.append(len(scales) if std > 0 else -1)
        scales += [std] * (width if std > 0 else 0)
    a.put_i("ncol", cols)
    a.head["nw"] = len(scales)
    noise = np.zeros((n_rows, 0))
    if scales:
        noise = sensors[groups[0]].rng.normal(0.0, np.array(scales), size=(n_rows, len(scales)))
    a.put_f("noise", noise)


def _arm_sensing(a: _Arena, ax: AxisLayout, n: int, hold: Any, fault: Any) -> None:
    """The encoder, dropout and sensor faults of :func:`~funnel_mj.engine._kernels._arm_measure`."""
    q, dt = ax.encoder_quantum, ax.encoder_dt
    a.head.update(quant=q is not None, diff=dt is not None, dropout=hold.any(), faulty=fault.any())
    block = np.zeros(2 + 4 * n)
    block[0] = dt if dt is not None else 1.0
    block[2 + 3 * n :] = q if q is not None else 1.0
    a.put_f("sens", block)
    a.put_f("hold", hold.astype(np.float64))
    a.put_f("fault", fault.astype(np.float64) if fault.any() else np.zeros(0))


def _axis_extras(a: _Arena, ax: AxisLayout, dt: float, n_steps: int, k0: int) -> None:
    """An axis plant's force table (one value per physics step) and extra traces
    (:func:`~funnel_mj.engine._kernels._axis_traces`)."""
    extra = ax.force is not None or ax.trace("velocity") is not None
    a.head.update(xtr=extra, fdof=ax.force_dof if ax.force is not None else -1)
    ts = np.asarray((np.arange(n_steps, dtype=np.int64) + k0) * dt, dtype=np.float64)
    # ts: the t of plant.before_step(t) at each step
    a.put_f("ftab", ax.force(ts) if ax.force is not None else np.zeros(0))


def _servo_plant(a: _Arena, sv: ServoLayout, dt: float, n_steps: int, k0: int) -> None:
    """The two-mass plant layer: parameters, addresses and the load torque of every step."""
    a.head.update(
        coef=sv.coef_m, gr=sv.gr, tlim=sv.torque_limit or 0.0, mnf0=sv.m_nf0, mnf=sv.m_nf, d=sv.d,
        abl=sv.a_bl, sharp=sv.sharpness, lim=sv.torque_limit is not None,
        expl=not sv.implicit_friction,
    )  # fmt: skip
    a.put_f("limv", np.zeros(1))
    a.put_i("mq", [sv.qpos_motor, sv.qpos_load, sv.qvel_motor, sv.qvel_load, sv.tendon])
    a.put_i("act", [sv.act_id])
    ts = np.asarray((np.arange(n_steps, dtype=np.int64) + k0) * dt, dtype=np.float64)
    a.put_f("ml", sv.load_torque(ts))  # ts: the t of plant.before_step(t) at each step


def _plant_only(s: Setup, k0: int) -> tuple[FloatArray, IntArray, Head, FloatArray]:
    """``W``, ``L``, ``h`` of the plant layer alone, for a law that runs in Python."""
    a = _Arena()
    a.head.update(n=s.plant.n_channels, law=LAW_PYTHON)
    sv = servo_layout(s.plant)
    if sv is not None:
        _servo_plant(a, sv, s.dt, s.n_steps, k0)
    return (*a.arrays(), np.zeros(1))
