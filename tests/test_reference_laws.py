"""The controller classes (their compiled kernels) against plain reference laws on random inputs.

The oracle is ``tests/reference_laws.py``, written from the spec in plain numpy; the classes run
the kernels of ``funnel_mj.controllers.funnel_kernels`` / ``kernels`` (which the compiled loop
runs too). Each test also checks that its random inputs exercise the branch it is about (the
distance floor, the gain cap, saturation holds), and that a deliberately wrong law would fail
the same comparison. The ERC, P-PI and LQ+I scenario tests run a short packaged scenario in the
compiled engine and feed the oracle the measured inputs of that run, recorded in lockstep.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
import reference_laws as ref

from funnel_mj import FunnelMjError, simulate
from funnel_mj.controllers import (
    PID,
    ActiveDamping,
    ErcController,
    ErcParams,
    FunnelController,
    FunnelParams,
    LQIController,
    LQIParams,
    PIDParams,
    PIExtension,
    PIParams,
    PPICascade,
    PPICascadeParams,
    RobotAuxOutput,
    TwoMassAuxOutput,
    funnel_gain,
)
from funnel_mj.controllers.base import ControlLaw
from funnel_mj.controllers.boundaries import Decay, ErcTube, ExponentialBoundary
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build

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


ERC_SIGNALS = {"e_star": "error_reference", "upper": "boundary_upper",
               "lower": "boundary_lower", "psi": "psi", "alpha": "gain", "u": "u"}  # fmt: skip


class _ErcRawDifference(ref.Erc):
    def rate(self, i: int, e: float) -> float:  # ė as a raw finite difference
        de = (e - self.e_f[i]) / self.dt
        self.e_f[i] = e
        return float(de)


class _ErcUnscaledFloor(ref.Erc):
    def distance(self, e: float, upper: float, lower: float) -> float:  # floor not × half-width
        return max(min(upper - e, e - lower), self.floor)


class _ErcUnclipped(ref.Erc):
    def scaling(self, i: int, dev: float, dev_rate: float) -> float:  # Ψ_D term may go negative
        return float(min(self.psi_d[i] * dev * dev_rate, self.psi_d_max[i]) + self.psi_0[i])


def _erc_oracle_run(cls, args, t, e, restart):  # type: ignore[no-untyped-def]
    o = cls(*args)
    rows = []
    for k in range(t.size):
        if k == restart[0]:
            o.restart(restart[1])
        rows.append(o.step(t[k], e[k]))
    return {a: np.array([r[a] for r in rows]) for a in ERC_SIGNALS}


def test_erc_matches_reference_tube_gain_scaling_and_restart() -> None:
    rng = np.random.default_rng(19)
    nsim, m, steps, dt = 3, 4, 120, 1e-3
    t_exp, psi_0 = rng.uniform(0.02, 0.1, m), rng.uniform(1.0, 5.0, m)
    mu, t_f = rng.uniform(0.01, 0.05, m), rng.uniform(0.002, 0.01, m)
    psi_d, psi_d_max = 0.5 / mu**2, rng.uniform(2.0, 6.0, m)
    ku, kl, floor, amax = (1.0, 0.03), (0.5, 0.05), 0.05, 1500.0
    params = ErcParams(
        t_exp=tuple(t_exp), psi_0=tuple(psi_0), psi_d=tuple(psi_d), psi_d_max=tuple(psi_d_max),
        derivative_tc=tuple(t_f), alpha_max=amax, floor_fraction=floor,
    )  # fmt: skip
    erc = ErcController(params, ErcTube(tuple(mu), Decay(*ku), Decay(*kl)), m, dt)
    erc.reset(nsim)
    t = np.arange(steps) * dt
    # e(0) away from 0 so e* and ė* matter; a 15 Hz swing of ±1.3 μ around e* plus a random
    # walk: inside the tube, near its limits (floored distance, capped gain) and beyond
    e0 = rng.normal(size=(nsim, m)) * 5.0 * mu
    swing = 1.3 * mu * np.sin(2 * np.pi * 15.0 * t[:, None, None] + rng.uniform(0, 7, (nsim, m)))
    walk = np.cumsum(rng.normal(size=(steps, nsim, m)), axis=0) * 0.1 * mu
    e = e0 * np.exp(-t[:, None, None] / t_exp) + swing + walk
    restart = (60, 0.0595)  # between two samples: e* restarts at t_r, e(0) from the next sample
    got: dict[str, list[np.ndarray]] = {a: [] for a in ERC_SIGNALS}
    for k in range(steps):
        if k == restart[0]:
            erc.restart(restart[1])
        erc.step(float(t[k]), e[k])
        for a, b in ERC_SIGNALS.items():
            got[a].append(erc.signals[b])
    have = {a: np.array(v) for a, v in got.items()}
    args = (m, dt, t_exp, psi_0, psi_d, psi_d_max, t_f, mu, ku, kl, floor, amax)
    wants = [_erc_oracle_run(ref.Erc, args, t, e[:, s], restart) for s in range(nsim)]
    # the kernel takes the distance as half-width − |e − mid| and updates the filter as
    # e_f + (e − e_f)·c: round-off of |e|, |e*| + μ(1 + κ) divided by the floored distance
    # (≥ 0.05·half-width) or by e − e_f; measured ≤ 2e-13, a wrong law differs by > 1e-3
    for s, want in enumerate(wants):
        for a in ERC_SIGNALS:
            np.testing.assert_allclose(have[a][:, s], want[a], rtol=1e-11, atol=0.0, err_msg=a)
    want = {a: np.stack([w[a] for w in wants], axis=1) for a in ERC_SIGNALS}
    # the restart took e(0) anew: e* jumps to the error of the first sample after t_r
    np.testing.assert_array_equal(want["e_star"][restart[0]], e[restart[0]] * np.exp(
        -(t[restart[0]] - restart[1]) / t_exp))  # fmt: skip
    # the inputs exercise every branch: Ψ clipped at 0, at Ψ_D,max and between; the distance
    # floored with and without the cap; plain (21); violations (logged per sample)
    psi, alpha = want["psi"], want["alpha"]
    dist = np.minimum(want["upper"] - e, e - want["lower"])
    floored = dist < floor * (want["upper"] - want["lower"]) / 2
    assert (psi == psi_0).any() and (psi == psi_0 + psi_d_max).any()
    assert ((psi > psi_0) & (psi < psi_0 + psi_d_max)).sum() >= 20
    assert (floored & (alpha == amax)).any() and (floored & (alpha < amax)).any()
    assert (~floored).sum() >= 100
    assert len(erc.violations.time) == int((dist <= 0.0).sum()) >= 1  # one entry per channel
    # a deliberately wrong law fails the same comparison
    for wrong in (_ErcRawDifference, _ErcUnscaledFloor, _ErcUnclipped):
        bad = [_erc_oracle_run(wrong, args, t, e[:, s], restart) for s in range(nsim)]
        assert not all(
            np.allclose(have[a][:, s], bad[s][a], rtol=1e-6)
            for s in range(nsim)
            for a in ERC_SIGNALS
        ), wrong.__name__


@pytest.mark.parametrize("anti_windup", [False, True])
def test_ppi_cascade_matches_reference(anti_windup: bool) -> None:
    rng = np.random.default_rng(23 + anti_windup)
    nsim, n, steps, dt = 3, 6, 60, 1e-3
    gear = np.array([105.0, 210.0, 60.0, 99.0, 79.2, 99.0])
    kp, ks, ts = 5.0 * rng.uniform(0.5, 2), 0.5 * rng.uniform(0.5, 2), 0.05 * rng.uniform(0.5, 2)
    law = PPICascade(PPICascadeParams(kp=kp, ks=ks, ts=ts, gear_ratio=gear,
                                      anti_windup=anti_windup), dt)  # fmt: skip
    u0 = rng.normal(size=(nsim, n))
    law.reset(nsim, u0)
    q_ref, dq_ref = rng.normal(size=(steps, nsim, n)), rng.normal(size=(steps, nsim, n))
    # the rotor near its reference (errors of a few mrad), speeds with a drift of one sign
    theta = q_ref + 3e-3 * rng.normal(size=(steps, nsim, n))
    dtheta = dq_ref + 0.02 * rng.normal(size=(steps, nsim, n)) - 0.01
    sat = rng.random((steps, nsim, n)) < 0.4
    got = np.array([
        law.step(k * dt, {"pos": theta[k], "vel": dtheta[k]}, {"pos": q_ref[k], "vel": dq_ref[k]},
                 sat[k])
        for k in range(steps)
    ])  # fmt: skip
    cols = (q_ref, dq_ref, theta, dtheta, sat)
    for s in range(nsim):
        q, dq, th, dth, st = (x[:, s] for x in cols)
        want = ref.ppi_run(q, dq, th, dth, st, dt, kp, ks, ts, gear, u0[s], anti_windup)
        # the class sums in link units and scales by ks·|i| once; the oracle works in motor
        # units: the current's round-off is a few ulp of the terms (|i|·|e| ≲ 1e3)
        np.testing.assert_allclose(got[:, s], want, rtol=1e-11, atol=1e-11)
        # a deliberately wrong law fails: references not scaled to the motor side, no speed
        # feed-forward, or anti-windup the other way (the holds happened)
        for wrong in (
            ref.ppi_run(q / gear, dq / gear, th, dth, st, dt, kp, ks, ts, gear, u0[s], anti_windup),
            ref.ppi_run(q, 0 * dq, th, dth, st, dt, kp, ks, ts, gear, u0[s], anti_windup),
            ref.ppi_run(q, dq, th, dth, st, dt, kp, ks, ts, gear, u0[s], not anti_windup),
        ):
            assert not np.allclose(got[:, s], wrong, rtol=1e-6)
    # at zero error the first current is the u0 the integral was started with
    law.reset(1, u0[:1])
    z = np.zeros((1, n))
    np.testing.assert_allclose(law.step(0.0, {"pos": z, "vel": z}, {"pos": z, "vel": z}), u0[:1],
                               rtol=1e-14)  # fmt: skip


def _random_lqi_plant(rng: np.random.Generator, n: int, m: int) -> tuple:  # type: ignore[type-arg]
    a = rng.normal(size=(n, n)) - 1.5 * np.eye(n)
    b, c = rng.normal(size=(n, m)), rng.normal(size=(m, n))
    g = rng.normal(size=(n + m, n + m))
    return a, b, c, g @ g.T / (n + m) + 0.1 * np.eye(n + m), np.diag(rng.uniform(0.05, 1.0, m))


def test_lqi_design_matches_reference_riccati() -> None:
    from funnel_mj.controllers.lqi import two_mass_linear_model, two_mass_weights

    rng = np.random.default_rng(29)
    a, b, c = two_mass_linear_model()
    q, r = two_mass_weights()
    cases = [(a, b, c, q, r, 5e-4), (a, b, c, q, r, 5e-3), (*_random_lqi_plant(rng, 4, 2), 1e-2)]
    for a, b, c, q, r, dt in cases:
        law = LQIController(
            LQIParams(a=a, b=b, c=c, q=q, r=r, state_keys=tuple("wxyz"[: a.shape[0]])), dt
        )
        k_x, k_i = ref.lqi_design(a, b, c, q, r, dt)
        # scipy's Schur-based DARE and ZOH against the matrix exponential and the fixed point
        # of the recursion: both ~1e-13 of the gains; 1e-9 leaves room for the conditioning
        np.testing.assert_allclose(law.k_x, k_x, rtol=1e-9, atol=1e-9 * np.abs(k_x).max())
        np.testing.assert_allclose(law.k_i, k_i, rtol=1e-9, atol=1e-9 * np.abs(k_i).max())
    # a deliberately wrong design fails: the continuous-time LQR gain of the same weights
    # (differs ~25 % at the two-mass 5 ms), or the integral with the other sign
    import scipy.linalg

    a, b, c, q, r, dt = cases[1]
    n, m = b.shape
    aa = np.block([[a, np.zeros((n, m))], [-c, np.zeros((m, m))]])
    ba = np.vstack([b, np.zeros((m, m))])
    kc = np.linalg.solve(r, ba.T @ scipy.linalg.solve_continuous_are(aa, ba, q, r))
    law = LQIController(LQIParams(a=a, b=b, c=c, q=q, r=r), dt)
    assert not np.allclose(law.k_x, kc[:, :n], rtol=1e-3)
    assert not np.allclose(law.k_i, kc[:, n:], rtol=1e-3)  # −K_i: the sign convention


@pytest.mark.parametrize("anti_windup", [False, True])
def test_lqi_matches_reference(anti_windup: bool) -> None:
    rng = np.random.default_rng(31 + anti_windup)
    nsim, n, m, steps, dt = 3, 4, 2, 60, 1e-2
    a, b, c, q, r = _random_lqi_plant(rng, n, m)
    keys = ("x0", "x1", "x2", "x3")
    law = LQIController(LQIParams(a=a, b=b, c=c, q=q, r=r, state_keys=keys, output_key="y",
                                  anti_windup=anti_windup), dt)  # fmt: skip
    u0 = rng.normal(size=(nsim, m))
    law.reset(nsim, u0)
    x = rng.normal(size=(steps, nsim, n))
    y_ref = rng.normal(size=(steps, nsim, m)) + 0.5
    sat = rng.random((steps, nsim, m)) < 0.4
    got = np.array([
        law.step(k * dt, {key: x[k][:, [j]] for j, key in enumerate(keys)}, {"y": y_ref[k]}, sat[k])
        for k in range(steps)
    ])  # fmt: skip
    k_x, k_i = law.k_x, law.k_i  # the design is checked above; here the law around it
    for s in range(nsim):
        xs, rs, st = x[:, s], y_ref[:, s], sat[:, s]
        want = ref.lqi_run(a, b, c, k_x, k_i, xs, rs, st, dt, u0[s], anti_windup)
        # the class precomputes the steady-state maps N_x, N_u and sums in a fixed order, the
        # oracle solves the steady state per sample: a few ulp of the terms (|K|·|x| ~ 10)
        np.testing.assert_allclose(got[:, s], want, rtol=1e-10, atol=1e-10)
        # a deliberately wrong law fails: the integral with the other sign, anti-windup the
        # other way (the holds happened)
        for wrong in (
            ref.lqi_run(a, b, c, k_x, -k_i, xs, rs, st, dt, u0[s], anti_windup),
            ref.lqi_run(a, b, c, k_x, k_i, xs, rs, st, dt, u0[s], not anti_windup),
        ):
            assert not np.allclose(got[:, s], wrong, rtol=1e-6)


class _Recorder(ControlLaw):
    """A Python law that runs ``inner`` and records every call the engine makes to it: the
    run's own measured inputs, for an oracle fed in lockstep."""

    def __init__(self, inner: ControlLaw) -> None:
        super().__init__(inner.n_channels, inner.dt)
        self.inner = inner
        self.events: list[tuple[Any, ...]] = []

    def reset(self, nsim: int = 1, u0: np.ndarray | None = None) -> None:
        self.events.append(("reset", None if u0 is None else np.array(u0)))
        self.inner.reset(nsim, u0)

    def restart_clock(self) -> None:
        self.events.append(("restart_clock",))
        self.inner.restart_clock()

    def continue_clock(self, elapsed: float) -> None:
        self.events.append(("continue_clock", elapsed))
        self.inner.continue_clock(elapsed)

    def step(self, t, meas, ref, saturated=None):  # type: ignore[no-untyped-def]
        u = self.inner.step(t, meas, ref, saturated)
        copy = (
            {k: np.array(v[0]) for k, v in meas.items()},
            {k: np.array(v[0]) for k, v in ref.items()},
        )
        sat = np.zeros(self.n_channels, bool) if saturated is None else np.array(saturated[0])
        self.events.append(("step", t, *copy, sat, u[0].copy()))
        self.signals = self.inner.signals
        return u


