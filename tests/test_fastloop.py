"""The one engine gives the reference loop's traces, violations, start report, metrics bit for bit.

The oracle is ``tests/reference_loop.py``: the closed loop written out step by step in Python.
Every run is checked twice: with the law's compiled kernel where it has one
(``engine_law="auto"``) and with its Python class called from the compiled loop once per control
sample (``engine_law="python"``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from reference_loop import reference_run

from funnel_mj import FunnelMjError
from funnel_mj.engine import run as fl
from funnel_mj.engine.traces import Traces
from funnel_mj.outputs.metrics import RunResult, compute_metrics
from funnel_mj.runner.simulation import EngineLaw, SimulationError, simulate
from funnel_mj.scenario import Scenario, load_raw, load_scenario, packaged_scenarios, validate
from funnel_mj.scenario.factory import build

SHORT = "timing.duration_s=0.3"
START = "[-30.0, 80.0, 65.0, -20.0, -90.0, 10.0]"
END = "[50.0, -15.0, -55.0, -75.0, 100.0, -70.0]"
PTP = (
    f'reference={{kind="ptp", start_deg={START}, end_deg={END}, speed_max_rad_s=3.0, '
    "acc_max_rad_s2=30.0, start_time_s=0.05}"
)
K_P = np.eye(6) + 0.05 * (np.ones((6, 6)) - np.eye(6))  # not diagonal: exercises the sum order
PID = 'kind="pid", kp=2000.0, ki=20000.0, kd=40.0'  # the README's hand-picked motor-side PID
SHRUNK = [  # a funnel far narrower than the error: violated from ~0.1 s on (e(0) = 0 inside)
    "controller.boundary.mu_deg=0.002",
    "controller.boundary.delta_deg=0.004",
    "controller.boundary.tau_delta_s=0.02",
]

CASES: dict[str, tuple[str, list[str]]] = {
    "arm_mimo": ("manutec_r3_fc_mimo", [SHORT]),
    "arm_erc_disturbed_encoder": (
        "manutec_r3_erc_siso",
        [
            SHORT,
            "sensors.velocity='encoder_difference'",
            "sensors.encoder_counts_per_rev=4096",
            'disturbance=[{kind="dropout", t_s=0.05, duration_s=0.01},'
            '{kind="impulse", t_s=0.08, duration_s=0.005, force_n=[0.0, 30.0, -50.0]},'
            '{kind="payload", t_s=0.1, mass_kg=3.0, offset_m=[0.05, 0.0, 0.1]}]',
        ],
    ),
    "arm_siso": ("manutec_r3_fc_siso", [SHORT]),
    "two_mass_noise": ("two_mass_fc", ["timing.duration_s=0.5"]),
    "arm_every_3": ("manutec_r3_fc_mimo", [SHORT, "timing.control_every=3"]),
    "arm_mimo_violated": ("manutec_r3_fc_mimo", [SHORT, *SHRUNK]),
    "arm_siso_ptp_quantised_saturated": (
        "manutec_r3_fc_siso",
        [
            SHORT,
            PTP,
            "sensors.pos.quantum=1e-4",
            "sensors.vel.noise_std=1e-3",
            "controller.anti_windup=true",
            "plant.current_limit_a=1.5",
            "init.mode=rest",  # 1.5 A cannot hold the arm in a settle phase
            "controller.psi=[10.0, 9.0, 8.0, 7.0, 6.0, 5.0]",
        ],
    ),
    "arm_full_kp_every_2": (
        "manutec_r3_fc_mimo",
        [
            SHORT,
            f"controller.aux.k_p={K_P.tolist()}",
            "sensors.pos.noise_std=1e-5",
            "timing.control_every=2",
        ],
    ),
    "two_mass_explicit_gr2": (
        "two_mass_fc",
        [
            "timing.duration_s=0.6",
            "plant.implicit_friction=false",
            "plant.gr=2.0",
            "controller.active_damping=0.0",
            "plant.torque_limit_nm=5.0",
            "controller.anti_windup=true",
            "sensors.twist.quantum=1e-4",
            "timing.control_every=2",
            "controller.mode=mimo",
            "plant.load_torque=[[0.2, 2.0], [0.4, -1.0]]",
        ],
    ),
    "arm_ppi": ("manutec_r3_ppi", [SHORT]),
    "arm_ppi_msl_ptp": ("msl_fullrobot_ppi", [SHORT]),
    "arm_ppi_saturated_aw_noise_every_3": (
        "manutec_r3_ppi",
        [
            SHORT,
            "plant.current_limit_a=2.0",
            "init.mode=rest",
            "controller.anti_windup=true",
            "sensors.pos.noise_std=1e-5",
            "sensors.vel.quantum=1e-3",
            "timing.control_every=3",
        ],
    ),
    "arm_pid": ("manutec_r3_ppi", [SHORT, f"controller={{{PID}}}"]),
    "arm_pid_no_kd_bias_ptp": (  # kd = 0: no derivative term; ki = 0 axes hold u0 as a bias
        "manutec_r3_ppi",
        [
            SHORT,
            PTP,
            'controller={kind="pid", kp=[2000.0, 1500.0, 1000.0, 300.0, 300.0, 100.0], '
            "ki=[0.0, 20000.0, 0.0, 3000.0, 3000.0, 1000.0]}",
        ],
    ),
    "arm_pid_saturated_aw_noise_every_3": (
        "manutec_r3_ppi",
        [
            SHORT,
            f"controller={{{PID}, anti_windup=true}}",
            "plant.current_limit_a=2.0",
            "init.mode=rest",
            "sensors.pos.noise_std=1e-5",
            "sensors.vel.quantum=1e-3",
            "timing.control_every=3",
        ],
    ),
    "two_mass_lq": ("two_mass_lq", ["timing.duration_s=1.0"]),
    "two_mass_lq_saturated_aw_explicit_noise_every_3": (
        "two_mass_lq",
        [
            "timing.duration_s=1.2",
            "controller.anti_windup=true",
            "plant.torque_limit_nm=3.0",
            "plant.implicit_friction=false",
            "sensors.omega_m.noise_std=0.01",
            "timing.control_every=3",
        ],
    ),
    "arm_erc": ("manutec_r3_erc_siso", [SHORT]),
    "arm_erc_violated_noise": (
        "manutec_r3_erc_siso",
        [SHORT, "controller.mu_deg=0.01", "sensors.vel.noise_std=1e-3", "controller.psi_d_max=3.0"],
    ),
    "arm_erc_saturated_aw_every_2": (
        "manutec_r3_erc_siso",
        [
            SHORT,
            "init.mode=rest",
            "controller.t_exp_s=0.05",
            "plant.current_limit_a=3.0",
            "controller.anti_windup=true",
            "timing.control_every=2",
        ],
    ),
    # the slide through its 15 N pulse (from 0.5 s) over the 10 N limit: F_d and the widening
    "slide_sat_saturated_pulse": ("slide_fc_sat", ["timing.duration_s=1.0"]),
    "slide_fc_noise_saturated": (
        "slide_fc",
        ["timing.duration_s=1.0", "sensors.pos.noise_std=1e-4"],
    ),
    "two_mass_erc_restart_damping": ("two_mass_erc", ["timing.duration_s=2.5"]),
    "two_mass_erc_violated_saturated_explicit_every_2": (
        "two_mass_erc",
        [
            "timing.duration_s=1.0",
            "controller.mu_rad_s=0.05",
            "sensors.omega_a.noise_std=0.01",
            "plant.implicit_friction=false",
            "timing.control_every=2",
            "plant.torque_limit_nm=4.0",
        ],
    ),
}


# every packaged scenario, short: 0.15 s of the run and the scenario's own settle phase (0.5 s)
PACKAGED = sorted(packaged_scenarios())


def _engine(sc: Scenario, engine_law: EngineLaw, **kw: Any) -> RunResult:
    return simulate(sc, engine_law=engine_law, progress=False, **kw)


def _oracle(sc: Scenario, setup: Any = None) -> RunResult:
    s = setup if setup is not None else build(sc)
    tr, violations, start = reference_run(sc, s)
    return RunResult(sc, s, tr, violations, 0.0, start)


def _assert_same(a: RunResult, b: RunResult, metrics: bool = True) -> None:
    """``b`` (the engine) equals ``a`` (the oracle) bit for bit (``metrics``: and its metrics)."""
    ta, tb = a.traces, b.traces
    assert list(ta.signals) == list(tb.signals)
    assert ta.channels == tb.channels
    for name, arr in ta.items():
        # bit-identical: same arithmetic in the same order (fastloop module docstring)
        np.testing.assert_array_equal(tb[name], arr, err_msg=name)
    for attr in ("time", "step", "frame_time", "body_pos", "body_quat"):
        np.testing.assert_array_equal(getattr(tb, attr), getattr(ta, attr), err_msg=attr)
    assert a.violations == b.violations
    assert a.start == b.start  # the settle report: errors, peak input, violations (exact)
    if not metrics:
        return
    ma, mb = compute_metrics(a), compute_metrics(b)
    timing = {"wall_time_s", "real_time_factor"}
    assert {k: v for k, v in ma.values.items() if k not in timing} == {
        k: v for k, v in mb.values.items() if k not in timing
    }
    assert ma.bounds == mb.bounds


def _check_both(sc: Scenario) -> tuple[RunResult, RunResult, RunResult]:
    """Oracle, compiled-law engine run, Python-law engine run; asserts both equal the oracle."""
    ref, comp, py = _oracle(sc), _engine(sc, "auto"), _engine(sc, "python")
    _assert_same(ref, comp)
    _assert_same(ref, py)
    assert py.engine["law"] == "python"
    return ref, comp, py


@pytest.mark.parametrize("name", PACKAGED)
def test_every_packaged_scenario_equals_the_reference_loop(name: str) -> None:
    sc = load_scenario(name, ["timing.duration_s=0.15"])
    _, comp, _ = _check_both(sc)
    s = build(sc)
    assert comp.engine["law"] == ("compiled" if fl.why_python(s) is None else "python")
    if sc.init.mode == "settle":
        assert comp.start["settle"]["peak_input"]  # the settle phase ran and was reported


def test_the_compiled_laws_stay_compiled() -> None:
    """The laws with a kernel run compiled in their packaged scenarios (no silent Python law)."""
    compiled = {n for n in PACKAGED if fl.why_python(build(load_scenario(n, [SHORT]))) is None}
    assert {
        "manutec_r3_fc_mimo", "manutec_r3_fc_siso", "manutec_r3_erc_siso", "manutec_r3_ppi",
        "two_mass_fc", "two_mass_erc", "two_mass_lq", "msl_fullrobot_ppi",
        "manutec_r3_fc_reldeg2", "manutec_r3_fc_sampled", "manutec_r3_fc_sat", "manutec_r3_ct",
        "slide_fc", "slide_fc_sat", "acc92_lq", "acc92_lmi", "acc92_lqg", "acc92_fc",
        "acc92_fc_obs", "acc92_bir21",
    } <= compiled  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_engine_equals_reference_loop(case: str) -> None:
    name, over = CASES[case]
    sc = load_scenario(name, over)
    assert fl.why_python(build(sc)) is None  # each case exercises a compiled kernel
    ref, comp, _ = _check_both(sc)
    assert comp.engine == {"law": "compiled"}
    if "saturated" in case or "gr2" in case:
        assert np.nansum(ref.traces["input/saturated"]) > 0  # the limit was exercised


BYO = Path(__file__).resolve().parent / "byo_laws.py"
# noise on x2 and on the accelerometer a2, a quantised v1: the draws of all five sensors in order
ACC92_SENSORS = [
    "sensors.x2.noise_std=1e-3", "sensors.a2.noise_std=1e-2", "sensors.v1.quantum=1e-3",
]  # fmt: skip
G = "params={g=[0.5, 2.0, 1.0, 2.0, 0.3]}"  # |u(0)| = 2 > 1: the limit is exercised


def test_a_compiled_law_on_the_acc92_plant_equals_the_reference_loop_and_its_numpy_twin() -> None:
    """The acc92 plant in the compiled loop: sensors (noise drawn up front, in measure's
    order), the |u| limit, the acc92 traces and a law's declared outputs, over a 20 s run."""
    over = ["timing.duration_s=20.0", *ACC92_SENSORS]
    law = f'controller={{kind="python", entry="{BYO}:CompiledAcc92Feedback", {G}}}'
    sc = load_scenario("acc92_lq", [law, *over])
    assert fl.why_python(build(sc)) is None
    ref, comp, py = _oracle(sc), _engine(sc, "auto"), _engine(sc, "python")
    _assert_same(ref, comp, metrics=False)  # acc92's metrics linearise packaged laws only
    _assert_same(ref, py, metrics=False)
    assert comp.engine == {"law": "compiled"} and py.engine["law"] == "python"
    tr = ref.traces
    assert np.sum(tr["input/saturated"]) > 10  # the limit was hit
    noise = tr["law/x2"] - tr["acc92/x2"]  # the measured x2 the law saw: x2 plus its noise
    assert 0.5e-3 < np.std(noise) < 2e-3  # std 1e-3 (2000 samples: within 50 %)
    a2 = (tr["acc92/x1"] - tr["acc92/x2"])[:, 0]  # k = m2 = 1: a2 = x1 − x2
    assert 0.5e-2 < np.std(tr["law/a2"][:, 0] - a2) < 2e-2
    numpy_law = f'controller={{kind="python", entry="{BYO}:Acc92Feedback", {G}}}'
    twin = _engine(load_scenario("acc92_lq", [numpy_law, *over]), "auto")
    assert twin.engine["law"] == "python"
    for name in ("input/command", "acc92/x2", "acc92/v1"):  # the same arithmetic: bit for bit
        np.testing.assert_array_equal(comp.traces[name], twin.traces[name], err_msg=name)


