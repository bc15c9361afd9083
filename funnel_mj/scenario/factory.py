"""Scenario → plant, reference and control law (no TOML, no Rerun here)."""

from __future__ import annotations

import copy
import functools
import math
from pathlib import Path

import mujoco
import numpy as np

from .._checks import per_axis
from ..controllers import ControlLaw
from ..controllers.baselines import PID, PIDParams
from ..controllers.references import (
    PTPReference,
    QuinticPTPReference,
    Reference,
    StepSequenceReference,
)
from ..engine.setup import Setup
from ..errors import FunnelMjError
from ..plants.acc92 import SENSOR_KEYS, Acc92Params, Acc92Plant
from ..plants.arm import ArmPlant, ArmVariation, Plant, TwoMassPlant, arm_spec
from ..plants.disturbances import (
    Disturbance,
    Dropout,
    Impulse,
    Payload,
    SensorFault,
    add_payloads,
    resolve_faults,
)
from ..plants.modes import check_timestep
from ..plants.sensors import SensorSpec
from ..plants.slide import SlideParams, SlidePlant
from ..plants.two_mass import TwoMassParams
from ..resources import model_path
from . import (
    Acc92PlantCfg,
    ArmPlantCfg,
    ComputedTorqueCfg,
    PIDNominalCfg,
    PIDRelayCfg,
    PTPCfg,
    QuinticCfg,
    Scenario,
    SlidePlantCfg,
    TwoMassPlantCfg,
)
from .joint_ranges import check_joint_ranges
from .registry import LawContext, fits, law_kind
from .sections import ImpulseCfg, PayloadCfg, SensorFaultCfg, SensorsCfg


def _sensors(
    sensors: SensorsCfg, allowed: tuple[str, ...], arm: bool = False
) -> dict[str, SensorSpec]:
    cfg = sensors.groups()
    for key in ("velocity", "encoder_counts_per_rev"):
        if not arm and getattr(sensors, key) is not None:
            raise FunnelMjError(
                f"sensors.{key} = {getattr(sensors, key)!r}: only arm plants have an encoder; "
                f"this plant's sensors: {list(allowed)}"
            )
    unknown = sorted(set(cfg) - set(allowed))
    if unknown:
        raise FunnelMjError(f"sensors.{unknown[0]}: unknown sensor; valid sensors: {list(allowed)}")
    return {k: SensorSpec(v.noise_std, v.quantum, v.delay_samples) for k, v in cfg.items()}


@functools.lru_cache(maxsize=8)
def _urdf_model(
    urdf: str,
    elastic: str,
    locked: tuple[str, ...],
    timestep: float | None,
    v: ArmVariation | None,
    items: tuple[Disturbance, ...],
) -> mujoco.MjModel:
    """A URDF arm compiled once per settings (a URDF's import and meshes take seconds)."""
    from ..plants.urdf import build_spec, urdf_path

    src = Path(urdf)
    spec, _ = build_spec(
        src if src.suffix == ".urdf" else urdf_path(urdf), elastic=elastic, locked=locked
    )
    spec = arm_spec(spec, v)
    if timestep is not None:
        spec.option.timestep = timestep
    _add_payloads(spec, items)
    return _compile(spec, urdf)


def _add_payloads(spec: mujoco.MjSpec, items: tuple[Disturbance, ...]) -> None:
    n_axes = sum(1 for a in spec.actuators if str(a.name).startswith("axis"))
    add_payloads(spec, items, n_axes)


