"""Which packaged laws run compiled through the compiled protocol, on which plant: one table.

A numpy law listed here has a *compiled twin*: a :class:`~.compiled_law.CompiledLaw` built from it
that runs the same arithmetic in the same order, so the engine calls it by address like a user
law and leaves the numpy law, after the run, as its class would (``leave``). A plant is named by
the measurement its laws read: ``"axis"`` (arm, slide: pos, vel), ``"servo"`` (Ω_M, Δφ, Ω_A) or
``"state"`` (acc92: x1, x2, v1, v2, a2).
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any, NamedTuple

from . import acc92_step, baseline_step, erc_step, family_step, funnel_step
from .base import ControlLaw
from .baselines import PID, PPICascade
from .compiled_law import CompiledLaw
from .erc import ErcController
from .laws import FunnelLaw
from .linear import LinearCompensator
from .lqi import LQIController
from .observer import ObservedFunnelLaw, ObservedLaw
from .reldeg import RelDegFunnelLaw
from .sampled import SampledFunnelLaw
from .saturation import SaturationFunnelLaw


class Twin(NamedTuple):
    """How a listed class compiles on a plant: why a law of it cannot (or None), and the build."""

    why_not: Callable[[Any], str | None]
    build: Callable[[Any, tuple[int, int]], CompiledLaw]


def _funnel(plant: str) -> Twin:
    def why_not(law: FunnelLaw) -> str | None:
        erc = isinstance(law.core, ErcController)
        return (erc_step.why_not if erc else funnel_step.why_not)(law, plant)

    def build(law: FunnelLaw, exp: tuple[int, int]) -> CompiledLaw:
        erc = isinstance(law.core, ErcController)
        return (erc_step.CompiledERC if erc else funnel_step.CompiledFC)(law, exp, plant)

    return Twin(why_not, build)


_BASELINE = Twin(baseline_step.why_not, baseline_step.twin)
_FAMILY = Twin(
    lambda law: family_step.why_not(law, "arm"),
    lambda law, exp: family_step.CompiledFamily(law, exp, "arm"),
)
_ACC92 = Twin(acc92_step.why_not, acc92_step.compiled_twin)

#: (law class, plant) → how its laws compile there
TWINS: dict[tuple[type, str], Twin] = {
    (FunnelLaw, "axis"): _funnel("axis"),
    (SaturationFunnelLaw, "axis"): _funnel("axis"),
    (FunnelLaw, "servo"): _funnel("servo"),
    (SaturationFunnelLaw, "servo"): _funnel("servo"),  # why_not says why it does not compile
    (PPICascade, "axis"): _BASELINE,
    (PID, "axis"): _BASELINE,
    (LQIController, "servo"): _BASELINE,
    (RelDegFunnelLaw, "axis"): _FAMILY,
    (SampledFunnelLaw, "axis"): _FAMILY,
    **{
        (cls, "state"): _ACC92
        for cls in (
            LinearCompensator, ObservedLaw, FunnelLaw, ObservedFunnelLaw, RelDegFunnelLaw,
            SampledFunnelLaw,
        )
    },
}  # fmt: skip


@functools.cache
def overridden(sub: type, cls: type) -> tuple[str, ...]:
    """The methods and properties of ``cls`` (its bases' included, ``__init__`` not) that its
    subclass ``sub`` redefines: a subclass that redefines none computes what ``cls`` computes."""
    names = []
    for name in dir(cls):
        attr = inspect.getattr_static(cls, name)
        if name == "__init__" or not (inspect.isfunction(attr) or isinstance(attr, property)):
            continue
        if inspect.getattr_static(sub, name) is not attr:
            names.append(name)
    return tuple(names)


def _listed(law: ControlLaw, plant: str) -> tuple[Twin | None, str | None]:
    """The table's entry for ``law`` on ``plant`` and why its law does not compile (or None)."""
    for cls in type(law).__mro__:
        twin = TWINS.get((cls, plant))
        if twin is None:
            continue
        changed = overridden(type(law), cls)
        if changed:
            return twin, (
                f"control law {type(law).__name__} redefines {cls.__name__}."
                f"{', '.join(changed)} (a compiled twin runs {cls.__name__}'s own code)"
            )
        return twin, twin.why_not(law)
    return None, (
        f"control law {type(law).__name__} has no compiled step on the {plant} plant kind; "
        "docs/reference/engine.md lists the compiled laws"
    )


def why_not(law: ControlLaw, plant: str) -> str | None:
    """Why ``law`` has no compiled step on ``plant`` (it then runs as a Python law), or None:
    it is a law of the compiled protocol, or a listed class (or a subclass that redefines none of
    its methods) whose twin builds."""
    return None if isinstance(law, CompiledLaw) else _listed(law, plant)[1]


def compiled_step(law: ControlLaw, plant: str, exp: tuple[int, int]) -> CompiledLaw:
    """The compiled step the engine calls for ``law`` on ``plant`` (:func:`why_not` is None): the
    law itself or its twin, built from the law's parameters and state now. ``exp``: numpy's
    float64 ``exp`` loop and its data."""
    if isinstance(law, CompiledLaw):
        return law
    twin, why = _listed(law, plant)
    assert twin is not None and why is None, why
    return twin.build(law, exp)
