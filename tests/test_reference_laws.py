"""The controller classes (their compiled kernels) against plain reference laws on random inputs.

The oracle is ``tests/reference_laws.py``, written from the spec in plain numpy; the classes run
the kernels of ``funnel_mj.controllers.funnel_kernels`` / ``kernels`` (which the compiled loop
runs too). Each test also checks that its random inputs exercise the branch it is about (the
distance floor, the gain cap, saturation holds), and that a deliberately wrong law would fail
the same comparison.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_laws as ref

from funnel_mj import FunnelMjError
from funnel_mj.controllers import (
    PID,
    ActiveDamping,
    FunnelController,
    FunnelParams,
    PIDParams,
    PIExtension,
    PIParams,
    RobotAuxOutput,
    TwoMassAuxOutput,
    funnel_gain,
)
from funnel_mj.controllers.boundaries import ExponentialBoundary

# The kernels sum pairwise, the oracle by BLAS (norm, @): they differ by a few ulp of the sum.
# The gain divides by d_V >= floor·∂F = 1e-3·∂F, which amplifies a relative error ≤ 1e3·eps of
# ∂F − ‖e‖ — so 1e-11 bounds the relative difference with a wide margin; a wrong guard or law
# differs by orders of magnitude more (checked below).
RTOL = 1e-11


def _fc_inputs(rng: np.random.Generator, nsim: int, m: int, mimo: bool) -> tuple:  # type: ignore[type-arg]
    g = 1 if mimo else m
    f = rng.uniform(0.5, 2.0, size=(nsim, g))
    # errors well inside, near (floored distance) and beyond the boundary (violations); none
    # within round-off of it, so the violation count has one right answer
    scale = rng.choice([0.1, 0.9, 0.99, 1.01, 1.5], size=(nsim, g))
    direction = rng.normal(size=(nsim, m))
    if mimo:
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        e = direction * (scale * f)
    else:
        e = np.sign(direction) * scale * f
    f[0, 0] = np.inf  # an infinite boundary gives α = 0
    return e, f


def _gains(gain, psi, f, norm):  # type: ignore[no-untyped-def]
    p = np.broadcast_to(psi, f.shape)
    return np.array([gain(a, b, c) for a, b, c in zip(p.flat, f.flat, norm.flat, strict=True)])


@pytest.mark.parametrize("mimo", [True, False])
def test_funnel_controller_matches_reference_gain_guard_and_norm(mimo: bool) -> None:
    rng = np.random.default_rng(11 + mimo)
    nsim, m, floor, amax = 60, 6, 0.05, 50.0
    psi = np.array([3.0]) if mimo else rng.uniform(0.2, 2.0, size=m)
    e, f = _fc_inputs(rng, nsim, m, mimo)
    fc = FunnelController(
        FunnelParams(psi=float(psi[0]) if mimo else tuple(psi), mode="mimo" if mimo else "siso",
                     alpha_max=amax, floor_fraction=floor),
        ExponentialBoundary(2.0, 0.1, 1.0), m,
    )  # fmt: skip
    fc.reset(nsim)
    u = fc._feedback(0.0, f, fc.norm(e), e)
    rows = [ref.fc_step(e[s], f[s], psi, mimo, floor, amax) for s in range(nsim)]
    norm, alpha, u_ref = (np.array([r[k] for r in rows]) for k in range(3))
    np.testing.assert_allclose(fc.signals["error_norm"], norm, rtol=RTOL)
    np.testing.assert_allclose(fc.signals["gain"], alpha, rtol=RTOL)
    np.testing.assert_allclose(u, u_ref, rtol=RTOL, atol=0.0)
    assert np.all(np.isfinite(u)) and np.all(fc.signals["gain"] >= 0.0)
    assert np.all(fc.signals["gain"][np.isinf(f)] == 0.0)
    # every sample with ‖e‖ >= ∂F is a violation (margin ∂F − ‖e‖), one entry per gain
    viol = np.isfinite(f) & (norm >= f)
    assert len(fc.violations) == int(viol.sum()) >= 1
    np.testing.assert_allclose(sorted(fc.violations.margin), sorted((f - norm)[viol]), rtol=1e-9)
    # the inputs exercise the floor (d_V < floor·∂F) with and without the cap, and the plain (7)
    fin = np.isfinite(f)
    floored = fin & (f - norm < floor * f)
    capped = alpha >= amax
    assert (floored & capped).any() and (floored & ~capped).any() and (fin & ~floored).any()
    # so a deliberately wrong guard fails this comparison: floor not scaled by ∂F, no cap,
    # or no floor at all (a negative gain beyond the boundary)
    for wrong in (
        lambda p, b, c: 0.0 if np.isinf(b) else min(p / max(b - c, floor), amax),
        lambda p, b, c: 0.0 if np.isinf(b) else p / max(b - c, floor * b),
        lambda p, b, c: 0.0 if np.isinf(b) else min(p / (b - c), amax),
    ):
        assert not np.allclose(_gains(wrong, psi, f, norm), fc.signals["gain"].ravel(), rtol=RTOL)


def test_funnel_gain_function_matches_reference() -> None:
    rng = np.random.default_rng(3)
    f = rng.uniform(0.5, 2.0, 200)
    f[:5] = np.inf
    n = f * rng.uniform(0.0, 1.3, 200)
    psi = rng.uniform(0.1, 3.0, 200)
    got = funnel_gain(psi, f, n, floor_fraction=1e-2, alpha_max=30.0)
    want = [ref.fc_gain(a, b, c, 1e-2, 30.0) for a, b, c in zip(psi, f, n, strict=True)]
    np.testing.assert_allclose(got, want, rtol=0.0, atol=0.0)  # same scalar formula: exact
    assert got.shape == (200,) and funnel_gain(1.0, [[2.0, np.inf]], 1.0).shape == (1, 2)


def test_restart_rechooses_f0_like_the_reference() -> None:
    rng = np.random.default_rng(5)
    factor, f_inf, t_e, m = 1.5, 0.05, 0.2, 3
    fc = FunnelController(
        FunnelParams(psi=1.0, restart_f0_factor=factor), ExponentialBoundary(1.0, f_inf, t_e), m
    )
    fc.reset(4)
    e = rng.normal(size=(4, m))
    for t in (0.0, 0.1):  # f0 chosen at the first sample from ‖e(0)‖
        fc.step(t, e)
    fc.restart(0.3)
    e2 = 0.01 * rng.normal(size=(4, m))  # small error: factor·‖e‖ + f_inf, clipped at f_inf
    e2[0] = 0.0
    for t in (0.3, 0.45):
        fc.step(t, e2)
    for s in range(4):
        f0 = max(factor * np.linalg.norm(e2[s]) + f_inf, f_inf)
        want = ref.exp_boundary(f0, f_inf, t_e, 0.45 - 0.3)
        assert fc.signals["boundary"][s, 0] == pytest.approx(want, rel=RTOL)
    assert fc.signals["boundary"][0, 0] == pytest.approx(f_inf + 0.0, rel=RTOL)


@pytest.mark.parametrize("anti_windup", [False, True])
def test_pi_extension_matches_reference(anti_windup: bool) -> None:
    rng = np.random.default_rng(7 + anti_windup)
    nsim, m, steps, dt = 5, 3, 60, 1e-3
    t_i = rng.uniform(0.01, 0.2, size=m)
    u = rng.normal(size=(steps, nsim, m)) + 0.5  # a drift so the output keeps one sign mostly
    sat = rng.random((steps, nsim, m)) < 0.4
    pi = PIExtension(PIParams(t_i=tuple(t_i), anti_windup=anti_windup), m, dt)
    pi.reset(nsim)
    got = np.array([pi.step(u[k], sat[k]) for k in range(steps)])
    for s in range(nsim):
        want = ref.pi_run(u[:, s], sat[:, s], dt, t_i, anti_windup)
        np.testing.assert_allclose(got[:, s], want, rtol=1e-12, atol=1e-12)  # same ops, ±ulp
    wrong = np.array([ref.pi_run(u[:, s], sat[:, s], dt, t_i, not anti_windup)
                      for s in range(nsim)]).swapaxes(0, 1)  # fmt: skip
    assert not np.allclose(got, wrong, rtol=1e-6)  # the holds happened and changed the output


@pytest.mark.parametrize("with_kd", [False, True])
def test_pid_matches_reference(with_kd: bool) -> None:
    rng = np.random.default_rng(9 + with_kd)
    nsim, n, steps, dt = 4, 3, 50, 1e-3
    kp, ki = rng.uniform(0.5, 5.0, n), np.array([0.0, 20.0, 200.0])
    kd = rng.uniform(0.01, 0.1, n) if with_kd else np.zeros(n)
    u0 = rng.normal(size=(nsim, n))
    pid = PID(PIDParams(kp=kp, ki=ki, kd=kd, anti_windup=True), n, dt)
    pid.reset(nsim, u0)
    r, y = rng.normal(size=(steps, nsim, n)), rng.normal(size=(steps, nsim, n))
    rv, yv = rng.normal(size=(steps, nsim, n)), rng.normal(size=(steps, nsim, n))
    sat = rng.random((steps, nsim, n)) < 0.5
    got = np.array([
        pid.step(k * dt, {"pos": y[k], "vel": yv[k]}, {"pos": r[k], "vel": rv[k]}, sat[k])
        for k in range(steps)
    ])  # fmt: skip
    for s in range(nsim):
        has_i = ki > 0
        bias = np.where(has_i, 0.0, u0[s])
        i0 = np.where(has_i, u0[s] / np.where(has_i, ki, 1.0), 0.0)
        e, de = r[:, s] - y[:, s], (rv[:, s] - yv[:, s]) if with_kd else None
        want = ref.pid_run(e, de, sat[:, s], dt, kp, ki, kd, bias, i0, True)
        np.testing.assert_allclose(got[:, s], want, rtol=1e-12, atol=1e-12)  # same ops, ±ulp
        free = ref.pid_run(e, de, sat[:, s], dt, kp, ki, kd, bias, i0, False)
        assert not np.allclose(got[:, s], free, rtol=1e-6)  # anti-windup held some integrals


def test_auxiliary_outputs_and_damping_match_reference() -> None:
    rng = np.random.default_rng(13)
    n, nsim = 6, 8
    k_p = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    k_d = 0.01 * np.eye(n)
    aux = RobotAuxOutput(k_p, k_d)
    q, qd, qr, qdr = (rng.normal(size=(nsim, n)) for _ in range(4))
    got = aux.error({"pos": q, "vel": qd}, {"pos": qr, "vel": qdr})
    want = np.array([ref.robot_aux(k_p, k_d, qr[s] - q[s], qdr[s] - qd[s]) for s in range(nsim)])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)  # pairwise vs BLAS order
    assert not np.allclose(got, np.array([ref.robot_aux(k_p.T, k_d, qr[s] - q[s], qdr[s] - qd[s])
                                          for s in range(nsim)]), rtol=1e-6)  # fmt: skip
    tm = TwoMassAuxOutput(k=(0.6, 0.2, 0.5), gr=2.0)
    damp = ActiveDamping(k_d=3.0, gr=2.0)
    w_m, x, w_a, w_r = (rng.normal(size=(nsim, 1)) for _ in range(4))
    meas = {"omega_m": w_m, "twist": x, "omega_a": w_a}
    e = tm.error(meas, {"omega_a": w_r})
    u_d = damp.torque(meas)
    for s in range(nsim):
        a = (w_m[s, 0], x[s, 0], w_a[s, 0])
        assert e[s, 0] == pytest.approx(ref.two_mass_aux(tm.k, 2.0, *a, w_r[s, 0]), rel=1e-12)
        assert u_d[s, 0] == pytest.approx(ref.damping(3.0, 2.0, w_m[s, 0], w_a[s, 0]), rel=1e-12)


def test_norms_and_aux_sums_are_numpys_pairwise_sums_bit_for_bit() -> None:
    # the compiled loop's traces equal the former numpy expressions only if the kernels sum in
    # numpy's order: every width up to the 128 the kernels take, blocks of 8 and the tails
    rng = np.random.default_rng(17)
    for m in range(1, 129):
        e = rng.normal(size=(3, m)) * 10.0 ** rng.integers(-6, 6, size=(3, m))
        fc = FunnelController(FunnelParams(mode="mimo"), ExponentialBoundary(1.0, 0.1, 1.0), m)
        np.testing.assert_array_equal(fc.norm(e), np.sqrt(np.sum(e * e, axis=1, keepdims=True)))
        if m % 16 == 5:
            k_p = np.eye(m) + 0.01 * rng.normal(size=(m, m))
            aux = RobotAuxOutput(k_p, np.eye(m))
            dq, dqd = rng.normal(size=(3, m)), rng.normal(size=(3, m))
            got = aux.error({"pos": np.zeros((3, m)), "vel": np.zeros((3, m))},
                            {"pos": dq, "vel": dqd})  # fmt: skip
            want = (dq[:, None, :] * k_p[None]).sum(axis=2) + (dqd[:, None, :] * np.eye(m)).sum(
                axis=2
            )
            np.testing.assert_array_equal(got, want)
    with pytest.raises(FunnelMjError, match=r"funnel\.mode = 'mimo' with 129 channels: at most"):
        FunnelController(FunnelParams(mode="mimo"), ExponentialBoundary(1.0, 0.1, 1.0), 129)
