"""End-to-end regressions: every packaged scenario holds its bounds; the paper's claims."""

from __future__ import annotations

import math

import pytest

from funnel_mj.metrics import compute_metrics
from funnel_mj.scenario import load_scenario, packaged_scenarios
from funnel_mj.simulate import simulate


@pytest.mark.parametrize("name", sorted(packaged_scenarios()))
def test_packaged_scenario_holds_its_bounds(name: str) -> None:
    m = compute_metrics(simulate(load_scenario(name)))
    failed = {k: b for k, b in m.bounds.items() if not b["ok"]}
    assert not failed, failed


@pytest.mark.parametrize("name", ["manutec_r3_fc_mimo", "manutec_r3_fc_siso"])
def test_paper_robot_experiment_half_degree_no_violation(name: str) -> None:
    r = simulate(load_scenario(name))
    m = compute_metrics(r).values
    # the paper's result (§4.6): max position error ≤ μ = 0.5° on every axis, MIMO and SISO
    assert max(m["max_abs_error_motor_deg"]) <= 0.5
    assert m["funnel_violations"] == 0 and min(m["min_funnel_margin"]) > 0
    # gains "up to about 40" in the paper's degree units; ours peak at ~30 (α_rad·π/180)
    assert 10 < m["max_gain"] * math.pi / 180 < 60


DEVIATION = ["plant.theta_a=0.666", "plant.c=500.0"]  # load inertia ×2, stiffness ×0.5


def _iae(name: str, over: list[str]) -> float:
    return float(compute_metrics(simulate(load_scenario(name, over))).values["iae_load_rad"])


def test_two_mass_ranking_nominal_and_deviated() -> None:
    """Pins the ranking measured on our bench (README table), which differs from the paper.

    Nominal IAE [rad]: LQ 5.07 < FC 7.12 < ERC 9.57; load inertia ×2 and stiffness ×0.5:
    LQ 8.36 < ERC 10.9 ≈ FC 11.0. The 22 N·m limit dominates the transients; the paper's
    bench parameters are unpublished (reference/two_mass.md).
    """
    nominal = {k: _iae(f"two_mass_{k}", []) for k in ("fc", "erc", "lq")}
    deviated = {k: _iae(f"two_mass_{k}", DEVIATION) for k in ("fc", "erc", "lq")}
    assert nominal["lq"] < nominal["fc"] < nominal["erc"], nominal
    assert deviated["lq"] < min(deviated["fc"], deviated["erc"]), deviated
    # every controller degrades under the deviation (no controller is immune to saturation)
    assert all(deviated[k] > nominal[k] for k in nominal)
