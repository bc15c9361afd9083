"""The plant protocol of the compiled loop: what the engine reads of a plant, by its layout.

A plant returns its layout from ``compiled_layout()`` (:class:`AxisLayout`: a law measures
``pos``/``vel`` per axis, the arm and the slide), ``state_layout()`` (:class:`StateLayout`: its
named state, the acc92 benchmark) or ``servo_layout()`` (:class:`ServoLayout`: the two-mass
servo, whose plant layer adds forces each physics step). A :class:`PlantKind`
(:mod:`funnel_mj.plants.kinds`) turns a layout into buffers and compiled hooks; the engine knows
a plant by these two only, never by its class.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from .sensors import Sensor

if TYPE_CHECKING:
    from ..buffers import Arena

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: the signals the axis kernels write per sample, by slot: reference, true measured-joint
#: position, true "link" position, the two errors (reference − position), true measured-joint
#: speed, the force table's value at the sample
TRACE_SLOTS = ("reference", "position", "position_link", "error", "error_link", "velocity", "force")


@dataclass(frozen=True)
class AxisLayout:
    """What the compiled loop reads of a plant with ``n`` measured axes.

    Attributes:
        motor_qadr: ``qpos`` addresses of the measured joints (n,).
        motor_vadr: ``qvel`` addresses of the measured joints (n,).
        link_qadr: ``qpos`` addresses of the output-side ("link") joints (n,).
        act_ids: actuator ids (n,): ``ctrl`` takes the command, clipped to ``input_limit``.
        input_limit: |u| limit per axis (n,), or None for none.
        sensors: the ``pos`` and ``vel`` sensors of ``measure``.
        encoder_quantum: position quantum after the ``pos`` sensor (n,), or None.
        encoder_dt: speed from position differences over this period [s], or None.
        traces: trace name → (slot of :data:`TRACE_SLOTS`, channel labels), in trace order.
        force_dof: the DOF whose ``qfrc_applied`` takes ``force`` (−1: none).
        force: the generalised force at plant times ``t`` [s] (one per physics step), or None.
        held: the measurement repeated during a sensor dropout, or None (no dropouts).
    """

    motor_qadr: IntArray
    motor_vadr: IntArray
    link_qadr: IntArray
    act_ids: IntArray
    input_limit: FloatArray | None
    sensors: dict[str, Sensor]
    encoder_quantum: FloatArray | None
    encoder_dt: float | None
    traces: dict[str, tuple[str, tuple[str, ...]]]
    force_dof: int = -1
    force: Callable[[FloatArray], FloatArray] | None = None
    held: Callable[[], dict[str, FloatArray]] | None = None

    def trace(self, slot: str) -> str | None:
        """The trace name of ``slot``, or None when the plant does not trace it."""
        return next((k for k, (s, _) in self.traces.items() if s == slot), None)

    @property
    def axes(self) -> tuple[str, ...]:
        """The axes' names: the channel labels of the reference trace."""
        return next(labels for s, labels in self.traces.values() if s == "reference")


def axis_layout(plant: Any) -> AxisLayout | None:
    """``plant.compiled_layout()``, or None for a plant without one."""
    f = getattr(plant, "compiled_layout", None)
    return f() if callable(f) else None


@dataclass(frozen=True)
class StateLayout:
    """What the compiled loop reads of a plant measured as ``[x1, x2, v1, v2, a2]`` (acc92).

    Attributes:
        qadr: ``qpos`` addresses of x1, x2 (2,). vadr: ``qvel`` addresses of v1, v2 (2,).
        act_id: the actuator whose ``ctrl`` takes the command, clipped to ``input_limit``.
        input_limit: the |u| limit (> 0).
        spring: k [N/m] and m2 [kg] of ``accel``'s a2 = k (x1 − x2) / m2.
        sensors: the sensors of x1, x2, v1, v2, a2, in the order ``measure`` calls them.
        traces: trace name → channel labels of the reference and of x1, x2, v1, v2, in order.
        channels: the input's channel labels.
    """

    qadr: IntArray
    vadr: IntArray
    act_id: int
    input_limit: float
    spring: tuple[float, float]
    sensors: tuple[Sensor, ...]
    traces: dict[str, tuple[str, ...]]
    channels: tuple[str, ...] = ("u",)


def state_layout(plant: Any) -> StateLayout | None:
    """``plant.state_layout()``, or None for a plant without one."""
    f = getattr(plant, "state_layout", None)
    return f() if callable(f) else None


#: the signals the servo kernels write per sample, by slot: reference, true Ω_M, Ω_A, Δφ and
#: the load torque M_L of the step
SERVO_SLOTS = ("reference", "omega_m", "omega_a", "twist", "load_torque")


