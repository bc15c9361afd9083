"""The ``[controller]`` section: funnel boundary, auxiliary output, every law's keys."""

from __future__ import annotations

from typing import Any, Literal, cast

from pydantic import (
    Field,
    SerializeAsAny,
    field_validator,
    model_validator,
)

from ..controllers.auxiliary import TwoMassAuxOutput
from ..controllers.baselines import PIDParams, PPICascadeParams
from ..controllers.boundaries import Decay
from ..controllers.erc import ErcParams
from ..controllers.funnel import FunnelParams
from ..controllers.lqi import LQIParams
from ..controllers.pi import PIParams
from ..controllers.reldeg import RelDegParams
from ..controllers.saturation import WideningParams
from ._base import Vec, _deg_keys, _Strict, _tuples
from .registry import TUNINGS as TUNINGS
from .registry import Tuning as Tuning
from .registry import law_kind, tuning_defaults
from .sections import (
    Acc92PlantCfg,
    TwoMassPlantCfg,
)

TUNING_DEFAULT = tuning_defaults()
"""Each registered law kind's tuning protocol (a live view of :mod:`.registry`)."""


def law_tuning(c: Any) -> Tuning:
    """The protocol a law's knowledge needs at least: its kind's, ``nominal_model`` with an
    observer (it runs the nominal model), a user law's by its ``model_based`` flag."""
    if c.kind == "python":
        return "nominal_model" if c.model_based else "spec"
    base = law_kind(c.kind).tuning
    if getattr(c, "observer", None) is not None and base == "spec":
        return "nominal_model"
    return base


class LawCfg(_Strict):
    """Keys every law takes: ``tuning``, how its settings were found (default: its kind's).

    The base of every law kind's schema (:func:`funnel_mj.scenario.registry.register_law`).
    """

    kind: str
    tuning: Tuning | None = None

    @model_validator(mode="after")
    def _tuning_claim(self) -> LawCfg:
        need = law_tuning(self)
        if self.tuning is not None and TUNINGS.index(self.tuning) < TUNINGS.index(need):
            allowed = list(TUNINGS[TUNINGS.index(need) :])
            raise ValueError(
                f"tuning = {self.tuning!r}: a {self.kind!r} law uses at least "
                f"{need!r} knowledge; allowed: {allowed}"
            )
        return self

    @property
    def tuning_protocol(self) -> Tuning:
        """The declared ``tuning``, else the kind's default (a user law's: ``plant_trial``)."""
        if self.tuning is not None:
            return self.tuning
        return "plant_trial" if self.kind == "python" else law_tuning(self)


_LawCfg = LawCfg  # the packaged schemas below