ACC92_LONG = ["timing.duration_s=20.0", *ACC92_SENSORS]  # 2000 samples at 10 ms
ACC92_CASES: dict[str, tuple[str, list[str]]] = {
    "lq_noise": ("acc92_lq", ACC92_LONG),
    "lq_saturated": ("acc92_lq", [*ACC92_LONG, "plant.input_limit=0.5"]),
    "lmi_noise": ("acc92_lmi", ACC92_LONG),
    "lmi_saturated": ("acc92_lmi", [*ACC92_LONG, "plant.input_limit=0.3"]),
    "lqg_noise": ("acc92_lqg", ACC92_LONG),
    "lqg_saturated": ("acc92_lqg", [*ACC92_LONG, "plant.input_limit=0.5"]),
    "fc_noise": ("acc92_fc", ACC92_LONG),
    "fc_saturated": ("acc92_fc", [*ACC92_LONG, "plant.input_limit=0.5"]),
    # a funnel narrower than |u| <= 0.3 can hold: violated, the log left as the class leaves it
    "fc_violated_saturated": (
        "acc92_fc",
        [*ACC92_LONG, "plant.input_limit=0.3", "controller.boundary.f_inf=0.01"],
    ),
    "fc_obs_noise": ("acc92_fc_obs", ACC92_LONG),
    "fc_obs_saturated": ("acc92_fc_obs", [*ACC92_LONG, "plant.input_limit=0.5"]),
    "bir21_noise_saturated": ("acc92_bir21", ACC92_LONG),  # DT1 jerk from the noisy a2; at |u| = 1
    "bir21_saturated": ("acc92_bir21", [*ACC92_LONG, "plant.input_limit=0.5"]),
    # other references: a set-point step at 10 s; a quintic move (BIR21 reads x2*, ẋ2*, ẍ2*)
    "fc_step_restart": (
        "acc92_fc",
        [*ACC92_LONG, "reference.times_s=[0.0, 10.0]", "reference.values=[0.0, 2.0]"],
    ),
    "bir21_quintic_saturated": (
        "acc92_bir21",
        [
            *ACC92_LONG,
            'reference={kind="quintic", start=[0.0], end=[0.2], duration_s=4.0, start_time_s=10.0}',
        ],
    ),
}


