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

Build = Callable[[ControlLaw, tuple[int, int]], "CompiledLaw | str | None"]


def _family(plant: str) -> Build:
    def build(law: ControlLaw, exp: tuple[int, int]) -> CompiledLaw | str:
        assert isinstance(law, RelDegFunnelLaw | SampledFunnelLaw)
        why = family_step.why_not(law, plant)
        return why if why is not None else family_step.CompiledFamily(law, exp, plant)

    return build


def _fc(plant: str) -> Build:
    def build(law: ControlLaw, exp: tuple[int, int]) -> CompiledLaw | str:
        assert isinstance(law, FunnelLaw)
        core = erc_step if isinstance(law.core, ErcController) else funnel_step
        return core.twin(law, exp, plant)

    return build


#: (law class, plant) → the builder of its twin, which returns the twin or why it has none
TWINS: dict[tuple[type, str], Build] = {
    (FunnelLaw, "axis"): _fc("axis"),
    (SaturationFunnelLaw, "axis"): _fc("axis"),
    (FunnelLaw, "servo"): _fc("servo"),
    (SaturationFunnelLaw, "servo"): _fc("servo"),  # why_not says why it does not compile
    (PPICascade, "axis"): baseline_step.twin,
    (PID, "axis"): baseline_step.twin,
    (LQIController, "servo"): baseline_step.twin,
    (RelDegFunnelLaw, "axis"): _family("arm"),
    (SampledFunnelLaw, "axis"): _family("arm"),
    **{
        (cls, "state"): acc92_step.compiled_twin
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


def compiled_twin(law: ControlLaw, plant: str, exp: tuple[int, int]) -> CompiledLaw | str | None:
    """The compiled step the engine calls for ``law`` on ``plant``: the law itself (a law of the
    compiled protocol), its twin, the reason its twin cannot be built (str), or None (no twin:
    a Python law). A subclass of a listed class has its base's twin when it redefines none of
    the base's methods. ``exp``: numpy's float64 ``exp`` loop and its data."""
    if isinstance(law, CompiledLaw):
        return law
    for cls in type(law).__mro__:
        build = TWINS.get((cls, plant))
        if build is None:
            continue
        changed = overridden(type(law), cls)
        if changed:
            return (
                f"control law {type(law).__name__} redefines {cls.__name__}."
                f"{', '.join(changed)} (a compiled twin runs {cls.__name__}'s own code)"
            )
        return build(law, exp)
    return None
