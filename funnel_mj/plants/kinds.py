"""The plant kinds the compiled loop runs, registered in one place: a kind is one module that
fills :class:`~.protocol.PlantKind`, and one entry of :data:`KINDS` (or, from outside the
package, one :func:`register_kind` call).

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
#: the packaged kinds: the first ``PACKAGED`` of :data:`KINDS`, whose loops numba caches on disk
PACKAGED = len(KINDS)


def register_kind(kind: PlantKind) -> None:
    """Add ``kind`` after the packaged kinds (again: nothing). Its loop is compiled in each
    process that runs it, not cached on disk: the cache would know it by its position only."""
    global KINDS
    if kind not in KINDS:
        KINDS = (*KINDS, kind)


def kind_of(plant: Any) -> tuple[PlantKind, Any] | None:
    """The first kind whose layout ``plant`` has, with that layout, or None."""
    for kind in KINDS:
        layout = kind.layout(plant)
        if layout is not None:
            return kind, layout
    return None