def _lockstep(name: str, over: list[str]):  # type: ignore[no-untyped-def]
    """The packaged scenario run by the compiled engine, and the calls its law received (the same
    run with the same law behind a recording Python wrapper, its command trace bit for bit)."""
    sc = load_scenario(name, ["timing.duration_s=0.1", *over])
    run = simulate(sc, progress=False)
    assert run.engine["law"] == "compiled"
    setup = build(sc)
    rec = _Recorder(setup.law)
    again = simulate(sc, setup=dataclasses.replace(setup, law=rec), progress=False)
    assert again.engine["law"] == "python"
    np.testing.assert_array_equal(again.traces["input/command"], run.traces["input/command"])
    steps = [ev for ev in rec.events if ev[0] == "step"]
    # the run's rows are the last samples (after a settle phase's and its clock restart)
    n_run = run.traces["input/command"].shape[0]
    assert np.array_equal(np.array([ev[5] for ev in steps[-n_run:]]), run.traces["input/command"])
    return sc, run, rec.events, n_run


def _controls(events):  # type: ignore[no-untyped-def]
    assert events[0] == ("reset", None)  # every controller state starts at zero
    return [ev for ev in events if ev[0] == "step"]


def _erc_scenario_oracle(cls, sc, dt, events, n):  # type: ignore[no-untyped-def]
    """``cls`` (an ``ref.Erc``) on the aux output of the recorded samples, then the PI."""
    c, full = sc.controller, np.ones(n)
    oracle = cls(
        n, dt, c.t_exp_s * full, c.psi_0 * full, c.psi_d * full, c.psi_d_max * full,
        c.derivative_tc_s * full, c.mu * full,
        (c.kappa_upper.amplitude, c.kappa_upper.time_constant_s),
        (c.kappa_lower.amplitude, c.kappa_lower.time_constant_s),
        ErcParams().floor_fraction, c.alpha_max or np.inf,
    )  # fmt: skip
    k_p, k_d = c.aux.k_p * np.eye(n), c.aux.k_d * np.eye(n)
    u, sat, psi = [], [], []
    for ev in events[1:]:
        if ev[0] == "restart_clock":  # the settle phase ends: e* and the tube start at t = 0
            oracle.restart(0.0)
            continue
        assert ev[0] == "step", ev[0]
        _, t, meas, r, s, _ = ev
        out = oracle.step(
            t, ref.robot_aux(k_p, k_d, r["pos"] - meas["pos"], r["vel"] - meas["vel"])
        )
        u.append(out["u"])
        psi.append(out["psi"])
        sat.append(s)
    return ref.pi_run(np.array(u), np.array(sat), dt, c.t_i_s * full, c.anti_windup), np.array(psi)


