"""``funnel-mj benchmark``: the suite, the scorecard, its determinism and its bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from funnel_mj.benchmark.run import make_plan
from funnel_mj.cli import main
from funnel_mj.errors import FunnelMjError
from funnel_mj.scenario.suite import load_suite

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.output


def test_suite_is_versioned_and_covers_the_issue() -> None:
    s = load_suite("fmj-1")
    assert s.suite == "fmj-1"
    tasks = {t.name for t in s.task}
    for name in ("r3_paper_move", "r3_msl_path", "r3_family", "ur5_move", "panda_move",
                 "z1_move", "r3_payload_pickup", "r3_impulse", "r3_dropout", "r3_noisy_sensors",
                 "r3_encoder", "r3_soft_joints", "r3_heavy_rotors", "two_mass_nominal",
                 "two_mass_deviated", "two_mass_family", "acc92_k_family"):  # fmt: skip
        assert name in tasks
    family = next(t for t in s.task if t.name == "r3_family")
    assert family.size(quick=False) == 1000 and family.size(quick=True) < 1000
    laws = {law.name for law in s.law}
    assert {"pid_hand", "pid_nominal", "pid_relay", "fc_mimo", "computed_torque"} <= laws


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--suite", "huge"], "--suite 'huge': unknown; allowed: ['quick', 'full']"),
        (["--task", "nope"], "--task 'nope': unknown; tasks of fmj-1: ["),
        (["nolaw"], "law 'nolaw': unknown; packaged laws: ["),
        (["docs/my_pid.py:MotorPID", "--tuning", "guess"], "--tuning 'guess': allowed: ['spec', "),
        (["two_mass_lq", "--task", "r3_paper_move"],
         "law 'two_mass_lq' is for the two_mass plant, task 'r3_paper_move' is arm"),
        (["docs/my_pid.py:MotorPID", "--params", "[1]"], "--params '[1]': expected a JSON object"),
    ],
)  # fmt: skip
def test_bad_input_one_line_exit_2_nothing_written(
    tmp_path: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "bench"
    code, text = _run("benchmark", *args, "--out", str(out), "--no-progress")
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and message in lines[0], text
    assert not out.exists()


def test_a_law_that_does_not_fit_is_skipped_with_a_line_when_all_tasks_run() -> None:
    plan = make_plan(["two_mass_lq"])
    arm = [p for p in plan.pairs if p.task.name == "r3_paper_move"]
    assert arm[0].skipped == (
        "law 'two_mass_lq' is for the two_mass plant, task 'r3_paper_move' is arm"
    )
    servo = [p for p in plan.pairs if p.task.name == "two_mass_nominal"]
    assert servo[0].skipped is None and servo[0].scenario is not None


def test_tasks_of_the_parallel_work_are_guarded_or_run() -> None:
    plan = make_plan(["fc_mimo"], tasks=["r3_payload_pickup"])
    pair = plan.pairs[0]
    # without [[disturbance]] in the schema the task is skipped with a line naming the key
    assert pair.scenario is not None or "task needs 'disturbance'" in str(pair.skipped)


def test_same_seed_same_scorecard_and_the_outputs(tmp_path: Path) -> None:
    args = ["benchmark", "pid_hand", "fc_mimo", "--task", "r3_family", "--task", "r3_paper_move"]
    args += ["--n", "2", "--seed", "4", "--no-progress", "--json"]
    code1, text1 = _run(*args, "--out", str(tmp_path / "a"))
    code2, _ = _run(*args, "--out", str(tmp_path / "b"))
    assert code1 in (0, 1) and code1 == code2, text1
    a = (tmp_path / "a" / "scorecard.json").read_text()
    assert a == (tmp_path / "b" / "scorecard.json").read_text()  # bit for bit
    card = json.loads(a)
    assert json.loads(text1) == card
    rows = {(r["task"], r["law"]): r for r in card["rows"]}
    assert rows["r3_family", "pid_hand"]["n"] == 2 and rows["r3_paper_move", "fc_mimo"]["n"] == 1
    assert rows["r3_paper_move", "fc_mimo"]["tuning"] == "spec"
    assert rows["r3_paper_move", "pid_hand"]["tuning"] == "plant_trial"
    assert rows["r3_paper_move", "pid_hand"]["funnel_violation_rate"] is None  # no funnel
    assert rows["r3_paper_move", "fc_mimo"]["funnel_violation_rate"] == 0.0
    # the hand-picked PID's measured tracking error on the paper's move (README): 0.082°
    assert rows["r3_paper_move", "pid_hand"]["error_p50"] == pytest.approx(0.082, abs=0.001)
    for r in card["rows"]:
        assert r["energy_p50"] > 0 and r["chatter_p50"] > 0 and r["peak_input_max"] <= 9.0
    assert card["family_plants"] == {"r3_family": 2}  # --n, not the suite's 1000 or 4
    md = (tmp_path / "a" / "scorecard.md").read_text()
    assert md.startswith("# Scorecard fmj-1 (quick suite, 2 plants per family task, seed 4)")
    assert "## r3_family" in md and "| plant_trial | pid_hand | 2 |" in md
    png = (tmp_path / "a" / "pass_rate.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_user_law_is_scored_with_its_declared_tuning(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(ROOT)  # the entry is a file relative to the working folder
    code, text = _run(
        "benchmark", "docs/my_pid.py:MotorPID", "--params", '{"kp": 2000, "ki": 20000, "kd": 40}',
        "--tuning", "plant_trial", "--task", "r3_paper_move", "--out", str(tmp_path / "u"),
        "--no-progress", "--json",
    )  # fmt: skip
    assert code in (0, 1), text
    (row,) = json.loads(text)["rows"]
    assert row["law"] == "docs/my_pid.py:MotorPID" and row["tuning"] == "plant_trial"
    # the same gains as the packaged pid_hand: the same tracking error
    assert row["error_p50"] == pytest.approx(0.082, abs=0.001)


def test_pid_baselines_report_their_gains_in_the_scorecard() -> None:
    plan = make_plan(["pid_nominal", "pid_relay"], tasks=["r3_paper_move"])
    nominal = plan.tuning_reports["pid_nominal"]["r3_paper_move"]
    relay = plan.tuning_reports["pid_relay"]["r3_paper_move"]
    assert len(nominal["kp"]) == 6 and nominal["rule"].startswith("independent joint")
    assert relay["duration_s"] == pytest.approx(2.0) and 0 < relay["peak_current_a"] <= 9.0


def test_unknown_suite_name_is_one_line() -> None:
    with pytest.raises(FunnelMjError, match=r"suite 'fmj-9': unknown; packaged suites: \["):
        load_suite("fmj-9")
