"""``closed_loop_over_bare_by_scenario`` for ``funnel-mj bench``: each scenario's cost per step.

Per physics step, each scenario's 0.5 s run over a bare Python ``mj_step`` loop of the same model
holding the initial currents, best of ``repeat`` interleaved repeats.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ..runner.simulation import simulate
from ..scenario import load_scenario
from ..scenario.factory import build

BY_SCENARIO = (
    "manutec_r3_fc_mimo", "manutec_r3_fc_siso", "manutec_r3_erc_siso", "manutec_r3_ppi",
    "two_mass_lq",
)  # fmt: skip
TARGET = 1.10


def by_scenario(
    say: Callable[[str], Any], out: dict[str, Any], repeat: int = 3
) -> dict[str, dict[str, float]]:
    """The per-scenario ratio; records the verdicts in ``out``."""
    from .common import bare_step_time, verdict

    bare_r: dict[str, float] = {}
    over = ["timing.duration_s=0.5"]
    for name in BY_SCENARIO:
        sc = load_scenario(name, over)
        bare = closed = math.inf
        for _ in range(repeat):
            bare = min(bare, bare_step_time(sc))
            setup = build(sc)
            r = simulate(sc, progress=False, setup=setup)
            closed = min(closed, r.wall_time_s / setup.n_steps)
        bare_r[name] = closed / bare
        met = verdict(out, f"closed_loop_over_bare_by_scenario.{name}", closed / bare, "<=", TARGET)
        say(
            f"  {name:22s}{closed / bare:8.2f}   (closed_loop_over_bare_by_scenario; target "
            f"<= {TARGET:g}: {met})"
        )
    return {"closed_loop_over_bare_by_scenario": bare_r}
