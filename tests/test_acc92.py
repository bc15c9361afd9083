"""ACC benchmark (Wie & Bernstein 1992): model vs transfer function, plant, laws, verdict, sweep."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
import scipy.signal
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.controllers.observer import ObservedFunnelLaw
from funnel_mj.controllers.state_aux import StateAuxOutput, zero_dynamics_polynomial
from funnel_mj.errors import FunnelMjError
from funnel_mj.modelbased.acc92_design import (
    LMI_TOOLBOX_COMPENSATOR,
    closed_loop_poles,
    law_linearisation,
    settling_time,
)
from funnel_mj.outputs.metrics import compute_metrics
from funnel_mj.plants.acc92 import (
    Acc92Params,
    Acc92Plant,
    build_model,
    linear_model,
    transfer_u_to_x2,
)
from funnel_mj.plants.sensors import SensorSpec
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build
from funnel_mj.sweeps.params import noise_rng, parse_vary
from funnel_mj.sweeps.plants import plant_overrides
from funnel_mj.sweeps.rows import run_batch


def _impulse_response(params: Acc92Params, dof: int, t_end: float, dt: float) -> np.ndarray:
    """x2(t) of the MuJoCo model after a unit impulse on dof 0 (= u, mass 1) or 1 (mass 2)."""
    m = build_model(params, timestep=dt)
    d = mujoco.MjData(m)
    d.qvel[dof] = 1.0 / (params.m1 if dof == 0 else params.m2)
    out = []
    for _ in range(round(t_end / dt)):
        out.append(d.qpos[1])
        mujoco.mj_step(m, d)
    return np.array(out)


@pytest.mark.parametrize("k", [0.5, 1.0, 2.0])
def test_model_impulse_response_is_the_transfer_function(k: float) -> None:
    # m1 = m2 = 1: u → x2 = k/(s²(s² + 2k)) = (1/2)/s² − (1/2)/(s² + 2k), so the impulse
    # response is t/2 − sin(ωt)/(2ω), ω = √(2k); at k = 1 that is 1/(s²(s² + 2)).
    dt, t_end = 1e-3, 10.0
    t = np.arange(round(t_end / dt)) * dt
    w = math.sqrt(2 * k)
    x2 = _impulse_response(Acc92Params(k=k), 0, t_end, dt)
    # semi-implicit Euler at 1 ms: phase error O(ω dt) of the sin term, < 1e-3 m over 10 s
    np.testing.assert_allclose(x2, t / 2 - np.sin(w * t) / (2 * w), atol=1e-3)
    # w2 → x2 = (s² + k)/(s²(s² + 2k)): t/2 + sin(ωt)/(2ω)
    x2w = _impulse_response(Acc92Params(k=k), 1, t_end, dt)
    np.testing.assert_allclose(x2w, t / 2 + np.sin(w * t) / (2 * w), atol=1e-3)


def test_nominal_transfer_function_and_unequal_masses_against_scipy() -> None:
    num, den = transfer_u_to_x2(Acc92Params())
    np.testing.assert_array_equal(num, [1.0])
    np.testing.assert_array_equal(den, [1.0, 0.0, 2.0, 0.0, 0.0])  # s²(s² + 2)
    p, dt = Acc92Params(k=1.7, m1=0.6, m2=1.4), 1e-3
    t = np.arange(8000) * dt
    _, y = scipy.signal.impulse(scipy.signal.lti(*transfer_u_to_x2(p)), T=t)
    a, b, _, c = linear_model(p)
    _, y_ss = scipy.signal.impulse(scipy.signal.lti(a, b, c, 0.0), T=t)
    np.testing.assert_allclose(y_ss, y, atol=1e-9)  # the state-space model is the same TF
    # the MuJoCo model: u impulse = v1(0) = 1/m1; 1 ms semi-implicit Euler, < 1e-3 m over 8 s
    np.testing.assert_allclose(_impulse_response(p, 0, 8.0, dt), y, atol=1e-3)


def test_plant_impulse_saturation_and_seeded_sensors() -> None:
    p = Acc92Plant(Acc92Params(m2=2.0), impulse=3.0, input_limit=1.0)
    p.rest_state()
    assert p.truth()["v2"][0] == 1.5  # impulse / m2
    assert p.actuate(np.array([2.5]))[0] and p.applied()[0] == 1.0
    assert not p.actuate(np.array([-0.5]))[0] and p.applied()[0] == -0.5
    noisy = {"x2": SensorSpec(noise_std=0.01)}
    a = Acc92Plant(Acc92Params(), sensors=noisy, rng=np.random.default_rng(3))
    b = Acc92Plant(Acc92Params(), sensors=noisy, rng=np.random.default_rng(3))
    for x in (a, b):
        x.rest_state()
    ma, mb = a.measure(), b.measure()
    assert ma["x2"][0, 0] == mb["x2"][0, 0] != 0.0 and ma["v2"][0, 0] == 1.0


def test_aux_output_conditions_give_stable_zero_dynamics_for_every_k() -> None:
    good = StateAuxOutput((1.7, -1.112, 1.0, 1.38))
    rng = np.random.default_rng(0)
    for _ in range(200):
        k, m2 = rng.uniform(0.01, 100.0), rng.uniform(0.01, 100.0)
        assert np.max(np.roots(zero_dynamics_polynomial(good.k, k, m2)).real) < 0
    # k1*k4 < k2*k3 (all else fine): N(s) has a root with Re > 0 — the check is not vacuous
    bad = (1.0, 0.5, 1.0, 0.2)
    assert np.max(np.roots(zero_dynamics_polynomial(bad, 1.0, 1.0)).real) > 0
    with pytest.raises(FunnelMjError, match=r"k1\*k4 > k2\*k3"):
        StateAuxOutput(bad)
    for kv, key in (((1, 0, 0, 1), r"k\[2\]"), ((0, 0.5, 1, 1), r"k\[0\]"),
                    ((1, -1, 1, 1), r"k\[1\]"), ((1, 0, 1, -1), r"k\[3\]")):  # fmt: skip
        with pytest.raises(FunnelMjError, match=key):
            StateAuxOutput(kv)


def test_published_compensator_transfer_function_and_closed_loop() -> None:
    c = LMI_TOOLBOX_COMPENSATOR
    num, den = scipy.signal.ss2tf(np.array(c["a"]), np.array(c["b"]), np.array(c["c"]), 0.0)
    # G_c(s) as quoted (4 significant digits) in acc92_design and models/acc92/README.md
    np.testing.assert_allclose(num[0][1:], [2.1236, 5.5116, -6.4315, -1.0274], atol=6e-4)
    np.testing.assert_allclose(den, [1, 4.6715, 12.9120, 18.2995, 12.6270], atol=6e-4)
    law = build(load_scenario("acc92_lmi", ["model.timestep_s=0.001"])).law
    for k in (0.5, 1.0, 2.0):
        a, b, _, cc = linear_model(Acc92Params(k=k))
        ac = np.block([[a, b @ np.array(c["c"])], [np.array(c["b"]) @ cc, np.array(c["a"])]])
        want = np.max(np.linalg.eigvals(ac).real)  # continuous loop
        got = np.max(closed_loop_poles(Acc92Params(k=k), law, 0.001).real)
        assert got < 0 and want < 0
        # sampled at 1 ms vs continuous: the hold and the compensator's one-sample lag move the
        # poles by O(dt) (1.1e-3 1/s at k = 1; 2.6e-3 1/s at 10 ms, k = 0.5)
        assert abs(got - want) < 0.01 * abs(want) + 1e-3


def test_settling_time_band() -> None:
    t = np.arange(5.0)
    assert settling_time(t, np.array([1.0, 0.5, 0.05, 0.2, 0.0]), 0.1) == 4.0
    assert settling_time(t, np.zeros(5), 0.1) == 0.0
    assert settling_time(t, np.array([0.0, 0, 0, 0, 0.3]), 0.1) == math.inf


def _cli(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.stdout, res.stderr


@pytest.mark.parametrize(
    "name", ["acc92_fc", "acc92_lq", "acc92_lmi", "acc92_fc_obs", "acc92_lqg", "acc92_bir21"]
)
def test_runs_meet_the_benchmark_specs(name: str, tmp_path: Path) -> None:
    code, out, _ = _cli("run", name, "--out", str(tmp_path / name), "--no-record")
    s = json.loads((tmp_path / name / "summary.json").read_text())
    m = s["metrics"]
    assert code == 0 and "PASSED" in out and s["kind"] == "acc92"
    assert m["settling_time_s"] <= 15.0 and m["peak_abs_input"] <= 1.0 and m["stable"]
    assert set(s["bounds"]) == {"settling_time_s", "peak_abs_input", "stable"}
    # the LQ/LQG/published designs and the observer use a plant model; the funnel laws do not
    model_based = name in ("acc92_lq", "acc92_lmi", "acc92_fc_obs", "acc92_lqg")
    assert s["model_based_controller"] is model_based


def test_a_worse_funnel_misses_the_spec_and_exits_1(tmp_path: Path) -> None:
    # a 4x weaker final gain (psi 0.1): the loop still settles, but too slowly for 15 s
    code, out, _ = _cli("run", "acc92_fc", "--set", "controller.psi=0.1", "--out",
                        str(tmp_path / "r"), "--no-record")  # fmt: skip
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert code == 1 and "FAIL" in out and not s["bounds"]["settling_time_s"]["ok"]


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("plant.k", "0", "plant.k = 0"),
        ("plant.k", "nan", "plant.k = nan"),
        ("plant.m1", "-1", "plant.m1 = -1"),
        ("plant.m2", "0.0", "plant.m2 = 0.0"),
        ("plant.impulse", "inf", "plant.impulse = inf"),
        ("controller.aux.k", "[1.0, 0.5, 1.0, 0.2]", "k1*k4 > k2*k3"),
    ],
)
def test_bad_input_one_line_exit_2(key: str, value: str, words: str, tmp_path: Path) -> None:
    out = tmp_path / "run"
    code, _, err = _cli("run", "acc92_fc", "--set", f"{key}={value}", "--out", str(out))
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("name", ["acc92_fc", "acc92_fc_obs"])
def test_sweep_rows_equal_single_runs(name: str) -> None:
    sc = load_scenario(name, ["timing.duration_s=20", "sensors.x2.noise_std=1e-3"])
    vary = parse_vary(["k=uniform(0.5,2)", "m2=uniform(0.8,1.2)"], sc)
    table = run_batch(sc, vary, 7, [0, 1, 2])
    for i in range(3):
        single = load_scenario(
            name,
            [
                "timing.duration_s=20",
                "sensors.x2.noise_std=1e-3",
                *plant_overrides(sc, table, i),
            ],
        )
        v = compute_metrics(simulate(single, setup=build(single, noise_rng(7, i)))).values
        for key in ("settling_time_s", "peak_abs_input", "max_pole_real_1_s"):
            assert table[key][i] == v[key], key  # bit for bit: same steps, same noise
        # running sum vs NumPy's pairwise sum: round-off only
        assert abs(table["control_effort"][i] - v["control_effort"]) <= 1e-12 * v["control_effort"]


def test_sweep_cli_writes_rows_with_k_settling_peak_and_verdict(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    code, text, _ = _cli("sweep", "acc92_lmi", "--n", "6", "--vary", "k=uniform(0.5,2)",
                         "--out", str(out), "--no-progress")  # fmt: skip
    from funnel_mj.outputs.columnar import read_sweep_table

    table, _ = read_sweep_table(out / "sweep.parquet")
    # exit 1: some of these plants miss a spec (0 only when every plant holds every bound)
    assert code == (0 if np.all(table["passed"]) else 1) and not np.all(table["passed"])
    assert len(table["k"]) == 6 and "P(miss)" in text
    assert np.all((table["k"] >= 0.5) & (table["k"] <= 2.0))
    ok = table["ok_settling_time_s"] & table["ok_peak_abs_input"] & table["ok_stable"]
    np.testing.assert_array_equal(table["passed"], ok)
    np.testing.assert_array_equal(table["ok_settling_time_s"], table["settling_time_s"] <= 15.0)
    s = json.loads((out / "summary.json").read_text())
    b = s["bounds"]["settling_time_s"]
    assert b["p_miss"] == 1 - b["ok"] / 6 and b["p_miss_95ci"][0] <= b["p_miss"]


def test_observer_estimate_converges_on_the_nominal_plant() -> None:
    sc = load_scenario("acc92_fc_obs", ["model.timestep_s=0.01"])
    s = build(sc)
    law = s.law
    assert isinstance(law, ObservedFunnelLaw)
    obs, plant = law.observer, s.plant
    obs.reset(1)
    plant.rest_state()
    for _ in range(3000):  # 30 s open loop (u = 0) after the impulse
        x_hat = obs.correct(plant.measure())
        obs.predict(np.zeros((1, 1)))
        mujoco.mj_step(plant.model, plant.data)
    err = np.array([x_hat[k][0, 0] for k in ("x1", "x2", "v1", "v2")]) - plant.state()
    # the error starts at |v2| = 1 (x̂ = 0) and decays with the observer's poles; what remains is
    # the ZOH model vs MuJoCo's semi-implicit Euler, relative to the drifting state (x ≈ 15 m
    # at 30 s with u = 0): < 1e-3 of |x| (measured 2.6e-4)
    assert np.max(np.abs(err)) < 1e-3 * np.linalg.norm(plant.state())


def test_observed_laws_read_x2_only() -> None:
    for name in ("acc92_fc_obs", "acc92_lqg"):
        law = build(load_scenario(name)).law
        ref = {"x2": np.zeros((1, 1))}
        x2 = np.array([[0.3]])
        law.reset(1)
        u_clean = law.step(0.0, {"x2": x2, "x1": np.zeros((1, 1)), "v1": np.zeros((1, 1)),
                                 "v2": np.zeros((1, 1))}, ref)  # fmt: skip
        law.reset(1)
        junk = {k: np.full((1, 1), np.nan) for k in ("x1", "v1", "v2")}
        u_junk = law.step(0.0, {"x2": x2} | junk, ref)
        assert u_clean[0, 0] != 0.0 and u_junk[0, 0] == u_clean[0, 0], name


@pytest.mark.parametrize(("k", "stable"), [(0.5, False), (1.0, True), (2.0, False)])
def test_stability_verdict_agrees_with_the_simulation(k: float, stable: bool) -> None:
    # the observer of the nominal plant costs the funnel law its robustness (stable 0.62..1.58)
    sc = load_scenario("acc92_fc_obs", [f"plant.k={k}", "timing.duration_s=60"])
    res = simulate(sc)
    m = compute_metrics(res).values
    x2 = np.abs(res.traces["acc92/x2"][:, 0])
    late, early = x2[-1000:].max(), x2[-2000:-1000].max()  # the last 10 s vs the 10 s before
    assert m["stable"] is stable
    assert bool(late < early) == stable  # the unstable loop's oscillation grows (or saturates)


def test_lqg_with_the_lq_weight_misses_the_settling_time_exit_1(tmp_path: Path) -> None:
    # acc92_lqg's r = 0.1 meets the spec; acc92_lq's r = 2 on the same observer settles too late
    args = ("--set", "controller.r=2.0", "--out", str(tmp_path / "r"), "--no-record")
    code, _, _ = _cli("run", "acc92_lqg", *args)
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert code == 1 and not s["bounds"]["settling_time_s"]["ok"] and s["bounds"]["stable"]["ok"]


def test_report_draws_the_acc92_runs(tmp_path: Path) -> None:
    from PIL import Image

    from funnel_mj.outputs.report import LAYOUT_KEY, write_report

    dirs = []
    for name in ("acc92_fc", "acc92_lmi"):
        dirs.append(tmp_path / name)
        assert _cli("run", name, "--out", str(dirs[-1]), "--no-record")[0] == 0
    (png,) = write_report(dirs, tmp_path / "report")
    with Image.open(png) as im:
        layout = json.loads(im.info[LAYOUT_KEY])
    assert png.name.startswith("acc92__") and layout["panels"] == 2 and len(layout["runs"]) == 2


def test_accelerometer_is_mujocos_acceleration_of_mass_2() -> None:
    p = Acc92Plant(Acc92Params(k=1.7, m2=0.8))
    p.rest_state()
    p.data.qpos[:] = [0.3, -0.2]
    p.actuate(np.array([0.7]))
    mujoco.mj_forward(p.model, p.data)
    # the spring alone acts on mass 2: k (x1 - x2)/m2 = 1.7 * 0.5/0.8 (round-off only)
    assert abs(p.truth()["a2"][0] - p.data.qacc[1]) < 1e-12
    assert abs(p.data.qacc[1] - 1.7 * 0.5 / 0.8) < 1e-12


def test_bir21_linearisation_is_the_law_near_the_origin() -> None:
    # at t -> inf (psi = psi_inf) and tiny errors every alpha is 1 + O(|e|^2): the law's u must
    # equal the linearisation's C f + D x (f: the DT1 filter state) to that order
    sc = load_scenario("acc92_bir21")
    s = build(sc)
    law, p = s.law, Acc92Params()
    _, _, c_k, d_k = law_linearisation(law, p)
    x = np.array([2e-6, -1e-6, 3e-6, 1e-6])
    a2 = p.k * (x[0] - x[1]) / p.m2
    meas = {k: np.array([[v]]) for k, v in zip(("x1", "x2", "v1", "v2", "a2"),
                                                 (*x, a2), strict=True)}  # fmt: skip
    ref = {k: np.zeros((1, 1)) for k in ("x2", "v2", "a2")}
    law.reset(1)
    law.step(1e4, meas, ref)  # first sample: the filter starts at a2
    f = np.array([a2])
    u = law.step(1e4 + s.control_dt, meas, ref)[0, 0]
    want = float((c_k @ f + d_k @ x)[0])
    # alpha(s) - 1 = O(s) with s = |e_k|^2 <= (T^3 |x| / psi_inf)^2 ~ 1e-8 here
    assert abs(u - want) < 1e-7 * abs(want)


def test_bir21_intermediate_exits_reach_summary_table_and_sweep_rows(tmp_path: Path) -> None:
    """k = 0.7: ‖e_k‖ ≥ 1 for k ≥ 2 at 3808 samples (e_2 3470, e_3 3679, e_4 3808: 10,957
    sample-variable pairs); the first jerk sample, a DT1 placeholder, is flagged."""
    out = tmp_path / "run"
    code, text, _ = _cli("run", "acc92_bir21", "--set", "plant.k=0.7", "--no-record", "--out",
                         str(out))  # fmt: skip
    assert code == 1  # off-nominal: fails its bounds
    s = json.loads((out / "summary.json").read_text())
    exits = s["intermediate_exits"]
    assert exits == {"e2": 3470, "e3": 3679, "e4": 3808, "any": 3808}  # counts: exact
    assert exits["e2"] + exits["e3"] + exits["e4"] == 10957
    assert s["metrics"]["intermediate_exits"] == 3808
    assert re.search(r"intermediate_exits\s+samples\s+3808", text)
    assert re.search(r"of which \|\|e_3\|\| >= 1\s+samples\s+3679", text)
    assert s["derivative_estimate"]["placeholder_t_s"] == [0.0]
    assert any("placeholder 0" in w for w in s["warnings"])
    sc = load_scenario("acc92_bir21", ["timing.duration_s=20"])
    table = run_batch(sc, parse_vary(["k=uniform(0.65,0.75)"], sc), 3, [0, 1])
    for i in range(2):
        single = load_scenario(
            "acc92_bir21", ["timing.duration_s=20", *plant_overrides(sc, table, i)]
        )
        v = compute_metrics(simulate(single)).values
        for key in ("intermediate_exits", "intermediate_exits_e2", "intermediate_exits_e4"):
            assert table[key][i] == v[key], key  # the row's count is the single run's
    assert min(table["intermediate_exits"]) > 0  # off-nominal: the column is live


BYO = Path(__file__).resolve().parent / "byo_laws.py"


def test_a_law_without_a_linearisation_gets_an_unknown_stability_verdict_not_a_crash() -> None:
    """A user's own law on the acc92 plant: the benchmark cannot linearise it, so its run
    reports ``stable`` as unknown (None, with the reason) and the ``stable`` bound as failed
    (no evidence of stability is no pass); the run itself completes."""
    g = "params={g=[0.5, 2.0, 1.0, 2.0, 0.3]}"
    law = f'controller={{kind="python", entry="{BYO}:Acc92Feedback", {g}}}'
    sc = load_scenario("acc92_lq", [law, "timing.duration_s=2.0"])
    assert sc.bounds.stable is True
    m = compute_metrics(simulate(sc, progress=False))
    assert m.values["stable"] is None and m.values["max_pole_real_1_s"] is None
    assert "no local linearisation for Acc92Feedback" in m.values["stable_unknown"]
    assert m.bounds["stable"] == {"value": None, "limit": 0.0, "ok": False}
    assert math.isfinite(m.values["control_effort"])  # the other verdict numbers are there
