"""dm_env environment: specs, reset/step, control period, reward, and equality with simulate."""

from __future__ import annotations

import dm_env
import numpy as np
import pytest
from dm_control.rl import control
from numpy.testing import assert_allclose

from funnel_mj import FunnelMjError
from funnel_mj.runner.env import PlantPhysics, ScenarioTask, make_env
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import Scenario, load_scenario
from funnel_mj.scenario.factory import build_law

ARM_KEYS = ["motor_pos", "motor_vel", "link_pos", "link_vel", "ref_pos", "ref_vel", "ref_acc"]
EXPLICIT = ["plant.implicit_friction=false", "model.timestep_s=5e-5", "timing.control_every=4"]
SERVO_KEYS = ["omega_m", "twist", "omega_a", "ref_omega_a"]


def _task(env: control.Environment) -> ScenarioTask:
    task = env.task
    assert isinstance(task, ScenarioTask)
    return task


def _agent_run(sc: Scenario, episodes: int = 1) -> tuple[list[np.ndarray], list[float], object]:
    """Drive the env with the scenario's own control law; per episode: true states, rewards."""
    env = make_env(sc)
    task = _task(env)
    law = build_law(sc, task.plant, task.setup.control_dt, task.setup.restart_times)
    states: list[np.ndarray] = []
    rewards: list[float] = []
    for _ in range(episodes):
        ts = env.reset()
        law.reset(1, task.rest_command[None])
        rows = []
        while True:
            truth = task.plant.truth()
            rows.append(truth["motor_pos"] if task.arm else truth["omega_a"])
            if ts.last():
                break
            o = ts.observation
            if task.arm:
                meas = {"pos": o["motor_pos"][None], "vel": o["motor_vel"][None]}
                ref = {"pos": o["ref_pos"][None], "vel": o["ref_vel"][None]}
            else:
                meas = {k: o[k][None] for k in ("omega_m", "twist", "omega_a")}
                ref = {"omega_a": o["ref_omega_a"][None]}
            u = law.step(float(o["time"][0]), meas, ref, o["saturated"][None] > 0.5)
            ts = env.step(u[0])
            rewards.append(float(ts.reward))
        states.append(np.array(rows[:-1]))  # simulate records the samples before the last step
    return states, rewards, law


def test_specs_match_the_observation_arm_mimo() -> None:
    env = make_env(load_scenario("manutec_r3_fc_mimo", ["timing.duration_s=0.01"]))
    assert isinstance(env, dm_env.Environment) and isinstance(env.physics, PlantPhysics)
    a = env.action_spec()
    assert a.shape == (6,) and a.dtype == np.float64 and a.name == "motor_current"
    assert_allclose(a.maximum, 9.0) and assert_allclose(a.minimum, -9.0)
    spec = env.observation_spec()
    assert list(spec) == [*ARM_KEYS, "saturated", "time", "boundary"]
    assert spec["boundary"].shape == (1,) and spec["motor_pos"].shape == (6,)
    ts = env.reset()
    assert ts.first() and ts.reward is None and ts.discount is None
    for k, s in spec.items():
        s.validate(ts.observation[k])
    assert ts.observation["time"][0] == 0.0
    assert_allclose(ts.observation["boundary"], np.radians(1.0), rtol=1e-12)  # ∂F(0) = ∂F0


def test_specs_siso_two_mass_and_no_funnel() -> None:
    siso = make_env(load_scenario("manutec_r3_fc_siso", ["timing.duration_s=0.01"]))
    assert siso.observation_spec()["boundary"].shape == (6,)
    servo = make_env(load_scenario("two_mass_fc", ["timing.duration_s=0.01"]))
    assert list(servo.observation_spec()) == [*SERVO_KEYS, "saturated", "time", "boundary"]
    assert servo.action_spec().shape == (1,) and servo.action_spec().name == "motor_torque"
    lq = make_env(load_scenario("two_mass_lq", ["timing.duration_s=0.01"]))
    assert "boundary" not in lq.observation_spec()
    ts = lq.reset()
    for k, s in lq.observation_spec().items():
        s.validate(ts.observation[k])


