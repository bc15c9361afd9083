"""Settle → run handover (``init.handover``): the jump report, the continuous rule, bad input.

``restart`` (default) starts the funnel at ∂F0 again at t = 0, so gain and command jump;
``continuous`` lets the funnel go on from its width at the end of the settle phase. The report
in ``summary.json`` ``init.handover`` holds gain and command at the last settle sample and the
first run sample.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario

# Consecutive sample changes of a settling signal differ by a few per cent (the command still
# drifts as the integrators converge; measured ratio jump / last settle step at most 1.12 on
# reldeg2 axis 2 with the continuous rule). The restart jumps are 70 to 10^4 times one step.
STEP_TOL = 1.25


def _init(tmp_path: Path, scenario: str, *sets: str) -> dict:
    out = tmp_path / "run"
    args = ["run", scenario, "--no-record", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    init = json.loads((out / "summary.json").read_text())["init"]
    g = init["handover"]["gain"]  # the run table says it too (4 digits)
    line = f"gain {g['last_settle'][0]:.4g} -> {g['first_run'][0]:.4g} A/rad"
    assert f"handover at t = 0: {init['handover']['rule']}, {line}" in res.stdout
    return init


def _ratio(h: dict, key: str) -> float:
    """Largest |jump| / |last settle step| over the channels."""
    jump = np.abs(np.asarray(h[key]["jump"]))
    step = np.abs(np.asarray(h[key]["settle_step"]))
    sel = jump > 1e-12  # a channel that does not move (no jump, no step) is continuous
    return float(np.max(jump[sel] / step[sel])) if sel.any() else 0.0


@pytest.mark.parametrize(
    ("scenario", "gain_before", "gain_after"),
    [("manutec_r3_fc_mimo", 984.0, 619.8), ("manutec_r3_fc_reldeg2", 2807.6, 1771.2)],
)
def test_restart_jumps_and_continuous_does_not(
    tmp_path: Path, scenario: str, gain_before: float, gain_after: float
) -> None:
    h = _init(tmp_path / "restart", scenario)["handover"]
    assert h["rule"] == "restart"
    # the paper's restart: the gain falls to ∂F0's value (tolerance: the printed 4 digits)
    assert h["gain"]["last_settle"][0] == pytest.approx(gain_before, abs=0.1)
    assert h["gain"]["first_run"][0] == pytest.approx(gain_after, abs=0.1)
    assert _ratio(h, "gain") > 100 and _ratio(h, "command") > 50

    h = _init(tmp_path / "continuous", scenario, "init.handover=continuous")["handover"]
    assert h["rule"] == "continuous"
    assert h["gain"]["last_settle"][0] == pytest.approx(gain_before, abs=0.1)
    assert _ratio(h, "gain") <= STEP_TOL
    assert _ratio(h, "command") <= STEP_TOL


def test_reldeg2_restart_drops_the_holding_current(tmp_path: Path) -> None:
    """Axis 2 loses 37 % of its holding current at t = 0 under the restart."""
    h = _init(tmp_path, "manutec_r3_fc_reldeg2")["handover"]["command"]
    before, after = h["last_settle"][1], h["first_run"][1]
    assert 1.0 - after / before == pytest.approx(0.37, abs=0.01)  # 0.01: the 2 digits


def test_continuous_is_the_same_in_the_compiled_and_the_python_law() -> None:
    """The compiled loop's funnel tables follow the carried-on funnel as the class does."""
    sc = load_scenario("manutec_r3_fc_mimo", ["init.handover=continuous", "timing.duration_s=0.2"])
    fast, slow = simulate(sc), simulate(sc, engine_law="python")
    assert fast.engine["law"] == "compiled" and slow.engine["law"] == "python"
    for key in ("funnel/boundary_upper", "funnel/gain", "input/command"):
        np.testing.assert_array_equal(fast.traces[key], slow.traces[key])
    # the funnel went on: at t = 0 it is narrower than ∂F0 (1 deg)
    assert fast.traces["funnel/boundary_upper"][0, 0] < np.deg2rad(1.0) * 0.9


def test_handover_not_allowed_is_one_line_exit_2_nothing_written(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = CliRunner().invoke(
        main, ["run", "manutec_r3_fc_mimo", "--set", "init.handover=smooth", "--out", str(out)]
    )
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert "init.handover" in lines[0] and "'smooth'" in lines[0]
    assert "'restart'" in lines[0] and "'continuous'" in lines[0]
    assert not out.exists()


def test_continuous_across_a_reference_step_is_refused(tmp_path: Path) -> None:
    """Speed steps at t = 0 (two-mass): the funnel cannot go on across them; one line, exit 2."""
    out = tmp_path / "run"
    args = ["run", "two_mass_fc", "--out", str(out), "--set", "init.mode=settle"]
    args += ["--set", "init.settle_s=0.2", "--set", "init.handover=continuous"]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "init.handover = 'continuous'" in lines[0], res.output
    assert "steps at t = 0" in lines[0] and "'restart'" in lines[0]
    assert not out.exists()
