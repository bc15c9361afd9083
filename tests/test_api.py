"""The public Python API: what ``from funnel_mj import …`` gives a user, and the traces' units."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

import funnel_mj
from funnel_mj import (
    FunnelMjError,
    compare,
    compute_metrics,
    load_scenario,
    simulate,
    sweep,
    traces_table,
)
from funnel_mj.outputs.columnar import traces_from_parquet, write_traces_parquet


@pytest.fixture(scope="module")
def servo_run():
    return simulate(load_scenario("two_mass_fc", ["timing.duration_s=1.0"]))


def test_runner_simulate_is_the_function_not_a_module():
    import funnel_mj.runner as runner

    assert callable(runner.simulate)
    assert runner.simulate is funnel_mj.simulate


def test_issue_one_liner_prints_readable_metrics():
    code = (
        "from funnel_mj import load_scenario, simulate; "
        "r = simulate(load_scenario('two_mass_fc')); print(r.metrics)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "iae_load_rad [rad]" in out.stdout  # name and unit on one line
    assert "passed: True" in out.stdout
    assert "Metrics(" not in out.stdout  # not the dataclass repr


def test_result_metrics_are_compute_metrics(servo_run):
    m = servo_run.metrics
    assert m.values == compute_metrics(servo_run).values
    assert m["iae_load_rad"] == m.values["iae_load_rad"]
    assert m.kind == "two_mass"


def test_traces_table_carries_units(servo_run, tmp_path):
    tab = traces_table(servo_run.traces)
    assert tab.schema.field("time_s").metadata[b"unit"] == b"s"
    assert tab.schema.field("servo/speed_load[omega_a]").metadata[b"unit"] == b"rad/s"
    assert tab.schema.field("input/command[load]").metadata[b"unit"].decode() == "N·m"
    assert servo_run.traces.units["funnel/gain"] == "N·m·s/rad"
    col = tab.column("servo/speed_load[omega_a]").to_numpy()
    np.testing.assert_array_equal(col, servo_run.traces["servo/speed_load"][:, 0])  # bit for bit
    path = write_traces_parquet(servo_run.traces, tmp_path / "t.parquet")
    assert pq.read_schema(path).field("servo/twist[twist]").metadata[b"unit"] == b"rad"
    assert traces_from_parquet(path).units == servo_run.traces.units


def test_arm_units_are_rad_and_amperes():
    r = simulate(load_scenario("manutec_r3_ppi", ["timing.duration_s=0.01", "init.mode=rest"]))
    units = r.traces.units
    assert units["tracking/error_motor"] == "rad"
    assert units["input/command"] == "A"
    assert all(units[k] for k in r.traces.signals)  # no signal without a unit


def test_compare_runs_like_for_like_and_refuses_differences():
    c = compare(["two_mass_fc", "two_mass_lq"], {"timing.duration_s": 1.0})
    assert set(c.results) == {"two_mass_fc", "two_mass_lq"}
    assert c.worst("iae_load_rad")["two_mass_lq"] == pytest.approx(
        c.metrics["two_mass_lq"]["iae_load_rad"], rel=0, abs=0
    )
    assert "iae_load_rad [rad]" in str(c)
    with pytest.raises(FunnelMjError, match="like-for-like settings differ"):
        compare([load_scenario("two_mass_fc", ["seed=3"]), load_scenario("two_mass_lq")])


def test_sweep_gives_rows_and_summary():
    vary = ["c_scale=uniform(0.5,2)"]
    s = sweep("two_mass_fc", 3, vary, seed=1, overrides=["timing.duration_s=1.0"])
    assert len(s.rows["sim"]) == 3
    assert 0.0 <= s.pass_rate <= 1.0
    assert s.summary["n"] == 3
    assert "sweep two_mass_fc: 3 plants" in str(s)


def test_sweep_is_the_function_after_the_sweeps_package_was_imported():
    code = (
        "import funnel_mj.sweeps.plan\n"  # what any sweep or the CLI imports first
        "from funnel_mj import sweep\n"
        "import funnel_mj\n"
        "s = sweep('two_mass_fc', 2, ['c_scale=uniform(0.5,2)'], seed=1,"
        " overrides=['timing.duration_s=0.5'])\n"
        "print(len(s.rows['sim']), funnel_mj.sweep is sweep, callable(funnel_mj.sweep))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["2", "True", "True"]
