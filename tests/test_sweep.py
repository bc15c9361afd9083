"""Sweeps: each row equals the single run of its plant; Dask, Parquet, resume and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.errors import FunnelMjError
from funnel_mj.outputs.columnar import read_sweep_table, write_sweep_table
from funnel_mj.outputs.metrics import compute_metrics
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build
from funnel_mj.sweeps.params import draw_parameters, noise_rng
from funnel_mj.sweeps.plants import plant_overrides
from funnel_mj.sweeps.rows import run_batch
from funnel_mj.sweeps.run import make_plan, run_sweep

ARM = ["timing.duration_s=0.2", "sensors.pos.noise_std=2e-5", "sensors.vel.noise_std=1e-3"]
ARM_VARY = [
    "payload_mass_kg=uniform(0,15)",
    "payload_offset_m=ball(0.3)",
    "stiffness_scale[*]=uniform(0.5,2)",
    "damping_scale=loguniform(0.5,2)",
    "friction_scale=uniform(0.5,3)",
    "rotor_inertia_scale=normal(1,0.1)",
]
SMALL = ["payload_mass_kg=uniform(0,15)", "stiffness_scale=uniform(0.5,2)"]


def _same(a: dict, b: dict) -> bool:
    if list(a) != list(b):
        return False
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.dtype != y.dtype or not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
            return False
    return True


def _single(name: str, overrides: list[str], seed: int, sim: int) -> tuple[dict, bool, list]:
    sc = load_scenario(name, overrides)
    result = simulate(sc, setup=build(sc, rng=noise_rng(seed, sim)), progress=False)
    m = compute_metrics(result)
    return m.values, m.passed, m.channels


def test_arm_batch_equals_single_runs_bit_for_bit() -> None:
    plan = make_plan("manutec_r3_fc_mimo", 3, ARM_VARY, seed=7, overrides=ARM)
    table = run_batch(plan.scenario, plan.vary, plan.seed, [0, 1, 2], nthread=2)
    for i in range(3):
        values, passed, joints = _single(
            "manutec_r3_fc_mimo", ARM + plant_overrides(plan.scenario, table, i), 7, i
        )
        for key in ("max_abs_error_motor_deg", "max_abs_error_link_deg"):
            assert [table[f"{key}[{j}]"][i] for j in joints] == values[key]
            assert table[key][i] == max(values[key])
        assert table["max_gain"][i] == max(values["max_gain"])  # the worst gain channel
        assert table["peak_input"][i] == max(values["peak_input"])
        assert table["funnel_violations"][i] == values["funnel_violations"]
        assert bool(table["passed"][i]) == passed


def test_link_mass_scale_matches_single_runs_to_roundoff() -> None:
    # the compiler re-diagonalises the scaled full link inertia (≤ 2 ulp in body_inertia and
    # body_iquat) where the batch scales the compiled principal inertia: round-off, no more
    sc_set = ["timing.duration_s=0.2"]
    plan = make_plan("manutec_r3_fc_siso", 2, ["link_mass_scale=uniform(0.7,1.4)"], 3, 8, sc_set)
    table = run_batch(plan.scenario, plan.vary, plan.seed, [0, 1], nthread=1)
    for i in range(2):
        values, _, _ = _single(
            "manutec_r3_fc_siso", sc_set + plant_overrides(plan.scenario, table, i), 3, i
        )
        np.testing.assert_allclose(
            table["max_abs_error_motor_deg"][i], max(values["max_abs_error_motor_deg"]), rtol=1e-9
        )


def test_two_mass_batch_equals_single_runs() -> None:
    over = ["timing.duration_s=0.3"]
    vary = ["theta_a_scale=uniform(0.5,4)", "c_scale=uniform(0.5,2)", "a_bl=uniform(0,0.05)"]
    vary.append("m_nf0_scale=choice(0.5,1,2)")
    plan = make_plan("two_mass_fc", 3, vary, seed=5, overrides=over)
    table = run_batch(plan.scenario, plan.vary, plan.seed, [0, 1, 2], nthread=2)
    for i in range(3):
        values, passed, _ = _single(
            "two_mass_fc", over + plant_overrides(plan.scenario, table, i), 5, i
        )
        assert table["max_abs_error_load_rad_s"][i] == values["max_abs_error_load_rad_s"][0]
        assert table["max_gain"][i] == max(values["max_gain"])  # the worst gain channel
        assert table["funnel_violations"][i] == values["funnel_violations"]
        assert bool(table["passed"][i]) == passed
        # the only non-bit-identical column: a running sum here, NumPy's pairwise sum there
        np.testing.assert_allclose(table["iae_load_rad"][i], values["iae_load_rad"], rtol=1e-13)


def test_without_vary_rows_are_the_nominal_plant_with_their_own_noise() -> None:
    over = ["timing.duration_s=0.1", "sensors.omega_a.noise_std=0.01"]
    plan = make_plan("two_mass_fc", 2, [], seed=6, overrides=over)
    table = run_batch(plan.scenario, plan.vary, plan.seed, [0, 1], nthread=2)
    for i in range(2):
        values, _, _ = _single("two_mass_fc", over, 6, i)
        assert table["iae_load_rad"][i] == values["iae_load_rad"]
    assert table["iae_load_rad"][0] != table["iae_load_rad"][1]  # each its own noise stream


def test_draws_depend_on_seed_and_index_only() -> None:
    plan = make_plan("manutec_r3_fc_mimo", 8, ARM_VARY, seed=1)
    full = draw_parameters(plan.vary, 1, range(8))
    part = draw_parameters(plan.vary, 1, [5, 6])
    assert all(np.array_equal(full[k][5:7], part[k]) for k in full)
    offset = np.stack([full[f"payload_offset_m[{c}]"] for c in "xyz"], 1)
    assert np.all(np.linalg.norm(offset, axis=1) <= 0.3)
    assert np.all((full["stiffness_scale[3]"] >= 0.5) & (full["stiffness_scale[3]"] < 2))


def test_failed_simulation_is_recorded_not_fatal() -> None:
    vary = ["stiffness_scale=choice(1,300)"]  # 300× stiffer springs diverge at 0.5 ms
    over = ["timing.duration_s=0.25", "init.mode=rest"]  # rest: they diverge after t = 0
    plan = make_plan("manutec_r3_fc_mimo", 4, vary, seed=0, overrides=over)
    table = run_batch(plan.scenario, plan.vary, plan.seed, range(4), nthread=2)
    stiff = table["stiffness_scale"] == 300
    assert stiff.any() and (~stiff).any()
    assert np.array_equal(table["failed"], stiff)
    # the reason is the message the single run of that plant stops with
    assert all("MuJoCo warning mjWARN_BADQACC" in r for r in table["reason"][stiff])
    assert not table["passed"][stiff].any() and table["passed"][~stiff].all()
    assert np.all(table["fail_time_s"][stiff] > 0)
    # a failed row keeps the metrics of the samples before the failure: finite, and the
    # diverging plant's error is already far larger than the healthy plants' (> 10x)
    err = table["max_abs_error_motor_deg[joint1]"]
    assert np.all(np.isfinite(err[stiff]))
    assert err[stiff].min() > 10 * err[~stiff].max()


def test_dask_local_cluster_equals_local_run() -> None:
    over = ["timing.duration_s=0.1"]
    local = make_plan("manutec_r3_fc_mimo", 6, SMALL, seed=2, chunk_size=6, overrides=over)
    dask = make_plan("manutec_r3_fc_mimo", 6, SMALL, seed=2, chunk_size=2, overrides=over)
    a = run_sweep(local)
    b = run_sweep(dask, dask_local=2)
    assert a is not None and b is not None and _same(a, b)


def test_ctrl_c_stops_the_running_plants_of_a_chunk() -> None:
    # two 1000 s plants (2 M steps, ~7 s of CPU each on a quiet machine): an interrupt after
    # 0.3 s ends the chunk at the running plants' next check, not at their end
    import _thread
    import threading
    import time

    over = ["timing.duration_s=1000", "timing.control_every=10"]
    plan = make_plan("two_mass_fc", 2, [], overrides=over)
    threading.Timer(0.3, _thread.interrupt_main).start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_batch(plan.scenario, plan.vary, plan.seed, [0, 1], nthread=2)
    # generous for a loaded machine; without the check it lasts until both runs end (> 6 s)
    assert time.perf_counter() - t0 < 4.0


def test_parquet_round_trip(tmp_path: Path) -> None:
    plan = make_plan("manutec_r3_fc_mimo", 3, SMALL, overrides=["timing.duration_s=0.05"])
    table = run_sweep(plan)
    assert table is not None
    table["reason"][1] = "MuJoCo warning (bad qacc)"
    table["max_gain"][2] = np.nan
    path = write_sweep_table(table, tmp_path / "t.parquet", {"funnel_mj.sweeps.run": "{}"})
    back, meta = read_sweep_table(path)
    assert _same(table, back) and meta["funnel_mj.sweeps.run"] == "{}"


def test_resume_after_interruption_equals_uninterrupted(tmp_path: Path) -> None:
    over = ["timing.duration_s=0.05"]
    plan = make_plan("manutec_r3_fc_mimo", 7, SMALL, seed=4, chunk_size=2, overrides=over)
    whole = run_sweep(plan)
    assert run_sweep(plan, tmp_path, max_chunks=1) is None
    calls = []

    def interrupt(done: float) -> None:
        calls.append(done)
        if done >= 4.5:  # Ctrl-C in the middle of the third chunk
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(plan, tmp_path, progress=interrupt)
    chunks = sorted(p.name for p in (tmp_path / "chunks").iterdir())
    assert chunks == ["chunk_0000.parquet", "chunk_0001.parquet"]
    resumed = run_sweep(plan, tmp_path)
    assert whole is not None and resumed is not None and _same(whole, resumed)
    on_disk, _ = read_sweep_table(tmp_path / "sweep.parquet")
    assert _same(whole, on_disk)
    other = make_plan("manutec_r3_fc_mimo", 7, SMALL, seed=5, chunk_size=2, overrides=over)
    with pytest.raises(FunnelMjError, match=r"other arguments \(--seed: 4 there, 5 here\)"):
        run_sweep(other, tmp_path)


@pytest.mark.parametrize(
    ("item", "match"),
    [
        (
            "stifness_scale=uniform(0.5,2)",
            r"unknown parameter; valid parameters: \['control_every', 'damping_scale'",
        ),
        ("stiffness_scale=uniform(2,2)", "empty range"),
        ("stiffness_scale=uniform(-1,2)", "stiffness_scale must be > 0, got -1"),
        ("stiffness_scale=-0.5", "stiffness_scale must be > 0"),
        ("stiffness_scale[5]=uniform(0.5,2)", r"no axis 5; allowed: \[1, 2, 3\]"),
        ("payload_offset_m=uniform(0,0.3)", r"allowed: ball\(r\)"),
        ("friction_scale=beta(1,2)", "unknown distribution"),
        ("payload_mass_kg", "expected key=distribution"),
    ],
)
def test_invalid_vary_raises(item: str, match: str) -> None:
    with pytest.raises(FunnelMjError, match=match):
        make_plan("manutec_r3_fc_mimo", 4, [item])


def test_two_mass_keys_are_listed() -> None:
    with pytest.raises(FunnelMjError, match=r"valid parameters: \['a_bl', 'c_scale'"):
        make_plan("two_mass_fc", 4, ["payload_mass_kg=1"])


def test_cli_sweep_bad_vary_exits_2_with_one_line(tmp_path: Path) -> None:
    r = CliRunner().invoke(main, ["sweep", "manutec_r3_fc_mimo", "--n", "4", "--vary", "x=1"])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: --vary 'x=1': unknown parameter")


def test_cli_sweep_writes_table_and_summary(tmp_path: Path) -> None:
    args = ["sweep", "manutec_r3_fc_mimo", "--n", "3", "--chunk", "2", "--out", str(tmp_path)]
    args += ["--vary", "payload_mass_kg=uniform(0,15)", "--set", "timing.duration_s=0.05"]
    r = CliRunner().invoke(main, [*args, "--no-progress"])
    assert r.exit_code == 0, r.output
    assert "passed 3/3" in r.output and "worst cases" in r.output
    table, meta = read_sweep_table(tmp_path / "sweep.parquet")
    assert table["sim"].tolist() == [0, 1, 2] and "funnel_mj.sweeps.run" in meta
    again = CliRunner().invoke(main, [*args, "--no-progress", "--seed", "9"])
    assert again.exit_code == 2 and "other arguments (--seed: 0 there, 9 here)" in again.output


@pytest.mark.parametrize(
    ("name", "extra"),
    [("manutec_r3_fc_mimo", ["payload_mass_kg=uniform(0,15)"]), ("two_mass_fc", []),
     ("manutec_r3_fc_sampled", [])],
)  # fmt: skip
def test_control_every_rows_equal_single_runs_at_their_period(name: str, extra: list[str]) -> None:
    # simulations grouped by period into separate batches inside one sweep; every row records its
    # period and equals the single run of the same plant at that period, bit for bit
    sets = ["timing.duration_s=0.3", *(ARM[1:] if "manutec" in name else [])]
    plan = make_plan(name, 4, ["control_every=grid(1,8,2)", *extra], seed=3, overrides=sets)
    table = run_batch(plan.scenario, plan.vary, plan.seed, [0, 1, 2, 3], nthread=1)
    assert table["sim"].tolist() == [0, 1, 2, 3] and table["control_every"].tolist() == [1, 8, 2, 1]
    dt = build(plan.scenario).dt
    assert table["control_period_s"].tolist() == [k * dt for k in (1, 8, 2, 1)]
    key = "max_abs_error_motor_deg" if "manutec" in name else "max_abs_error_load_rad_s"
    for i in range(4):
        over = plant_overrides(plan.scenario, table, i)
        assert f"timing.control_every={table['control_every'][i]}" in over
        values, passed, _ = _single(name, sets + over, 3, i)
        assert table[key][i] == max(np.atleast_1d(values[key]))
        assert table["max_gain"][i] == max(values["max_gain"])  # the worst gain channel
        assert table["funnel_violations"][i] == values["funnel_violations"]
        assert bool(table["passed"][i]) == passed


def test_cli_sweep_over_control_every_writes_one_row_per_simulation(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        main,
        ["sweep", "manutec_r3_fc_mimo", "--n", "7", "--set", "timing.duration_s=0.2",
         "--vary", "control_every=choice(1,2,4,8,16,32,64)", "--out", str(tmp_path)],
    )  # fmt: skip
    table, _ = read_sweep_table(tmp_path / "sweep.parquet")
    # exit 0 only when every simulation held every bound (the long periods may not)
    assert res.exit_code == (0 if all(table["passed"]) else 1), res.output
    assert len(table["sim"]) == 7
    assert set(table["control_every"].tolist()) <= {1, 2, 4, 8, 16, 32, 64}


@pytest.mark.parametrize(
    ("item", "match"),
    [
        ("control_every=choice(1,2.5)", "must be a positive integer.*got 2.5"),
        ("control_every=uniform(1,4)", "must be a positive integer.*got uniform"),
        ("control_every=0", "control_every must be > 0"),
    ],
)
def test_control_every_not_a_positive_integer_is_rejected(item: str, match: str) -> None:
    with pytest.raises(FunnelMjError, match=match):
        make_plan("two_mass_fc", 2, [item])
