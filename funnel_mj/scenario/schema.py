"""``[init]``, ``[bounds]`` and the whole :class:`Scenario`."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    BaseModel,
    Field,
    PrivateAttr,
    field_validator,
    model_validator,
)

from ._base import _deg_keys, _Strict
from .laws import (
    ControllerCfg,
    PythonLawCfg,
)
from .registry import law_kind, validate_controller
from .sections import (
    Acc92PlantCfg,
    ArmPlantCfg,
    DisturbanceCfg,
    ModelCfg,
    ReferenceCfg,
    SensorsCfg,
    SlidePlantCfg,
    TimingCfg,
    TwoMassPlantCfg,
)


class InitCfg(_Strict):
    """How a run starts (``[init]``); only ``steady_state`` uses the plant model.

    ``rest``: the plant at rest on the start pose with its static spring deflection (a braked
    robot), every controller state zero. ``settle``: the same, then the scenario's own closed loop
    holds the start pose for ``settle_s`` before t = 0 (simulated, reported separately).
    ``steady_state``: integrators preloaded with the holding currents computed from the plant model
    (model knowledge: labelled ``model_based_init`` in the outputs).

    ``handover`` (settle only, ``docs/handover.md``): ``restart`` — the funnel starts again at
    ∂F0 at t = 0 (the paper's); ``continuous`` — the funnel goes on from its width at the end of
    the settle phase, so gain and command do not jump at t = 0.
    """

    mode: Literal["rest", "settle", "steady_state"] = "rest"
    settle_s: float | None = Field(default=None, gt=0)
    handover: Literal["restart", "continuous"] = "restart"

    @model_validator(mode="after")
    def _settle_time(self) -> InitCfg:
        if self.mode == "settle" and self.settle_s is None:
            raise ValueError("mode = 'settle' needs settle_s > 0 [s] (the hold before t = 0)")
        return self  # settle_s with another mode is ignored (so --set init.mode=rest works)

    @property
    def model_based(self) -> bool:
        """True when the start uses the plant model (``steady_state``)."""
        return self.mode == "steady_state"


class BoundsCfg(_Strict):
    """Bounds the run must hold (each ``value <= limit``)."""

    max_abs_error_motor_deg: float | None = Field(default=None, gt=0)
    max_abs_error_link_deg: float | None = Field(default=None, gt=0)
    max_abs_error_m: float | None = Field(default=None, gt=0)  # the slide [m]
    final_abs_error_m: float | None = Field(default=None, gt=0)  # the slide, last sample [m]
    funnel_violations: int | None = Field(default=None, ge=0)
    max_gain: float | None = Field(default=None, gt=0)
    iae_load_rad: float | None = Field(default=None, gt=0)
    max_abs_error_load_settled_rad_s: float | None = Field(default=None, gt=0)
    settle_window_s: float = Field(default=0.5, ge=0)
    peak_current_a: float | None = Field(default=None, gt=0)
    settling_time_s: float | None = Field(default=None, gt=0)
    settle_band: float = Field(default=0.1, gt=0)
    peak_abs_input: float | None = Field(default=None, gt=0)
    stable: bool | None = None
    # the scenario's own boundary ∂F_des, whatever a saturation-aware law widens it to
    customer_funnel_violations: int | None = Field(default=None, ge=0)
    customer_funnel_time_outside_s: float | None = Field(default=None, ge=0)
    customer_funnel_worst_ratio: float | None = Field(default=None, gt=0)


class Scenario(_Strict):
    """A validated scenario (SI units)."""

    name: str
    description: str = ""
    seed: int = Field(default=0, ge=0)
    model: ModelCfg
    timing: TimingCfg
    plant: ArmPlantCfg | TwoMassPlantCfg | Acc92PlantCfg | SlidePlantCfg
    sensors: SensorsCfg = Field(default_factory=SensorsCfg)
    disturbance: list[DisturbanceCfg] | None = None
    reference: ReferenceCfg
    controller: ControllerCfg
    bounds: BoundsCfg = Field(default_factory=BoundsCfg)
    init: InitCfg = Field(default_factory=InitCfg)
    initial: list[float] | None = None
    # SI dotted path → (key as the user wrote it, factor user unit → SI), set by validate()
    _user_keys: dict[str, tuple[str, float]] = PrivateAttr(default_factory=dict)

    _units = model_validator(mode="before")(lambda d: _deg_keys(d, ("initial",)))

    _controller = field_validator("controller", mode="before")(lambda v: validate_controller(v))

    @field_validator("plant", mode="before")
    @classmethod
    def _plant_kind(cls, v: Any, info: Any) -> Any:
        model = info.data.get("model")
        two_mass = model is not None and model.name == "two_mass"
        target: type[BaseModel] = TwoMassPlantCfg if two_mass else ArmPlantCfg
        if model is not None and model.name == "acc92":
            target = Acc92PlantCfg
        if model is not None and model.name == "slide":
            target = SlidePlantCfg
        return target.model_validate(v or {})

    @property
    def plant_kind(self) -> str:
        """``"arm"``, ``"two_mass"``, ``"acc92"`` or ``"slide"``."""
        name = self.model.name
        return name if name in ("two_mass", "acc92", "slide") else "arm"

    @property
    def is_slide(self) -> bool:
        """True for the one-DOF slide (models/slide)."""
        return self.model.name == "slide"

    @property
    def is_two_mass(self) -> bool:
        """True for the two-mass servo."""
        return self.model.name == "two_mass"

    def user_key(self, path: str) -> tuple[str, float]:
        """The key at SI ``path`` as the user wrote it and the factor user unit → SI."""
        return self._user_keys.get(path, (path, 1.0))

    @property
    def is_acc92(self) -> bool:
        """True for the ACC robust-control benchmark plant."""
        return self.model.name == "acc92"

    @property
    def tuning(self) -> str:
        """The controller's tuning protocol: ``spec``, ``nominal_model`` or ``plant_trial``."""
        return self.controller.tuning_protocol

    @property
    def model_based_controller(self) -> bool:
        """True when the controller uses a plant model (CT, LQ and linear designs, observers)."""
        c = self.controller
        if isinstance(c, PythonLawCfg):
            return c.model_based
        return law_kind(c.kind).model_based or getattr(c, "observer", None) is not None
