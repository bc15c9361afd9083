"""Saturation-aware funnel control: growth from the excess, error-free return, equality with the
plain FC, and the customer-funnel verdict on a toy plant where the rejected rule hides a failure."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import saturation_old_rule as old
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.controllers import FunnelController, FunnelParams
from funnel_mj.controllers.boundaries import ExponentialBoundary
from funnel_mj.controllers.saturation import (
    SaturationFunnelController,
    SaturationFunnelLaw,
    WideningParams,
    widening_stats,
)
from funnel_mj.errors import FunnelMjError
from funnel_mj.outputs.metrics import compute_metrics
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario

# sim 76 of `funnel-mj sweep manutec_r3_fc_sat --n 200 --seed 1` with the README's --vary lines:
# 14.8 kg off the flange, heavy friction; its currents reach the 9 A limit for ~0.65 s
SATURATING = [
    "plant.friction_scale=[1.1902759461560106, 2.819174316355155, 2.2713941541370017, "
    "0.9434911809465079, 0.9915592575565522, 2.4613654233524347]",
    "plant.payload_mass_kg=14.777066608094977",
    "plant.payload_pos_m=[0.18905983835993218, -0.07056001349983032, 0.13894678613824032]",
    "plant.stiffness_scale=[0.7736829618223061, 0.7432276120399819, 1.4533623579828625, 1, 1, 1]",
]
DT = 1e-3


def _core(mode: str = "mimo", tw: float = 0.05, tg: float = 0.01) -> SaturationFunnelController:
    b = ExponentialBoundary(1.0, 0.1, 0.3)
    return SaturationFunnelController(
        FunnelParams(2.0, mode), WideningParams(tw, tg), b, 2, DT, limit=1.0
    )


def test_no_excess_equals_plain_core_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    sat, plain = _core(), FunnelController(FunnelParams(2.0), ExponentialBoundary(1.0, 0.1, 0.3), 2)
    sat.reset(4)
    plain.reset(4)
    for k in range(200):
        e = rng.uniform(-0.05, 0.05, (4, 2))
        sat.set_command(rng.uniform(-1.0, 1.0, (4, 2)), (k - 1) * DT)  # at or inside the limit
        np.testing.assert_array_equal(sat.step(k * DT, e), plain.step(k * DT, e))
    assert np.all(sat.w == 0.0) and np.all(sat.max_widening == 0.0)


def test_growth_is_the_exact_discretisation_of_the_excess() -> None:
    c = _core(tw=0.05, tg=0.01)
    c.reset(1)
    t = 0.4
    c.set_command(np.array([[3.0, 0.0]]), t - DT)  # excess 2 on channel 1: x = 2
    c.step(t, np.zeros((1, 2)))
    f_prev = float(c.boundary.value(t - DT))
    decay = math.exp(-DT / 0.05)
    # one sample of ẇ = ∂F_des·x/T_g from w = 0, integrated exactly: (1 − e^{−Δt/T_w})·T_w/T_g·∂F·x
    assert c.w[0, 0] == pytest.approx((1 - decay) * (0.05 / 0.01) * f_prev * 2.0, rel=1e-12)


def test_return_does_not_depend_on_the_error() -> None:
    runs = []
    for err in (0.0, 0.9):  # error far inside / close to the widened boundary during the return
        c = _core()
        c.reset(1)
        c.set_command(np.array([[5.0, 0.0]]), 0.5 - DT)
        c.step(0.5, np.zeros((1, 2)))
        w0 = float(c.w[0, 0])
        ws = []
        for k in range(1, 100):
            c.set_command(np.zeros((1, 2)), 0.5 + (k - 1) * DT)  # inside the limit from now on
            c.step(0.5 + k * DT, np.array([[err, 0.0]]))
            ws.append(float(c.w[0, 0]))
        runs.append(np.array(ws))
        # w(t) = w(t0)·e^{−(t−t0)/T_w}, rounding only
        k = np.arange(1, 100)
        np.testing.assert_allclose(ws, w0 * np.exp(-k * DT / 0.05), rtol=1e-12)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_snaps_back_to_the_customer_funnel() -> None:
    c = _core()
    c.reset(1)
    c.set_command(np.array([[5.0, 0.0]]), 1.0 - DT)
    c.step(1.0, np.zeros((1, 2)))
    w0 = float(c.w[0, 0])
    for k in range(1, 2000):
        c.set_command(np.zeros((1, 2)), 1.0 + (k - 1) * DT)
        c.step(1.0 + k * DT, np.zeros((1, 2)))
        if c.w[0, 0] == 0.0:
            break
    f = float(c.boundary.value(1.0 + k * DT))  # ∂F_des when it snaps
    # the stated return time T_w·ln(w0/(1e-3·∂F_des)), to one sample
    assert k * DT == pytest.approx(0.05 * math.log(w0 / (1e-3 * f)), abs=1.5 * DT)
    assert c.signals["boundary"][0, 0] == c.signals["boundary_customer"][0, 0]


def test_siso_widens_only_the_channel_with_an_excess() -> None:
    c = _core("siso")
    c.reset(1)
    c.set_command(np.array([[2.0, 0.5]]), 1.0 - DT)
    c.step(1.0, np.array([[0.1, 0.1]]))
    assert c.w[0, 0] > 0 and c.w[0, 1] == 0.0
    assert c.signals["boundary"][0, 1] == float(c.boundary.value(1.0))


@pytest.mark.parametrize(("tw", "tg"), [(0.0, 0.01), (0.05, 0.0), (-1.0, 0.01), (0.05, np.nan)])
def test_bad_widening_parameters(tw: float, tg: float) -> None:
    with pytest.raises(FunnelMjError, match=r"controller\.saturation\.(recover|growth)_time_s"):
        WideningParams(tw, tg)


# The review's toy plant: ẏ = d + sat(u), |u| ≤ 1, Ψ = 0.1, e = 0 − y, ∂F_des = 0.9e^{−t/0.3} + 0.1


def _toy(rule: str, d: Callable[[float], float], t_end: float) -> dict[str, np.ndarray]:
    b, params = ExponentialBoundary(1.0, 0.1, 0.3), FunnelParams(0.1, "siso")
    if rule == "new":
        c: FunnelController = SaturationFunnelController(
            params, WideningParams(0.05, 0.01), b, 1, DT, limit=1.0
        )
    else:  # the rejected rule, m = 0.5 (tests/saturation_old_rule.py)
        c = old.SaturationFunnelController(params, old.WideningParams(0.5, 0.05), b, 1, DT)
    c.reset(1)
    y, v, rows = 0.0, 0.0, []
    for k in range(round(t_end / DT)):
        t = k * DT
        if isinstance(c, SaturationFunnelController):
            c.set_command(np.array([[v]]), t - DT)
        else:
            c.set_saturation(np.array([[abs(v) > 1.0]]))
        v = float(c.step(t, np.array([[-y]]))[0, 0])
        rows.append((t, abs(y), float(b.value(t)), float(c.signals["boundary"][0, 0])))
        y += DT * (d(t) + min(max(v, -1.0), 1.0))  # explicit Euler of the toy
    a = np.array(rows)
    return {"t": a[:, 0], "e": a[:, 1], "f_des": a[:, 2], "f": a[:, 3]}


def _pulse(t: float) -> float:
    return 3.0 if t < 0.2 else 0.5  # above the limit for 0.2 s, then below it


def _back_inside(r: dict[str, np.ndarray]) -> float:
    out = r["t"][r["e"] >= r["f_des"]]
    return float(out[-1]) if out.size else 0.0


def test_toy_pulse_error_returns_to_the_customer_funnel() -> None:
    r = _toy("new", _pulse, 3.0)
    assert np.any(r["e"] >= r["f_des"])  # the pulse drives the error out of the customer funnel
    # back inside within the time docs/saturation.md states: the saturated input brings the
    # error down at û − d = 0.5 /s from its 0.56 at the end of the pulse, (0.56 − 0.1)/0.5 ≈ 0.9 s
    assert _back_inside(r) < 0.2 + 1.0
    assert r["e"][-1] < 0.1 and r["f"][-1] == r["f_des"][-1]  # inside, funnel returned


def test_toy_pulse_rejected_rule_fails_the_same_test() -> None:
    r = _toy("old", _pulse, 3.0)
    # the mutant stays inside its own widened funnel (0 violations there) while the error is far
    # outside the customer funnel at the end: the widening followed the error and never returned
    assert not np.any(r["e"] >= r["f"])
    assert _back_inside(r) > 2.9 and r["e"][-1] > 1.0


@pytest.mark.parametrize(("rule", "rate"), [("new", 1.0), ("old", 1.9)])
def test_toy_above_the_limit_error_grows_at_d_minus_the_limit(rule: str, rate: float) -> None:
    r = _toy(rule, lambda t: 2.0, 1.0)
    last = r["t"] >= 0.5
    slope = np.polyfit(r["t"][last], r["e"][last], 1)[0]
    # new: the input stays at its limit, ė = d − û = 1.0 /s; the rejected rule caps the funnel term
    # at Ψ(1 − m)/m = 0.1 and never saturates: 1.9 /s (the review's numbers; 2 % tolerance)
    assert slope == pytest.approx(rate, rel=0.02)


def _signals(name: str, sets: list[str]) -> tuple[dict[str, np.ndarray], object]:
    r = simulate(load_scenario(name, sets), progress=False, engine_law="python")
    return r.traces.signals, r


def test_nominal_run_equals_plain_fc_bit_for_bit() -> None:
    a, ra = _signals("manutec_r3_fc_sat", [])
    b, _ = _signals("manutec_r3_fc_mimo", [])
    assert isinstance(ra.setup.law, SaturationFunnelLaw)  # type: ignore[attr-defined]
    assert not a["input/saturated"].any()  # the nominal plant never reaches 9 A
    assert set(a) == set(b) | {"funnel/boundary_customer"}
    for k in b:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    np.testing.assert_array_equal(a["funnel/boundary_customer"], a["funnel/boundary_upper"])


def test_saturating_plant_reports_the_customer_funnel_and_returns() -> None:
    sig, r = _signals("manutec_r3_fc_sat", SATURATING)
    assert sig["input/saturated"].any()
    m = compute_metrics(r).values  # type: ignore[arg-type]
    cf = m["customer_funnel"]
    # the widened funnel is kept, the customer funnel is not: both are reported, separately
    assert m["funnel_violations"] == 0 and cf["violations"] > 0 and cf["worst_ratio"] > 1.0
    assert cf["time_outside_s"] == pytest.approx(cf["violations"] * r.setup.control_dt)  # type: ignore[attr-defined]
    assert m["max_funnel_widening"] > 0 and 0 < m["widened_s"] < 1.5
    assert not compute_metrics(r).bounds["customer_funnel_violations"]["ok"]  # type: ignore[arg-type]
    law = r.setup.law  # type: ignore[attr-defined]
    assert law.core.w[0, 0] == 0.0  # back in the customer funnel at the end of the run
    assert cf["last_outside_s"] < 1.5


@pytest.mark.parametrize("name", ["manutec_r3_ct", "manutec_r3_ppi"])
def test_laws_without_a_funnel_report_null_not_zero(name: str, tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = ["run", name, "--no-record", "--set", "timing.duration_s=0.05", "--out", str(out)]
    res = CliRunner().invoke(main, args)
    s = json.loads((out / "summary.json").read_text())
    assert s["funnel_violations"] is None and s["customer_funnel"] is None
    assert s["metrics"]["funnel_violations"] is None
    rows = [x.split() for x in res.stdout.splitlines() if "funnel_violations" in x]
    assert rows and all(r[-1] == "—" for r in rows)  # shown as not applicable, never as 0


_TIGHT = ["plant.current_limit_a=9.0", "reference.duration_s=0.8", "controller.boundary.f0_deg=3.0"]


@pytest.mark.parametrize(
    "sets",
    [
        [],  # the packaged run: settle phase, nothing widens after t = 0
        ["init.settle_s=0.3"],  # widened at the handover
        ["init.settle_s=0.3", "init.handover=continuous"],
        _TIGHT,  # a fast move that keeps the current at its limit
        ["controller.mode=siso", *_TIGHT],
        ["init.mode=rest", "plant.current_limit_a=6.0", "reference.duration_s=1.0"],
    ],
)
def test_compiled_widening_equals_the_class(sets: list[str]) -> None:
    """The compiled loop's saturation-aware FC gives the class's traces, violations and widening
    statistics bit for bit (the class runs as a Python law with engine law = python)."""
    sc = load_scenario("manutec_r3_fc_sat", ["timing.duration_s=1.2", *sets])
    comp = simulate(sc, progress=False)
    py = simulate(sc, progress=False, engine_law="python")
    assert (comp.engine["law"], py.engine["law"]) == ("compiled", "python")
    for key, arr in py.traces.items():
        np.testing.assert_array_equal(comp.traces[key], arr, err_msg=key)  # same arithmetic
    assert comp.violations.time == py.violations.time
    a, b = widening_stats(comp.setup.law), widening_stats(py.setup.law)
    assert a is not None and b is not None
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    if any("current_limit" in s for s in sets):  # these cases are about the widening: it acted
        assert a["widened_s"][0] > 0.5