class BoundaryCfg(_Strict):
    """Exponential boundary in the error's unit: specs (mu, delta, tau_delta_s, f0) or direct."""

    f0: float | None = Field(default=None, gt=0)
    f_inf: float | None = Field(default=None, gt=0)
    mu: float | None = Field(default=None, gt=0)
    delta: float | None = Field(default=None, gt=0)
    tau_delta_s: float | None = Field(default=None, gt=0)
    t_e_s: float | None = Field(default=None, gt=0)
    f0_factor: float | None = Field(default=None, gt=1)

    @model_validator(mode="before")
    @classmethod
    def _units(cls, data: Any) -> Any:
        out = _deg_keys(data, ("f0", "f_inf", "mu", "delta"))
        if not isinstance(out, dict):
            return out
        raw: dict[str, Any] = data

        def key(base: str) -> str:
            return next((k for k in raw if k == base or k.startswith(base + "_")), base)

        def show(base: str) -> str:
            return f"{key(base)} = {raw[key(base)]!r}"

        f0, mu, delta = (out.get(b) for b in ("f0", "mu", "delta"))
        if isinstance(mu, float) and isinstance(delta, float) and not delta > mu:
            raise ValueError(f"{show('delta')}: must be > {show('mu')} (f0 > delta > mu > 0)")
        if isinstance(f0, float) and isinstance(delta, float) and not f0 > delta:
            raise ValueError(f"{show('f0')}: must be > {show('delta')} (f0 > delta > mu > 0)")
        return out

    @model_validator(mode="after")
    def _complete(self) -> BoundaryCfg:
        spec_keys = [k for k in ("mu", "delta", "tau_delta_s") if getattr(self, k) is not None]
        direct_keys = [k for k in ("f_inf", "t_e_s") if getattr(self, k) is not None]
        specs, direct = len(spec_keys) == 3, len(direct_keys) == 2
        forms = "the customer specs (mu, delta, tau_delta_s) or the direct form (f_inf, t_e_s)"
        if specs and direct:
            raise ValueError(f"give either {forms}, not both")
        if not (specs or direct):
            want, have = (
                (("f_inf", "t_e_s"), direct_keys)
                if direct_keys and not spec_keys
                else (("mu", "delta", "tau_delta_s"), spec_keys)
            )
            missing = [k for k in want if k not in have]
            raise ValueError(
                f"{', '.join(missing)} missing (given: {', '.join(have) or 'none'}); give {forms}"
            )
        if (self.f0 is None) == (self.f0_factor is None):
            raise ValueError("give exactly one of f0 (fixed) and f0_factor (restart at steps)")
        if specs and self.f0_factor is not None:
            raise ValueError("f0_factor needs the direct form (f_inf, t_e_s)")
        return self


class AuxCfg(_Strict):
    """Auxiliary output: arm ``k_p``, ``k_d`` (diagonals or matrices); two-mass ``k`` (+ bounds)."""

    k_p: Vec | list[list[float]] | None = None
    k_d: Vec | list[list[float]] | None = None
    k: tuple[float, float, float] | tuple[float, float, float, float] | None = None
    theta_a_stated: float = Field(default=TwoMassAuxOutput.theta_a, gt=0)
    d_stated: float = Field(default=TwoMassAuxOutput.d, gt=0)

    _k_tuple = field_validator("k", mode="before")(_tuples)


class KappaCfg(_Strict):
    """ERC tube design function κ(t) = amplitude·exp(−t/time_constant_s)."""

    amplitude: float = Field(default=Decay.amplitude, ge=0)
    time_constant_s: float = Field(default=Decay.time_constant, gt=0)


class SaturationCfg(_Strict):
    """Funnel widening driven by the saturation excess (see docs/saturation.md)."""

    recover_time_s: float = Field(default=WideningParams.recover_time_s, gt=0)
    growth_time_s: float = Field(default=WideningParams.growth_time_s, gt=0)


class ObserverCfg(_Strict):
    """Kalman observer of the acc92 state from x2 alone, on the ``design`` (nominal) model.

    ``w_intensity``: spectral densities of the process noise w1, w2 [N²·s]; ``v_intensity``: of
    the x2 measurement noise [m²·s] (sampled: Q = G W Gᵀ·dt, R = V/dt).
    """

    w_intensity: tuple[float, float] = (1.0, 1.0)
    v_intensity: float = Field(default=1e-4, gt=0)
    design: Acc92PlantCfg = Field(default_factory=Acc92PlantCfg)

    _w_tuple = field_validator("w_intensity", mode="before")(_tuples)

    @field_validator("w_intensity")
    @classmethod
    def _nonneg(cls, v: tuple[float, float]) -> tuple[float, float]:
        if min(v) < 0:
            raise ValueError(f"w_intensity = {list(v)!r}: allowed values are >= 0")
        return v


