"""BIR21 funnel control for relative degree r: error variables, law, guard, scenario, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from funnel_mj.controllers.boundaries import ExponentialBoundary
from funnel_mj.controllers.reldeg import RelDegFunnelLaw, RelDegParams, alpha, error_variables
from funnel_mj.errors import FunnelMjError
from funnel_mj.outputs.metrics import compute_metrics
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario


def test_error_variables_are_the_source_recursion_for_r2(rng: np.random.Generator) -> None:
    # MassOnCarZoH.m: e1 = phi*e; e2 = phi*de + Gain(norm(e1)^2)*e1, Gain(s) = 1/(1-s)
    e, de = 0.005 * rng.standard_normal((4, 3)), 0.01 * rng.standard_normal((4, 3))
    phi = np.full((4, 1), 20.0)
    es, norms, alphas = error_variables(phi, [e, de], mimo=True)
    e1 = 20.0 * e
    n1 = np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = 20.0 * de + e1 / (1.0 - n1**2)
    assert_allclose(es[0], e1, rtol=1e-15)  # same arithmetic: round-off only
    assert_allclose(es[1], e2, rtol=1e-14)
    assert_allclose(norms[1], np.linalg.norm(e2, axis=1, keepdims=True), rtol=1e-14)
    assert_allclose(alphas[1], 1.0 / (1.0 - norms[1] ** 2), rtol=1e-14)


def test_time_unit_weights_the_kth_derivative_by_t_to_the_k() -> None:
    e, de = np.array([[0.002]]), np.array([[0.3]])
    phi = np.array([[100.0]])
    es, _, _ = error_variables(phi, [e, de], mimo=False, time_unit=0.01)
    a1 = 1.0 / (1.0 - 0.2**2)
    assert_allclose(es[1], [[100.0 * 0.01 * 0.3 + a1 * 0.2]], rtol=1e-14)


def test_alpha_is_a_bijection_onto_one_to_inf_and_the_guard_caps_it() -> None:
    s = np.array([0.0, 0.5, 0.99])
    assert_allclose(alpha(s), [1.0, 2.0, 100.0], rtol=1e-12)
    assert_allclose(alpha(np.array([5.0]), floor=1e-3), [1000.0], rtol=1e-9)  # clipped at 1-1e-3


def _law(mode: str = "mimo", r: int = 2) -> RelDegFunnelLaw:
    b = ExponentialBoundary(0.02, 0.01, 0.3)
    p = RelDegParams(r, mode, gain_a=5.0, time_unit_s=0.01)  # type: ignore[arg-type]
    return RelDegFunnelLaw(p, b, 2, 1e-3)


def test_law_pushes_against_the_error_and_logs_violations() -> None:
    law = _law()
    law.reset(2)
    meas = {"pos": np.array([[0.001, 0.0], [0.0, -0.03]]), "vel": np.zeros((2, 2))}
    ref = {"pos": np.zeros((2, 2)), "vel": np.zeros((2, 2))}
    u = law.step(0.0, meas, ref)
    assert u[0, 0] < 0 and u[0, 1] == 0  # y above the reference → negative input (positive HF gain)
    assert u[1, 1] > 0
    assert len(law.violations) == 1 and law.violations.sim == [1]  # 0.03 > ψ(0) = 0.02
    assert_allclose(law.signals["error"], [[-0.001, 0.0], [0.0, 0.03]], rtol=1e-12)  # ref − y


def test_batch_of_three_equals_three_single_runs(rng: np.random.Generator) -> None:
    meas = {"pos": 0.003 * rng.standard_normal((3, 2)), "vel": 0.1 * rng.standard_normal((3, 2))}
    ref = {"pos": np.zeros((3, 2)), "vel": np.zeros((3, 2))}
    for mode in ("mimo", "siso"):
        law = _law(mode)
        law.reset(3)
        batch = law.step(0.1, meas, ref)
        for i in range(3):
            one = _law(mode)
            one.reset(1)
            row = {k: v[i : i + 1] for k, v in meas.items()}
            single = one.step(0.1, row, {k: v[i : i + 1] for k, v in ref.items()})
            assert np.array_equal(batch[i : i + 1], single)  # same arithmetic, bit for bit


def test_relative_degree_above_the_plants_is_rejected() -> None:
    with pytest.raises(FunnelMjError, match=r"relative_degree = 3: larger than the plant"):
        _law(r=3)
    with pytest.raises(FunnelMjError, match=r"relative_degree = 0: allowed values are integers"):
        RelDegParams(0)


def _run(name: str, *sets: str) -> dict[str, object]:
    return compute_metrics(simulate(load_scenario(name, list(sets)), progress=False)).values


def test_scenario_holds_the_paper_bounds_mimo_and_per_joint() -> None:
    # the acceptance bound: max motor-side error <= 0.5°, no funnel violation (measured 0.18°)
    for mode in ("mimo", "siso"):
        v = _run("manutec_r3_fc_reldeg2", f'controller.mode="{mode}"')
        assert max(v["max_abs_error_motor_deg"]) <= 0.5, mode  # type: ignore[call-overload]
        assert v["funnel_violations"] == 0, mode


@pytest.mark.parametrize(
    "broken",
    [["controller.gain_a=3.0"], ["controller.time_unit_s=1.0", "init.mode=rest"]],
)
def test_scenario_fails_with_a_too_small_gain_or_the_unscaled_time(broken: list[str]) -> None:
    # gain 3 A: 1.42° and 524 violations; T = 1 s (from rest; its settle phase already leaves
    # ‖e_2‖ ≥ 1): saturated all the time, 0.53°
    v = _run("manutec_r3_fc_reldeg2", *broken)
    assert max(v["max_abs_error_motor_deg"]) > 0.5  # type: ignore[call-overload]


def _servo_law(**kw: object) -> RelDegFunnelLaw:
    b = ExponentialBoundary(2.0, 0.2, 1.0)
    p = RelDegParams(2, "siso", gain_a=1.0, time_unit_s=0.05)
    return RelDegFunnelLaw(p, b, 1, 1e-3, signals=("omega_a",), **kw)  # type: ignore[arg-type]


def test_unmeasured_derivative_needs_the_filter_and_the_filter_tracks_a_ramp() -> None:
    with pytest.raises(FunnelMjError, match=r"needs 1 measured derivatives.*derivative_tc_s"):
        _servo_law()
    law = _servo_law(derivative_tc_s=0.01)
    law.reset(1)
    ref = {"omega_a": np.zeros((1, 1))}
    for k in range(200):  # y = 3·t: the DT1 estimate converges to 3 (lag e^{-t/T}: 2e-9 at 0.2 s)
        t = k * 1e-3
        law.step(t, {"omega_a": np.array([[3.0 * t]])}, ref)
    t, y = 0.2, 0.6
    law.step(t, {"omega_a": np.array([[y]])}, ref)
    psi = float(law.signals["boundary"][0, 0])
    e1 = y / psi
    e2 = 0.05 * 3.0 / psi + e1 / (1 - e1**2)  # φ·T·ė + α(e1²)·e1 with ė ≈ 3
    assert_allclose(law.signals["e_norms"][0], [e1, e2], rtol=1e-7)  # transient e^{-20} left


def test_funnel_restarts_at_the_reference_steps_around_the_error() -> None:
    law = _servo_law(derivative_tc_s=0.01, restart_times=[0.5], f0_factor=2.0)
    law.reset(1)
    meas, ref = {"omega_a": np.zeros((1, 1))}, {"omega_a": np.array([[1.0]])}
    law.step(0.0, meas, ref)
    assert_allclose(law.signals["boundary"], [[2.0 * 1.0 + 0.2]], rtol=1e-12)
    law.step(0.4, meas, ref)
    assert float(law.signals["boundary"][0, 0]) < 2.2  # shrinking from its start
    law.step(0.5, meas, {"omega_a": np.array([[-3.0]])})  # step at 0.5 s: ψ = 2·3 + 0.2
    assert_allclose(law.signals["boundary"], [[6.2]], rtol=1e-12)


def test_recursion_for_r3_weights_each_derivative_and_chains_the_alphas() -> None:
    # e1 = φe, e2 = φTė + α(e1²)e1, e3 = φT²ë + α(e2²)e2 (scalar, SISO)
    phi, T = 50.0, 0.1
    e, de, dde = 0.004, 0.02, 0.3
    es, _, _ = error_variables(
        np.array([[phi]]), [np.array([[x]]) for x in (e, de, dde)], mimo=False, time_unit=T
    )
    e1 = phi * e
    e2 = phi * T * de + e1 / (1 - e1**2)
    e3 = phi * T**2 * dde + e2 / (1 - e2**2)
    assert_allclose([x[0, 0] for x in es], [e1, e2, e3], rtol=1e-14)  # round-off only


def test_jerk_channel_enters_e4_with_weight_t_cubed() -> None:
    """r = 4 on acc92's signals (x2, v2, a2 measured; the jerk a DT1 estimate of a2): a nonzero
    jerk at the second sample, checked against the recursion written out by hand."""
    T, dt, tc, k_u, psi = 1.25, 0.01, 0.05, 0.3, 2.0
    law = RelDegFunnelLaw(
        RelDegParams(4, "mimo", gain_a=k_u, time_unit_s=T), ExponentialBoundary(psi, psi, 1.0),
        1, dt, plant_relative_degree=4, signals=("x2", "v2", "a2"), derivative_tc_s=tc,
    )  # fmt: skip
    ref = {k: np.zeros((1, 1)) for k in ("x2", "v2", "a2")}
    x2, v2, a2_0, a2_1 = 0.2, 0.1, 0.1, 0.11

    def meas(a2: float) -> dict[str, np.ndarray]:
        return {"x2": np.array([[x2]]), "v2": np.array([[v2]]), "a2": np.array([[a2]])}

    law.step(0.0, meas(a2_0), ref)  # the DT1 starts at a2_0 (its estimate there is 0)
    u = float(law.step(dt, meas(a2_1), ref)[0, 0])
    jerk = (a2_1 - a2_0) * (1.0 - np.exp(-dt / tc)) / dt  # DT1 from rest at a2_0: ≈ 0.18 m/s³
    phi = 1.0 / psi

    def a(s: float) -> float:
        return 1.0 / (1.0 - s)

    e1 = phi * x2
    e2 = phi * T * v2 + a(e1**2) * e1
    e3 = phi * T**2 * a2_1 + a(e2**2) * e2
    e4 = phi * T**3 * jerk + a(e3**2) * e3  # the jerk's term is ≈ 40 % of e4 here
    assert abs(e4) < 1.0 and phi * T**3 * jerk > 0.3 * e4
    assert_allclose(u, -k_u * a(e4**2) * e4, rtol=1e-12)  # same arithmetic: round-off only


COMPILED_CASES = {  # the packaged laws, and what makes their arithmetic take other branches
    "bir21 mimo": ("manutec_r3_fc_reldeg2", []),
    "bir21 mimo, gain too small: violations and exits": (
        "manutec_r3_fc_reldeg2", ["controller.gain_a=2.0"],
    ),
    "bir21 siso r=1 from rest, noisy": (
        "manutec_r3_fc_reldeg2",
        ['controller.mode="siso"', "controller.relative_degree=1", "controller.gain_a=0.5",
         'init.mode="rest"', "sensors.pos.noise_std=1e-4", "sensors.vel.noise_std=1e-2"],
    ),
    "sampled siso": ("manutec_r3_fc_sampled", []),
    "sampled mimo, noisy": (
        "manutec_r3_fc_sampled",
        ['controller.mode="mimo"', "sensors.pos.noise_std=1e-4", "sensors.vel.noise_std=1e-2"],
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", list(COMPILED_CASES))
def test_compiled_family_law_equals_its_class(case: str) -> None:
    name, sets = COMPILED_CASES[case]
    runs = {}
    for engine_law in ("compiled", "python"):
        sc = load_scenario(name, [*sets, "timing.duration_s=1.0"])
        runs[engine_law] = simulate(sc, engine_law=engine_law, progress=False)
    c, p = runs["compiled"], runs["python"]
    assert c.engine["law"] == "compiled" and p.engine["law"] == "python"
    assert list(c.traces.signals) == list(p.traces.signals)
    for k in p.traces.signals:  # bit for bit: numpy's operations, in numpy's order
        assert c.traces.signals[k].tobytes() == p.traces.signals[k].tobytes(), k
    lc, lp = c.setup.law, p.setup.law  # the law as its class leaves it after the run
    assert lc.violations == lp.violations
    assert lc.intermediate_exits.tolist() == lp.intermediate_exits.tolist()
    assert [n.tobytes() for n in lc.initial_norms] == [n.tobytes() for n in lp.initial_norms]
    assert lc._psi_now.tobytes() == lp._psi_now.tobytes() and lc._t0 == lp._t0
    if "violations" in case:  # the case exercises the log it claims to
        assert len(lp.violations) > 0 and int(lp.intermediate_exits[0]) > 0
