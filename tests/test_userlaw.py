"""Bring your own law: a plain-numpy class named by a scenario runs in runs, compares and sweeps."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.sweeps.run import make_plan, run_sweep

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "my_pid.py"  # the README example
LAW = (
    'controller={kind="python", entry="my_pid.py:MotorPID", '
    "params={kp=2000.0, ki=20000.0, kd=40.0}}"
)


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    shutil.copy(EXAMPLE, tmp_path / "my_pid.py")  # the README's example file, as a user has it
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.stdout, res.stderr


def test_a_python_law_runs_like_a_packaged_one(here: Path) -> None:
    code, out, err = _run(
        "run", "manutec_r3_ppi", "--set", LAW, "--set", "timing.duration_s=1.0",
        "--out", "run", "--no-record",
    )  # fmt: skip
    assert code == 0, out + err
    s = json.loads((here / "run" / "summary.json").read_text())
    assert s["controller"] == "python" and s["model_based_controller"] is False
    # a stiff PID holds the paper's bound on the nominal arm (measured 0.08° over 2 s)
    assert max(s["metrics"]["max_abs_error_motor_deg"]) < 0.5
    assert s["init"]["mode"] == "settle"  # the same model-free start as every arm scenario


def test_a_python_law_in_a_sweep_gets_nsim_rows(here: Path) -> None:
    plan = make_plan(
        "manutec_r3_ppi", 3, ["payload_mass_kg=uniform(0,5)"], seed=1,
        overrides=[LAW, "timing.duration_s=0.3"],
    )  # fmt: skip
    table = run_sweep(plan, here / "sw")
    assert table is not None and len(table["sim"]) == 3 and not np.any(table["failed"])


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("my_pid.py", r"expected 'file\.py:Class' or 'package\.module:Class'"),
        ("nofile.py:MotorPID", r"file 'nofile\.py' does not exist"),
        ("my_pid.py:Nope", r"no 'Nope' in 'my_pid\.py'; it has \["),
        ("my_pid.py:np", r"np is not a subclass of funnel_mj\.controllers\.ControlLaw"),
        ("no_such_module_xyz:Law", r"importing 'no_such_module_xyz' failed: ModuleNotFoundError"),
    ],
)
def test_a_bad_entry_is_one_line_exit_2(here: Path, entry: str, message: str) -> None:
    code, _, err = _run(
        "run", "manutec_r3_ppi", "--set", f'controller={{kind="python", entry="{entry}"}}',
        "--out", "bad",
    )  # fmt: skip
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert __import__("re").search(message, err), err
    assert not (here / "bad").exists()


def test_wrong_params_name_the_constructor(here: Path) -> None:
    bad = 'controller={kind="python", entry="my_pid.py:MotorPID", params={kp=1.0}}'
    code, _, err = _run("run", "manutec_r3_ppi", "--set", bad, "--out", "bad")
    assert code == 2 and "MotorPID(n_channels=6" in err and "missing" in err, err


TRACED = '''


class TracedPID(MotorPID):
    """MotorPID with its integral traced."""

    def traces(self, joints):
        return {"law/integral": joints}

    def trace_row(self, signals, row):
        signals["law/integral"][row] = self.integral[0]
'''


def test_a_python_law_traces_signals_of_its_own(here: Path) -> None:
    """``traces`` declares a signal and ``trace_row`` writes it at each sample: it is a trace
    of the run like the plant's, with the law's own values."""
    from funnel_mj.runner.simulation import simulate
    from funnel_mj.scenario import load_scenario

    (here / "traced_pid.py").write_text(EXAMPLE.read_text() + TRACED)  # MotorPID, traced
    law = LAW.replace("my_pid.py:MotorPID", "traced_pid.py:TracedPID")
    r = simulate(load_scenario("manutec_r3_ppi", [law, "timing.duration_s=0.2"]), progress=False)
    assert r.engine["law"] == "python"
    integral = np.asarray(r.traces["law/integral"])
    assert integral.shape == (len(r.traces), 6)
    assert r.traces.channels["law/integral"] == r.traces.channels["tracking/error_motor"]
    np.testing.assert_array_equal(integral[-1], r.setup.law.integral[0])  # the law's last value
    assert np.all(np.ptp(integral, axis=0) > 0)  # written at every sample, not once