class FunnelCfg(_LawCfg):
    """Funnel controller (MIMO/SISO) with optional PI, active damping, auxiliary output."""

    kind: Literal["funnel"]
    mode: Literal["mimo", "siso"] = FunnelParams.mode
    psi: Vec = Field(default=cast(float, FunnelParams.psi))
    alpha_max: float | None = Field(default=None, gt=0)
    t_i_s: float | None = Field(default=None, gt=0)
    anti_windup: bool = PIParams.anti_windup
    active_damping: float = Field(default=0.0, ge=0)
    aux: AuxCfg
    boundary: BoundaryCfg
    saturation: SaturationCfg | None = None
    observer: ObserverCfg | None = None  # acc92 only: estimate the state from x2


class ErcCfg(_LawCfg):
    """Error Reference Control (SISO) with damping scaling, optional PI and active damping."""

    kind: Literal["erc"]
    t_exp_s: float = Field(gt=0)
    mu: float = Field(gt=0)
    kappa_upper: KappaCfg = Field(default_factory=KappaCfg)
    kappa_lower: KappaCfg = Field(default_factory=KappaCfg)
    psi_0: float = Field(ge=1)
    psi_d: float = Field(default=ErcParams.psi_d, ge=0)
    psi_d_max: float = Field(default=ErcParams.psi_d_max, ge=0)
    derivative_tc_s: float = Field(default=ErcParams.derivative_tc, gt=0)
    alpha_max: float | None = Field(default=None, gt=0)
    t_i_s: float | None = Field(default=None, gt=0)
    anti_windup: bool = PIParams.anti_windup
    active_damping: float = Field(default=0.0, ge=0)
    aux: AuxCfg

    _units = model_validator(mode="before")(lambda d: _deg_keys(d, ("mu",)))


class PPICfg(_LawCfg):
    """The Modelica RobotR3 P-PI cascade (kp, ks, Ts) with the per-axis gear ratios |i|."""

    kind: Literal["ppi"]
    kp_1_s: float = Field(default=PPICascadeParams.kp, gt=0)
    ks_a_s_rad: float = Field(default=PPICascadeParams.ks, gt=0)
    ts_s: float = Field(default=PPICascadeParams.ts, gt=0)
    gear_ratio: list[float]
    anti_windup: bool = PPICascadeParams.anti_windup


class PIDCfg(_LawCfg):
    """PID per channel (scalars broadcast to all channels) with conditional anti-windup."""

    kind: Literal["pid"]
    kp: Vec = Field(default=cast(float, PIDParams.kp))
    ki: Vec = Field(default=cast(float, PIDParams.ki))
    kd: Vec = Field(default=cast(float, PIDParams.kd))
    anti_windup: bool = PIDParams.anti_windup


class PIDNominalCfg(_LawCfg):
    """Independent-joint PID from the nominal model (:mod:`funnel_mj.modelbased.pid_tuning`).

    ``bandwidth_fraction``: ω_n over the axis's first elastic mode; ``integral_fraction``: the
    integral zero K_I/K_P over ω_n.
    """

    kind: Literal["pid_nominal"]
    bandwidth_fraction: float = Field(default=0.5, gt=0, lt=1)
    zeta: float = Field(default=1.0, gt=0)
    integral_fraction: float = Field(default=0.1, ge=0, lt=1)
    samples_per_period: float = Field(default=40.0, ge=4)
    anti_windup: bool = False


class PIDRelayCfg(_LawCfg):
    """PID from a relay experiment on the plant under test, then Tyreus–Luyben.

    ``relay_fraction``: relay amplitude d over the current limit (``relay_a`` [A]: d itself);
    ``hysteresis_rad`` (or ``_deg``): relay hysteresis ε on the motor error [rad];
    ``duration_s``: the experiment [s] (its second half is measured).
    """

    kind: Literal["pid_relay"]
    relay_fraction: float = Field(default=0.2, gt=0, lt=1)
    relay_a: float | None = Field(default=None, gt=0)
    hysteresis: float = Field(default=1.0e-4, gt=0)
    duration_s: float = Field(default=2.0, gt=0)
    anti_windup: bool = True  # the relay-tuned integral winds up at the limit without it

    _units = model_validator(mode="before")(lambda d: _deg_keys(d, ("hysteresis",)))


