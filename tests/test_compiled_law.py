"""The compiled control-law protocol (funnel_mj.controllers.compiled_law).

A user's @cfunc step runs in the compiled loop, gives the plain-numpy law's traces bit for bit,
works in sweeps, and bad entries give one line.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.engine.run import why_python
from funnel_mj.errors import FunnelMjError
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build
from funnel_mj.sweeps.run import make_plan, run_sweep

DOCS = Path(__file__).resolve().parents[1] / "docs"
LAWS = Path(__file__).resolve().parent / "byo_laws.py"
GAINS = "params={kp=2000.0, ki=20000.0, kd=40.0}"  # the README's
PI = "params={kp=2.0, ki=20.0}"  # a servo PI that runs into the 22 N·m limit at each step


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    for f in ("my_pid.py", "my_pid_compiled.py"):  # the README's example files, as a user has them
        shutil.copy(DOCS / f, tmp_path / f)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _arm(entry: str, *extra: str) -> list[str]:
    law = f'controller={{kind="python", entry="{entry}", {GAINS}, anti_windup=true}}'
    return [law, "timing.duration_s=0.6", *extra]


def _servo(cls: str) -> list[str]:
    law = f'controller={{kind="python", entry="{LAWS}:{cls}", {PI}, anti_windup=true}}'
    return [law, "timing.duration_s=1.2", "reference.times_s=[0.0, 0.6]"]


def _same_traces(a: object, b: object) -> None:
    ta, tb = a.traces, b.traces  # type: ignore[attr-defined]
    assert list(ta.signals) == list(tb.signals)
    for k in ta.signals:  # bit for bit: the same float64 operations in the same order
        assert ta.signals[k].tobytes() == tb.signals[k].tobytes(), k


# a 5 A limit and sensor noise + quantisation: the anti-windup and the sensors are exercised
ARM_EXTRA = (
    "plant.current_limit_a=5.0", "sensors.pos.noise_std=1e-5", "sensors.pos.quantum=1e-6",
    "sensors.vel.noise_std=1e-3",
)  # fmt: skip


def test_compiled_pid_runs_compiled_and_equals_the_numpy_pid(here: Path) -> None:
    numpy_sc = load_scenario("manutec_r3_ppi", _arm("my_pid.py:MotorPID", *ARM_EXTRA))
    sc = load_scenario("manutec_r3_ppi", _arm("my_pid_compiled.py:CompiledMotorPID", *ARM_EXTRA))
    s = build(sc)
    assert why_python(s) is None  # admitted to the compiled loop, not a fallback
    compiled = simulate(
        sc, setup=s, engine_law="compiled"
    )  # engine_law="compiled" raises if the loop does not cover it
    oracle = simulate(numpy_sc, engine_law="python")
    assert oracle.setup.law.integral.shape == (1, 6)
    assert np.any(oracle.traces["input/saturated"])  # the limit is reached: anti-windup acts
    _same_traces(compiled, oracle)
    # the law is left as its Python step leaves it: its integral state after the run
    assert compiled.setup.law.state.tobytes() == oracle.setup.law.integral.tobytes()
    # the compiled law run as a Python law calls the same machine code: the same traces again
    _same_traces(simulate(sc, engine_law="python"), oracle)


def test_compiled_servo_law_equals_its_numpy_twin() -> None:
    sc = load_scenario("two_mass_lq", _servo("CompiledServoPI"))
    s = build(sc)
    assert why_python(s) is None
    compiled = simulate(sc, setup=s, engine_law="compiled")
    oracle = simulate(load_scenario("two_mass_lq", _servo("ServoPI")), engine_law="python")
    assert np.any(oracle.traces["input/saturated"])
    _same_traces(compiled, oracle)


def test_a_compiled_law_in_a_sweep_equals_the_numpy_law(here: Path) -> None:
    tables = []
    for entry in ("my_pid.py:MotorPID", "my_pid_compiled.py:CompiledMotorPID"):
        plan = make_plan(
            "manutec_r3_ppi", 3, ["payload_mass_kg=uniform(0,5)"], seed=1,
            overrides=_arm(entry, "timing.duration_s=0.3"),
        )  # fmt: skip
        tables.append(run_sweep(plan, here / entry.split(":")[1]))
    a, b = tables
    assert a is not None and b is not None and len(a["sim"]) == 3 and not np.any(b["failed"])
    for k in a:  # every metric column of every plant, bit for bit
        if np.asarray(a[k]).dtype.kind == "f":
            assert np.asarray(a[k]).tobytes() == np.asarray(b[k]).tobytes(), k


def test_declared_outputs_are_traced_by_name_in_both_loops(tmp_path: Path) -> None:
    sc = load_scenario("two_mass_lq", _servo("TracedServoPI"))
    compiled = simulate(sc, engine_law="compiled")
    integral = compiled.traces["law/integral"]
    assert integral.shape == (len(compiled.traces), 1) and np.all(np.isfinite(integral))
    assert np.ptp(integral) > 0  # it integrates the speed error: it moves
    assert integral[-1].tobytes() == compiled.setup.law.state[0].tobytes()  # the last sample's
    _same_traces(compiled, simulate(sc, engine_law="python"))  # the same signal from Python
    out = tmp_path / "run"  # and a user sees it in the run's traces file
    sets = [x for kv in _servo("TracedServoPI") for x in ("--set", kv)]
    res = CliRunner().invoke(main, ["run", "two_mass_lq", *sets, "--out", str(out)])
    assert res.exit_code in (0, 1), res.output  # 1: this PI fails the scenario's LQ bounds
    table = pq.read_table(out / "traces.parquet")
    assert table.column("law/integral[load]").to_numpy().tobytes() == integral[:, 0].tobytes()


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        (  # an output named like a signal the engine writes
            "ClashingOutput",
            "ClashingOutput.outputs: ['input/command'] are signals of the plant or the input; a "
            "law's outputs are signals of its own (e.g. 'law/integral')",
        ),
        (  # a nonzero return code stops the run
            "FailsLater",
            "FailsLater.compiled_step returned 7 at t = 0.5 s (simulation 0); 0 means success",
        ),
    ],
)
def test_a_failing_law_stops_both_loops_with_one_line(cls: str, message: str) -> None:
    sc = load_scenario("two_mass_lq", _servo(cls))
    for engine_law in ("compiled", "python"):
        with pytest.raises(FunnelMjError) as err:
            simulate(sc, engine_law=engine_law)
        assert str(err.value) == message


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        ("NoStep", r"NoStep\.compiled_step = NoneType: expected a numba @cfunc\(STEP_SIGNATURE\)"),
        ("WrongSignature", r"WrongSignature\.compiled_step = a cfunc \(float64, float64, int64, "),
        ("NotACfunc", r"NotACfunc\.compiled_step = CPUDispatcher: expected a numba @cfunc"),
        ("ListParams", r"ListParams\.params: expected a C-contiguous 1-D float64 numpy array, "),
    ],
)
def test_a_bad_compiled_law_is_one_line_exit_2(tmp_path: Path, cls: str, message: str) -> None:
    law = f'controller={{kind="python", entry="{LAWS}:{cls}", {PI}}}'
    out = tmp_path / "bad"
    res = CliRunner().invoke(main, ["run", "two_mass_lq", "--set", law, "--out", str(out)])
    err = res.stderr
    assert res.exit_code == 2 and len(err.strip().splitlines()) == 1, err
    assert f"controller.entry = '{LAWS}:{cls}': " in err and re.search(message, err), err
    assert not out.exists()


def test_bad_params_and_plant_are_one_line(tmp_path: Path) -> None:
    runner = CliRunner()
    bad = f'controller={{kind="python", entry="{LAWS}:CompiledServoPI", params={{kp=1.0}}}}'
    res = runner.invoke(main, ["run", "two_mass_lq", "--set", bad, "--out", str(tmp_path / "a")])
    assert res.exit_code == 2 and "CompiledServoPI(n_channels=1" in res.stderr, res.stderr
    assert "missing 1 required keyword-only argument: 'ki'" in res.stderr
    law = f'controller={{kind="python", entry="{LAWS}:CompiledServoPI", {PI}}}'
    res = runner.invoke(main, ["run", "slide_fc", "--set", law, "--out", str(tmp_path / "b")])
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "a compiled law; they run on the arm, two-mass and acc92 plants, not 'slide'" in (
        res.stderr
    )
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_a_plant_kind_of_its_own_gives_y_and_r_in_its_signals_order() -> None:
    """From Python, a compiled law on a plant that is neither the arm, acc92 nor the servo reads
    y and r in the order the plant's measure and reference give its signals."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("byo_laws", LAWS)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    law = mod.Weigh()
    u = law.step(0.0, {"a": np.array([[1.0]]), "b": np.array([[3.0]])}, {"c": np.array([[0.5]])})
    assert u[0, 0] == 1.0 + 10.0 * 3.0 + 100.0 * 0.5  # y = [a, b]: 81 (reversed: 63)