@pytest.mark.parametrize("case", list(ACC92_CASES))
def test_acc92_laws_compiled_equal_the_reference_loop(case: str) -> None:
    """The packaged acc92 laws' compiled twins over 20 s with noisy sensors (and a tighter |u|
    limit: the observer predicts with the clipped input): traces, metrics, violations and the
    law's state after the run are the numpy class's bit for bit."""
    name, over = ACC92_CASES[case]
    sc = load_scenario(name, over)
    assert fl.why_python(build(sc)) is None
    ref, comp, _ = _check_both(sc)
    assert comp.engine == {"law": "compiled"}
    sat = np.sum(ref.traces["input/saturated"])
    assert sat > 10 if "saturated" in case else sat == 0
    if "violated" in case:
        assert len(ref.violations) > 10  # compared with the engine's in _check_both
    if "restart" in case:  # the funnel restarted at the 10 s step: ∂F back to ∂F0
        f = ref.traces["funnel/boundary_upper"][:, 0]
        assert f[1000] == 4.19 and f[999] < 1.0
    a, b = ref.setup.law, comp.setup.law
    lin_a, lin_b = getattr(a, "inner", a), getattr(b, "inner", b)
    if hasattr(lin_a, "xi"):
        np.testing.assert_array_equal(lin_b.xi, lin_a.xi)  # type: ignore[attr-defined]
    if hasattr(a, "core"):  # FC: the restarts done and the time origin they set
        assert b._next_restart == a._next_restart  # type: ignore[attr-defined]
        np.testing.assert_array_equal(b.core.t_start, a.core.t_start)  # type: ignore[attr-defined]
    if hasattr(a, "derivative_tc"):  # BIR21: its DT1 filter, exits and first-sample norms
        np.testing.assert_array_equal(b._filt, a._filt)  # type: ignore[attr-defined]
        assert b.estimate_placeholders == a.estimate_placeholders == [0.0]  # type: ignore[attr-defined]
        np.testing.assert_array_equal(b.intermediate_exits, a.intermediate_exits)  # type: ignore[attr-defined]
        for na, nb in zip(a.initial_norms, b.initial_norms, strict=True):  # type: ignore[attr-defined]
            np.testing.assert_array_equal(nb, na)
    if hasattr(a, "observer"):
        for attr in ("x_pred", "x_filt"):
            np.testing.assert_array_equal(
                getattr(b.observer, attr),
                getattr(a.observer, attr),
                err_msg=attr,  # type: ignore[attr-defined]
            )


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("acc92_lmi", r"LinearCompensator: command at t = .* not finite"),
        ("acc92_lqg", r"LinearCompensator: command at t = .* not finite"),
        ("acc92_fc", r"funnel error at t = .* s is not finite: array"),
        ("acc92_fc_obs", r"funnel error at t = .* s is not finite: array"),
        ("acc92_bir21", r"funnel error variables at t = .* s are not finite"),
    ],
)
def test_acc92_non_finite_command_stops_like_the_reference_loop(name: str, message: str) -> None:
    sc = load_scenario(name, [SHORT, "sensors.x2.noise_std=1e308"])  # x2 reads ±inf
    assert fl.why_python(build(sc)) is None  # "auto" runs the compiled twin
    with pytest.raises(FunnelMjError, match=message):
        _oracle(sc)
    with pytest.raises(FunnelMjError) as exc:
        _oracle(sc)
    for engine_law in ("auto", "python"):
        with pytest.raises(FunnelMjError) as got:
            simulate(sc, engine_law=engine_law)
        assert str(got.value) == str(exc.value)  # the same sample, the same command


