"""Funnel controller on plants it does not know: scalar, coupled MIMO, PI, guard, batching."""

from __future__ import annotations

import numpy as np
import pytest

from funnel_mj import FunnelMjError
from funnel_mj.controllers import (
    FunnelController,
    FunnelParams,
    PIExtension,
    PIParams,
    funnel_gain,
)
from funnel_mj.controllers.boundaries import ExponentialBoundary, InfiniteStartBoundary
from funnel_mj.controllers.funnel import MIMO_CHANNEL

DT = 1e-4  # fixed step of the test integrator (and the controller), s


def _run_scalar(
    b: np.ndarray,
    amp: np.ndarray,
    omega: np.ndarray,
    dist: np.ndarray,
    e0: np.ndarray,
    *,
    mode: str = "siso",
    duration: float = 3.0,
    pi: PIParams | None = None,
    dt: float = DT,
) -> tuple[FunnelController, np.ndarray, np.ndarray, np.ndarray]:
    """ẏ = b·u + d(t), y* = amp·sin(ωt); forward Euler with the controller as ZOH at DT.

    Returns the controller, errors, margins and gains over time, each (n_steps, nsim).
    """
    nsim = b.shape[0]
    boundary = ExponentialBoundary.from_specs(delta=0.3, tau_delta=0.5, mu=0.05, f0=1.0)
    fc = FunnelController(FunnelParams(psi=1.0, mode=mode), boundary, n_channels=1)  # type: ignore[arg-type]
    fc.reset(nsim)
    pie = PIExtension(pi, 1, dt) if pi is not None else None
    if pie is not None:
        pie.reset(nsim)
    y = -e0.copy()  # y*(0) = 0 → e(0) = −y(0)
    n = round(duration / dt)
    errs, margins, gains = (np.empty((n, nsim)) for _ in range(3))
    for k in range(n):
        t = k * dt
        e = amp * np.sin(omega * t) - y
        u = fc.step(t, e[:, None])
        if pie is not None:
            u = pie.step(u)
        errs[k], margins[k], gains[k] = e, fc.signals["distance"][:, 0], fc.signals["gain"][:, 0]
        d = dist[:, 0] * np.sin(dist[:, 1] * t) + dist[:, 2]
        y = y + dt * (b * u[:, 0] + d)
    return fc, errs, margins, gains


def test_fc_keeps_scalar_error_in_funnel_for_50_unknown_plants(rng: np.random.Generator) -> None:
    n = 50
    b = rng.uniform(0.5, 20.0, n)  # high-frequency gain, unknown to the controller
    amp, omega = rng.uniform(0.2, 1.0, n), rng.uniform(0.5, 3.0, n)
    dist = np.column_stack([rng.uniform(0, 1, n), rng.uniform(1, 10, n), rng.uniform(-1, 1, n)])
    e0 = rng.uniform(-0.8, 0.8, n)  # inside ∂F0 = 1
    fc, _errs, margins, gains = _run_scalar(b, amp, omega, dist, e0)
    assert np.all(margins > 0), f"min margin {margins.min()}"
    assert len(fc.violations) == 0
    # bounded gain: Ψ/(∂F − |e|) stayed far below the guard's cap Ψ/(1e-3·∂F)
    assert np.all(np.isfinite(gains)) and gains.max() < 1e3, gains.max()


