"""Law kinds registered once (funnel_mj.scenario.registry).

A kind defined in tests/registered_law.py (a compiled PID, its schema and builder) is registered
by the one call below and runs through simulate, ``run``, ``compare``, ``sweep`` and the dm_env
like a packaged kind: the same traces bit for bit as docs/my_pid.py's numpy PID named as a
``python`` law, with its own tuning protocol in every output.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from click.testing import CliRunner
from registered_law import MotorPIDCfg, RegisteredMotorPID, build_motor_pid

from funnel_mj.cli import main
from funnel_mj.errors import FunnelMjError
from funnel_mj.outputs.columnar import read_sweep_table
from funnel_mj.runner.env import ScenarioTask, make_env
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import LawCfg, law_kind, law_kinds, load_scenario, register_law
from funnel_mj.scenario.factory import build

KIND = register_law(MotorPIDCfg, build_motor_pid, tuning="nominal_model", plants=("arm",))

DOCS = Path(__file__).resolve().parents[1] / "docs"
GAINS = "kp=2000.0, ki=20000.0, kd=40.0"  # docs/howto/controller.md's
REGISTERED = f'controller={{kind="test_motor_pid", {GAINS}}}'
PYTHON = (
    f'controller={{kind="python", entry="my_pid.py:MotorPID", params={{{GAINS}}}, '
    "anti_windup=true}"
)
# a 5 A limit that saturates (the anti-windup acts) and noisy, quantised sensors
EXTRA = (
    "timing.duration_s=0.4", "plant.current_limit_a=5.0", "sensors.pos.noise_std=1e-5",
    "sensors.pos.quantum=1e-6", "sensors.vel.noise_std=1e-3",
)  # fmt: skip


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    shutil.copy(DOCS / "my_pid.py", tmp_path / "my_pid.py")  # the numpy oracle, as a user has it
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _same_traces(a: object, b: object) -> None:
    ta, tb = a.traces, b.traces  # type: ignore[attr-defined]
    assert list(ta.signals) == list(tb.signals)
    for k in ta.signals:  # bit for bit: the same float64 operations in the same order
        assert ta.signals[k].tobytes() == tb.signals[k].tobytes(), k


def test_the_one_call_makes_a_kind_the_scenario_and_factory_know() -> None:
    assert law_kinds()["test_motor_pid"] is KIND and KIND.cfg is MotorPIDCfg
    sc = load_scenario("manutec_r3_ppi", [REGISTERED, "timing.duration_s=0.01"])
    assert isinstance(sc.controller, MotorPIDCfg) and sc.controller.anti_windup
    assert sc.tuning == "nominal_model" and not sc.model_based_controller
    law = build(sc).law
    assert isinstance(law, RegisteredMotorPID) and law.params.tolist() == [2000, 2e4, 40, 1]


def test_registered_law_equals_the_numpy_pid_bit_for_bit(here: Path) -> None:
    sc = load_scenario("manutec_r3_ppi", [REGISTERED, *EXTRA])
    oracle = simulate(load_scenario("manutec_r3_ppi", [PYTHON, *EXTRA]), progress=False)
    res = simulate(sc, progress=False)
    assert np.any(oracle.traces["input/saturated"])  # the limit is reached: anti-windup acts
    _same_traces(res, oracle)
    assert res.setup.law.state.tobytes() == oracle.setup.law.integral.tobytes()


def _cli(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.stdout, res.stderr


def test_run_and_compare_on_the_command_line(here: Path) -> None:
    sets = [a for x in (REGISTERED, *EXTRA) for a in ("--set", x)]
    code, _, err = _cli("run", "manutec_r3_ppi", *sets, "--no-record", "--out", "reg")
    assert code in (0, 1), err  # 1: the run failed its bounds (the 5 A limit)
    summary = json.loads((here / "reg" / "summary.json").read_text())
    assert summary["controller"] == "test_motor_pid" and summary["tuning"] == "nominal_model"
    # compare: the written scenario against the same one with the numpy PID as a python law
    text = (here / "reg" / "scenario.toml").read_text()
    assert 'kind = "test_motor_pid"' in text
    law = text[text.index("[controller]") : text.index("[bounds]")]
    py = (
        '[controller]\nkind = "python"\nentry = "my_pid.py:MotorPID"\nanti_windup = true\n\n'
        f"[controller.params]\n{GAINS.replace(', ', chr(10))}\n\n"
    )
    name = 'name = "manutec_r3_ppi"'
    (here / "reg.toml").write_text(text.replace(name, 'name = "reg"'))
    (here / "py.toml").write_text(text.replace(name, 'name = "py"').replace(law, py))
    code, out, err = _cli("compare", "reg.toml", "py.toml", "--json")
    assert code in (0, 1), err
    table = json.loads(out)
    assert table["differences"] == {}  # like for like: plant, sensors, anti-windup, seed
    assert table["tuning"] == {"reg": "nominal_model", "py": "plant_trial"}
    assert table["scenarios"] == ["reg", "py"]  # grouped by the protocol (spec first)
    assert len(table["metrics"]) > 5
    for row in table["metrics"].values():  # the same numbers from both laws
        assert row["reg"] == row["py"], row


def test_sweep_rows_equal_the_numpy_pid_and_carry_the_kind_s_tuning(here: Path) -> None:
    tables = {}
    for name, law in (("reg", REGISTERED), ("py", PYTHON)):
        code, _, err = _cli(
            "sweep", "manutec_r3_ppi", "--n", "3", "--vary", "payload_mass_kg=uniform(0,5)",
            "--set", law, "--set", "timing.duration_s=0.3", "--seed", "1", "--out", name,
            "--no-progress",
        )  # fmt: skip
        assert code in (0, 1), err
        tables[name], _ = read_sweep_table(here / name / "sweep.parquet")
    reg, py = tables["reg"], tables["py"]
    assert len(reg["sim"]) == 3 and not np.any(reg["failed"])
    assert (
        list(reg["tuning"]) == ["nominal_model"] * 3 and list(py["tuning"]) == ["plant_trial"] * 3
    )
    for k in reg:  # every metric column of every plant, bit for bit
        if np.asarray(reg[k]).dtype.kind == "f":
            assert np.asarray(reg[k]).tobytes() == np.asarray(py[k]).tobytes(), k
    assert json.loads((here / "reg" / "summary.json").read_text())["tuning"] == "nominal_model"


def test_the_dm_env_runs_the_registered_law_as_simulate_does() -> None:
    sc = load_scenario("manutec_r3_ppi", [REGISTERED, "timing.duration_s=0.2", "init.mode=rest"])
    env = make_env(sc)
    task = env.task
    assert isinstance(task, ScenarioTask) and isinstance(task.setup.law, RegisteredMotorPID)
    law = task.setup.law
    ts = env.reset()
    law.reset(1, task.rest_command[None])
    rows = []
    while True:
        rows.append(task.plant.truth()["motor_pos"])
        if ts.last():
            break
        o = ts.observation
        meas = {"pos": o["motor_pos"][None], "vel": o["motor_vel"][None]}
        ref = {"pos": o["ref_pos"][None], "vel": o["ref_vel"][None]}
        ts = env.step(law.step(float(o["time"][0]), meas, ref, o["saturated"][None] > 0.5)[0])
    expected = simulate(sc, progress=False).traces["tracking/position_motor"]
    assert np.array_equal(np.array(rows[:-1]), expected)  # same order, same numbers


def test_bad_input_for_a_registered_kind_is_one_line() -> None:
    with pytest.raises(FunnelMjError) as err:  # its keys come from its schema
        load_scenario("manutec_r3_ppi", [f'controller={{kind="test_motor_pid", {GAINS}, psi=3}}'])
    assert str(err.value) == (
        "scenario: controller.psi = 3: unknown key; valid keys: "
        "['anti_windup', 'kd', 'ki', 'kind', 'kp', 'tuning']"
    )
    bad = 'controller={kind="test_motor_pid", kp=-1.0, ki=1.0, kd=0.0}'
    with pytest.raises(FunnelMjError, match=r"^scenario: controller\.kp = -1\.0: Input should"):
        load_scenario("manutec_r3_ppi", [bad])
    with pytest.raises(FunnelMjError) as err:  # its registered tuning is the least it may claim
        load_scenario("manutec_r3_ppi", [REGISTERED.replace("}", ', tuning="spec"}')])
    assert "tuning = 'spec': a 'test_motor_pid' law uses at least 'nominal_model'" in str(err.value)
    with pytest.raises(FunnelMjError, match=r"allowed kinds: \[.*'python', 'test_motor_pid'\]"):
        load_scenario("manutec_r3_ppi", ["controller={kp=1.0}"])
    with pytest.raises(FunnelMjError) as err:  # the plants it fits
        build(load_scenario("two_mass_fc", [REGISTERED]))
    msg = str(err.value)
    assert msg.startswith("controller.kind = 'test_motor_pid': the two-mass servo takes 'funnel'")
    assert "test_motor_pid'" not in msg.split("takes")[1]


def test_a_bad_registration_is_one_line() -> None:
    with pytest.raises(FunnelMjError, match=r"^register_law: kind 'test_motor_pid' is registered"):
        register_law(MotorPIDCfg, build_motor_pid, tuning="spec", plants=("arm",))
    with pytest.raises(FunnelMjError, match=r"^register_law: kind 'funnel' is registered already"):
        register_law(law_kind("funnel").cfg, build_motor_pid, tuning="spec", plants=("arm",))

    class NoLiteral(LawCfg):
        kind: str = "x"

    with pytest.raises(FunnelMjError, match=r"^register_law: NoLiteral\.kind must be Literal"):
        register_law(NoLiteral, build_motor_pid, tuning="spec", plants=("arm",))

    class Other(LawCfg):
        kind: Literal["test_other"]

    with pytest.raises(FunnelMjError, match=r"^register_law: plants = \['robot'\]; allowed: "):
        register_law(Other, build_motor_pid, tuning="spec", plants=("robot",))
    with pytest.raises(FunnelMjError, match=r"^register_law: tuning = 'guess'; allowed: "):
        register_law(Other, build_motor_pid, tuning="guess", plants=("arm",))  # type: ignore[arg-type]
    assert "test_other" not in law_kinds()
    assert re.fullmatch(r"[a-z_]+", KIND.name)