@pytest.mark.parametrize(
    ("name", "over", "message"),
    [
        ("two_mass_erc", ["sensors.omega_m"], r"erc error at t = .* s is not finite: array"),
        ("manutec_r3_erc_siso", ["sensors.pos", "init.mode=rest", "controller.alpha_max=100.0"],
         r"erc error at t = .* s is not finite: array"),
        ("two_mass_fc", ["sensors.omega_a"], r"funnel error at t = .* s is not finite: array"),
        # e(0) ~ 1e307 leaves no float64 room for the tube: α = α_max = inf, u = NaN
        ("manutec_r3_erc_siso", ["sensors.pos", "init.mode=rest"], r"mjWARN_BADCTRL"),
        ("manutec_r3_fc_mimo", ["sensors.pos", "init.mode=rest"], r"mjWARN_BADCTRL"),
    ],
)  # fmt: skip
def test_a_non_finite_error_stops_the_twin_like_the_reference_loop(
    name: str, over: list[str], message: str
) -> None:
    """A sensor reading ±1e308 or ±inf: the twin stops at the oracle's sample with its message."""
    sensor, *rest = over
    sc = load_scenario(name, ["timing.duration_s=0.1", f"{sensor}.noise_std=1e308", *rest])
    assert fl.why_python(build(sc)) is None  # "auto" runs the compiled twin
    with pytest.raises(FunnelMjError, match=message) as exc:
        _oracle(sc)
    for engine_law in ("auto", "python"):
        with pytest.raises(FunnelMjError) as got:
            simulate(sc, engine_law=engine_law)
        assert str(got.value) == str(exc.value)  # the same sample, the same error values