def test_fc_mimo_on_coupled_three_channel_plant(rng: np.random.Generator) -> None:
    n = 50
    boundary = ExponentialBoundary.from_specs(delta=0.3, tau_delta=0.5, mu=0.05, f0=1.0)
    q = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
    bmat = q @ (rng.uniform(0.5, 10.0, (n, 3, 1)) * np.swapaxes(q, 1, 2))  # SPD, not diagonal
    off = bmat - np.eye(3) * np.diagonal(bmat, axis1=1, axis2=2)[:, None, :]
    assert np.all(np.abs(off).max(axis=(1, 2)) > 0.05)
    fc = FunnelController(FunnelParams(psi=1.0, mode="mimo"), boundary, 3)
    fc.reset(n)
    amp, omega = rng.uniform(0.2, 0.6, (n, 3)), rng.uniform(0.5, 3.0, (n, 3))
    y = rng.uniform(-0.3, 0.3, (n, 3))  # ‖e(0)‖ < 0.6 < ∂F0 = 1
    worst = np.full(n, np.inf)
    gmax = np.zeros(n)
    for k in range(round(2.0 / DT)):
        t = k * DT
        e = amp * np.sin(omega * t) - y
        u = fc.step(t, e)
        worst = np.minimum(worst, fc.signals["distance"][:, 0])
        gmax = np.maximum(gmax, fc.signals["gain"][:, 0])
        y = y + DT * (np.einsum("sij,sj->si", bmat, u) + 0.5 * np.sin(5 * t + np.arange(3)))
    assert np.all(worst > 0), worst.min()
    assert len(fc.violations) == 0
    assert gmax.max() < 1e3  # bounded, far below the guard's cap


def test_mimo_equals_siso_with_one_channel(rng: np.random.Generator) -> None:
    args = (
        rng.uniform(0.5, 20, 8),
        rng.uniform(0.2, 1, 8),
        rng.uniform(0.5, 3, 8),
        np.column_stack([rng.uniform(0, 1, 8), rng.uniform(1, 10, 8), rng.uniform(-1, 1, 8)]),
        rng.uniform(-0.8, 0.8, 8),
    )
    _, e_mimo, m_mimo, g_mimo = _run_scalar(*args, mode="mimo", duration=0.5)
    _, e_siso, m_siso, g_siso = _run_scalar(*args, mode="siso", duration=0.5)
    # sqrt(e²) == |e| exactly in IEEE round-to-nearest, so the runs are bit-identical
    np.testing.assert_array_equal(e_mimo, e_siso)
    np.testing.assert_array_equal(g_mimo, g_siso)
    np.testing.assert_array_equal(m_mimo, m_siso)


def test_pi_funnel_rejects_constant_disturbance() -> None:
    b = np.array([0.7, 5.0, 15.0])
    zero = np.zeros(3)
    dist = np.column_stack([zero, zero, [0.8, -1.0, 0.5]])  # constant disturbance
    _, errs, margins, _ = _run_scalar(
        b, zero, zero, dist, np.array([0.5, -0.5, 0.2]), duration=8.0, pi=PIParams(t_i=0.5), dt=1e-3
    )
    assert np.all(margins > 0)
    # pure FC would settle at |e| = Ψ·|d|/(b·Ψ + ...) ≈ 1e-2 here; PI drives it to zero
    assert np.max(np.abs(errs[-1])) < 1e-4, errs[-1]
    _, errs_p, _, _ = _run_scalar(
        b, zero, zero, dist, np.array([0.5, -0.5, 0.2]), duration=8.0, dt=1e-3
    )
    assert np.min(np.abs(errs_p[-1])) > 10 * np.max(np.abs(errs[-1]))


def test_guard_outside_funnel_gives_alpha_max_and_records_violation() -> None:
    boundary = ExponentialBoundary(f0=1.0, f_inf=0.5, t_e=0.1)
    fc = FunnelController(FunnelParams(psi=2.0, mode="siso", alpha_max=40.0), boundary, 2)
    fc.reset(1)
    u = fc.step(0.25, np.array([[0.1, -3.0]]))
    gain = fc.signals["gain"][0]
    assert np.all(np.isfinite(gain)) and np.all(gain > 0)
    assert gain[1] == 40.0  # capped
    assert u[0, 1] == -120.0
    assert len(fc.violations) == 1
    assert fc.violations.time == [0.25] and fc.violations.channel == [1]
    assert fc.violations.margin[0] < 0
    # MIMO: the norm violates, recorded on the MIMO channel
    fm = FunnelController(FunnelParams(psi=2.0, mode="mimo"), boundary, 2)
    fm.reset(1)
    fm.step(0.0, np.array([[0.8, 0.8]]))
    assert fm.violations.channel == [MIMO_CHANNEL]
    assert np.isfinite(fm.signals["gain"]).all() and fm.signals["gain"][0, 0] > 0


