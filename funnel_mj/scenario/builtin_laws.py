"""The packaged law kinds: each one's builder and its registration (:mod:`.registry`).

Imported by the scenario package once its names are bound; :mod:`.factory` is imported inside the
builders that use it, because it imports plant modules that import the scenario package.
"""

from __future__ import annotations

import math

import numpy as np

from ..controllers import (
    ActiveDamping,
    ControlLaw,
    ErcController,
    ErcParams,
    FunnelController,
    FunnelLaw,
    FunnelParams,
    PIParams,
    RobotAuxOutput,
    TwoMassAuxOutput,
)
from ..controllers.baselines import PID, PIDParams, PPICascade, PPICascadeParams
from ..controllers.boundaries import Decay, ErcTube, ExponentialBoundary
from ..controllers.lqi import LQIController, LQIParams, two_mass_linear_model
from ..controllers.observer import ObservedFunnelLaw
from ..controllers.state_aux import StateAuxOutput
from ..errors import FunnelMjError
from .acc92_laws import acc92_law, acc92_observer
from .family import build_family_law
from .laws import (
    AuxCfg,
    ComputedTorqueCfg,
    ErcCfg,
    FunnelCfg,
    LinearCfg,
    LQCfg,
    LQRCfg,
    PIDCfg,
    PIDNominalCfg,
    PIDRelayCfg,
    PPICfg,
    PythonLawCfg,
    RelDegCfg,
    SampledCfg,
)
from .registry import LawContext, register_law

ARM, SERVO, ACC92, SLIDE = "arm", "two_mass", "acc92", "slide"


def _robot_aux(a: AuxCfg, n: int) -> RobotAuxOutput:
    if a.k_p is None or a.k_d is None:
        raise FunnelMjError("controller.aux: the arm needs k_p and k_d")
    gains = []
    for key, x in (("k_p", a.k_p), ("k_d", a.k_d)):
        arr = np.asarray(x, dtype=np.float64)
        if (arr.ndim == 1 and arr.size != n) or (arr.ndim >= 2 and arr.shape != (n, n)):
            raise FunnelMjError(
                f"controller.aux.{key} = {arr.tolist()}: expected a scalar, {n} values (the "
                f"diagonal) or an ({n}, {n}) matrix"
            )
        gains.append(np.broadcast_to(arr, (n,)) if arr.ndim <= 1 else arr)
    return RobotAuxOutput(gains[0], gains[1])


def _aux(
    c: FunnelCfg | ErcCfg, ctx: LawContext
) -> RobotAuxOutput | TwoMassAuxOutput | StateAuxOutput:
    """The auxiliary output of ``c`` for the plant's kind."""
    plant = ctx.plant
    if plant.kind == ACC92:
        if c.aux.k is None or len(c.aux.k) != 4:
            raise FunnelMjError(
                f"controller.aux.k = {c.aux.k!r}: the acc92 plant needs k = [k1, k2, k3, k4]"
            )
        if c.active_damping > 0:
            raise FunnelMjError(
                f"controller.active_damping = {c.active_damping!r}: the acc92 plant has no "
                "shaft to damp; allowed: 0"
            )
        return StateAuxOutput((c.aux.k[0], c.aux.k[1], c.aux.k[2], c.aux.k[3]))
    if plant.kind == SERVO:
        if c.aux.k is None or len(c.aux.k) != 3:
            raise FunnelMjError("controller.aux.k: the two-mass servo needs k = [k1, k2, k3]")
        k3 = (c.aux.k[0], c.aux.k[1], c.aux.k[2])
        return TwoMassAuxOutput(k3, plant.params.gr, c.aux.theta_a_stated, c.aux.d_stated)
    return _robot_aux(c.aux, plant.n_channels)


def _pi_damping(
    c: FunnelCfg | ErcCfg, ctx: LawContext
) -> tuple[PIParams | None, ActiveDamping | None]:
    gr = ctx.plant.params.gr if ctx.plant.kind == SERVO else 1.0
    pi = PIParams(c.t_i_s, c.anti_windup) if c.t_i_s is not None else None
    damping = ActiveDamping(c.active_damping, gr) if c.active_damping > 0 else None
    return pi, damping