def test_erc_scenario_commands_match_reference() -> None:
    sc, run, events, n_run = _lockstep("manutec_r3_erc_siso", [])
    _controls(events)
    assert [ev[0] for ev in events].count("restart_clock") == 1  # at the end of the settle phase
    got, c = run.traces["input/command"], sc.controller
    want, psi = _erc_scenario_oracle(ref.Erc, sc, run.setup.control_dt, events, got.shape[1])
    # ERC's round-off (≤ 1e-11 relative, test above) through the PI's running sum over the
    # settle phase and the run: 1e-10 of the largest command (measured ~1e-16)
    np.testing.assert_allclose(got, want[-n_run:], rtol=0.0, atol=1e-10 * np.abs(got).max())
    assert ((psi > c.psi_0) & (psi < c.psi_0 + c.psi_d_max)).any()  # the damping scaling acted
    # a deliberately wrong law (ė as a raw finite difference) fails the same comparison
    bad, _ = _erc_scenario_oracle(_ErcRawDifference, sc, run.setup.control_dt, events, got.shape[1])
    assert not np.allclose(got, bad[-n_run:], atol=1e-6 * np.abs(got).max())


def test_ppi_scenario_commands_match_reference() -> None:
    sc, run, events, n_run = _lockstep("manutec_r3_ppi", [])
    c = sc.controller
    steps = _controls(events)
    assert {ev[0] for ev in events[1:]} <= {"step", "restart_clock"}  # keeps the P-PI integral
    th, dth, q, dq, sat = (np.array([f(ev) for ev in steps]) for f in (
        lambda ev: ev[2]["pos"], lambda ev: ev[2]["vel"], lambda ev: ev[3]["pos"],
        lambda ev: ev[3]["vel"], lambda ev: ev[4]))  # fmt: skip
    gear, dt = np.array(c.gear_ratio), run.setup.control_dt
    gains = (c.kp_1_s, c.ks_a_s_rad, c.ts_s, gear, np.zeros(gear.size), c.anti_windup)
    want = ref.ppi_run(q, dq, th, dth, sat, dt, *gains)
    got = run.traces["input/command"]
    # link vs motor units (|i| up to 210), a running sum over settle phase and run: 1e-10 of
    # the largest command (measured 1.6e-13)
    np.testing.assert_allclose(got, want[-n_run:], rtol=0.0, atol=1e-10 * np.abs(got).max())
    wrong = ref.ppi_run(q / gear, dq / gear, th, dth, sat, dt, *gains)
    assert not np.allclose(got, wrong[-n_run:], atol=1e-6 * np.abs(got).max())  # motor units


