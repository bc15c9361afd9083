"""End-to-end regressions: every packaged scenario holds its bounds; the paper's claims, with teeth.

The paper-claim checks run the packaged scenarios as users do: model-free start (a simulated
0.5 s settle phase, no model-computed preload), motor- and link-side bounds. Each claim is also
run against deliberately broken laws and a worse controller, and must fail there.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from funnel_mj import FunnelMjError
from funnel_mj.outputs.fairness import differences, settings
from funnel_mj.outputs.metrics import compute_metrics
from funnel_mj.outputs.run_folder import summary
from funnel_mj.runner.simulation import EngineLaw, simulate
from funnel_mj.scenario import Scenario, load_raw, load_scenario, packaged_scenarios, validate


@pytest.mark.parametrize("name", sorted(packaged_scenarios()))
def test_packaged_scenario_holds_its_bounds(name: str) -> None:
    m = compute_metrics(simulate(load_scenario(name)))
    failed = {k: b for k, b in m.bounds.items() if not b["ok"]}
    assert not failed, failed


def _claim(sc: Scenario, engine_law: EngineLaw = "auto") -> tuple[bool, dict[str, Any]]:
    """The paper's §4.6 result on this run: ≤ 0.5° motor and link side, inside the funnel."""
    try:
        r = simulate(sc, engine_law=engine_law, progress=False)
    except FunnelMjError as exc:  # diverged, or could not even hold the start pose
        return False, {"error": str(exc)}
    m = compute_metrics(r).values
    holds = (
        max(m["max_abs_error_motor_deg"]) <= 0.5
        and max(m["max_abs_error_link_deg"]) <= 0.5
        and m["funnel_violations"] in (0, None)  # None: a law without a funnel
        and min(m.get("min_funnel_margin", [-math.inf])) > 0  # no funnel: no claim
    )
    return holds, m | {"summary": summary(r, compute_metrics(r))}


PAPER = ["manutec_r3_fc_mimo", "manutec_r3_fc_siso"]


@pytest.mark.parametrize("name", PAPER)
def test_paper_robot_experiment_model_free(name: str) -> None:
    holds, m = _claim(load_scenario(name))
    assert m["summary"]["model_based_init"] is False and m["summary"]["init_mode"] == "settle"
    assert holds, {k: m[k] for k in ("max_abs_error_motor_deg", "max_abs_error_link_deg")}
    # gains "up to about 40" in the paper's degree convention (A/deg = A/rad · π/180)
    assert 10 < max(m["max_gain"]) * math.pi / 180 < 60  # the worst joint (SISO: per joint)


@pytest.fixture
def broken_gain(request: pytest.FixtureRequest) -> Iterator[None]:
    """Replace the funnel gain kernel the class calls, for one test (the compiled loop is
    bypassed there)."""
    from funnel_mj.controllers import funnel_kernels

    original = funnel_kernels.fc_output_batch
    f0 = math.radians(1.0)

    def constant_alpha(mimo, psi, floor, amax, f, nrm, err, alpha, u):  # type: ignore[no-untyped-def]
        # α frozen at its t = 0 value Ψ/∂F0: a plain P controller with the same start gain
        alpha[:] = np.asarray(psi, float) / f0
        u[:] = (alpha[:, :1] if mimo else alpha) * err

    def flipped_sign(*args):  # type: ignore[no-untyped-def]
        original(*args)
        args[-2][:] *= -1.0
        args[-1][:] *= -1.0

    mutants = {"constant_alpha": constant_alpha, "flipped_sign": flipped_sign}
    funnel_kernels.fc_output_batch = mutants[request.param]
    yield
    funnel_kernels.fc_output_batch = original


@pytest.mark.parametrize("name", PAPER)
@pytest.mark.parametrize("broken_gain", ["constant_alpha", "flipped_sign"], indirect=True)
def test_paper_claim_fails_for_a_broken_gain(name: str, broken_gain: None) -> None:
    holds, m = _claim(load_scenario(name), engine_law="python")
    # measured: constant α 0.95° motor side and hundreds of violations; flipped sign cannot
    # even hold the start pose in the settle phase
    assert not holds, m


@pytest.mark.parametrize("name", PAPER)
def test_pi_extension_reduces_the_error(name: str) -> None:
    raw, _ = load_raw(name)
    raw["controller"].pop("t_i_s")
    _, with_pi = _claim(load_scenario(name))
    _, without = _claim(validate(raw))
    # measured 0.171° → 0.252° (MIMO), 0.203° → 0.291° (SISO); the funnel alone still holds 0.5°
    a, b = max(with_pi["max_abs_error_motor_deg"]), max(without["max_abs_error_motor_deg"])
    assert b > 1.25 * a, (a, b)


@pytest.mark.parametrize("name", PAPER)
def test_funnel_control_beats_the_cascade_like_for_like(name: str) -> None:
    fc, ppi = load_scenario(name), load_scenario("manutec_r3_ppi")
    assert differences([settings(fc), settings(ppi)], [fc.name, ppi.name]) == {}
    _, m_fc = _claim(fc)
    holds_ppi, m_ppi = _claim(ppi)
    # measured 0.171° (MIMO) / 0.203° (SISO) against the MSL cascade's 0.419° (same start,
    # limit, sensors, reference); the cascade has no funnel, so the claim itself does not hold
    assert max(m_fc["max_abs_error_motor_deg"]) < 0.6 * max(m_ppi["max_abs_error_motor_deg"])
    assert not holds_ppi


DEVIATION = ["plant.theta_a=0.666", "plant.c=500.0"]  # load inertia ×2, stiffness ×0.5


def _iae(name: str, over: list[str]) -> float:
    return float(compute_metrics(simulate(load_scenario(name, over))).values["iae_load_rad"])


def test_two_mass_ranking_like_for_like() -> None:
    """Pins the measured ranking on our bench (README table), anti-windup on for all three.

    IAE [rad], nominal: LQ 5.08 < FC 7.14 < ERC 9.89; load inertia ×2 and stiffness ×0.5:
    LQ 8.37 < FC 9.40 < ERC 11.4. Without anti-windup for anyone LQ is worst (10.8 nominal):
    the ranking rests on the saturation policy, so the comparison fixes it for everybody.
    """
    names = [f"two_mass_{k}" for k in ("fc", "erc", "lq")]
    scs = [load_scenario(n) for n in names]
    assert differences([settings(s) for s in scs], names) == {}
    nominal = {k: _iae(f"two_mass_{k}", []) for k in ("fc", "erc", "lq")}
    deviated = {k: _iae(f"two_mass_{k}", DEVIATION) for k in ("fc", "erc", "lq")}
    assert nominal["lq"] < nominal["fc"] < nominal["erc"], nominal
    assert deviated["lq"] < deviated["fc"] < deviated["erc"], deviated
    assert all(deviated[k] > nominal[k] for k in nominal)  # nobody is immune to the deviation
    no_aw = _iae("two_mass_lq", ["controller.anti_windup=false"])
    assert no_aw > max(nominal.values())  # LQ + I winds up badly without it
