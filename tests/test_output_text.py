"""What a user reads: units and joint names, pass/fail counts, exit codes, help, headless."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from funnel_mj.cli import main

ROOT = Path(__file__).parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _run(*args: str, env: dict[str, str] | None = None) -> tuple[int, str, str]:
    res = CliRunner().invoke(main, list(args), env=env)
    return res.exit_code, res.stdout, res.stderr


def test_run_table_names_the_joints_and_every_unit(tmp_path: Path) -> None:
    code, out, _ = _run("run", "manutec_r3_fc_siso", "--set", "timing.duration_s=0.2",
                        "--no-record", "--out", str(tmp_path / "r"))  # fmt: skip
    assert code == 0, out
    lines = out.splitlines()
    header = next(x for x in lines if x.strip().startswith("metric"))
    assert re.match(r"\s+metric\s+unit\s+joint1\s+joint2\s+joint3\s+joint4\s+joint5\s+joint6$",
                    header), header  # fmt: skip
    units = {
        "max_abs_error_motor_deg": "deg", "max_gain": "A/rad",
        "min_funnel_margin": "rad (aux. error)", "peak_input": "A",
        "saturation_duty": "% of samples", "funnel_violations": "samples",
    }  # fmt: skip
    for key, unit in units.items():
        row = next(x for x in lines if x.split() and x.split()[0] == key)
        assert f" {unit} " in row, row


def test_one_name_per_metric_in_run_compare_and_summary(tmp_path: Path) -> None:
    short = ("--set", "timing.duration_s=0.05", "--set", "init.mode=rest")
    code, out, _ = _run("run", "manutec_r3_fc_siso", *short, "--no-record", "--out",
                        str(tmp_path / "r"))  # fmt: skip
    assert code == 0, out
    run_rows = {x.split()[0] for x in out.splitlines() if x.startswith("  ") and x.split()}
    code, cmp_out, _ = _run("compare", "manutec_r3_fc_mimo", "manutec_r3_fc_siso", *short)
    assert code == 0, cmp_out
    cmp_rows = {x.split()[0] for x in cmp_out.splitlines() if x.split()}
    assert "max_gain" in run_rows and "max_gain" in cmp_rows  # the same name in both tables
    assert "peak_gain" not in run_rows | cmp_rows
    summ = json.loads((tmp_path / "r" / "summary.json").read_text())
    gains = summ["metrics"]["max_gain"]  # per joint, as every per-channel metric
    assert len(gains) == 6 and summ["max_gain"] == max(gains)  # the top level: worst joint
    assert "peak_gain" not in summ["metrics"]


def test_acc92_funnel_metrics_have_units(tmp_path: Path) -> None:
    _, out, _ = _run("run", "acc92_fc", "--set", "timing.duration_s=0.5", "--no-record",
                        "--out", str(tmp_path / "r"))  # fmt: skip
    rows = {x.split()[0]: x.split() for x in out.splitlines() if x.startswith("  ") and x.split()}
    assert rows["max_gain"][1] == "N/m", out  # input [N] per error unit [m]
    assert rows["min_funnel_margin"][1] == "m", out


def test_a_metric_that_does_not_apply_prints_as_a_dash() -> None:
    from funnel_mj.outputs.tables import run_table

    summary = {
        "scenario": "s", "controller": "pid", "kind": "arm", "channels": ["q1", "q2"],
        "metrics": {"max_abs_error_motor_deg": [0.1, 0.2], "funnel_violations": None,
                    "min_funnel_margin": [None, None]},
        "bounds": {}, "passed": True,
    }  # fmt: skip
    rows = {x.split()[0]: x.split() for x in run_table(summary).splitlines() if x.startswith("  ")}
    assert rows["funnel_violations"][2:] == ["—"]  # shown, never as 0
    assert rows["min_funnel_margin"][-2:] == ["—", "—"]


def test_two_mass_table_units(tmp_path: Path) -> None:
    code, out, _ = _run("run", "two_mass_fc", "--set", "timing.duration_s=0.2", "--no-record",
                        "--out", str(tmp_path / "r"))  # fmt: skip
    assert code == 0, out
    peak = next(x for x in out.splitlines() if x.strip().startswith("peak_input"))
    metrics = json.loads((tmp_path / "r" / "summary.json").read_text())["metrics"]
    assert "iae_load_rad" in metrics and "iae_load" not in metrics  # one name per metric
    header = next(x for x in out.splitlines() if x.strip().startswith("metric"))
    assert "N·m" in peak and header.split()[-1] == "load", header


@pytest.mark.parametrize("python_law", [True, False])
def test_run_table_says_when_the_law_runs_as_a_python_law(tmp_path: Path, python_law: bool) -> None:
    # a Python law is several times slower (its class runs at every sample): the table says so
    delay = ["--set", "sensors.pos.delay_samples=2"] if python_law else []  # not compiled
    sets = ["--set", "timing.duration_s=0.05", "--set", "init.mode=rest", *delay]
    code, out, _ = _run("run", "manutec_r3_fc_mimo", *sets, "--no-record", "--out", str(tmp_path))
    assert code == 0, out
    assert ("engine: Python law" in out) is python_law, out
    if python_law:  # and why, as summary.json's engine.why_python
        assert "engine: Python law, called once per control sample (a sensor with delay)" in out


def _tight(tmp_path: Path) -> Path:
    f = tmp_path / "tight.toml"
    text = (ROOT / "scenarios" / "manutec_r3_fc_mimo.toml").read_text()
    f.write_text(
        text.replace("duration_s = 2.0", "duration_s = 0.2").replace(
            "max_abs_error_motor_deg = 0.5", "max_abs_error_motor_deg = 0.001"
        )
    )
    return f


def test_compare_exits_1_when_a_run_fails_its_bounds(tmp_path: Path) -> None:
    # before: compare exited 0 although the help says 1 when a bound fails
    code, out, _ = _run("compare", str(_tight(tmp_path)), "manutec_r3_fc_siso",
                        "--allow-differences")  # fmt: skip
    assert code == 1, out
    assert re.search(r"max_abs_error_motor_deg \[deg\]\s", out), out
    passed = next(x for x in out.splitlines() if x.startswith("passed"))
    assert passed.split()[1:] == ["False", "True"], passed


def test_sweep_counts_bound_failures_apart_from_simulation_failures(tmp_path: Path) -> None:
    code, out, err = _run(
        "sweep", "two_mass_fc", "--n", "3", "--no-progress", "--out", str(tmp_path / "s"),
        "--set", "timing.duration_s=0.3", "--set", "bounds.iae_load_rad=0.01",
    )  # fmt: skip
    assert code == 1, (out, err)  # before: 0 whatever the pass rate
    assert "passed 0/3 (0.0 %); failed a bound 3; simulation failed (diverged) 0" in out, out
    assert re.search(r"iae_load_rad\s+rad\s", out), out


def test_top_level_help_is_not_cut() -> None:
    code, out, _ = _run("--help")
    assert code == 0
    cmds = out.split("Commands:")[1].strip().splitlines()
    assert len(cmds) >= 6
    for line in cmds:
        assert not line.rstrip().endswith("..."), line
        assert not line.rstrip().endswith("Fig."), line


def _commands() -> list[tuple[str, click.Command]]:
    assert isinstance(main, click.Group)
    return sorted(main.commands.items())


@pytest.mark.parametrize(("name", "cmd"), _commands(), ids=[n for n, _ in _commands()])
def test_every_option_has_help_and_no_raw_markup(name: str, cmd: click.Command) -> None:
    for p in cmd.params:
        if isinstance(p, click.Option):
            assert p.help, f"{name} {p.opts}: no help text"
    code, out, _ = _run(name, "--help")
    assert code == 0 and "``" not in out, out


def test_importing_the_env_is_silent_without_a_display() -> None:
    env = {k: v for k, v in ENV.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    res = subprocess.run([sys.executable, "-c", "import funnel_mj.runner.env"], env=env,
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert res.returncode == 0 and res.stderr == "", res.stderr  # before: a GLFW DISPLAY warning


def test_spawn_without_a_display_says_so_and_still_records(tmp_path: Path) -> None:
    env = {k: v for k, v in ENV.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    res = subprocess.run(
        [sys.executable, "-c", "from funnel_mj.cli import main; main()", "run", "two_mass_fc",
         "--spawn", "--set", "timing.duration_s=0.2", "--out", str(tmp_path / "r")],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    notes = [x for x in res.stderr.replace("\r", "\n").splitlines() if "--spawn" in x]
    assert len(notes) == 1 and "no display" in notes[0], res.stderr
    assert (tmp_path / "r" / "recording.rrd").stat().st_size > 0


@pytest.mark.parametrize("addr", ["notanaddress", "127.0.0.1:abc", "ftp://host:21", ":9876"])
def test_connect_refuses_a_malformed_address(addr: str, tmp_path: Path) -> None:
    code, _, err = _run("run", "two_mass_fc", "--connect", addr, "--out", str(tmp_path / "r"))
    assert code == 2 and err.startswith(f"error: --connect {addr!r}"), err
    assert not (tmp_path / "r").exists()


def test_bench_verdicts_say_met_or_missed() -> None:
    from funnel_mj.bench.command import verdict

    out: dict[str, object] = {}
    assert verdict(out, "closed_loop_over_bare", 1.2, "<=", 1.5) == "met"
    assert verdict(out, "speedup_vs_scipy", 0.8, ">=", 1.0) == "MISSED"
    assert out["verdicts"] == {
        "closed_loop_over_bare": {"target": "<= 1.5", "met": True},
        "speedup_vs_scipy": {"target": ">= 1", "met": False},
    }
