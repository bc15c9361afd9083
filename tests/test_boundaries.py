"""Boundaries: values, derivatives, customer-spec constructor, ERC tube, invalid input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from funnel_mj import FunnelMjError
from funnel_mj.controllers.boundaries import (
    Decay,
    ErcTube,
    ExponentialBoundary,
    InfiniteStartBoundary,
)


def _fd(fun, t: np.ndarray, h: float = 1e-6) -> np.ndarray:
    return (fun(t + h) - fun(t - h)) / (2 * h)


def test_paper_robot_specs_give_t_e_of_0p3_over_ln2() -> None:
    b = ExponentialBoundary.from_specs(delta=0.75, tau_delta=0.3, mu=0.5, f0=1.0)
    # (∂F0 − μ)/(δ − μ) = 0.5/0.25 = 2
    assert math.isclose(float(b.t_e), 0.3 / math.log(2.0), rel_tol=0, abs_tol=1e-15)
    assert float(b.value(0.0)) == 1.0
    assert abs(float(b.value(0.3)) - 0.75) < 1e-12  # hits δ at τ_δ
    assert abs(float(b.value(50.0)) - 0.5) < 1e-12  # tends to μ


def test_customer_specs_hit_delta_at_tau_delta_vectorised(rng: np.random.Generator) -> None:
    mu = rng.uniform(0.01, 1.0, size=(4, 3))
    delta = mu + rng.uniform(0.01, 1.0, size=(4, 3))
    f0 = delta + rng.uniform(0.01, 2.0, size=(4, 3))
    tau = rng.uniform(0.05, 2.0, size=(4, 3))
    b = ExponentialBoundary.from_specs(delta, tau, mu, f0)
    np.testing.assert_allclose(b.value(tau), delta, rtol=0, atol=1e-12)
    assert b.value(0.0).shape == (4, 3)


def test_exponential_derivative_matches_finite_difference() -> None:
    b = ExponentialBoundary(f0=[1.0, 3.0], f_inf=[0.5, 0.1], t_e=[0.4, 0.05])
    t = np.linspace(0.01, 2.0, 50)[:, None]
    # central difference with h = 1e-6: truncation ~h²·|∂F'''| ≲ 1e-8, rounding ~1e-10
    np.testing.assert_allclose(b.derivative(t), _fd(b.value, t), rtol=1e-6, atol=1e-7)


def test_infinite_start_boundary() -> None:
    b = InfiniteStartBoundary(t_ramp=0.2, mu=0.5)
    assert np.isinf(b.value(0.0))
    assert np.isinf(b.initial())
    t = np.linspace(0.01, 0.39, 40)  # ramp ends at T/μ = 0.4 s
    np.testing.assert_allclose(b.value(t), 0.2 / t, rtol=1e-15)
    np.testing.assert_allclose(b.derivative(t), _fd(b.value, t), rtol=1e-5)
    np.testing.assert_allclose(b.value(np.array([0.5, 3.0])), 0.5)
    np.testing.assert_allclose(b.derivative(np.array([0.5, 3.0])), 0.0)


def test_erc_tube_separate_kappas() -> None:
    tube = ErcTube(mu=0.1, kappa_upper=Decay(5.0, 0.2), kappa_lower=Decay(1.0, 0.5))
    up, lo = tube.limits(0.0, np.array([0.3]))
    np.testing.assert_allclose(up, 0.3 + 0.1 * 6.0)
    np.testing.assert_allclose(lo, 0.3 - 0.1 * 2.0)
    up, lo = tube.limits(100.0, np.array([0.0]))
    np.testing.assert_allclose([up[0], lo[0]], [0.1, -0.1], atol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"delta": 0.5, "tau_delta": 0.3, "mu": 0.5, "f0": 1.0}, r"boundary\.delta = 0\.5.*> "),
        ({"delta": 0.75, "tau_delta": 0.3, "mu": 0.5, "f0": 0.7}, r"boundary\.f0 = 0\.7.*> "),
        ({"delta": 0.75, "tau_delta": 0.0, "mu": 0.5, "f0": 1.0}, r"boundary\.tau_delta = 0\.0"),
        ({"delta": 0.75, "tau_delta": 0.3, "mu": -1.0, "f0": 1.0}, r"boundary\.mu = -1\.0"),
        ({"delta": float("nan"), "tau_delta": 0.3, "mu": 0.5, "f0": 1.0}, r"finite"),
    ],
)
def test_invalid_specs(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(FunnelMjError, match=match):
        ExponentialBoundary.from_specs(**kwargs)


def test_widening_funnel_rejected() -> None:
    with pytest.raises(FunnelMjError, match=r"boundary\.f0 = 0\.1.*f_inf"):
        ExponentialBoundary(f0=0.1, f_inf=0.2, t_e=1.0)