def test_control_period_holds_the_command_and_the_episode_ends_on_time() -> None:
    sc = load_scenario("manutec_r3_fc_mimo", ["timing.duration_s=0.0102", "timing.control_every=5"])
    env = make_env(sc)
    task = _task(env)
    dt = task.setup.dt
    assert task.setup.n_steps == 20 and task.n_env_steps == 4
    assert env.control_timestep() == pytest.approx(5 * dt)
    ts = env.reset()
    u = task.rest_command + 0.5
    seen = []
    for k in range(task.n_env_steps):
        assert ts.observation["time"][0] == k * 5 * dt  # exactly k·dt, as in simulate
        ts = env.step(u)
        seen.append(env.physics.step_count)
        assert_allclose(task.plant.applied(), u)  # zero-order hold over the 5 physics steps
    assert seen == [5, 10, 15, 20]
    assert ts.last() and ts.discount == 1.0  # a time limit, not a terminal state
    assert env.step(u).first()  # stepping after the end starts a new episode


def test_saturation_is_reported_and_bad_actions_rejected() -> None:
    env = make_env(load_scenario("manutec_r3_fc_mimo", ["timing.duration_s=0.01"]))
    env.reset()
    ts = env.step(np.array([20.0, 0, 0, 0, 0, -20.0]))
    assert_allclose(ts.observation["saturated"], [1, 0, 0, 0, 0, 1])
    assert_allclose(_task(env).plant.applied()[[0, 5]], [9.0, -9.0])
    with pytest.raises(FunnelMjError, match=r"action: expected shape \(6,\), got \(3,\)"):
        env.step(np.zeros(3))
    with pytest.raises(FunnelMjError, match="must be finite"):
        env.step(np.full(6, np.nan))


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("manutec_r3_fc_mimo", ["timing.duration_s=0.5", "init.mode=rest"]),
        (  # SISO, a controller every 5 steps, noisy, quantised and delayed sensors
            "manutec_r3_fc_siso",
            [
                "timing.duration_s=0.5",
                "init.mode=steady_state",
                "timing.control_every=5",
                "sensors.pos.noise_std=2e-5",
                "sensors.pos.quantum=1e-5",
                "sensors.vel.delay_samples=2",
            ],
        ),
        ("two_mass_fc", ["timing.duration_s=0.6"]),  # funnel restarts at the reference steps
        # the compiled plant layer: a load-torque step inside the run, and explicit friction
        ("two_mass_fc", ["timing.duration_s=0.4", "plant.load_torque=[[0.2, 5.0]]"]),
        ("two_mass_fc", ["timing.duration_s=0.3", *EXPLICIT]),
        ("msl_fullrobot_ppi", ["timing.duration_s=0.3"]),  # a baseline law
    ],
)
def test_funnel_law_as_agent_reproduces_simulate_bit_for_bit(
    name: str, overrides: list[str]
) -> None:
    sc = load_scenario(name, overrides)
    states, _, law = _agent_run(sc)
    res = simulate(sc, progress=False)
    key = (
        "tracking/position_motor" if "tracking/position_motor" in res.traces else "servo/speed_load"
    )
    expected = res.traces[key]
    assert states[0].shape == expected.shape
    assert np.array_equal(states[0], expected)  # same per-step order, same noise draws
    if hasattr(law, "violations"):
        assert len(law.violations) == len(res.violations)


def test_reward_is_the_normalised_funnel_error_and_episodes_repeat() -> None:
    sc = load_scenario("manutec_r3_fc_mimo", ["timing.duration_s=0.3", "init.mode=rest"])
    states, rewards, _ = _agent_run(sc, episodes=2)
    assert np.array_equal(states[0], states[1])  # reset restores the rest state exactly
    res = simulate(sc, progress=False)
    tr = res.traces
    ratio = tr["funnel/error"][:, -1] / tr["funnel/boundary_upper"][:, 0]  # ‖e‖/∂F per sample
    n = len(ratio)
    # the reward after env step k is -‖e‖/∂F at sample k + 1 (noise-free: measured = true)
    assert_allclose(rewards[: n - 1], -ratio[1:], rtol=1e-12, atol=1e-15)
    assert all(-1.0 < r <= 0.0 for r in rewards)  # inside the funnel throughout