def test_python_laws_with_delay_and_other_plants() -> None:
    """What only the Python-law mode covers: delayed sensors (arm, acc92), a settle on the servo."""
    for name, over in (
        ("manutec_r3_fc_mimo", [SHORT, "sensors.pos.delay_samples=2"]),
        ("two_mass_lq", ["timing.duration_s=0.4", "init.mode=settle", "init.settle_s=0.2",
                         "sensors.omega_a.noise_std=0.01"]),
        ("acc92_bir21", ["timing.duration_s=2.0", "sensors.x2.noise_std=1e-4",
                         "sensors.a2.delay_samples=1"]),
        ("manutec_r3_fc_sat", [SHORT, "timing.control_every=3"]),
    ):  # fmt: skip
        _check_both(load_scenario(name, over))


def test_violations_recorded_identically() -> None:
    ref, b, _ = _check_both(load_scenario("manutec_r3_fc_mimo", [SHORT, *SHRUNK]))
    assert len(ref.violations) > 100 and set(ref.violations.channel) == {-1}  # MIMO norm
    assert all(m <= 0 for m in b.violations.margin)
    _, over = CASES["arm_siso_ptp_quantised_saturated"]
    ref, b, _ = _check_both(load_scenario("manutec_r3_fc_siso", over))
    assert len(set(ref.violations.channel)) > 1  # per-axis channels


