"""Error Reference Control: tube tracking, damping scaling, restart, invalid input."""

from __future__ import annotations

import numpy as np
import pytest

from funnel_mj import FunnelMjError
from funnel_mj.controllers import ErcController, ErcParams, damping_scaling
from funnel_mj.controllers.boundaries import Decay, ErcTube

DT = 1e-4


def _run(b: np.ndarray, e0: np.ndarray, params: ErcParams, duration: float = 2.0):  # type: ignore[no-untyped-def]
    """Scalar plant ẏ = b·u + d(t) with y* = 0.3·sin(2t); forward Euler at DT."""
    n = b.shape[0]
    tube = ErcTube(0.05, Decay(5.0, 0.2), Decay(5.0, 0.2))
    erc = ErcController(params, tube, 1, DT)
    erc.reset(n)
    y = -e0.copy()
    steps = round(duration / DT)
    out = {k: np.empty((steps, n)) for k in ("e", "e_star", "margin", "psi", "gain")}
    for k in range(steps):
        t = k * DT
        e = 0.3 * np.sin(2 * t) - y
        u = erc.step(t, e[:, None])
        s = erc.signals
        out["e"][k], out["e_star"][k] = e, s["error_reference"][:, 0]
        out["margin"][k], out["psi"][k] = s["distance"][:, 0], s["psi"][:, 0]
        out["gain"][k] = s["gain"][:, 0]
        y = y + DT * (b * u[:, 0] + 0.5 * np.sin(7 * t))
    return erc, out


def test_erc_keeps_error_in_tube_and_close_to_error_reference(rng: np.random.Generator) -> None:
    b = rng.uniform(0.5, 20.0, 30)
    e0 = rng.uniform(-0.8, 0.8, 30)
    params = ErcParams(t_exp=0.3, psi_0=1.0, psi_d=0.2, psi_d_max=5.0, derivative_tc=0.005)
    erc, out = _run(b, e0, params)
    assert np.all(out["margin"] > 0), out["margin"].min()
    assert len(erc.violations) == 0
    dev = np.abs(out["e"] - out["e_star"])
    # after the tube has closed (κ ≈ 0 beyond 1 s) the deviation stays inside μ = 0.05, and on
    # average well inside it (the gain law pushes e towards e*)
    late = slice(round(1.0 / DT), None)
    assert dev[late].max() < 0.05
    assert dev[late].mean() < 0.02, dev[late].mean()
    np.testing.assert_allclose(out["e_star"][0], e0)  # e*(0) = e(0)
    np.testing.assert_allclose(out["e_star"][-1], e0 * np.exp(-(2.0 - DT) / 0.3), rtol=1e-12)


def test_damping_scaling_saturates_and_never_below_psi0() -> None:
    dev = np.linspace(-10, 10, 201)
    rate = np.linspace(10, -10, 201)[:, None]
    psi = damping_scaling(2.0, 0.5, 3.0, dev, rate)
    assert psi.min() == 2.0  # Ψ_0 where the product is ≤ 0
    assert psi.max() == 5.0  # Ψ_0 + Ψ_D,max when saturated
    assert np.all((psi >= 2.0) & (psi <= 5.0))


def test_damping_scaling_in_closed_loop_bounds(rng: np.random.Generator) -> None:
    params = ErcParams(t_exp=0.3, psi_0=1.0, psi_d=50.0, psi_d_max=5.0)
    _, out = _run(rng.uniform(0.5, 20.0, 10), rng.uniform(-0.8, 0.8, 10), params, duration=0.5)
    assert out["psi"].min() >= 1.0
    assert out["psi"].max() <= 6.0
    assert out["psi"].max() == 6.0  # the large Ψ_D does drive it into saturation here


def test_restart_takes_new_initial_error() -> None:
    erc = ErcController(ErcParams(t_exp=0.1), ErcTube(0.1), 2, 1e-3)
    erc.reset(1)
    erc.step(0.0, np.array([[1.0, -1.0]]))
    erc.restart(0.5)
    erc.step(0.5, np.array([[0.2, 3.0]]))
    np.testing.assert_allclose(erc.signals["error_reference"], [[0.2, 3.0]])


def test_outside_tube_is_recorded_with_finite_gain() -> None:
    erc = ErcController(ErcParams(psi_0=1.0, alpha_max=100.0), ErcTube(0.1), 1, 1e-3)
    erc.reset(1)
    erc.step(0.0, np.array([[0.0]]))  # e* ≡ 0
    u = erc.step(0.001, np.array([[0.5]]))
    assert erc.signals["gain"][0, 0] == 100.0 and u[0, 0] == 50.0
    assert len(erc.violations) == 1 and erc.violations.margin[0] < 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"psi_0": 0.5}, r"erc\.psi_0 = 0\.5: allowed range is >= 1"),
        ({"psi_d": -1.0}, r"erc\.psi_d = -1\.0: allowed range is >= 0"),
        ({"t_exp": 0.0}, r"erc\.t_exp = 0\.0: allowed range is > 0"),
        ({"derivative_tc": -0.1}, r"erc\.derivative_tc"),
    ],
)
def test_invalid_erc_params(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(FunnelMjError, match=match):
        ErcParams(**kwargs)


def test_a_tube_float64_cannot_resolve_gives_the_gain_cap_not_a_crash() -> None:
    """e(0) = 1e300 with μ = 0.01: e* ± μ rounds to e*, the tube's half-width is 0 and (21)'s
    Ψ/0 is α_max (IEEE), where a ZeroDivisionError would stop the run without a message."""
    for alpha_max in (50.0, np.inf):
        c = ErcController(ErcParams(alpha_max=alpha_max), ErcTube(0.01), 1, 0.001)
        c.reset(1)
        c.step(0.0, np.array([[1e300]]))
        assert c.signals["boundary_upper"][0, 0] == c.signals["boundary_lower"][0, 0]
        assert c.signals["gain"][0, 0] == alpha_max
