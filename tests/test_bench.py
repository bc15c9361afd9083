"""The bench's scipy peer is the same closed loop: both trajectories agree (no timing asserted)."""

from __future__ import annotations

import numpy as np

from funnel_mj.bench.command import scipy_two_mass_fc
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario


def test_scipy_closed_loop_matches_the_mujoco_run() -> None:
    # noise and anti-windup off: the ODE peer has neither
    sc = load_scenario("two_mass_fc", ["sensors={}", "controller.anti_windup=false"])
    _, t, w_scipy = scipy_two_mass_fc(sc)
    r = simulate(sc)
    w = np.interp(t, r.traces.time, r.traces["servo/speed_load"][:, 0])
    # measured 0.0144 rad/s; the ODE-equivalence test of the plant allows 1 % of the 20 rad/s range
    assert np.max(np.abs(w - w_scipy)) < 0.05
    assert np.ptp(w_scipy) > 19.0  # the profile really swings 10 → −10 rad/s


def test_bench_quick_prints_the_figures_against_mujoco() -> None:
    import json
    import math

    from click.testing import CliRunner

    from funnel_mj.cli import main
    from funnel_mj.scenario import packaged_scenarios

    res = CliRunner().invoke(main, ["bench", "--json", "--quick"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    arm = out["closed_loop_over_rollout_by_scenario"]
    servo = out["closed_loop_over_replay_by_scenario"]
    names = set(packaged_scenarios())
    assert {"manutec_r3_fc_mimo", "manutec_r3_ct", "panda_fc_siso", "z1_fc_mimo"} <= set(arm)
    assert set(servo) == {n for n in names if n.startswith("two_mass")}
    # acc92 and the slide have no MuJoCo peer: their plants add forces that rollout cannot apply
    # (and a run with [[disturbance]]: its weld or applied force is not in the replayed ctrl)
    peerless = ("acc92", "slide", "manutec_r3_fc_mimo_payload_pickup")
    assert set(arm) | set(servo) == {n for n in names if not n.startswith(peerless)}
    ratios = [*arm.values(), *servo.values()]
    ratios += [out[k] for k in ("sweep_over_rollout", "ct_sweep_cpu_s", "closed_loop_over_bare")]
    assert all(math.isfinite(v) and v > 0 for v in ratios)  # speeds are not asserted
    # the peers did the run's own physics: the same inputs from the same state give the same
    # trajectory (measured: exactly 0; 1e-9 [rad, rad/s] allows a reordered sum inside MuJoCo)
    diffs = [*out["rollout_max_state_diff_by_scenario"].values()]
    diffs += out["replay_max_state_diff_by_scenario"].values()
    diffs += out["split_max_state_diff_by_scenario"].values()
    assert len(diffs) == len(ratios) - 3 + 2 * len(arm) and max(diffs) <= 1e-9
    # where an arm run's time goes: the engine replaying the run's applied inputs from its start
    # state (the arm's replay difference covers the applied inputs, the traced angles and the
    # final state), bare split steps by address and the rollout, every arm scenario
    assert set(out["replay_max_state_diff_by_scenario"]) == set(arm) | set(servo)
    for key in ("replay_over_rollout_by_scenario", "law_share_by_scenario", "step_us_by_scenario"):
        assert set(out[key]) == set(arm), key
    for name, us in out["step_us_by_scenario"].items():
        assert set(us) == {"closed", "replay", "split", "rollout"}, name
        assert all(math.isfinite(v) and v > 0 for v in us.values()), (name, us)