@pytest.mark.parametrize("name", ["manutec_r3_fc_mimo", "two_mass_fc"])
def test_without_pi(name: str) -> None:
    raw, _ = load_raw(name)
    raw["controller"].pop("t_i_s")
    raw["timing"]["duration_s"] = 0.2
    sc = validate(raw)
    assert build(sc).law.pi is None  # type: ignore[attr-defined]
    _check_both(sc)


def test_law_state_after_the_run_matches() -> None:
    sc = load_scenario("two_mass_fc", ["timing.duration_s=2.2"])  # restarts at the reversal
    a = _oracle(sc).setup.law
    for engine_law in ("auto", "python"):
        s = build(sc)
        simulate(sc, setup=s, engine_law=engine_law)
        b = s.law
        np.testing.assert_array_equal(b.pi.integral, a.pi.integral)  # type: ignore[attr-defined]
        assert b._next_restart == a._next_restart == 1  # type: ignore[attr-defined]
        np.testing.assert_array_equal(b.core.t_start, a.core.t_start)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(b.core.boundary.f0, a.core.boundary.f0)  # type: ignore[attr-defined]


def test_live_batches_and_progress_match() -> None:
    sc = load_scenario("manutec_r3_fc_mimo", [SHORT])
    ref = _oracle(sc).traces["funnel/error"]
    for engine_law in ("auto", "python"):
        batches: list[tuple[int, int, np.ndarray]] = []

        def live(tr: Traces, start: int, stop: int, batches: list[Any] = batches) -> None:
            batches.append((start, stop, tr["funnel/error"][start:stop].copy()))

        simulate(sc, engine_law=engine_law, live=live, live_every=250, progress=True)
        # each batch is sent once its last row is written, with exactly those rows
        assert [x[:2] for x in batches] == [(0, 250), (250, 500), (500, 600)]
        for start, stop, e in batches:
            np.testing.assert_array_equal(e, ref[start:stop])


