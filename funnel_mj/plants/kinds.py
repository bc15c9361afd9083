"""The plant kinds the compiled loop runs, registered in one place: a kind is one module that
fills :class:`~.protocol.PlantKind`, and one entry of :data:`KINDS`.

The engine compiles its loop once per kind (its position here) and reads a plant only through
the kind whose ``layout`` it has.
"""

from __future__ import annotations

from typing import Any

from .axis_kind import AXIS
from .protocol import PlantKind
from .servo_kind import SERVO
from .state_kind import STATE

KINDS: tuple[PlantKind, ...] = (AXIS, STATE, SERVO)


def kind_of(plant: Any) -> tuple[PlantKind, Any] | None:
    """The kind of ``plant`` and its layout, or None for a plant with none of the layouts."""
    for kind in KINDS:
        layout = kind.layout(plant)
        if layout is not None:
            return kind, layout
    return None
