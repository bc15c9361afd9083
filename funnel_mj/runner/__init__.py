"""A scenario's run: built, started (``[init]``) and simulated by the engine; the dm_env.

``simulate``, ``RunResult`` and ``SimulationError`` (from :mod:`.simulation`) load on first use.
"""

from __future__ import annotations

from typing import Any


def __getattr__(name: str) -> Any:
    if name in ("simulate", "RunResult", "SimulationError"):
        from . import simulation

        return getattr(simulation, name)
    raise AttributeError(f"module 'funnel_mj.runner' has no attribute {name!r}")
