"""The run loop: no global callback, determinism, zero-order hold, warnings, sensors, metrics."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from funnel_mj import FunnelMjError
from funnel_mj.outputs.metrics import compute_metrics, step_response
from funnel_mj.plants.sensors import Sensor, SensorSpec
from funnel_mj.runner.simulation import SimulationError, simulate
from funnel_mj.scenario import load_scenario

SHORT = ["timing.duration_s=0.3"]


def test_no_global_callback_is_left_installed() -> None:
    before = mujoco.get_mjcb_control()
    simulate(load_scenario("manutec_r3_fc_mimo", SHORT))
    assert mujoco.get_mjcb_control() is before is None


def test_same_scenario_and_seed_give_identical_traces() -> None:
    over = ["timing.duration_s=0.5"]
    a = simulate(load_scenario("two_mass_fc", over)).traces
    b = simulate(load_scenario("two_mass_fc", over)).traces
    c = simulate(load_scenario("two_mass_fc", over, seed=7)).traces
    for name, arr in a.items():
        np.testing.assert_array_equal(arr, b[name])  # bit-identical
    assert not np.array_equal(a["funnel/error"], c["funnel/error"])  # the seed drives the noise


def test_zero_order_hold_every_n_steps() -> None:
    r = simulate(load_scenario("manutec_r3_fc_mimo", [*SHORT, "timing.control_every=4"]))
    tr = r.traces
    assert len(tr) == 150  # 600 physics steps / 4
    np.testing.assert_array_equal(np.diff(tr.step), 4)
    assert r.setup.control_dt == pytest.approx(4 * r.setup.dt)


def test_mujoco_warning_stops_the_run_naming_time_and_joint(tmp_path: Path) -> None:
    f = tmp_path / "wild.toml"
    f.write_text(
        """
name = "wild"
[model]
name = "manutec_r3"
[timing]
duration_s = 1.0
[plant]
[reference]
kind = "quintic"
start_deg = [-30.0, 80.0, 65.0, -20.0, -90.0, 10.0]
end_deg = [50.0, -15.0, -55.0, -75.0, 100.0, -70.0]
duration_s = 0.5
[controller]
kind = "pid"
kp = 1e14
"""
    )
    with pytest.raises(SimulationError, match=r"t = \d+\.\d+ s: MuJoCo warning .*joint '\w+'"):
        simulate(load_scenario(str(f)))


def test_sensor_noise_quantisation_delay_seeded() -> None:
    spec = SensorSpec(noise_std=0.1, quantum=0.05, delay_samples=2)
    s1, s2 = Sensor(spec, np.random.default_rng(3)), Sensor(spec, np.random.default_rng(3))
    xs = [np.full(4, float(k)) for k in range(5)]
    y1, y2 = [s1(x) for x in xs], [s2(x) for x in xs]
    np.testing.assert_array_equal(np.array(y1), np.array(y2))
    q = np.array(y1) / 0.05
    np.testing.assert_allclose(q, np.round(q), atol=1e-9)  # on the quantisation grid
    # delay 2: the first outputs repeat the first sample, then x_{k−2} (+ noise ≤ 5σ)
    assert np.all(np.abs(y1[4] - 2.0) < 0.6) and np.all(np.abs(y1[1] - 0.0) < 0.6)
    with pytest.raises(FunnelMjError, match=r"sensor\.noise_std = -1"):
        SensorSpec(noise_std=-1)


def test_metrics_of_paper_run_and_step_response() -> None:
    r = simulate(load_scenario("manutec_r3_fc_mimo", SHORT))
    m = compute_metrics(r)
    v = m.values
    assert len(v["max_abs_error_motor_rad"]) == 6 and len(v["max_abs_error_link_rad"]) == 6
    np.testing.assert_allclose(
        v["max_abs_error_motor_rad"], np.abs(r.traces["tracking/error_motor"]).max(axis=0)
    )
    assert v["funnel_violations"] == 0 and v["min_funnel_margin"][0] > 0
    assert m.bounds["max_abs_error_motor_deg"]["ok"]
    # first-order step 1 − exp(−t/τ): rise 10–90 % = τ·ln 9, 2 % settling = τ·ln 50
    t = np.arange(0, 5, 1e-4)
    sr = step_response(t, 1 - np.exp(-t / 0.2), 0.0, 5.0, 0.0, 1.0)
    assert sr["rise_time_s"] == pytest.approx(0.2 * np.log(9), abs=2e-4)
    assert sr["settling_time_s"] == pytest.approx(0.2 * np.log(50), abs=2e-4)
    assert sr["overshoot_pct"] == 0.0