@dataclass(frozen=True)
class ServoLayout:
    """What the compiled loop reads of the two-mass servo (spec section 7).

    The parameters are those of :func:`~funnel_mj.plants.two_mass_terms.plant_terms`, which the
    engine calls before each ``mj_step1``.

    Attributes:
        qpos_motor, qpos_load: ``qpos`` addresses of the motor and load joints.
        qvel_motor, qvel_load: their ``qvel`` addresses (``qfrc_applied`` takes the terms there).
        tendon: the shaft tendon's id (implicit friction rewrites its ``tendon_damping``).
        act_id: the actuator whose ``ctrl`` takes the motor torque, clipped to ``torque_limit``.
        torque_limit: the |M_M| limit [N·m], or None for none.
        coef_m: the shaft's motor coefficient 1/gr. gr: gear ratio.
        d: shaft damping [N·m·s/rad]. a_bl: backlash half-gap [rad].
        m_nf: viscous load friction [N·m·s/rad]. m_nf0: arctan friction amplitude [N·m].
        sharpness: the arctan friction's slope factor [s/rad].
        implicit_friction: the stiff terms enter as implicit damping.
        sensors: the ``omega_m``, ``twist`` and ``omega_a`` sensors of ``measure``.
        traces: trace name → (slot of :data:`SERVO_SLOTS`, channel labels), in trace order.
        load_torque: M_L at plant times ``t`` [s] (one per physics step) [N·m].
        report_load_torque: records M_L of the last step the engine ran, as ``truth()`` reports
            it (``before_step``'s bookkeeping).
        channels: the input's channel labels.
    """

    qpos_motor: int
    qpos_load: int
    qvel_motor: int
    qvel_load: int
    tendon: int
    act_id: int
    torque_limit: float | None
    coef_m: float
    gr: float
    d: float
    a_bl: float
    m_nf: float
    m_nf0: float
    sharpness: float
    implicit_friction: bool
    sensors: dict[str, Sensor]
    traces: dict[str, tuple[str, tuple[str, ...]]]
    load_torque: Callable[[FloatArray], FloatArray]
    report_load_torque: Callable[[float], None]
    channels: tuple[str, ...] = ("load",)


def servo_layout(plant: Any) -> ServoLayout | None:
    """``plant.servo_layout()``, or None for a plant without one."""
    f = getattr(plant, "servo_layout", None)
    return f() if callable(f) else None


class Run(NamedTuple):
    """What a plant kind lays a run's buffers out from."""

    n: int  # channels
    n_rows: int  # control samples
    dt: float  # physics step [s]
    n_steps: int  # physics steps
    k0: int  # the plant time of step 0, in steps (a settle phase: negative)
    steps: IntArray  # the plant step of each sample (k0 included)
    disturbances: tuple[Any, ...]
    atan: tuple[int, int]  # numpy's float64 arctan loop and its data argument (addresses)


class PlantKind(NamedTuple):
    """A kind of plant the compiled loop runs; one module each, registered in
    :mod:`funnel_mj.plants.kinds`.

    The compiled hooks (numba functions; ``mj`` is the run's
    :class:`~funnel_mj.buffers.MjArrays`, ``h`` its :class:`~funnel_mj.buffers.Head`, ``p`` the
    kind's own ``header``):

    - ``pre_step(k, mj, W, L, h, p)``, before each ``mj_step1``: forces MuJoCo does not model;
    - ``measure(k, row, mj, W, L, h, p)``, at a control sample after ``mj_step1``: the
      measurement into the scratch block ``W[h.scr …]``;
    - ``actuate(k, row, mj, W, L, h, p, T)``: the command ``W[h.scr + 8 n …]`` to ``ctrl``,
      and the sample's trace row.

    The Python side:

    - ``layout(plant)``: its layout, or None (not this kind);
    - ``channels(layout)``: the input's channel labels, and the plant's traces with theirs;
    - ``pack(arena, layout, run)``: every block the hooks read; returns trace name → the header
      field of its offset in ``T``; ``writes``: every such field ``actuate`` writes;
    - ``pack_steps``: the blocks ``pre_step`` reads alone (a Python law, the dm_env);
    - for a Python law's samples and a run's end: ``before_sample(layout, plant, W, p, k, t)``,
      ``trace_row(layout, plant, signals, row, r_pos)`` and ``finish(layout, plant, W, p,
      last_step, t_sample)`` (``t_sample``: the last sample's time after a compiled law).
    """

    name: str  # the measurement its law reads, which picks the compiled twins (controllers.twins)
    layout: Callable[[Any], Any]
    reference: tuple[str, ...]  # the law's reference keys: r, ṙ, r̈ in order
    header: type[Any]
    channels: Callable[[Any], tuple[list[str], dict[str, list[str]]]]
    pack: Callable[[Arena, Any, Run], dict[str, str]]
    pack_steps: Callable[[Arena, Any, Run], None]
    writes: tuple[str, ...]
    pre_step: Any
    measure: Any
    actuate: Any
    before_sample: Callable[[Any, Any, FloatArray, Any, int, float], None]
    trace_row: Callable[[Any, Any, dict[str, Any], int, FloatArray], None]
    finish: Callable[[Any, Any, FloatArray, Any, int, float | None], None]
