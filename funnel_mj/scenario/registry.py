"""The law kinds a scenario's ``[controller] kind`` may name, each registered once.

A kind is its config schema (a pydantic model whose ``kind`` field is ``Literal["name"]``), its
builder ``build(cfg, ctx) -> ControlLaw``, its tuning protocol, the plant kinds it fits and
whether it has a funnel. The packaged kinds register in :mod:`.builtin_laws`; a new kind is one
:func:`register_law` call, and the scenario schema, the loader's messages, the factory and the
benchmark then know it.
"""

from __future__ import annotations

import typing
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, TypeVar

from pydantic import BaseModel, Field, TypeAdapter

from ..errors import FunnelMjError

if TYPE_CHECKING:
    from ..controllers.base import ControlLaw

Tuning = Literal["spec", "nominal_model", "plant_trial"]
"""How a law's settings were found: from the specification and input limit only, from the nominal
model, or by experiments on the plant under test (ordered by the plant knowledge they use)."""

TUNINGS: tuple[Tuning, ...] = ("spec", "nominal_model", "plant_trial")

PLANT_KINDS = ("arm", "two_mass", "acc92", "slide")
"""The plant kinds (``Plant.kind``)."""

PLANT_NAMES = {
    "arm": "arm",
    "two_mass": "two-mass servo",
    "acc92": "acc92 plant",
    "slide": "slide plant",
}

C = TypeVar("C", bound=BaseModel)


@dataclass(frozen=True)
class LawContext:
    """What a builder may use besides its config: the scenario, the built plant, the control
    period [s] and the reference's step times [s] (the funnel's restarts)."""

    scenario: Any  # funnel_mj.scenario.Scenario
    plant: Any  # the plant of plant kind ``plant.kind``
    control_dt: float
    restarts: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class LawKind:
    """One registered law kind (:func:`register_law`)."""

    name: str
    cfg: type[BaseModel]
    build: Callable[[Any, LawContext], ControlLaw]
    tuning: Tuning
    plants: tuple[str, ...]
    funnel: bool = False
    model_based: bool = False


_KINDS: dict[str, LawKind] = {}
_ADAPTER: list[TypeAdapter[Any]] = []  # the controller union of the kinds registered so far


def _kind_name(cfg: type[BaseModel]) -> str:
    info = cfg.model_fields.get("kind")
    args = typing.get_args(info.annotation) if info is not None else ()
    if info is None or typing.get_origin(info.annotation) is not Literal or len(args) != 1:
        raise FunnelMjError(
            f"register_law: {cfg.__name__}.kind must be Literal['<kind>'] (one string), "
            f"got {getattr(info, 'annotation', None)!r}"
        )
    return str(args[0])


def register_law(
    cfg: type[C],
    build: Callable[[C, LawContext], ControlLaw],
    *,
    tuning: Tuning,
    plants: tuple[str, ...],
    funnel: bool = False,
    model_based: bool = False,
) -> LawKind:
    """Register the law kind named by ``cfg``'s ``kind`` Literal.

    ``cfg`` should subclass :class:`funnel_mj.scenario.laws.LawCfg` (the ``tuning`` key and its
    check); ``tuning``: the kind's default protocol; ``plants``: the plant kinds it fits
    (:data:`PLANT_KINDS`); ``funnel``: its traces carry a funnel; ``model_based``: the law
    itself runs a plant model.

    Raises:
        FunnelMjError: a name registered already, a bad ``kind`` field, tuning or plant kind.
    """
    name = _kind_name(cfg)
    if name in _KINDS:
        raise FunnelMjError(
            f"register_law: kind {name!r} is registered already ({_KINDS[name].cfg.__name__})"
        )
    if tuning not in TUNINGS:
        raise FunnelMjError(f"register_law: tuning = {tuning!r}; allowed: {list(TUNINGS)}")
    bad = [p for p in plants if p not in PLANT_KINDS]
    if bad or not plants:
        raise FunnelMjError(
            f"register_law: plants = {list(plants)!r}; allowed: one or more of {list(PLANT_KINDS)}"
        )
    kind = LawKind(name, cfg, build, tuning, tuple(plants), funnel, model_based)
    _KINDS[name] = kind
    _ADAPTER.clear()
    return kind


def law_kinds() -> Mapping[str, LawKind]:
    """Every registered kind by name, in registration order."""
    return dict(_KINDS)


def law_kind(name: str) -> LawKind:
    """The registered kind ``name`` (a validated scenario names only registered kinds)."""
    return _KINDS[name]


class _TuningDefaults(Mapping[str, Tuning]):
    """Kind name → its registered tuning protocol (read only, follows the registry)."""

    def __getitem__(self, name: str) -> Tuning:
        return _KINDS[name].tuning

    def __iter__(self) -> Iterator[str]:
        return iter(dict(_KINDS))

    def __len__(self) -> int:
        return len(_KINDS)


def tuning_defaults() -> Mapping[str, Tuning]:
    """Each registered kind's tuning protocol, as a live read-only mapping."""
    return _TuningDefaults()


def validate_controller(value: Any) -> Any:
    """``value`` (a ``[controller]`` table) validated by the discriminated union of the
    registered kinds' schemas (pydantic's tag and key errors, located under the kind)."""
    if isinstance(value, tuple(k.cfg for k in _KINDS.values())):
        return value
    if not _ADAPTER:
        members = tuple(k.cfg for k in _KINDS.values())
        union: Any = members[0] if len(members) == 1 else typing.Union[members]  # noqa: UP007
        tagged: Any = typing.Annotated[union, Field(discriminator="kind")]
        _ADAPTER.append(TypeAdapter(tagged))
    return _ADAPTER[0].validate_python(value)


def fits(name: str, plant_kind: str) -> None:
    """Check that kind ``name`` fits the plant kind ``plant_kind``.

    Raises:
        FunnelMjError: one line naming the kind and the kinds this plant takes.
    """
    if plant_kind in _KINDS[name].plants:
        return
    ok = [repr(k) for k, v in _KINDS.items() if plant_kind in v.plants]
    allowed = ok[0] if len(ok) == 1 else f"{', '.join(ok[:-1])} or {ok[-1]}"
    raise FunnelMjError(
        f"controller.kind = {name!r}: the {PLANT_NAMES[plant_kind]} takes {allowed}"
    )