def build_funnel(c: FunnelCfg, ctx: LawContext) -> ControlLaw:
    """Funnel control (MIMO/SISO; with saturation widening or, on acc92, an observer)."""
    plant, n, control_dt, restarts = ctx.plant, ctx.plant.n_channels, ctx.control_dt, ctx.restarts
    if c.observer is not None and plant.kind != ACC92:
        raise FunnelMjError("controller.observer: only the acc92 plant has an observer")
    aux = _aux(c, ctx)
    pi, damping = _pi_damping(c, ctx)
    b = c.boundary
    if b.mu is not None:
        boundary = ExponentialBoundary.from_specs(b.delta, b.tau_delta_s, b.mu, b.f0)  # type: ignore[arg-type]
    else:
        f0 = b.f0 if b.f0 is not None else 2.0 * float(b.f_inf)  # type: ignore[arg-type]
        boundary = ExponentialBoundary(f0, b.f_inf, b.t_e_s)  # type: ignore[arg-type]
    psi = tuple(c.psi) if isinstance(c.psi, list) else c.psi
    fparams = FunnelParams(psi, c.mode, c.alpha_max or math.inf, restart_f0_factor=b.f0_factor)
    if c.saturation is not None:
        from ..controllers.saturation import (
            SaturationFunnelController,
            SaturationFunnelLaw,
            WideningParams,
        )
        from .factory import input_limit

        widening = WideningParams(c.saturation.recover_time_s, c.saturation.growth_time_s)
        sat_core = SaturationFunnelController(
            fparams, widening, boundary, n, control_dt, input_limit(plant)
        )
        return SaturationFunnelLaw(
            aux, sat_core, control_dt, pi=pi, damping=damping, restart_times=restarts
        )
    core = FunnelController(fparams, boundary, n)
    if c.observer is not None:
        return ObservedFunnelLaw(
            acc92_observer(c.observer, plant, control_dt), aux, core, control_dt, pi=pi,
            restart_times=restarts,
        )  # fmt: skip
    return FunnelLaw(aux, core, control_dt, pi=pi, damping=damping, restart_times=restarts)


def build_erc(c: ErcCfg, ctx: LawContext) -> ControlLaw:
    """Error Reference Control."""
    aux = _aux(c, ctx)
    pi, damping = _pi_damping(c, ctx)
    tube = ErcTube(
        c.mu,
        Decay(c.kappa_upper.amplitude, c.kappa_upper.time_constant_s),
        Decay(c.kappa_lower.amplitude, c.kappa_lower.time_constant_s),
    )
    params = ErcParams(
        c.t_exp_s, c.psi_0, c.psi_d, c.psi_d_max, c.derivative_tc_s, c.alpha_max or math.inf
    )
    core = ErcController(params, tube, ctx.plant.n_channels, ctx.control_dt)
    return FunnelLaw(aux, core, ctx.control_dt, pi=pi, damping=damping, restart_times=ctx.restarts)


def build_ppi(c: PPICfg, ctx: LawContext) -> ControlLaw:
    """The Modelica RobotR3 P-PI cascade."""
    n = ctx.plant.n_channels
    if len(c.gear_ratio) != n:
        raise FunnelMjError(
            f"controller.gear_ratio: expected {n} values (one per axis), got {len(c.gear_ratio)}"
        )
    params = PPICascadeParams(
        kp=c.kp_1_s, ks=c.ks_a_s_rad, ts=c.ts_s, gear_ratio=c.gear_ratio,
        anti_windup=c.anti_windup,
    )  # fmt: skip
    return PPICascade(params, ctx.control_dt)


def build_pid(c: PIDCfg, ctx: LawContext) -> ControlLaw:
    """PID with the scenario's gains."""
    params = PIDParams(kp=c.kp, ki=c.ki, kd=c.kd, anti_windup=c.anti_windup)
    return PID(params, ctx.plant.n_channels, ctx.control_dt)


