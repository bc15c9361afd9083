"""The one-DOF slide (models/slide): disturbance above the force limit, customer funnel, input."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
import saturation_old_rule as old
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.engine.setup import Setup
from funnel_mj.outputs.metrics import compute_metrics
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import Scenario, load_scenario
from funnel_mj.scenario.factory import build, build_law

F_MAX, T_ABOVE, T_BELOW = 10.0, 0.5, 0.8  # slide_fc_sat: 15 N from 0.5 s, 5 N from 0.8 s
RETURN_S = 1.2  # docs/saturation.md: back in the customer funnel within 1.2 s of t = 0.8 s


def test_slide_fc_sat_summary_leaves_and_regains_the_customer_funnel(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = CliRunner().invoke(main, ["run", "slide_fc_sat", "--no-record", "--out", str(out)])
    assert res.exit_code == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    cf = s["customer_funnel"]
    assert set(cf) >= {"violations", "time_outside_s", "worst_ratio"}
    assert cf["violations"] > 0 and cf["worst_ratio"] > 1.0  # the 15 N pulse pushes it out
    assert s["funnel_violations"] == 0  # its own, widened funnel: a separate number
    assert T_BELOW < cf["last_outside_s"] < T_BELOW + RETURN_S
    assert s["metrics"]["final_abs_error_m"][0] < 0.005  # ∂F∞ = 5 mm: inside at the end
    assert "customer_funnel_violations" in res.stdout


def _traces(name: str, sets: list[str] | None = None) -> tuple[object, dict[str, np.ndarray]]:
    r = simulate(load_scenario(name, sets or []), progress=False)
    return r, r.traces.signals


def test_outside_only_while_and_after_the_disturbance_exceeds_the_limit() -> None:
    r, sig = _traces("slide_fc_sat")
    t = r.traces.time  # type: ignore[attr-defined]
    e, f = np.abs(sig["funnel/error"][:, 0]), sig["funnel/boundary_customer"][:, 0]
    outside = t[e >= f]
    assert outside.min() >= T_ABOVE  # inside before the pulse
    assert np.any((outside >= T_ABOVE) & (outside < T_BELOW))  # out while F_d > F_max
    assert outside.max() < T_BELOW + RETURN_S
    law = r.setup.law  # type: ignore[attr-defined]
    assert law.core.w[0, 0] == 0.0  # the widening has returned to the customer funnel


def test_plain_fc_on_the_same_disturbance_runs_and_reports_the_same_funnel() -> None:
    r, _ = _traces("slide_fc")
    m = compute_metrics(r).values  # type: ignore[arg-type]
    # the plain FC's own funnel is the customer funnel: the two counts are one number
    assert m["funnel_violations"] == m["customer_funnel"]["violations"] > 0


def test_rejected_rule_hides_a_lost_slide() -> None:
    # the mutant with m = 0.7 caps its funnel term at Ψ(1 − m)/m = 4.3 N < the 5 N load: the
    # slide is pushed away for ever while the mutant's own funnel is never left
    sc = load_scenario("slide_fc_sat")
    s = build(sc)
    law = s.law
    core = old.SaturationFunnelController(
        law.core.params, old.WideningParams(0.7, 0.05), law.core._template, 1, s.control_dt
    )
    mut = old.SaturationFunnelLaw(law.aux, core, s.control_dt, restart_times=s.restart_times)
    r = simulate(sc, setup=dataclasses.replace(s, law=mut), progress=False)
    e = np.abs(r.traces["funnel/error"][:, 0])
    f_des = law.core._template.value(r.traces.time)
    assert len(r.violations) == 0 and e[-1] > 10 * f_des[-1]


def test_disturbance_is_recorded_and_the_run_is_deterministic() -> None:
    r1, a = _traces("slide_fc_sat")
    _, b = _traces("slide_fc_sat")
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    t = r1.traces.time  # type: ignore[attr-defined]
    expect = np.where(t < T_ABOVE, 0.0, np.where(t < T_BELOW, 15.0, 5.0))
    np.testing.assert_array_equal(a["slide/disturbance"][:, 0], expect)
    assert np.max(np.abs(a["input/applied"])) == F_MAX


# control_every = 4 with F_d stepping between samples (at steps 500.5, 800.5): the engine writes F_d
# at each control sample, as the Python law does; the factory refuses this on the slide
EVERY_4 = ["timing.control_every=4", "plant.disturbance=[[0.5005, 15.0], [0.8005, 5.0]]"]


def _setup(sc: Scenario) -> Setup:
    """factory.build, and for control_every > 1 the same without its refusal."""
    every = sc.timing.control_every
    if every == 1:
        return build(sc)
    s = build(sc.model_copy(update={"timing": sc.timing.model_copy(update={"control_every": 1})}))
    law = build_law(sc, s.plant, s.dt * every, s.restart_times)
    return dataclasses.replace(s, law=law, control_dt=s.dt * every)


@pytest.mark.parametrize(
    ("name", "over"), [("slide_fc", []), ("slide_fc_sat", []), ("slide_fc_sat", EVERY_4)]
)
def test_the_compiled_slide_equals_its_python_law_bit_for_bit(name: str, over: list[str]) -> None:
    sc = load_scenario(name, over)
    comp, py = (
        simulate(sc, setup=_setup(sc), engine_law=e, progress=False) for e in ("compiled", "python")
    )
    assert comp.engine == {"law": "compiled"} and py.engine["law"] == "python"
    assert list(comp.traces.signals) == list(py.traces.signals)
    for k, v in py.traces.items():  # bit for bit: the same arithmetic in the same order
        np.testing.assert_array_equal(comp.traces[k], v, err_msg=k)
    np.testing.assert_array_equal(comp.traces.time, py.traces.time)
    assert comp.violations == py.violations
    a, b = comp.setup.plant, py.setup.plant
    assert (
        a.disturbance_now == b.disturbance_now == 5.0
    )  # F_d after the run, as the class leaves it
    np.testing.assert_array_equal(a.data.qfrc_applied, b.data.qfrc_applied)
    f = py.traces["slide/disturbance"][:, 0]
    t, every = py.traces.time, sc.timing.control_every
    first = 0.5 if every == 1 else 0.504  # the first sample at or after the step of F_d
    np.testing.assert_array_equal(f[t < first], 0.0)
    assert f[t == first] == 15.0
    if "sat" in name:
        ca, cb = comp.setup.law.core, py.setup.law.core  # type: ignore[attr-defined]
        np.testing.assert_array_equal(ca.w, cb.w)
        assert ca.widened_samples[0] == cb.widened_samples[0] > 0


def _law(kind: str, dt: float) -> object:
    """A law the factory does not build for the slide whose kernels the axis plants share."""
    from funnel_mj.controllers import PID, PPICascade
    from funnel_mj.controllers.baselines import PIDParams, PPICascadeParams

    # gains that saturate the 10 N force during the 15 N pulse
    if kind == "erc":  # ERC + PI (anti-windup), restarted e* at 0.5 s, a tube that shrinks
        from funnel_mj.controllers import ErcController, ErcParams, FunnelLaw, RobotAuxOutput
        from funnel_mj.controllers.boundaries import Decay, ErcTube
        from funnel_mj.controllers.pi import PIParams

        tube = ErcTube(0.002, Decay(4.0, 0.2), Decay(2.0, 0.1))
        core = ErcController(ErcParams(0.1, 20.0, 5.0, 50.0, 0.002), tube, 1, dt)
        aux = RobotAuxOutput([[1.0]], [[0.05]])
        pi = PIParams(t_i=0.05, anti_windup=True)
        return FunnelLaw(aux, core, dt, pi=pi, restart_times=[0.5])
    if kind == "pid":
        return PID(PIDParams(kp=400.0, ki=2000.0, kd=40.0, anti_windup=True), 1, dt)
    p = PPICascadeParams(kp=20.0, ks=50.0, ts=0.05, gear_ratio=(1.0,), anti_windup=True)
    return PPICascade(p, dt)


@pytest.mark.parametrize("kind", ["pid", "ppi", "erc"])
def test_a_pid_a_p_pi_and_erc_on_the_slide_run_compiled_as_their_classes(kind: str) -> None:
    sc = load_scenario("slide_fc", ["timing.duration_s=1.0"])
    runs = []
    for e in ("compiled", "python"):
        s = build(sc)
        s = dataclasses.replace(s, law=_law(kind, s.control_dt))
        runs.append(simulate(sc, setup=s, engine_law=e, progress=False))
    comp, py = runs
    assert comp.engine == {"law": "compiled"}
    for k, v in py.traces.items():  # bit for bit
        np.testing.assert_array_equal(comp.traces[k], v, err_msg=k)
    a, b = comp.setup.law, py.setup.law
    if kind == "erc":  # the state the class ends with: PI integral, e(0), filter, restarts
        np.testing.assert_array_equal(a.pi.integral, b.pi.integral)  # type: ignore[attr-defined]
        for attr in ("e0", "_filt", "t_start"):
            np.testing.assert_array_equal(getattr(a.core, attr), getattr(b.core, attr))  # type: ignore[attr-defined]
        assert a._next_restart == b._next_restart == 1  # type: ignore[attr-defined]
    else:
        np.testing.assert_array_equal(a.integral, b.integral)  # type: ignore[attr-defined]
    assert np.nansum(py.traces["input/saturated"]) > 0  # the limit was exercised


BAD = [
    ("plant.disturbance=[[0.8, 5.0], [0.5, 15.0]]", r"plant\.disturbance: .*not time-ordered"),
    ("plant.disturbance=[[0.5, 15.0], [0.5, 5.0]]", r"plant\.disturbance: .*not time-ordered"),
    ("plant.disturbance=[[0.5, nan]]", r"plant\.disturbance\[0\]\[1\] = nan: .*finite"),
    ("plant.disturbance=[[inf, 1.0]]", r"plant\.disturbance\[0\]\[0\] = inf: .*finite"),
    ("plant.force_limit_n=0", r"plant\.force_limit_n = 0(\.0)?: .*greater than 0"),
    ("plant.force_limit_n=-3", r"plant\.force_limit_n = -3(\.0)?: .*greater than 0"),
    ("timing.control_every=2", r"timing\.control_every = 2: .*allowed: 1"),
    ("init.mode=settle", r"init\.mode = 'settle'"),
    # the slide has no encoder: the key would do nothing
    ("sensors.velocity=encoder_difference", r"sensors\.velocity = 'encoder_difference': only arm"),
]


@pytest.mark.parametrize(("override", "pattern"), BAD)
def test_bad_slide_input_one_line_exit_2_nothing_written(
    override: str, pattern: str, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    extra = ["--set", "init.settle_s=0.1"] if "settle" in override else []
    args = ["run", "slide_fc_sat", "--no-record", "--set", override, *extra, "--out", str(out)]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(pattern, lines[0]), res.stderr
    assert not out.exists()