def _compile(spec: mujoco.MjSpec, where: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:  # MuJoCo's compiler: bad attribute values, missing references
        msg = " ".join(s.strip() for s in str(exc).splitlines() if s.strip())
        raise FunnelMjError(f"model {where}: MuJoCo cannot compile it: {msg}") from None


def _arm_model(
    sc: Scenario, variation: ArmVariation | None, items: tuple[Disturbance, ...] = ()
) -> mujoco.MjModel:
    """The arm model of ``sc`` with ``variation`` and the payloads of ``items`` (None and (): the
    nominal model)."""
    m = sc.model
    if m.urdf is not None:
        model = _urdf_model(m.urdf, m.elastic, tuple(m.locked), m.timestep_s, variation, items)
        return copy.copy(model)  # a model of its own: sweeps and laws write into theirs
    file = Path(m.path) if m.path else model_path(str(m.name))
    spec = arm_spec(file, variation)
    if m.timestep_s is not None:
        spec.option.timestep = m.timestep_s
    _add_payloads(spec, items)
    return _compile(spec, str(m.path or m.name))


def build_plant(sc: Scenario, rng: np.random.Generator) -> Plant | Acc92Plant | SlidePlant:
    """The plant of ``sc`` with its variations, limits and sensors."""
    p = sc.plant
    if isinstance(p, Acc92PlantCfg):
        return Acc92Plant(
            Acc92Params(p.k, p.m1, p.m2),
            timestep=sc.model.timestep_s,
            impulse=p.impulse,
            input_limit=p.input_limit,
            sensors=_sensors(sc.sensors, SENSOR_KEYS),
            rng=rng,
        )
    if isinstance(p, SlidePlantCfg):
        return SlidePlant(
            SlideParams(p.mass_kg, p.damping_ns_m),
            force_limit=p.force_limit_n,
            disturbance=p.disturbance,
            timestep=sc.model.timestep_s,
            sensors=_sensors(sc.sensors, ("pos", "vel")),
            rng=rng,
        )
    if isinstance(p, TwoMassPlantCfg):
        params = TwoMassParams(p.theta_m, p.theta_a, p.c, p.d, p.gr, p.a_bl, p.m_nf, p.m_nf0)
        return TwoMassPlant(
            params,
            timestep=sc.model.timestep_s,
            implicit_friction=p.implicit_friction,
            torque_limit=p.torque_limit_nm,
            load_torque=p.load_torque,
            sensors=_sensors(sc.sensors, ("omega_m", "twist", "omega_a")),
            rng=rng,
        )
    assert isinstance(p, ArmPlantCfg)
    items = disturbances(sc)
    variation = ArmVariation(
        payload_mass_kg=p.payload_mass_kg,
        payload_pos_m=tuple(p.payload_pos_m) if p.payload_pos_m is not None else None,  # type: ignore[arg-type]
        stiffness_scale=_tuple(p.stiffness_scale),
        damping_scale=_tuple(p.damping_scale),
        friction_scale=_tuple(p.friction_scale),
        rotor_inertia_scale=_tuple(p.rotor_inertia_scale),
        gear_ratio_scale=_tuple(p.gear_ratio_scale),
        link_mass_scale=p.link_mass_scale,
        inertia_scale=p.inertia_scale,
    )
    return _arm_plant(sc, _arm_model(sc, variation, items), rng)


def disturbances(sc: Scenario) -> tuple[Disturbance, ...]:
    """The scenario's ``[[disturbance]]`` entries (arm plants only).

    Raises:
        FunnelMjError: disturbances on a plant other than an arm.
    """
    items: list[Disturbance] = []
    for i, x in enumerate(sc.disturbance or []):
        if not isinstance(sc.plant, ArmPlantCfg):
            raise FunnelMjError(
                f"disturbance[{i}].kind = {x.kind!r}: disturbances act on arm plants only "
                f"(model {sc.model.name!r}); remove [[disturbance]]"
            )
        if isinstance(x, PayloadCfg):
            off = (x.offset_m[0], x.offset_m[1], x.offset_m[2])
            items.append(Payload(x.t_s, x.mass_kg, off, x.radius_m))
        elif isinstance(x, ImpulseCfg):
            items.append(Impulse(x.t_s, x.duration_s, (x.force_n[0], x.force_n[1], x.force_n[2])))
        elif isinstance(x, SensorFaultCfg):
            items.append(SensorFault(x.t_s, x.sensor, x.joint, x.duration_s))
        else:
            items.append(Dropout(x.t_s, x.duration_s))
    return tuple(items)


def _arm_plant(sc: Scenario, model: mujoco.MjModel, rng: np.random.Generator) -> ArmPlant:
    """The ArmPlant of a compiled arm model: limits, sensors and the encoder."""
    p, se = sc.plant, sc.sensors
    assert isinstance(p, ArmPlantCfg)
    specs = _sensors(se, ("pos", "vel"), arm=True)
    plant = ArmPlant(model, p.current_limit_a, specs, rng)
    counts = se.encoder_counts_per_rev
    if counts is not None:
        if specs.get("pos", SensorSpec()).quantum > 0:
            raise FunnelMjError(
                f"sensors.pos.quantum = {specs['pos'].quantum!r}: give either it or "
                f"sensors.encoder_counts_per_rev = {counts!r}, not both"
            )
        ratio = plant.gear_ratio
        if ratio is None:
            raise FunnelMjError(
                f"sensors.encoder_counts_per_rev = {counts!r}: the model declares no gear ratios "
                "(custom numeric 'gear_ratio'); give sensors.pos.quantum [rad] instead"
            )
        c = np.asarray(per_axis("sensors.encoder_counts_per_rev", counts, plant.n_channels))
        plant.encoder_quantum = 2.0 * np.pi / (c * ratio)
    if se.velocity == "encoder_difference":
        vel = specs.get("vel")
        if vel is not None and not vel.ideal:
            raise FunnelMjError(
                "sensors.velocity = 'encoder_difference': the speed comes from the position; "
                "remove [sensors.vel] (its noise, quantum and delay would be unused)"
            )
        plant.encoder_dt = float(model.opt.timestep) * sc.timing.control_every
    return plant


def input_limit(plant: Plant | Acc92Plant | SlidePlant) -> np.ndarray | float | None:
    """The plant's |input| limit per channel (current [A], torque [N·m], force [N]) or None."""
    if isinstance(plant, ArmPlant):
        return plant.current_limit
    if isinstance(plant, TwoMassPlant):
        return plant.torque_limit
    return plant.input_limit


def _tuple(v: float | list[float]) -> float | tuple[float, ...]:
    return tuple(v) if isinstance(v, list) else v


def build_reference(sc: Scenario) -> Reference:
    """The reference trajectory of ``sc``."""
    r = sc.reference
    if isinstance(r, QuinticCfg):
        return QuinticPTPReference(r.start, r.end, r.duration_s, r.start_time_s)
    if isinstance(r, PTPCfg):
        return PTPReference(r.start, r.end, r.speed_max_rad_s, r.acc_max_rad_s2, r.start_time_s)
    return StepSequenceReference(r.times_s, r.values)


def build_law(
    sc: Scenario, plant: Plant | Acc92Plant | SlidePlant, control_dt: float, restarts: list[float]
) -> ControlLaw:
    """The control law of ``sc`` for ``plant``: its registered kind's builder (:mod:`.registry`).

    Raises:
        FunnelMjError: a kind that does not fit the plant, or the builder's own checks.
    """
    kind = law_kind(sc.controller.kind)
    fits(kind.name, plant.kind)
    return kind.build(sc.controller, LawContext(sc, plant, control_dt, list(restarts)))


def _start_pose(sc: Scenario) -> np.ndarray:
    if sc.initial is not None:
        return np.asarray(sc.initial, dtype=np.float64)
    return np.asarray(build_reference(sc).evaluate(0.0)[0], dtype=np.float64)


def _tuned_pid(
    sc: Scenario,
    c: PIDNominalCfg | PIDRelayCfg,
    plant: Plant | Acc92Plant | SlidePlant,
    control_dt: float,
) -> ControlLaw:
    """The packaged PID kernel with gains the law computes (modelbased.pid_tuning)."""
    from ..modelbased import pid_tuning

    if not isinstance(plant, ArmPlant):
        raise FunnelMjError(
            f"controller.kind = {c.kind!r}: needs an arm (model.name, model.path or model.urdf)"
        )
    q0 = _start_pose(sc)
    if isinstance(c, PIDNominalCfg):
        nominal = ArmPlant(_arm_model(sc, None), None)
        gains, report = pid_tuning.nominal_gains(
            nominal, q0, control_dt, c.bandwidth_fraction, c.zeta, c.integral_fraction,
            c.samples_per_period,
        )  # fmt: skip
    else:
        if c.relay_a is None and plant.current_limit is None:
            raise FunnelMjError(
                "controller.relay_fraction: the plant has no current limit; give "
                "controller.relay_a [A] (the relay amplitude)"
            )
        amp = np.full(plant.n_channels, c.relay_a) if c.relay_a is not None else (
            c.relay_fraction * np.asarray(plant.current_limit, np.float64)
        )  # fmt: skip
        report = pid_tuning.relay_experiment(
            plant, q0, sc.timing.control_every, amp, c.hysteresis, c.duration_s
        )
        gains = pid_tuning.relay_gains(report)
        report = {"rule": "relay (Astrom-Hagglund), Tyreus-Luyben: K_u/2.2, 2.2 T_u, T_u/6.3"} | (
            report | {k: v.tolist() for k, v in gains.items()}
        )
    law = PID(PIDParams(anti_windup=c.anti_windup, **gains), plant.n_channels, control_dt)
    law.tuning_report = report  # type: ignore[attr-defined]
    return law


def _computed_torque(
    sc: Scenario, c: ComputedTorqueCfg, plant: Plant | Acc92Plant | SlidePlant, control_dt: float
) -> ControlLaw:
    from ..modelbased.computed_torque import ComputedTorque, ComputedTorqueParams, controller_model

    if not isinstance(plant, ArmPlant) or sc.model.urdf is not None:
        raise FunnelMjError(
            "controller.kind = 'computed_torque': needs an MJCF arm (model.name or model.path)"
        )
    params = ComputedTorqueParams(
        c.omega_rad_s, c.zeta, c.model_error, c.model_payload_kg, c.friction_feedforward,
        c.friction_speed_rad_s,
    )  # fmt: skip
    nominal = Path(sc.model.path) if sc.model.path else model_path(str(sc.model.name))
    model = controller_model(Path(c.model_path) if c.model_path else nominal, params)
    if model.nu != plant.model.nu:
        raise FunnelMjError(
            f"controller.model_path: the controller model has {model.nu} actuators, the plant "
            f"{plant.model.nu}"
        )
    return ComputedTorque(model, params, build_reference(sc), control_dt)


def build(sc: Scenario, rng: np.random.Generator | None = None) -> Setup:
    """Plant, reference and law for one run of ``sc``."""
    rng = rng if rng is not None else np.random.default_rng(sc.seed)
    plant = build_plant(sc, rng)
    reference = build_reference(sc)
    if reference.n != plant.n_channels:
        raise FunnelMjError(
            f"reference: {reference.n} channels, but the model has {plant.n_channels} axes"
        )
    if isinstance(plant, SlidePlant) and sc.timing.control_every != 1:
        raise FunnelMjError(
            f"timing.control_every = {sc.timing.control_every!r}: the slide's disturbance is "
            "written at each control sample, which must be each physics step; allowed: 1"
        )
    if not isinstance(plant, Acc92Plant | SlidePlant):  # slides without joint ranges
        check_joint_ranges(sc, plant)
    check_timestep(plant.model, sc.model.timestep_s)
    dt = float(plant.model.opt.timestep)
    control_dt = dt * sc.timing.control_every
    restarts = reference.step_times if isinstance(reference, StepSequenceReference) else []
    law = build_law(sc, plant, control_dt, restarts)
    n_steps = max(1, math.floor(sc.timing.duration_s / dt + 1e-9))
    items = disturbances(sc)
    if isinstance(plant, ArmPlant):
        items = resolve_faults(items, plant.joint_names, plant.axis_names)
    return Setup(plant, reference, law, dt, control_dt, n_steps, restarts, items)