def build_tuned_pid(c: PIDNominalCfg | PIDRelayCfg, ctx: LawContext) -> ControlLaw:
    """PID with the gains its rule computes."""
    from .factory import _tuned_pid

    return _tuned_pid(ctx.scenario, c, ctx.plant, ctx.control_dt)


def build_computed_torque(c: ComputedTorqueCfg, ctx: LawContext) -> ControlLaw:
    """Computed torque on the controller's own model."""
    from .factory import _computed_torque

    return _computed_torque(ctx.scenario, c, ctx.plant, ctx.control_dt)


def build_lq(c: LQCfg, ctx: LawContext) -> ControlLaw:
    """LQ + I on the nominal linear two-mass model."""
    d = c.design
    a, b_in, c_out = two_mass_linear_model(d.theta_m, d.theta_a, d.c, d.d, d.gr, d.m_nf)
    params = LQIParams(a=a, b=b_in, c=c_out, q=np.diag(c.q_diag), r=c.r, anti_windup=c.anti_windup)
    return LQIController(params, ctx.control_dt)


def build_family(c: RelDegCfg | SampledCfg, ctx: LawContext) -> ControlLaw:
    """BIR21 or the sampled-data funnel law."""
    return build_family_law(c, ctx.plant, ctx.control_dt, ctx.restarts)


def build_acc92(c: LQRCfg | LinearCfg, ctx: LawContext) -> ControlLaw:
    """The ACC benchmark's LQ/LQG and fixed linear laws."""
    law = acc92_law(c, ctx.plant, ctx.control_dt)
    assert law is not None  # both kinds are acc92_law's
    return law


def build_python(c: PythonLawCfg, ctx: LawContext) -> ControlLaw:
    """A user's law class named by ``entry`` (:mod:`funnel_mj.controllers.userlaw`)."""
    from ..controllers.userlaw import load_law

    return load_law(
        c.entry, ctx.plant.n_channels, ctx.control_dt, anti_windup=c.anti_windup,
        params=c.params, plant_kind=ctx.plant.kind,
    )  # fmt: skip


# the tuning protocols are declared here only (docs/results/benchmark.md)
register_law(FunnelCfg, build_funnel, tuning="spec", plants=(ARM, SERVO, ACC92, SLIDE), funnel=True)
register_law(ErcCfg, build_erc, tuning="spec", plants=(ARM, SERVO), funnel=True)
# Modelica RobotR3's published gains: no design rule is published with them; they were chosen
# by simulating the nominal robot, the status of the hand-picked PID (docs/results/benchmark.md)
register_law(PPICfg, build_ppi, tuning="plant_trial", plants=(ARM,))
# hand-picked by trials on the nominal arm, the plant of the nominal tasks
# (docs/results/benchmark.md)
register_law(PIDCfg, build_pid, tuning="plant_trial", plants=(ARM,))
register_law(PIDNominalCfg, build_tuned_pid, tuning="nominal_model", plants=(ARM,))
register_law(PIDRelayCfg, build_tuned_pid, tuning="plant_trial", plants=(ARM,))
register_law(LQCfg, build_lq, tuning="nominal_model", plants=(SERVO,), model_based=True)
register_law(RelDegCfg, build_family, tuning="spec", plants=(ARM, SERVO, ACC92), funnel=True)
register_law(SampledCfg, build_family, tuning="spec", plants=(ARM,), funnel=True)
register_law(
    ComputedTorqueCfg, build_computed_torque, tuning="nominal_model", plants=(ARM,),
    model_based=True,
)  # fmt: skip
register_law(LQRCfg, build_acc92, tuning="nominal_model", plants=(ACC92,), model_based=True)
register_law(LinearCfg, build_acc92, tuning="nominal_model", plants=(ACC92,), model_based=True)
# a user law's protocol follows its model_based flag (laws.law_tuning)
register_law(PythonLawCfg, build_python, tuning="plant_trial", plants=(ARM, SERVO, ACC92, SLIDE))
