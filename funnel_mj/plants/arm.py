"""Plant layer: a MuJoCo arm built from a model folder plus a scenario's variations.

Names resolve to addresses once (``jnt_qposadr``/``jnt_dofadr``); actuator limits are applied here
(the model files carry none) with a saturation flag per channel, and measurements pass through the
seeded sensor model. Conventions: actuators ``axis1…N`` take the motor-current reference [A] on the
motor-side joint (``rotor<k>`` elastic, ``joint<k>`` rigid); elastic axes are tendons ``spring<k>``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import finite, per_axis, positive
from ..errors import FunnelMjError
from .protocol import AxisLayout, ServoLayout
from .sensors import Sensor, SensorSpec
from .two_mass import FRICTION_SHARPNESS, TwoMassForces, TwoMassParams
from .two_mass import build_model as build_two_mass_model

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class ArmVariation:
    """Plant variations applied to an arm model before compiling it.

    Scales are scalars or one value per axis (link masses: scalar). ``None`` keeps the file's value.

    Attributes:
        payload_mass_kg: mass of body ``load`` [kg] ≥ 0.
        payload_pos_m: position of body ``load`` in its parent (the flange) [m].
        stiffness_scale: factor on the spring stiffness of each elastic axis, > 0.
        damping_scale: factor on the spring damping of each elastic axis, ≥ 0.
        friction_scale: factor on the drive friction (Coulomb and viscous), ≥ 0.
        rotor_inertia_scale: factor on the reflected rotor inertia (armature), > 0.
        gear_ratio_scale: factor g on each axis's gear ratio |i|, > 0: everything reflected
            through the gear follows (armature J·i² and, for an elastic axis, spring c·i², d·i²
            and motor-side viscous friction ×g², motor-side Coulomb friction |i|·Rv0 and the
            actuator's |i|·k_m ×g; a rigid axis's link-side friction stays).
        link_mass_scale: factor on the mass and inertia of the links ``link1…N``, > 0.
        inertia_scale: factor on the rotational inertia (about the centre of mass) of the body
            that carries each link joint ``joint1…N``, > 0; mass, centre of mass and gravity
            load stay.
    """

    payload_mass_kg: float | None = None
    payload_pos_m: tuple[float, float, float] | None = None
    stiffness_scale: float | tuple[float, ...] = 1.0
    damping_scale: float | tuple[float, ...] = 1.0
    friction_scale: float | tuple[float, ...] = 1.0
    rotor_inertia_scale: float | tuple[float, ...] = 1.0
    gear_ratio_scale: float | tuple[float, ...] = 1.0
    link_mass_scale: float = 1.0
    inertia_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.payload_mass_kg is not None:
            positive("plant.payload_mass_kg", self.payload_mass_kg, allow_zero=True)
        if self.payload_pos_m is not None and finite(
            "plant.payload_pos_m", self.payload_pos_m
        ).shape != (3,):
            raise FunnelMjError(f"plant.payload_pos_m = {self.payload_pos_m!r}: expected 3 values")
        positive("plant.stiffness_scale", self.stiffness_scale)
        positive("plant.damping_scale", self.damping_scale, allow_zero=True)
        positive("plant.friction_scale", self.friction_scale, allow_zero=True)
        positive("plant.rotor_inertia_scale", self.rotor_inertia_scale)
        positive("plant.gear_ratio_scale", self.gear_ratio_scale)
        positive("plant.link_mass_scale", self.link_mass_scale)
        positive("plant.inertia_scale", self.inertia_scale)


def _first_line(exc: BaseException) -> str:
    lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
    return " ".join(lines[:2]) if lines else type(exc).__name__


def _names(spec_items: Sequence[object]) -> list[str]:
    return [str(getattr(x, "name", "")) for x in spec_items]


def arm_spec(source: Path | mujoco.MjSpec, variation: ArmVariation | None = None) -> mujoco.MjSpec:
    """Load an arm scene (or take a built MjSpec, edited in place) and apply ``variation``."""
    if isinstance(source, mujoco.MjSpec):
        spec = source
    else:
        if not Path(source).is_file():
            raise FunnelMjError(f"model.path = {str(source)!r}: file does not exist")
        try:
            spec = mujoco.MjSpec.from_file(str(source))
        except ValueError as exc:  # MuJoCo's XML parser: one line is enough
            raise FunnelMjError(f"model.path = {str(source)!r}: {_first_line(exc)}") from None
    model_file = source if not isinstance(source, mujoco.MjSpec) else "(in-memory spec)"
    v = variation or ArmVariation()
    joints = set(_names(spec.joints))
    n = sum(1 for a in _names(spec.actuators) if a.startswith("axis"))
    if n == 0:
        raise FunnelMjError(f"model {model_file}: no actuators named axis1…N")
    bodies = set(_names(spec.bodies))
    if v.payload_mass_kg is not None or v.payload_pos_m is not None:
        if "load" not in bodies:
            raise FunnelMjError(f"plant.payload_*: model {model_file} has no body 'load'")
        load = spec.body("load")
        if v.payload_mass_kg is not None:
            load.mass = float(v.payload_mass_kg)
        if v.payload_pos_m is not None:
            load.pos = list(v.payload_pos_m)
    stiff = per_axis("plant.stiffness_scale", v.stiffness_scale, n)
    damp = per_axis("plant.damping_scale", v.damping_scale, n)
    fric = per_axis("plant.friction_scale", v.friction_scale, n)
    rotor = per_axis("plant.rotor_inertia_scale", v.rotor_inertia_scale, n)
    gear = per_axis("plant.gear_ratio_scale", v.gear_ratio_scale, n)
    tendons = set(_names(spec.tendons))
    for k in range(1, n + 1):
        elastic = f"rotor{k}" in joints
        g = gear[k - 1]
        motor = spec.joint(f"rotor{k}" if elastic else f"joint{k}")
        if motor is None:
            raise FunnelMjError(
                f"model {model_file}: actuator axis{k} has no joint 'joint{k}' (or 'rotor{k}')"
            )
        motor.armature = motor.armature * rotor[k - 1] * g**2
        # motor-side friction is reflected through the gear; a rigid axis's sits on the link
        g1, g2 = (g, g**2) if elastic else (1.0, 1.0)
        motor.frictionloss = motor.frictionloss * fric[k - 1] * g1
        motor.damping = [d * fric[k - 1] * g2 for d in motor.damping]
        if elastic and f"spring{k}" in tendons:
            t = spec.tendon(f"spring{k}")
            t.stiffness = [s * stiff[k - 1] * g**2 for s in t.stiffness]
            t.damping = [d * damp[k - 1] * g**2 for d in t.damping]
        if g != 1.0:
            act = spec.actuator(f"axis{k}")
            act.gear = [act.gear[0] * g, *list(act.gear[1:])]
    ratio = spec.numeric("gear_ratio")  # |i| per axis, where the model declares it
    if ratio is not None and len(ratio.data) == n and any(g != 1.0 for g in gear):
        ratio.data = [r * g for r, g in zip(ratio.data, gear, strict=True)]
    if v.link_mass_scale != 1.0:
        for k in range(1, n + 1):
            name = f"link{k}"
            if name in bodies:
                b = spec.body(name)
                b.mass = b.mass * v.link_mass_scale
                b.inertia = [i * v.link_mass_scale for i in b.inertia]
                b.fullinertia = [i * v.link_mass_scale for i in b.fullinertia]
    if v.inertia_scale != 1.0:
        for k in range(1, n + 1):
            b = spec.joint(f"joint{k}").parent
            b.inertia = [i * v.inertia_scale for i in b.inertia]
            b.fullinertia = [i * v.inertia_scale for i in b.fullinertia]
    return spec


class ArmPlant:
    """A geared arm: motor-side measurement, current-limited actuation, link-side truth.

    Args:
        model: compiled arm model following the naming conventions above.
        current_limit: |current| limit per axis [A] (scalar or (n,)), or None for none.
        sensors: ``{"pos": SensorSpec, "vel": SensorSpec}`` for the motor-side measurement.
        rng: noise generator (seeded by the scenario).
        data: an ``MjData`` of ``model`` to reuse (a sweep thread's); default: a new one.
        encoder_quantum: position quantum of a motor encoder per axis [rad, link units],
            applied after the ``pos`` sensor; None: none.
        encoder_dt: the measured speed is the difference of successive measured positions
            over ``encoder_dt`` [s] (the control period), instead of the ``vel`` sensor; None:
            the ``vel`` sensor.
    """

    kind = "arm"

    def __init__(
        self,
        model: mujoco.MjModel,
        current_limit: float | ArrayLike | None = None,
        sensors: dict[str, SensorSpec] | None = None,
        rng: np.random.Generator | None = None,
        data: mujoco.MjData | None = None,
        encoder_quantum: ArrayLike | None = None,
        encoder_dt: float | None = None,
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model) if data is None else data
        names = [model.actuator(i).name for i in range(model.nu)]
        n = sum(1 for a in names if a.startswith("axis"))
        self.axis_names = [f"axis{k}" for k in range(1, n + 1)]
        missing = [a for a in self.axis_names if a not in names]
        if missing:
            raise FunnelMjError(f"model: actuators {missing} missing; actuators: {names}")
        self.n_channels = n
        joint_names = [model.joint(i).name for i in range(model.njnt)]
        self.joint_names = [f"joint{k}" for k in range(1, n + 1)]
        for j in self.joint_names:
            if j not in joint_names:
                raise FunnelMjError(f"model: joint {j!r} missing; joints: {joint_names}")
        self.elastic = np.array([f"rotor{k}" in joint_names for k in range(1, n + 1)])
        motor_j = [f"rotor{k + 1}" if e else f"joint{k + 1}" for k, e in enumerate(self.elastic)]
        self.act_ids = np.array([model.actuator(a).id for a in self.axis_names])
        self.gear = model.actuator_gear[self.act_ids, 0].copy()
        self.motor_qadr = np.array([model.joint(j).qposadr[0] for j in motor_j])
        self.motor_vadr = np.array([model.joint(j).dofadr[0] for j in motor_j])
        self.link_qadr = np.array([model.joint(j).qposadr[0] for j in self.joint_names])
        self.link_vadr = np.array([model.joint(j).dofadr[0] for j in self.joint_names])
        self.stiffness = np.zeros(n)
        for k in np.nonzero(self.elastic)[0]:
            self.stiffness[k] = model.tendon_stiffness[model.tendon(f"spring{k + 1}").id]
        self.current_limit = (
            None
            if current_limit is None
            else per_axis(
                "plant.current_limit_a", positive("plant.current_limit_a", current_limit), n
            )
        )
        rng = rng if rng is not None else np.random.default_rng(0)
        s = sensors or {}
        self.sensors = {k: Sensor(s.get(k, SensorSpec()), rng) for k in ("pos", "vel")}
        self.encoder_quantum = (
            None
            if encoder_quantum is None
            else per_axis("sensors.encoder_counts_per_rev", encoder_quantum, n)
        )
        self.encoder_dt = encoder_dt
        self._last_pos: FloatArray | None = None  # the encoder difference's previous position
        self._held: dict[str, FloatArray] | None = None  # the last measurement (dropout)

    def reset_measurement(self) -> None:
        """Forget the previous measurement (encoder difference, dropout hold)."""
        self._last_pos, self._held = None, None

    @property
    def gear_ratio(self) -> FloatArray | None:
        """|i| per axis from the model's custom numeric ``gear_ratio``, or None."""
        m = self.model
        for i in range(m.nnumeric):
            if m.numeric(i).name == "gear_ratio":
                a, size = m.numeric_adr[i], m.numeric_size[i]
                return np.abs(np.asarray(m.numeric_data[a : a + size], dtype=np.float64))
        return None

    def rest_state(self, q0: ArrayLike) -> FloatArray:
        """Put the arm at rest at link angles ``q0`` [rad] with every spring preloaded by gravity.

        Returns:
            The motor currents [A] (n,) that hold this equilibrium (also written to ``ctrl``).
        """
        m, d = self.model, self.data
        q = finite("initial link angles", q0).reshape(-1)
        if q.shape != (self.n_channels,):
            raise FunnelMjError(
                f"initial link angles: expected {self.n_channels} values, got {q.size}"
            )
        mujoco.mj_resetData(m, d)
        self.reset_measurement()
        d.qpos[self.link_qadr] = q
        d.qpos[self.motor_qadr] = q
        mujoco.mj_forward(m, d)
        tau_link = d.qfrc_bias[self.link_vadr].copy()
        for k in np.nonzero(self.elastic)[0]:  # rotor = q + τ_g/(c·i²)
            d.qpos[self.motor_qadr[k]] = q[k] + tau_link[k] / self.stiffness[k]
        mujoco.mj_forward(m, d)
        # the motor must balance what pulls on its DOF: spring (elastic) or gravity (rigid)
        hold = d.qfrc_bias[self.motor_vadr] - d.qfrc_passive[self.motor_vadr]
        u0 = hold / self.gear
        d.ctrl[self.act_ids] = u0
        return np.asarray(u0)

    def truth(self) -> dict[str, FloatArray]:
        """True motor-side and link-side angles and speeds (n,), link units."""
        d = self.data
        return {
            "motor_pos": d.qpos[self.motor_qadr].copy(),
            "motor_vel": d.qvel[self.motor_vadr].copy(),
            "link_pos": d.qpos[self.link_qadr].copy(),
            "link_vel": d.qvel[self.link_vadr].copy(),
        }

    def measure(self, ideal: bool = False, hold: bool = False) -> dict[str, FloatArray]:
        """Measured motor-side signals for the controller, each (1, n) (``ideal``: no sensor).

        ``hold`` (a dropout): the last measurement again; the sensors still run (noise drawn,
        encoder counted), so the first sample after the dropout sees the signals of its time.
        """
        d = self.data
        if ideal:
            return {"pos": d.qpos[self.motor_qadr][None], "vel": d.qvel[self.motor_vadr][None]}
        pos = self.sensors["pos"](d.qpos[self.motor_qadr])
        if self.encoder_quantum is not None:
            pos = np.round(pos / self.encoder_quantum) * self.encoder_quantum
        if self.encoder_dt is None:
            vel = self.sensors["vel"](d.qvel[self.motor_vadr])
        else:
            last = pos if self._last_pos is None else self._last_pos
            vel = (pos - last) / self.encoder_dt
            self._last_pos = pos
        if hold and self._held is not None:
            return {k: v.copy() for k, v in self._held.items()}
        self._held = {"pos": pos[None], "vel": vel[None]}
        return {k: v.copy() for k, v in self._held.items()}

    def actuate(self, u: FloatArray) -> BoolArray:
        """Write current references (n,) to ``ctrl``, clipped to the limit; returns saturation."""
        if self.current_limit is None:
            self.data.ctrl[self.act_ids] = u
            return np.zeros(self.n_channels, dtype=bool)
        lim = self.current_limit
        self.data.ctrl[self.act_ids] = np.clip(u, -lim, lim)
        return np.asarray(np.abs(u) > lim)

    def applied(self) -> FloatArray:
        """The current references actually applied (after the limit) [A], (n,)."""
        return np.asarray(self.data.ctrl[self.act_ids].copy())

    def before_step(self, t: float) -> None:
        """Nothing to add for the arm (all plant forces are native MuJoCo elements)."""

    def compiled_layout(self) -> AxisLayout:
        """The compiled loop's view of this arm (:mod:`funnel_mj.plants.protocol`)."""
        j = tuple(self.joint_names)
        return AxisLayout(
            self.motor_qadr, self.motor_vadr, self.link_qadr, self.act_ids,
            self.current_limit, self.sensors, self.encoder_quantum, self.encoder_dt,
            {
                "tracking/reference": ("reference", j),
                "tracking/position_motor": ("position", j),
                "tracking/position_link": ("position_link", j),
                "tracking/error_motor": ("error", j),
                "tracking/error_link": ("error_link", j),
            },
            held=self._measure_held,
        )  # fmt: skip

    def _measure_held(self) -> dict[str, FloatArray]:
        return self.measure(hold=True)


class TwoMassPlant:
    """The nonlinear two-mass servo with torque limit, load-torque steps and exact plant forces.

    Args:
        params: plant parameters.
        timestep: physics step [s] (None = the model file's).
        implicit_friction: integrate the stiff friction and shaft damping implicitly.
        torque_limit: |M_M| limit [N·m] or None.
        load_torque: (time [s], M_L [N·m]) steps, M_L held from each time on.
        sensors: ``{"omega_m", "twist", "omega_a"}`` sensor specs.
        rng: noise generator.
        model: a model with ``params`` and ``timestep`` already written in (a sweep writes them
            into a copy of the nominal's); default: :func:`~funnel_mj.plants.two_mass.build_model`.
        data: an ``MjData`` of ``model`` to reuse; default: a new one.
    """

    kind = "two_mass"
    n_channels = 1

    def __init__(
        self,
        params: TwoMassParams,
        *,
        timestep: float | None = None,
        implicit_friction: bool = True,
        torque_limit: float | None = None,
        load_torque: Sequence[tuple[float, float]] = (),
        sensors: dict[str, SensorSpec] | None = None,
        rng: np.random.Generator | None = None,
        model: mujoco.MjModel | None = None,
        data: mujoco.MjData | None = None,
    ) -> None:
        self.params = params
        self.model = build_two_mass_model(params, timestep=timestep) if model is None else model
        self.data = mujoco.MjData(self.model) if data is None else data
        self.forces = TwoMassForces(self.model, params, implicit_friction=implicit_friction)
        self.act_id = int(self.model.actuator("motor").id)
        self.torque_limit = (
            None if torque_limit is None else float(positive("plant.torque_limit_nm", torque_limit))
        )
        steps = sorted((float(t), float(v)) for t, v in load_torque)
        self._ml_t = np.array([t for t, _ in steps])
        self._ml_v = np.array([v for _, v in steps])
        rng = rng if rng is not None else np.random.default_rng(0)
        s = sensors or {}
        self.sensors = {
            k: Sensor(s.get(k, SensorSpec()), rng) for k in ("omega_m", "twist", "omega_a")
        }
        self.load_torque_now = 0.0

    def rest_state(self, q0: ArrayLike | None = None) -> FloatArray:
        """Start at rest with zero twist; returns the holding torque (zero), shape (1,)."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        return np.zeros(1)

    def truth(self) -> dict[str, FloatArray]:
        """True (Ω_M, Δφ, Ω_A), each (1,)."""
        w_m, x, w_a = self.forces.state(self.data)
        return {
            "omega_m": np.array([w_m]),
            "twist": np.array([x]),
            "omega_a": np.array([w_a]),
            "load_torque": np.array([self.load_torque_now]),
        }

    def applied(self) -> FloatArray:
        """The motor torque actually applied (after the limit) [N·m], (1,)."""
        return np.array([self.data.ctrl[self.act_id]])

    def measure(self, ideal: bool = False) -> dict[str, FloatArray]:
        """Measured (Ω_M, Δφ, Ω_A) for the controller, each (1, 1) (``ideal``: no sensor)."""
        tr = self.truth()
        if ideal:
            return {k: tr[k][None] for k in ("omega_m", "twist", "omega_a")}
        return {k: self.sensors[k](tr[k])[None] for k in ("omega_m", "twist", "omega_a")}

    def actuate(self, u: FloatArray) -> BoolArray:
        """Write motor torque (1,) to ``ctrl``, clipped to the limit; returns saturation."""
        val = float(u[0])
        if self.torque_limit is not None and abs(val) > self.torque_limit:
            self.data.ctrl[self.act_id] = np.sign(val) * self.torque_limit
            return np.array([True])
        self.data.ctrl[self.act_id] = val
        return np.array([False])

    def load_torque_table(self, t: FloatArray) -> FloatArray:
        """M_L at each of the times ``t`` [s] [N·m]: the last step's value at or before t
        (0 before the first)."""
        k = np.searchsorted(self._ml_t, t, side="right")
        m_l = self._ml_v[np.maximum(k - 1, 0)] if self._ml_v.size else np.zeros(np.size(t))
        return np.where(k > 0, m_l, 0.0)

    def _report_load_torque(self, m_l: float) -> None:
        self.load_torque_now = m_l

    def before_step(self, t: float) -> None:
        """Apply the load torque and the explicit plant terms for the step starting at ``t``."""
        self.load_torque_now = float(self.load_torque_table(np.array([t]))[0])
        self.forces.apply(self.data, self.load_torque_now)

    def servo_layout(self) -> ServoLayout:
        """The compiled loop's view of this servo (:mod:`funnel_mj.plants.protocol`)."""
        p, fo = self.params, self.forces
        return ServoLayout(
            fo._qm, fo._ql, fo._vm, fo._vl, fo._tendon, self.act_id, self.torque_limit,
            fo._coef_m, p.gr, p.d, p.a_bl, p.m_nf, p.m_nf0, FRICTION_SHARPNESS,
            fo.implicit_friction, self.sensors,
            {
                "servo/reference": ("reference", ("omega_a_ref",)),
                "servo/speed_motor": ("omega_m", ("omega_m",)),
                "servo/speed_load": ("omega_a", ("omega_a",)),
                "servo/twist": ("twist", ("twist",)),
                "servo/load_torque": ("load_torque", ("m_l",)),
            },
            self.load_torque_table, self._report_load_torque,
        )  # fmt: skip


Plant = ArmPlant | TwoMassPlant
