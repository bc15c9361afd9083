"""``python -m funnel_mj.analysis.acc92_stability``: the k intervals of stability per acc92 law.

Stability as in :func:`funnel_mj.modelbased.acc92_design.closed_loop_poles` (the sampled loop of the
law's local linearisation on the plant with spring k), on a grid of k.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..modelbased.acc92_design import FloatArray, closed_loop_poles
from ..plants.acc92 import Acc92Params


def stable_k_intervals(law: Any, dt: float, ks: FloatArray) -> list[tuple[float, float]]:
    """Runs of ``ks`` (sorted springs [N/m], m1 = m2 = 1) where ``law``'s sampled loop is stable."""
    ok = np.array(
        [np.max(closed_loop_poles(Acc92Params(k=float(k)), law, dt).real) < 0 for k in ks]
    )
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(int), 0]))
    return [(float(ks[a]), float(ks[b - 1])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def main() -> None:
    """Print the stable k intervals of the packaged acc92 laws (``python -m`` this module)."""
    from ..scenario import load_scenario, packaged_scenarios
    from ..scenario.factory import build

    ks = np.round(np.arange(0.30, 3.0001, 0.01), 2)
    print("stable k [N/m] of the sampled closed loop (grid 0.30..3.00, step 0.01, m1 = m2 = 1):")
    for name in (n for n in packaged_scenarios() if n.startswith("acc92_")):
        s = build(load_scenario(name))
        runs = stable_k_intervals(s.law, s.control_dt, ks)
        print(f"  {name:14s}", ", ".join(f"{a:.2f}..{b:.2f}" for a, b in runs) or "none")


if __name__ == "__main__":
    main()