class LQCfg(_LawCfg):
    """LQ state feedback + integral action designed on the nominal linear two-mass model."""

    kind: Literal["lq"]
    q_diag: tuple[float, float, float, float] = (1.0, 0.0, 100.0, 1.0e4)
    r: float = Field(default=0.01, gt=0)
    anti_windup: bool = LQIParams.anti_windup
    design: TwoMassPlantCfg = Field(default_factory=TwoMassPlantCfg)

    _q_tuple = field_validator("q_diag", mode="before")(_tuples)


class RelDegCfg(_LawCfg):
    """BIR21 funnel control for relative degree r on the output itself (no auxiliary output)."""

    kind: Literal["funnel_reldeg"]
    mode: Literal["mimo", "siso"] = RelDegParams.mode
    relative_degree: int = Field(default=RelDegParams.relative_degree, ge=1)
    gain_a: float = Field(default=RelDegParams.gain_a, gt=0)
    time_unit_s: float = Field(default=RelDegParams.time_unit_s, gt=0)
    t_i_s: float | None = Field(default=None, gt=0)
    anti_windup: bool = PIParams.anti_windup
    derivative_tc_s: float | None = Field(default=None, gt=0)
    boundary: BoundaryCfg


class SampledCfg(_LawCfg):
    """Sampled-data (zero-order hold) funnel control with threshold λ and input level β."""

    kind: Literal["funnel_sampled"]
    mode: Literal["mimo", "siso"] = RelDegParams.mode
    relative_degree: int = Field(default=RelDegParams.relative_degree, ge=1)
    lam: float = Field(default=0.5, gt=0, lt=1)
    beta_a: float = Field(default=1.0, gt=0)
    time_unit_s: float = Field(default=RelDegParams.time_unit_s, gt=0)
    boundary: BoundaryCfg
    bound_margin: float = Field(default=2.0, ge=1)


class ComputedTorqueCfg(_LawCfg):
    """Computed torque on the controller's own model (model-based; docs/robustness.md)."""

    kind: Literal["computed_torque"]
    omega_rad_s: float = Field(default=100.0, gt=0)
    zeta: float = Field(default=1.0, gt=0)
    model_error: float = Field(default=1.0, gt=0, le=10)
    model_payload_kg: float | None = Field(default=None, ge=0)
    model_path: str | None = None
    friction_feedforward: bool = True
    friction_speed_rad_s: float = Field(default=0.01, gt=0)


class LQRCfg(_LawCfg):
    """ACC benchmark LQ state feedback u = -K x, designed on the ``design`` (nominal) plant."""

    kind: Literal["lqr"]
    q_diag: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 0.0)
    r: float = Field(default=1.0, gt=0)
    design: Acc92PlantCfg = Field(default_factory=Acc92PlantCfg)
    observer: ObserverCfg | None = None  # LQG: estimate the state from x2

    _q_tuple = field_validator("q_diag", mode="before")(_tuples)


class LinearCfg(_LawCfg):
    """Fixed linear compensator xi' = A xi + B y, u = C xi + D y on the measurements ``inputs``."""

    kind: Literal["linear"]
    a: list[list[float]] = Field(default_factory=list)
    b: list[list[float]] = Field(default_factory=list)
    c: list[list[float]] = Field(default_factory=list)
    d: list[list[float]]
    inputs: list[str]
    source: str = ""


class PythonLawCfg(_LawCfg):
    """A user's control law (:mod:`funnel_mj.controllers.userlaw`): ``entry`` and ``params``."""

    kind: Literal["python"]
    entry: str
    params: dict[str, float | int | bool | str | list[float]] = Field(default_factory=dict)
    anti_windup: bool = False
    model_based: bool = False  # the law uses plant knowledge: its outputs say so


ControllerCfg = SerializeAsAny[LawCfg]
"""A ``[controller]`` table: one of the registered kinds' schemas, picked by ``kind``."""
