"""What a sweep runs: the plan (scenario, draws, chunking) and one chunk of it.

:mod:`funnel_mj.sweeps.run` runs plans locally, :mod:`funnel_mj.sweeps.cluster` on a Dask cluster;
both call :func:`run_chunk`, so the cluster module needs nothing from the local runner.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import FunnelMjError
from ..scenario import Scenario
from .params import Columns, Distribution, parse_vary
from .rows import run_batch


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep runs (from :func:`make_plan`; picklable, for Dask workers).

    Attributes:
        scenario: the validated scenario, overrides applied.
        vary: key → distribution, in draw order.
        seed: the sweep seed.
        n: number of simulations.
        chunk_size: simulations per chunk (one thread pool, one chunk file each).
        items: the ``--vary`` items as given.
        overrides: the ``--set`` overrides as given.
    """

    scenario: Scenario
    vary: dict[str, Distribution]
    seed: int
    n: int
    chunk_size: int
    items: tuple[str, ...] = ()
    overrides: tuple[str, ...] = field(default_factory=tuple)

    def chunk(self, index: int) -> list[int]:
        """Simulation indices of chunk ``index``."""
        return list(range(index * self.chunk_size, min(self.n, (index + 1) * self.chunk_size)))

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.n // self.chunk_size)

    def manifest(self) -> dict[str, Any]:
        """What a resumed sweep must match (the resolved scenario, seed, vary, n, chunking)."""
        from ..scenario import dump_toml

        vary = {k: str(d) for k, d in self.vary.items()}
        return {"scenario": self.scenario.name, "scenario_toml": dump_toml(self.scenario)} | {
            "seed": self.seed,
            "vary": vary,
            "n": self.n,
            "chunk_size": self.chunk_size,
        }


def make_plan(
    name: str,
    n: int,
    vary: Sequence[str] = (),
    seed: int | None = None,
    chunk_size: int = 256,
    overrides: Sequence[str] = (),
) -> SweepPlan:
    """Load scenario ``name`` (with ``--set`` overrides) and validate the sweep's inputs.

    Raises:
        FunnelMjError: bad scenario, override, ``--vary`` item, N or chunk size.
    """
    from ..scenario import load_scenario

    if int(n) < 1 or int(chunk_size) < 1:
        raise FunnelMjError(f"--n = {n}, --chunk = {chunk_size}: both must be integers >= 1")
    sc = load_scenario(name, list(overrides), seed)
    if sc.is_slide:
        raise FunnelMjError(
            f"sweep {sc.name}: the slide plant has no sweep parameters; run it with "
            "`funnel-mj run` (sweeps take the arm, two_mass and acc92 plants)"
        )
    return SweepPlan(
        sc, parse_vary(vary, sc), sc.seed, int(n), int(chunk_size), tuple(vary), tuple(overrides)
    )


def run_chunk(
    plan: SweepPlan, index: int, nthread: int = 0, progress: Callable[[float], None] | None = None
) -> tuple[int, Columns]:
    """Run chunk ``index`` of ``plan`` (what a Dask worker calls); returns (index, rows)."""
    return index, run_batch(
        plan.scenario, plan.vary, plan.seed, plan.chunk(index), nthread, progress
    )


def concat(tables: Sequence[Columns]) -> Columns:
    """Row-wise concatenation of tables with the same columns."""
    return {k: np.concatenate([np.asarray(t[k]) for t in tables]) for k in tables[0]}
