"""Disturbances on the arm (payload pick-up, force impulse, sensor dropout) and encoder sensing.

Real MuJoCo runs of the Manutec r3 through the one engine; the expected values come from the
model's own Jacobian and mass matrix at the end of the run.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest
from click.testing import CliRunner

from funnel_mj.cli import main
from funnel_mj.errors import FunnelMjError
from funnel_mj.outputs.columnar import traces_from_parquet
from funnel_mj.plants.arm import ArmPlant
from funnel_mj.runner.simulation import SimulationError, simulate
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build
from funnel_mj.sweeps.rows import run_batch
from funnel_mj.sweeps.run import make_plan

POSE = "[-30.0, 80.0, 65.0, -20.0, -90.0, 10.0]"  # the packaged move's start [deg]
HOLD = [f"reference.end_deg={POSE}"]  # hold the start pose (a move of zero length)
SEEN = str(Path(__file__).with_name("seen_law.py")) + ":SeenPD"


def _payload(t: float, m: float = 5.0, off: str = "[0.0, 0.0, 0.1]") -> str:
    return f'disturbance=[{{kind="payload", t_s={t}, mass_kg={m}, offset_m={off}}}]'


def test_payload_adds_its_weight_to_the_holding_current() -> None:
    # P-PI (integral action) holds the pose; without friction the holding current is unique
    over = [*HOLD, "timing.duration_s=3.0", "plant.friction_scale=0.0", _payload(1.0)]
    r = simulate(load_scenario("manutec_r3_ppi", over), progress=False)
    t, u = r.traces.time, r.traces["input/applied"]
    du = u[t > 2.5].mean(0) - u[(t > 0.5) & (t < 1.0)].mean(0)  # settled after / before [A]
    p = r.setup.plant
    m, d = p.model, p.data
    mujoco.mj_forward(m, d)
    ball = m.body("payload1").id
    jac = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jac, None, d.xipos[ball], m.body("link6").id)
    tau = jac.T @ (-m.body_mass[ball] * m.opt.gravity)  # J^T m g at the ball's centre [N·m]
    expected = tau[p.link_vadr] / p.gear  # each motor holds its link's share [A]
    assert np.abs(expected).max() > 0.4  # the payload matters (axes 3 and 5: ~0.45 A)
    # 1 % of the largest change: the weld's 0.3 mrad tilt and the loop's residual motion
    np.testing.assert_allclose(du, expected, atol=0.01 * np.abs(expected).max())
    assert r.traces["disturbance/active"][t < 1.0].max() == 0.0
    assert r.traces["disturbance/active"][t >= 1.0].min() == 1.0


def test_impulse_momentum_shows_in_the_link_velocities() -> None:
    base = [*HOLD, "timing.duration_s=0.502"]  # ends when the 2 ms impulse does
    imp = 'disturbance=[{kind="impulse", t_s=0.5, duration_s=0.002, force_n=[0.0, 0.0, -2500.0]}]'
    r0 = simulate(load_scenario("manutec_r3_ppi", base), progress=False)
    r1 = simulate(load_scenario("manutec_r3_ppi", [*base, imp]), progress=False)
    p = r1.setup.plant
    m, d = p.model, p.data
    mujoco.mj_forward(m, d)
    mass = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, mass)
    got = mass @ (d.qvel - r0.setup.plant.data.qvel)  # generalised momentum the impulse added
    # per axis: link + rotor (the gear spring only moves momentum between the two)
    axis = got[p.link_vadr] + np.where(p.elastic, got[p.motor_vadr], 0.0)
    jac = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jac, None, d.site_xpos[m.site("flange").id], m.body("link6").id)
    expected = (jac.T @ np.array([0.0, 0.0, -2500.0]) * 0.002)[p.link_vadr]  # J^T ∫F dt [N·m·s]
    assert np.abs(expected).max() > 5.0
    # 3 % of the largest: the controller and gravity act during the 2 ms, the arm moves a little
    np.testing.assert_allclose(axis, expected, atol=0.03 * np.abs(expected).max())
    force = r1.traces["disturbance/force_n"]
    assert force[r1.traces.time >= 0.5, 2].min() == -2500.0 and force[:, :2].max() == 0.0


def _seen(over: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray, object]:
    law = [
        'controller={kind="python", entry="' + SEEN + '", params={kp=200.0, kd=2.0}}',
        "init.mode=rest",
    ]
    r = simulate(load_scenario("manutec_r3_fc_mimo", [*law, *over]), progress=False)
    seen = r.setup.law.seen  # type: ignore[attr-defined]
    t = np.array([s[0] for s in seen])
    return t, np.array([s[1] for s in seen]), np.array([s[2] for s in seen]), r


def test_dropout_holds_every_measurement_the_law_sees() -> None:
    drop = 'disturbance=[{kind="dropout", t_s=0.5, duration_s=0.05}]'
    t, pos, vel, r = _seen(["timing.duration_s=0.7", "sensors.vel.noise_std=1e-3", drop])
    inside = (t >= 0.5 - 1e-12) & (t < 0.55 - 1e-12)
    assert inside.sum() == 100  # 50 ms at 0.5 ms
    k = np.flatnonzero(inside)
    assert (pos[k] == pos[k[0] - 1]).all() and (vel[k] == vel[k[0] - 1]).all()  # held exactly
    assert (np.abs(pos[k[-1] + 1] - pos[k[0] - 1]) > 1e-6).any()  # fresh values after it
    assert (np.diff(pos[: k[0]], axis=0) != 0).any(axis=1).all()  # moving before it
    assert (r.traces["disturbance/active"][:, 0] == inside).all()  # type: ignore[attr-defined]


def test_encoder_speed_is_the_quantised_position_difference() -> None:
    enc = ["sensors.velocity='encoder_difference'", "sensors.encoder_counts_per_rev=4096"]
    _, pos, vel, _ = _seen(["timing.duration_s=0.5", "timing.control_every=2", *enc])
    ratio = np.array([105.0, 210.0, 60.0, 99.0, 79.2, 99.0])  # |i|, models/manutec_r3/README.md
    quantum = 2 * np.pi / (4096 * ratio)  # [rad] in link units
    counts = pos / quantum
    np.testing.assert_allclose(counts, np.rint(counts), atol=1e-6)  # whole encoder counts
    period = 2 * 0.0005  # control_every · timestep [s]
    np.testing.assert_array_equal(vel[1:], (pos[1:] - pos[:-1]) / period)
    assert (vel[0] == 0).all() and np.abs(vel).max() > 0.1  # no difference at the first sample


def test_compiled_and_python_laws_see_the_same_disturbed_sensors() -> None:
    over = [
        "timing.duration_s=0.3", "sensors.velocity='encoder_difference'",
        "sensors.encoder_counts_per_rev=[4096, 4096, 4096, 2048, 2048, 2048]",
        "sensors.pos.noise_std=2e-5",
        'disturbance=[{kind="dropout", t_s=0.1, duration_s=0.01},'
        '{kind="impulse", t_s=0.15, duration_s=0.01, force_n=[0.0, 50.0, 0.0]},'
        '{kind="payload", t_s=0.2, mass_kg=2.0}]',
    ]  # fmt: skip
    sc = load_scenario("manutec_r3_fc_mimo", over)
    a = simulate(sc, progress=False)
    b = simulate(sc, progress=False, engine_law="python")
    assert a.engine["law"] == "compiled" and b.engine["law"] == "python"
    for name in a.traces.signals:
        np.testing.assert_array_equal(a.traces[name], b.traces[name], err_msg=name)


def test_a_zero_impulse_leaves_the_traces_bit_for_bit() -> None:
    # the event machinery alone (chunks cut at the events, kinematics read) changes nothing
    base = ["timing.duration_s=0.3"]
    zero = 'disturbance=[{kind="impulse", t_s=0.1003, duration_s=0.05, force_n=[0.0, 0.0, 0.0]}]'
    a = simulate(load_scenario("manutec_r3_fc_mimo", base), progress=False)
    b = simulate(load_scenario("manutec_r3_fc_mimo", [*base, zero]), progress=False)
    for name in a.traces.signals:
        np.testing.assert_array_equal(a.traces[name], b.traces[name], err_msg=name)
    assert set(b.traces.signals) - set(a.traces.signals) == {
        "disturbance/active", "disturbance/force_n",
    }  # fmt: skip


FAULT = 'disturbance=[{kind="sensor_fault", sensor="pos", joint="joint2", t_s=0.2}]'
PY_LAW = ['controller={kind="python", entry="' + SEEN + '", params={kp=200.0, kd=2.0}}']


@pytest.mark.parametrize("law", [[], PY_LAW], ids=["compiled", "python"])
def test_a_sensor_fault_stops_the_run_with_one_line_and_keeps_its_rows(
    tmp_path: Path, law: list[str]
) -> None:
    out = tmp_path / "run"
    sets = [*law, "init.mode=rest", "timing.duration_s=0.3", FAULT]
    args = ["run", "manutec_r3_fc_mimo", "--no-record", "--out", str(out)]
    res = CliRunner().invoke(main, [*args, *(x for s in sets for x in ("--set", s))])
    assert res.exit_code == 1, res.output  # a failed run, not bad input
    line = f"sensor pos (joint2) returned NaN at t = 0.2 s; outputs kept up to 0.1995 s in {out}/"
    assert res.stderr.strip() == f"error: {line}"
    summ = json.loads((out / "summary.json").read_text())
    assert summ["engine"]["law"] == ("python" if law else "compiled")
    assert summ["passed"] is False and summ["failure"].startswith("sensor pos (joint2)")
    tr = traces_from_parquet(out / "traces.parquet")
    assert len(tr) == 400 and tr.time[-1] < 0.2  # 0.2 s at 0.5 ms: every sample before it
    assert np.isfinite(tr["tracking/position_motor"]).all()
    assert np.isfinite(tr["input/applied"]).all()


def test_a_compiled_law_that_does_not_check_its_input_stops_at_the_fault(tmp_path: Path) -> None:
    # the docs' compiled PID returns NaN with code 0: the loop still names the sensor and
    # drops the row the law wrote for the faulted sample
    shutil.copy(Path(__file__).parents[1] / "docs" / "my_pid_compiled.py", tmp_path)
    entry = f"{tmp_path / 'my_pid_compiled.py'}:CompiledMotorPID"
    law = (
        f'controller={{kind="python", entry="{entry}", params={{kp=2000.0, ki=20000.0, kd=40.0}}}}'
    )
    sc = load_scenario("manutec_r3_ppi", [law, "timing.duration_s=0.3", FAULT])
    with pytest.raises(
        SimulationError, match=r"^sensor pos \(joint2\) returned NaN at t = 0.2 s$"
    ) as exc:
        simulate(sc, progress=False)
    part = exc.value.partial
    assert part.engine["law"] == "compiled" and len(part.traces) == 400
    assert np.isfinite(part.traces["input/command"]).all()


def test_a_sensor_fault_names_the_sensor_for_the_funnel_class_and_in_a_sweep() -> None:
    # the funnel law's own Python class: the sensor is named, not the funnel error
    vel = 'disturbance=[{kind="sensor_fault", sensor="vel", t_s=0.1, duration_s=0.05}]'
    sc = load_scenario("manutec_r3_fc_mimo", ["timing.duration_s=0.2", vel])
    with pytest.raises(
        SimulationError, match=r"^sensor vel \(all axes\) returned NaN at t = 0.1 s$"
    ):
        simulate(sc, progress=False, engine_law="python")
    plan = make_plan(
        "manutec_r3_fc_mimo", 2, [], seed=0, overrides=["timing.duration_s=0.3", FAULT]
    )
    table = run_batch(plan.scenario, plan.vary, plan.seed, range(2), nthread=1)
    assert table["failed"].all()
    assert list(table["reason"]) == ["sensor pos (joint2) returned NaN at t = 0.2 s"] * 2
    np.testing.assert_array_equal(table["fail_time_s"], 0.2)


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ('disturbance=[{kind="wind", t_s=1.0}]', "disturbance[0].kind = 'wind'"),
        (
            'disturbance=[{kind="dropout", t_s=-0.1, duration_s=0.1}]',
            "disturbance[0].t_s = -0.1: Input should be greater than or equal to 0",
        ),
        ('disturbance=[{kind="dropout", t_s=nan, duration_s=0.1}]', "disturbance[0].t_s = nan"),
        (
            'disturbance=[{kind="dropout", t_s=1.0, duration_s=0.0}]',
            "disturbance[0].duration_s = 0.0: Input should be greater than 0",
        ),
        (
            'disturbance=[{kind="impulse", t_s=1.0, duration_s=0.1, force_n=[1.0, 2.0]}]',
            "disturbance[0].force_n: [1.0, 2.0]: expected 3 values",
        ),
        ("sensors.velocity='tacho'", "'tacho': Input should be 'sensor' or 'encoder_difference'"),
        (
            'disturbance=[{kind="sensor_fault", sensor="acc", t_s=1.0}]',
            "disturbance[0].sensor = 'acc': Input should be 'pos' or 'vel'",
        ),
        (
            'disturbance=[{kind="sensor_fault", sensor="pos", joint="axis9", t_s=1.0}]',
            "disturbance[0].joint = 'axis9': not an axis of the arm; allowed: 'joint1' … "
            "'joint6' (or 'axis1' … 'axis6'), or leave it out (every axis)",
        ),
        (
            'disturbance=[{kind="sensor_fault", sensor="pos", t_s=-0.5}]',
            "disturbance[0].t_s = -0.5: Input should be greater than or equal to 0",
        ),
        ("sensors.encoder_counts_per_rev=0", "sensors.encoder_counts_per_rev: 0: counts"),
    ],
)
def test_bad_disturbance_or_sensor_is_one_line_and_exit_2(
    tmp_path: Path, setting: str, message: str
) -> None:
    out = tmp_path / "run"
    res = CliRunner().invoke(
        main, ["run", "manutec_r3_fc_mimo", "--set", setting, "--out", str(out)]
    )
    assert res.exit_code == 2
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not out.exists()


def test_disturbances_on_the_servo_and_encoders_without_gear_ratios_are_refused() -> None:
    with pytest.raises(FunnelMjError, match=r"disturbances act on arm plants only"):
        simulate(
            load_scenario(
                "two_mass_fc", ['disturbance=[{kind="dropout", t_s=1.0, duration_s=0.1}]']
            )
        )
    with pytest.raises(FunnelMjError, match=r"only arm plants have an encoder"):
        simulate(load_scenario("two_mass_fc", ["sensors.velocity='encoder_difference'"]))


@pytest.mark.parametrize("name", ["manutec_r3_fc_mimo", "ur5_fc_mimo"])
def test_inertia_scale_triples_the_link_inertia_and_keeps_the_weight(name: str) -> None:
    a = build(load_scenario(name)).plant
    b = build(load_scenario(name, ["plant.inertia_scale=3.0"])).plant
    assert isinstance(a, ArmPlant) and isinstance(b, ArmPlant)
    ma, mb = a.model, b.model
    for k in range(1, a.n_channels + 1):
        body = ma.jnt_bodyid[ma.joint(f"joint{k}").id]
        np.testing.assert_allclose(mb.body_inertia[body], 3.0 * ma.body_inertia[body], rtol=1e-12)
    np.testing.assert_array_equal(mb.body_mass, ma.body_mass)
    np.testing.assert_array_equal(mb.body_ipos, ma.body_ipos)
    q0 = load_scenario(name).reference.start  # [rad]
    # the same holding currents: gravity does not see the rotational inertia (1e-9 A: rounding)
    np.testing.assert_allclose(b.rest_state(q0), a.rest_state(q0), rtol=0, atol=1e-9)