def test_mujoco_warning_stops_the_run_like_the_reference_loop() -> None:
    over = [SHORT, "controller.psi=1e12", "plant.current_limit_a=1e15"]
    for init in (["init.mode=rest"], ["init.settle_s=0.3"]):  # in the run / in the settle phase
        sc = load_scenario("manutec_r3_fc_mimo", [*over, *init])
        with pytest.raises(SimulationError, match=r"t = -?\d+\.\d+ s: MuJoCo warning") as exc:
            _oracle(sc)
        for engine_law in ("auto", "python"):
            with pytest.raises(SimulationError) as got:
                simulate(sc, engine_law=engine_law)
            assert str(got.value) == str(exc.value)  # same time and joint


def test_erc_restarts_and_state_match() -> None:
    """ERC restarted at fixed times (e(0) retaken, e* restarts): traces and law state agree."""
    sc = load_scenario("manutec_r3_erc_siso", ["timing.duration_s=0.6", "controller.t_exp_s=0.05"])
    runs = []
    for kind in ("oracle", "auto", "python"):
        s = build(sc)
        s.law.restart_times = np.array([0.2, 0.4])  # type: ignore[attr-defined]
        assert fl.why_python(s) is None
        runs.append(_oracle(sc, s) if kind == "oracle" else simulate(sc, setup=s, engine_law=kind))
    a = runs[0]
    e_star = a.traces["funnel/error_reference"][:, 1]
    assert e_star[401] != 0.0 and abs(e_star[401]) > 100 * abs(e_star[399])  # it restarted
    la = a.setup.law
    for b in runs[1:]:
        _assert_same(a, b)
        lb = b.setup.law
        assert la._next_restart == lb._next_restart == 2  # type: ignore[attr-defined]
        for attr in ("e0", "_filt", "t_start"):
            np.testing.assert_array_equal(getattr(lb.core, attr), getattr(la.core, attr))  # type: ignore[attr-defined]
        np.testing.assert_array_equal(lb.pi.integral, la.pi.integral)  # type: ignore[attr-defined]


def test_ppi_state_and_non_finite_command_match() -> None:
    sc = load_scenario("manutec_r3_ppi", [SHORT, "controller.anti_windup=true"])
    want = _oracle(sc).setup.law.integral  # type: ignore[attr-defined]
    for engine_law in ("auto", "python"):
        s = build(sc)
        simulate(sc, setup=s, engine_law=engine_law)
        # the speed integral the run ends with: the same kernels, the same samples
        np.testing.assert_array_equal(s.law.integral, want)  # type: ignore[attr-defined]
    over = ["controller.ks_a_s_rad=1e300", "sensors.vel.noise_std=1e10", "init.mode=rest"]
    sc = load_scenario("manutec_r3_ppi", [SHORT, *over])  # |u| ~ 1e312: inf in the main loop
    with pytest.raises(FunnelMjError, match=r"PPICascade: command at t = .* not finite") as exc:
        _oracle(sc)
    for engine_law in ("auto", "python"):
        with pytest.raises(FunnelMjError) as got:
            simulate(sc, engine_law=engine_law)
        assert str(got.value) == str(exc.value)