def test_funnel_gain_never_negative_infinite_or_nan(rng: np.random.Generator) -> None:
    f = rng.uniform(0.01, 2, 1000)
    e = rng.uniform(0, 5, 1000)
    a = funnel_gain(1.0, f, e)
    assert np.all(np.isfinite(a)) and np.all(a > 0)
    assert np.all(a <= 1.0 / (1e-3 * f) * (1 + 1e-12))  # floor at 1e-3·∂F
    assert float(funnel_gain(1.0, np.inf, 3.0)) == 0.0  # infinite boundary → zero gain


def test_infinite_start_funnel_starts_with_zero_gain() -> None:
    fc = FunnelController(FunnelParams(psi=1.0), InfiniteStartBoundary(0.1, 0.05), 2)
    fc.reset(1)
    u = fc.step(0.0, np.array([[5.0, -5.0]]))
    assert np.all(u == 0.0) and len(fc.violations) == 0


def test_batch_of_64_equals_64_single_runs(rng: np.random.Generator) -> None:
    n = 64
    args = (
        rng.uniform(0.5, 20, n),
        rng.uniform(0.2, 1, n),
        rng.uniform(0.5, 3, n),
        np.column_stack([rng.uniform(0, 1, n), rng.uniform(1, 10, n), rng.uniform(-1, 1, n)]),
        rng.uniform(-0.8, 0.8, n),
    )
    _, e_batch, _, g_batch = _run_scalar(*args, duration=0.05, pi=PIParams(t_i=0.1))
    for i in range(n):  # every one of the 64
        one = tuple(a[i : i + 1] for a in args)
        _, e1, _, g1 = _run_scalar(*one, duration=0.05, pi=PIParams(t_i=0.1))
        np.testing.assert_array_equal(e_batch[:, i], e1[:, 0])  # element-wise maths: exact
        np.testing.assert_array_equal(g_batch[:, i], g1[:, 0])


def test_restart_rechooses_f0_from_error() -> None:
    boundary = ExponentialBoundary(f0=1.0, f_inf=0.2, t_e=0.3)
    fc = FunnelController(FunnelParams(psi=5.0, mode="siso", restart_f0_factor=1.2), boundary, 1)
    fc.reset(2)
    fc.step(0.0, np.array([[10.0], [-2.0]]))
    np.testing.assert_allclose(fc.signals["boundary"][:, 0], [12.2, 2.6])
    fc.restart(2.0)
    fc.step(2.0, np.array([[-20.0], [0.0]]))
    np.testing.assert_allclose(fc.signals["boundary"][:, 0], [24.2, 0.2])


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: FunnelParams(psi=0.0), r"funnel\.psi = 0\.0: allowed range is > 0"),
        (lambda: FunnelParams(psi=-1.0), r"funnel\.psi = -1\.0"),
        (lambda: FunnelParams(mode="both"), r"funnel\.mode = 'both'.*'mimo', 'siso'"),  # type: ignore[arg-type]
        (lambda: FunnelParams(alpha_max=0.0), r"funnel\.alpha_max = 0\.0"),
        (lambda: PIParams(t_i=0.0), r"pi\.t_i = 0\.0: allowed range is > 0"),
        (lambda: PIParams(t_i=float("nan")), r"pi\.t_i.*finite"),
        (
            lambda: FunnelController(
                FunnelParams(psi=(1.0, 2.0), mode="siso"), ExponentialBoundary(1, 0.5, 1), 3
            ),
            r"funnel\.psi: expected a scalar or shape \(3,\).*got shape \(2,\)",
        ),
    ],
)
def test_invalid_parameters(make, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(FunnelMjError, match=match):
        make()


def test_step_rejects_wrong_shape_and_nan() -> None:
    fc = FunnelController(FunnelParams(), ExponentialBoundary(1, 0.5, 1), 3)
    fc.reset(2)
    with pytest.raises(FunnelMjError, match=r"expected shape \(2, 3\), got shape \(2, 2\)"):
        fc.step(0.0, np.zeros((2, 2)))
    with pytest.raises(FunnelMjError, match="not finite"):
        fc.step(0.0, np.full((2, 3), np.nan))
