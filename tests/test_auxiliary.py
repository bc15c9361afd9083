"""Auxiliary outputs, active damping, PI anti-windup and the composed FunnelLaw."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from funnel_mj import FunnelMjError
from funnel_mj.controllers import (
    ActiveDamping,
    FunnelController,
    FunnelLaw,
    FunnelParams,
    PIExtension,
    PIParams,
    RobotAuxOutput,
    TwoMassAuxOutput,
)
from funnel_mj.controllers.boundaries import ExponentialBoundary


def test_robot_aux_output_paper_values() -> None:
    aux = RobotAuxOutput(np.eye(6), 0.01 * np.eye(6))
    np.testing.assert_allclose(aux.zero_dynamics_eigenvalues.real, -100.0)  # σ(Q) = {−100}
    meas = {"pos": np.zeros((2, 6)), "vel": np.ones((2, 6))}
    ref = {"pos": np.full((2, 6), 0.1), "vel": np.zeros((2, 6))}
    np.testing.assert_allclose(aux.error(meas, ref), 0.1 - 0.01)


@pytest.mark.parametrize(
    ("k_p", "k_d", "match"),
    [
        (np.eye(2), np.diag([0.01, -0.01]), r"aux\.k_d = .*positive definite"),
        (np.eye(2), np.array([[1.0, 0.5], [0.0, 1.0]]), r"aux\.k_d = .*symmetric"),
        (-np.eye(2), 0.01 * np.eye(2), r"aux\.k_p = .*Hurwitz"),
        (np.eye(3), 0.01 * np.eye(2), r"aux\.k_d: expected shape \(3, 3\)"),
    ],
)
def test_robot_aux_output_rejects(k_p: np.ndarray, k_d: np.ndarray, match: str) -> None:
    with pytest.raises(FunnelMjError, match=match):
        RobotAuxOutput(k_p, k_d)


def test_two_mass_aux_output_steady_state_and_32() -> None:
    aux = TwoMassAuxOutput(k=(0.2, 0.0, 0.4), gr=3.0, theta_a=0.333, d=0.5)
    # at the reference's steady state (Ω_M = gr·Ω_A*, any twist since k2 = 0) the error is zero
    meas = {"omega_m": np.array([[30.0]]), "twist": np.array([[0.01]]), "omega_a": [[10.0]]}
    assert aux.error(meas, {"omega_a": np.array([[10.0]])})[0, 0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(FunnelMjError, match=r"aux\.k\[0\] = 0\.0: \(32\) requires k1 > 0"):
        TwoMassAuxOutput(k=(0.0, 0.0, 1.0))
    with pytest.raises(
        FunnelMjError, match=r"aux\.k\[2\] = -0\.6: \(32\) .* requires k3 > -gr\*k1"
    ):
        TwoMassAuxOutput(k=(0.5, 0.0, -0.6))
    with pytest.raises(FunnelMjError, match=r"aux\.k\[1\] = -2\.0: \(32\) .* requires k2 > "):
        TwoMassAuxOutput(k=(0.5, -2.0, 0.5), theta_a=0.333, d=0.5)


THETA_M, THETA_A, C, D = 0.166, 0.333, 1000.0, 0.5  # the bench's linear part (two_mass.py)


def _zeros(k: tuple[float, float, float], gr: float) -> np.ndarray:
    """Zeros of M_M -> y' = k'x of the linear two-mass model (no backlash, no friction).

    An oracle independent of (32): states x = (Omega_M, dphi, Omega_A), dphi' = Omega_M/gr -
    Omega_A, Theta_M Omega_M' = M - (c dphi + d dphi')/gr, Theta_A Omega_A' = c dphi + d dphi'.
    """
    a = np.array(
        [
            [-D / (gr * gr * THETA_M), -C / (gr * THETA_M), D / (gr * THETA_M)],
            [1.0 / gr, 0.0, -1.0],
            [D / (gr * THETA_A), C / THETA_A, -D / THETA_A],
        ]
    )
    b = np.array([[1.0 / THETA_M], [0.0], [0.0]])
    num, _ = signal.ss2tf(a, b, np.array([k]), np.zeros((1, 1)))
    return np.roots(np.trim_zeros(num[0], "f"))


@pytest.mark.parametrize(
    ("gr", "k", "accepted"),
    [
        (0.5, (1.0, 0.0, -0.7), False),  # passes the paper's gr = 1 form, zero at +35 rad/s
        (3.0, (0.2, 0.0, -0.4), True),  # rejected by the gr = 1 form, minimum phase
        (3.0, (0.2, -1.0, 0.4), True),  # likewise
        (1.0, (0.5, 0.0, 0.5), True),  # the shipped two-mass design
        (1.0, (0.5, 0.0, -0.6), False),
    ],
)
def test_constraint_32_for_any_gear_ratio(
    gr: float, k: tuple[float, float, float], accepted: bool
) -> None:
    zeros = _zeros(k, gr)
    assert bool(np.all(zeros.real < 0)) == accepted, zeros  # the oracle agrees with the case
    if accepted:
        TwoMassAuxOutput(k=k, gr=gr, theta_a=THETA_A, d=D)
    else:
        with pytest.raises(FunnelMjError, match=r"\(32\) for gear ratio"):
            TwoMassAuxOutput(k=k, gr=gr, theta_a=THETA_A, d=D)


def test_constraint_32_agrees_with_the_zeros_on_random_designs() -> None:
    rng = np.random.default_rng(32)
    agree = 0
    for _ in range(300):
        gr = float(rng.uniform(0.2, 5.0))
        k = (float(rng.uniform(0.01, 2.0)), float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)))
        stable = bool(np.all(_zeros(k, gr).real < -1e-9))
        try:
            TwoMassAuxOutput(k=k, gr=gr, theta_a=THETA_A, d=D)
            ok = True
        except FunnelMjError:
            ok = False
        agree += ok == stable
    assert agree == 300  # (32) in its general form is exactly the minimum-phase condition


def test_active_damping() -> None:
    damp = ActiveDamping(k_d=8.0, gr=2.0)
    meas = {"omega_m": np.array([[4.0]]), "omega_a": np.array([[1.0]])}
    assert damp.torque(meas)[0, 0] == -8.0
    with pytest.raises(FunnelMjError, match=r"damping\.k_d = -1\.0: allowed range is >= 0"):
        ActiveDamping(k_d=-1.0)


def test_pi_holds_u0_and_anti_windup_stops_integration() -> None:
    pi = PIExtension(PIParams(t_i=0.1, anti_windup=True), 2, 0.01)
    pi.reset(1, np.array([[2.0, -1.0]]))
    np.testing.assert_allclose(pi.step(np.zeros((1, 2))), [[2.0, -1.0]])
    before = pi.integral.copy()
    pi.step(np.array([[1.0, 1.0]]), saturated=np.array([[True, True]]))
    # channel 0 saturated and pushing further: frozen; channel 1 moves back: integrates
    assert pi.integral[0, 0] == before[0, 0]
    assert pi.integral[0, 1] == before[0, 1] + 0.01


def test_funnel_law_composes_parts_and_restarts() -> None:
    aux = TwoMassAuxOutput(k=(0.5, 0.0, 0.5))
    core = FunnelController(
        FunnelParams(psi=5.0, mode="siso", restart_f0_factor=1.2),
        ExponentialBoundary(1.0, 0.2, 0.3),
        1,
    )
    law = FunnelLaw(
        aux, core, 1e-3, pi=PIParams(t_i=0.5), damping=ActiveDamping(8.0), restart_times=[2.0]
    )
    law.reset(1)
    meas = {"omega_m": [[0.0]], "twist": [[0.0]], "omega_a": [[0.0]]}
    u = law.step(0.0, meas, {"omega_a": [[10.0]]})
    sig = law.signals
    assert sig["boundary"][0, 0] == pytest.approx(12.2)  # 1.2·|e| + ∂F∞
    assert u[0, 0] == pytest.approx(sig["u_pi"][0, 0] + sig["u_damping"][0, 0])
    assert sig["u_pi"][0, 0] == pytest.approx(sig["u"][0, 0] * (1 + 1e-3 / 0.5))
    law.step(2.0, meas, {"omega_a": [[-10.0]]})
    assert law.signals["boundary"][0, 0] == pytest.approx(12.2)  # restarted at the reversal
    with pytest.raises(FunnelMjError, match="restart_times"):
        FunnelLaw(aux, core, 1e-3, restart_times=[2.0, 1.0])
    with pytest.raises(FunnelMjError, match="has 1 channels but the auxiliary output has 6"):
        FunnelLaw(RobotAuxOutput(np.eye(6), 0.01 * np.eye(6)), core, 1e-3)


def test_mimo_robot_law_batch_of_64_equals_singles(rng: np.random.Generator) -> None:
    """The 6-axis MIMO FC+PI law on 64 random measurement streams: batch == 64 single runs."""
    n, steps = 64, 40
    kp = np.diag(rng.uniform(0.5, 2.0, 6))
    kd = 0.01 * np.eye(6)
    q = rng.normal(0, 2e-3, (steps, n, 6))
    qd = rng.normal(0, 5e-2, (steps, n, 6))

    def make() -> FunnelLaw:
        core = FunnelController(
            FunnelParams(psi=10.0, mode="mimo"),
            ExponentialBoundary.from_specs(np.radians(0.75), 0.3, np.radians(0.5), np.radians(1)),
            6,
        )
        return FunnelLaw(RobotAuxOutput(kp, kd), core, 5e-4, pi=PIParams(t_i=0.1))

    def run(sl: slice) -> np.ndarray:
        law = make()
        law.reset(sl.stop - sl.start)
        ref = {"pos": np.zeros((sl.stop - sl.start, 6)), "vel": np.zeros((sl.stop - sl.start, 6))}
        return np.array(
            [law.step(k * 5e-4, {"pos": q[k, sl], "vel": qd[k, sl]}, ref) for k in range(steps)]
        )

    batch = run(slice(0, n))
    for i in range(n):
        # row-wise products and sums (no BLAS): bit-identical whatever the batch size
        np.testing.assert_array_equal(batch[:, i : i + 1], run(slice(i, i + 1)))
