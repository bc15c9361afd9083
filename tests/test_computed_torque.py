"""Computed-torque baseline (model-based) and the feasibility condition."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import reference_laws

from funnel_mj.analysis.feasibility import needed_current, report
from funnel_mj.controllers.base import ControlLaw
from funnel_mj.errors import FunnelMjError
from funnel_mj.modelbased.computed_torque import (
    ComputedTorque,
    ComputedTorqueParams,
    controller_model,
)
from funnel_mj.outputs.metrics import compute_metrics
from funnel_mj.resources import model_path
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build


def _run(name: str, sets: tuple[str, ...] = ()) -> dict[str, object]:
    return compute_metrics(simulate(load_scenario(name, list(sets)), progress=False)).values


def test_exact_model_beats_unknown_payload_and_says_model_based() -> None:
    exact, payload = _run("manutec_r3_ct"), _run("manutec_r3_ct_payload")
    e, p = max(exact["max_abs_error_motor_deg"]), max(payload["max_abs_error_motor_deg"])  # type: ignore[call-overload]
    assert e < 0.1  # measured 0.013° (ω = 100 rad/s, init.mode settle); 0.5° bound with room
    assert p > 5 * e  # measured 0.375°: 15 kg the model does not know
    assert exact["model_based_controller"] is True


def test_holding_torque_equals_the_plant_equilibrium() -> None:
    sc = load_scenario("manutec_r3_ct")
    s = build(sc)
    law = s.law
    assert isinstance(law, ComputedTorque)
    q0 = np.asarray(sc.reference.start)  # type: ignore[union-attr]
    u_hold = s.plant.rest_state(q0)  # the plant's own static equilibrium, springs deflected
    tau = law.torque(q0[None], np.zeros((1, 6)), np.zeros((1, 6)))[0]
    # gravity is the same with stiff springs (rotors are balanced): 1e-9 relative is round-off
    np.testing.assert_allclose(tau / law.gear, u_hold, rtol=1e-9, atol=1e-9)


def test_model_error_scales_the_inertial_torque() -> None:
    ref = build(load_scenario("manutec_r3_ct")).reference
    q, qdd = np.zeros((1, 6)), np.full((1, 6), 1.0)
    taus = []
    for s in (1.0, 1.2):
        p = ComputedTorqueParams(model_error=s, friction_feedforward=False)
        m = controller_model(model_path("manutec_r3"), p)
        m.opt.gravity[:] = 0.0  # inertial part only: M(q)·q̈ scales with the masses exactly
        law = ComputedTorque(m, p, ref, 5e-4)
        taus.append(law.torque(q, np.zeros((1, 6)), qdd)[0])
    np.testing.assert_allclose(taus[1], 1.2 * taus[0], rtol=1e-9)


@pytest.mark.parametrize(
    ("q", "qd"), [(np.zeros((2, 5)), np.zeros((2, 5))), (np.zeros((2, 6)), np.zeros((1, 6)))]
)
def test_torque_rejects_states_of_the_wrong_shape(q: np.ndarray, qd: np.ndarray) -> None:
    """The compiled inverse dynamics reads and writes by index: a wrong shape is refused first."""
    law = build(load_scenario("manutec_r3_ct")).law
    assert isinstance(law, ComputedTorque)
    with pytest.raises(ValueError, match=r"^ComputedTorque\.torque: q(d)? has shape \(\d, \d\), "):
        law.torque(q, qd, np.zeros((2, 6)))


@pytest.mark.parametrize("value", [0.0, -1.0, 10.5, float("nan")])
def test_model_error_out_of_range(value: float) -> None:
    with pytest.raises(FunnelMjError, match=r"model_error"):
        load_scenario("manutec_r3_ct", [f"controller.model_error={value}"])
        ComputedTorqueParams(model_error=value)


def test_controller_model_that_does_not_compile(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='hinge'/></body></worldbody>")
    with pytest.raises(FunnelMjError, match=r"does not compile"):
        build(load_scenario("manutec_r3_ct", [f"controller.model_path={str(bad)!r}"]))


def test_feasibility_nominal_and_heavy_payload() -> None:
    nominal = report("manutec_r3_fc_sat")
    assert nominal["feasible"] and nominal["needed_over_limit"] < 1.0  # measured 0.847
    assert nominal["shortest_admissible_duration_s"] < 1.8  # measured 1.47 s
    heavy = load_scenario(
        "manutec_r3_fc_sat",
        ["plant.payload_pos_m=[0.3, -0.1, 0.25]", "plant.friction_scale=3.0"],
    )
    assert np.max(needed_current(heavy)) > 9.0  # measured 11.75 A on axis 6


class _NumpyCT(ControlLaw):
    """The reference computed torque (tests/reference_laws.py) as a Python law."""

    def __init__(self, law: ComputedTorque) -> None:
        super().__init__(law.n_channels, law.dt)
        self.law = law
        self.reset()

    def reset(self, nsim: int = 1, u0: np.ndarray | None = None) -> None:
        self.nsim, self.prev = nsim, None

    def restart_clock(self) -> None:
        self.prev = None

    def step(self, t, meas, ref, saturated=None):  # type: ignore[no-untyped-def]
        u = reference_laws.computed_torque(
            self.law, meas["pos"][0], meas["vel"][0], ref["pos"][0], ref["vel"][0], self.prev,
            self.dt,
        )  # fmt: skip
        self.prev = ref["vel"][0].copy()
        return u[None]


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("manutec_r3_ct", ["timing.duration_s=0.6"]),
        ("manutec_r3_ct_payload", ["timing.duration_s=0.6", "controller.model_error=1.2"]),
        ("manutec_r3_ct", ["timing.duration_s=0.6", "init.mode=settle", "init.settle_s=0.1"]),
    ],
)
def test_compiled_law_equals_the_numpy_reference(name: str, sets: list[str]) -> None:
    """The compiled step (mj_inverse and numpy's tanh by address) gives the traces of the plain
    numpy/bindings computed torque, bit for bit, start phase included."""
    sc = load_scenario(name, sets)
    comp = simulate(sc, progress=False)
    assert comp.engine["law"] == "compiled"
    s = build(sc)
    assert isinstance(s.law, ComputedTorque)
    s.law = _NumpyCT(s.law)
    ref = simulate(sc, setup=s, progress=False)
    assert ref.engine["law"] == "python"
    for key, arr in ref.traces.items():
        np.testing.assert_array_equal(comp.traces[key], arr, err_msg=key)  # same arithmetic


def test_not_finite_command_stops_with_one_line() -> None:
    over = ["controller.omega_rad_s=1e150", "controller.zeta=1e150", "sensors.vel.noise_std=1e10"]
    sc = load_scenario("manutec_r3_ct", ["timing.duration_s=0.05", *over])
    with pytest.raises(FunnelMjError, match=r"^ComputedTorque: command at t = \S+ s is not finite"):
        simulate(sc, progress=False)
    with pytest.raises(FunnelMjError, match=r"omega_rad_s = 1e\+200: K_P = ω² is not finite"):
        build(load_scenario("manutec_r3_ct", ["controller.omega_rad_s=1e200"]))