def test_lq_scenario_commands_match_reference() -> None:
    sc, run, events, n_run = _lockstep("two_mass_lq", [])
    c, d = sc.controller, sc.controller.design
    dt = run.setup.control_dt
    a, b, cc = ref.two_mass_model(d.theta_m, d.theta_a, d.c, d.d, d.gr, d.m_nf)
    q, r = np.diag(c.q_diag), np.array([[c.r]])
    k_x, k_i = ref.lqi_design(a, b, cc, q, r, dt)  # the oracle's own design, from the scenario
    steps = _controls(events)
    x = np.array([[ev[2][k][0] for k in ("omega_m", "twist", "omega_a")] for ev in steps])
    y_ref = np.array([ev[3]["omega_a"] for ev in steps])
    sat = np.array([ev[4] for ev in steps])
    want = ref.lqi_run(a, b, cc, k_x, k_i, x, y_ref, sat, dt, np.zeros(1), c.anti_windup)
    got = run.traces["input/command"]
    # the design agrees to ~1e-13 of the gains (test above), times |x| and the integral: 1e-10
    # of the largest command (measured 2e-14)
    np.testing.assert_allclose(got, want[-n_run:], rtol=0.0, atol=1e-10 * np.abs(got).max())
    assert c.anti_windup and sat.any()  # the held integral is part of the comparison
    free = ref.lqi_run(a, b, cc, k_x, k_i, x, y_ref, sat, dt, np.zeros(1), False)
    assert not np.allclose(got, free[-n_run:], atol=1e-6 * np.abs(got).max())