def test_pid_state_and_non_finite_command_match() -> None:
    sc = load_scenario("manutec_r3_ppi", [SHORT, f"controller={{{PID}, anti_windup=true}}"])
    want = _oracle(sc).setup.law.integral  # type: ignore[attr-defined]
    for engine_law in ("auto", "python"):
        s = build(sc)
        simulate(sc, setup=s, engine_law=engine_law)
        np.testing.assert_array_equal(s.law.integral, want)  # type: ignore[attr-defined]
    over = ['controller={kind="pid", kp=1e300, kd=1e300}', "sensors.vel.noise_std=1e10"]
    sc = load_scenario("manutec_r3_ppi", [SHORT, *over, "init.mode=rest"])
    with pytest.raises(FunnelMjError, match=r"PID: command at t = .* not finite") as exc:
        _oracle(sc)
    for engine_law in ("auto", "python"):
        with pytest.raises(FunnelMjError) as got:
            simulate(sc, engine_law=engine_law)
        assert str(got.value) == str(exc.value)


@pytest.mark.parametrize(
    ("name", "over", "reason"),
    [
        ("acc92_lq", [SHORT, "sensors.x2.delay_samples=2"], "delay"),
        ("manutec_r3_fc_mimo", [SHORT, "sensors.pos.delay_samples=2"], "delay"),
    ],
)
def test_laws_without_a_kernel_run_in_python_and_say_so(
    name: str, over: list[str], reason: str
) -> None:
    sc = load_scenario(name, over)
    assert reason in (fl.why_python(build(sc)) or "")
    with pytest.raises(
        FunnelMjError, match=rf"engine_law = 'compiled': the law is not compiled for .*{reason}"
    ):
        simulate(sc, engine_law="compiled")
    r = simulate(sc)
    assert r.engine["law"] == "python" and reason in r.engine["why_python"]


def test_native_checks_pass_here_and_a_failed_check_fails_loudly(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from funnel_mj.engine import _native

    assert _native.UNAVAILABLE is None  # this install: signatures, _address, arctan loop checked
    # the header check fails for a declaration MuJoCo does not have (as after an API change)
    monkeypatch.setattr(_native, "_DECL", _native._DECL.replace("mjData", "mjDataX"))
    with pytest.raises(RuntimeError, match=r"no longer declares void mj_step1"):
        _native._mujoco_steps()
    monkeypatch.setattr(_native, "UNAVAILABLE", "the compiled engine's native calls failed (x)")
    for name in ("manutec_r3_fc_mimo", "acc92_fc"):  # a compiled and a Python law: no fallback
        sc = load_scenario(name, ["timing.duration_s=0.05"])
        with pytest.raises(FunnelMjError, match=r"native calls failed \(x\); .* cannot run"):
            simulate(sc)


@pytest.mark.parametrize(
    "name", ["manutec_r3_fc_mimo", "manutec_r3_erc_siso", "manutec_r3_fc_reldeg2"]
)
def test_continuous_handover_equals_the_reference_loop(name: str) -> None:
    """``init.handover = "continuous"``: compiled FC / ERC and the Python law carry the funnel
    over the settle phase as the reference loop does (traces and the handover report exact)."""
    sc = load_scenario(name, ["timing.duration_s=0.15", "init.handover=continuous"])
    _, comp, _ = _check_both(sc)
    h = comp.start["handover"]
    assert h["rule"] == "continuous" and "first_run" in h["command"]
    restart = _engine(load_scenario(name, ["timing.duration_s=0.15"]), "auto")
    assert not np.array_equal(  # the rule changes the run (the funnel is not ∂F0 at t = 0)
        restart.traces["funnel/boundary_upper"][0], comp.traces["funnel/boundary_upper"][0]
    )
