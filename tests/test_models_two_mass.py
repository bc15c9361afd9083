"""Validation of models/two_mass and funnel_mj.plants.two_mass against spec §7, eqs. (25)-(27)."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose
from numpy.typing import NDArray
from reference_plant import explicit_forces, implicit_split
from scipy.integrate import solve_ivp

from funnel_mj import FunnelMjError
from funnel_mj.plants.two_mass import (
    TwoMassForces,
    TwoMassParams,
    backlash,
    build_model,
    explicit_step_limit,
    friction,
)
from funnel_mj.plants.two_mass_terms import plant_terms
from funnel_mj.resources import model_path

T_END = 3.0
BREAKS = (0.4, 1.0, 1.8)  # torque steps [s]; the ODE is integrated piecewise between them
GRID = np.round(np.arange(round(T_END * 1000) + 1) * 1e-3, 12)  # comparison grid, 1 ms


def torque(t: float) -> float:
    """Open-loop motor torque [N m]: creep, two steps, a chirp through the backlash gap."""
    if t < BREAKS[0]:
        return 0.3  # below the friction level: the load creeps while the motor crosses the gap
    if t < BREAKS[1]:
        return 10.0
    if t < BREAKS[2]:
        return -10.0  # reversal: through the gap and Omega_A = 0
    tc = t - BREAKS[2]  # chirp 0.5 -> 3 Hz over 1.2 s around -2 N m: ~20 gap crossings
    return -2.0 + 6.0 * math.sin(2.0 * math.pi * (0.5 + 0.5 * (2.5 / 1.2) * tc) * tc)


def rattle(t: float) -> float:
    """A second, independently chosen profile: low-speed rattling in the backlash gap.

    A small torque reversing at 4 Hz around 0.4 N m keeps |Omega_A| below 0.8 rad/s and crosses
    the 0.02 rad gap ~30 times in 2 s, with the load sticking in its friction in between.
    """
    return 1.5 * math.sin(2.0 * math.pi * 4.0 * t) + 0.4


PROFILES = {"steps_chirp": (torque, BREAKS, T_END), "rattle": (rattle, (0.5, 1.0, 1.5), 2.0)}


@functools.cache
def reference(gr: float, profile: str = "steps_chirp") -> NDArray[np.float64]:
    """(25)-(27) written out independently and integrated by Radau; rows Omega_M, dphi, Omega_A."""
    p = TwoMassParams(gr=gr)
    torque, breaks, t_end = PROFILES[profile]
    grid = np.round(np.arange(round(t_end * 1000) + 1) * 1e-3, 12)

    def rhs(t: float, x: NDArray[np.float64]) -> list[float]:
        w_m, dphi, w_a = x
        rate = w_m / p.gr - w_a
        if dphi >= p.a_bl:
            shaft = p.c * (dphi - p.a_bl) + p.d * rate
        elif dphi <= -p.a_bl:
            shaft = p.c * (dphi + p.a_bl) + p.d * rate
        else:
            shaft = 0.0  # inside the gap: neither spring nor d * dBL/dt
        nf = p.m_nf * w_a + math.atan(1000.0 * w_a) * p.m_nf0
        return [(torque(t) - shaft / p.gr) / p.theta_m, rate, (shaft - nf) / p.theta_a]

    def jac(t: float, x: NDArray[np.float64]) -> list[list[float]]:
        w_a = x[2]
        out = abs(x[1]) >= p.a_bl
        c, d, g = (p.c if out else 0.0), (p.d if out else 0.0), p.gr
        s = p.m_nf + 1000.0 * p.m_nf0 / (1.0 + (1000.0 * w_a) ** 2)
        tm, ta = p.theta_m, p.theta_a
        return [
            [-d / g**2 / tm, -c / g / tm, d / g / tm],
            [1.0 / g, 0.0, -1.0],
            [d / g / ta, c / ta, (-d - s) / ta],
        ]

    edges = (0.0, *breaks, t_end)
    x0 = np.zeros(3)
    parts = []
    for lo, hi in itertools.pairwise(edges):
        last = hi == t_end
        t_eval = grid[(grid >= lo) & ((grid <= hi) if last else (grid < hi))]
        t_eval = np.append(t_eval, hi) if t_eval[-1] < hi else t_eval
        sol = solve_ivp(
            rhs, (lo, hi), x0, method="Radau", rtol=1e-9, atol=1e-12, jac=jac, t_eval=t_eval
        )
        assert sol.success, sol.message
        x0 = sol.y[:, -1]
        parts.append(sol.y if last else sol.y[:, :-1])
    y = np.hstack(parts)
    assert y.shape == (3, grid.size)
    return y


def simulate(
    params: TwoMassParams, dt: float, implicit: bool, profile: str = "steps_chirp"
) -> NDArray[np.float64]:
    """MuJoCo run of the same profile; (n_steps + 1, 3) states every step."""
    torque, _, t_end = PROFILES[profile]
    m = build_model(params, timestep=dt)
    d = mujoco.MjData(m)
    forces = TwoMassForces(m, params, implicit_friction=implicit)
    n = round(t_end / dt)
    out = np.zeros((n + 1, 3))
    out[0] = forces.state(d)
    for k in range(n):
        d.ctrl[0] = torque(k * dt)
        forces.apply(d)
        mujoco.mj_step(m, d)
        out[k + 1] = forces.state(d)
    assert [d.warning[i].number for i in range(len(d.warning))] == [0] * len(d.warning)
    return out


@pytest.mark.parametrize(
    ("gr", "implicit", "dt"),
    [
        (1.0, False, 1e-4),
        (1.0, False, 5e-4),
        (1.0, True, 5e-4),
        (3.0, False, 1e-4),
        (3.0, False, 5e-4),
        (3.0, True, 5e-4),
    ],
)
def test_matches_independent_ode(gr: float, implicit: bool, dt: float) -> None:
    y = reference(gr)
    out = simulate(TwoMassParams(gr=gr), dt, implicit)
    stride = round(1e-3 / dt)
    err = np.abs(out[::stride, 2] - y[2]).max()
    span = np.ptp(y[2])
    assert span > 10.0  # the profile really moves (about -6 .. 11 rad/s)
    crossings = np.count_nonzero(np.diff(np.abs(y[1]) >= 0.02))
    assert crossings > 30  # and really crosses the backlash gap
    # spec tolerance 1 % of the speed range; measured 0.08-0.34 % (gr 1), 0.03-0.20 % (gr 3).
    # The error is dominated by impact timing at the gap edges, so it is not monotonic in dt.
    assert err <= 0.01 * span


@pytest.mark.parametrize("implicit", [False, True])
def test_rattling_in_the_gap_converges_with_the_step(implicit: bool) -> None:
    """The 1 % claim is profile-dependent: at low speed in the gap it needs a smaller step.

    Measured on this profile (gr 1, max |error| over the 0.78 rad/s speed range): 2.1 % / 2.8 %
    (explicit / implicit friction) at 0.5 ms, 0.72 % / 0.65 % at 0.1 ms, 0.08 % / 0.05 % at
    25 us. Impacts at the gap edges are resolved to one step, so the error shrinks with dt.
    """
    y = reference(1.0, "rattle")
    span = np.ptp(y[2])
    assert np.count_nonzero(np.diff(np.abs(y[1]) >= 0.02)) >= 20  # really rattles in the gap
    errs = {}
    for dt in (5e-4, 1e-4):
        out = simulate(TwoMassParams(gr=1.0), dt, implicit, "rattle")
        errs[dt] = np.abs(out[:: round(1e-3 / dt), 2] - y[2]).max() / span
    assert errs[1e-4] <= 0.01  # the 1 % spec holds from 0.1 ms on for this profile
    assert errs[5e-4] > 2 * errs[1e-4]  # and the default 0.5 ms step is the limiting factor


@pytest.mark.parametrize("gr", [1.0, 3.0])
def test_linear_frequency_response(gr: float) -> None:
    """Backlash and friction off: FRF of the linearisation M_M -> Omega_M, peaks within 2 %."""
    p = TwoMassParams(gr=gr, a_bl=0.0, m_nf=0.0, m_nf0=0.0)
    m = build_model(p, timestep=1e-4)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    nx = 2 * m.nv
    a, b = np.zeros((nx, nx)), np.zeros((nx, m.nu))
    c, dd = np.zeros((m.nsensordata, nx)), np.zeros((m.nsensordata, m.nu))
    mujoco.mjd_transitionFD(m, d, 1e-6, True, a, b, c, dd)
    lam = np.log(np.linalg.eigvals(a).astype(complex)) / m.opt.timestep
    moving = np.abs(lam[np.abs(lam) > 1.0])  # drop the rigid-body pair at 0
    assert_allclose(moving, p.resonance, rtol=0.02)  # measured 1e-5
    row = m.sensor("omega_m").adr[0]

    def gain(w: float) -> float:
        z = np.exp(1j * w * m.opt.timestep)
        return float(abs(c[row] @ np.linalg.solve(z * np.eye(nx) - a, b[:, 0]) + dd[row, 0]))

    ws = np.linspace(10.0, 300.0, 2901)
    mags = np.array([gain(w) for w in ws])
    assert ws[np.argmax(mags)] == pytest.approx(p.resonance, rel=0.02)  # grid 0.1 rad/s
    assert ws[np.argmin(mags)] == pytest.approx(p.antiresonance, rel=0.02)


@pytest.mark.parametrize("gr", [1.0, 3.0])
def test_dead_band_tendon_spring_is_exactly_c_times_backlash(gr: float) -> None:
    p = TwoMassParams(gr=gr)
    m = build_model(p)
    d = mujoco.MjData(m)
    for twist in np.linspace(-0.1, 0.1, 41):
        d.qpos[:] = [0.3 * gr, 0.3 - twist]  # dphi = phi_M/gr - phi_A = twist
        mujoco.mj_forward(m, d)
        assert d.ten_length[0] == pytest.approx(twist, abs=1e-14)
        f = p.c * float(backlash(p, twist))
        assert_allclose(d.qfrc_spring, [-f / gr, f], rtol=1e-12, atol=1e-10)


def test_names_and_file_defaults() -> None:
    m = mujoco.MjModel.from_xml_path(str(model_path("two_mass", "scene.xml")))
    assert [m.joint(i).name for i in range(m.njnt)] == ["motor", "load"]
    assert [m.tendon(i).name for i in range(m.ntendon)] == ["shaft"]
    assert [m.actuator(i).name for i in range(m.nu)] == ["motor"]
    assert m.actuator_trnid[0, 0] == m.joint("motor").id
    assert not m.actuator_ctrllimited.any()
    assert [m.sensor(i).name for i in range(m.nsensor)] == ["omega_m", "omega_a", "twist"]
    assert m.sensor("twist").type[0] == mujoco.mjtSensor.mjSENS_TENDONPOS
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # the shipped file and build_model(TwoMassParams()) agree (models/two_mass/README.md defaults)
    b = build_model()
    for field in ("dof_armature", "dof_damping", "tendon_stiffness", "tendon_lengthspring"):
        assert_allclose(getattr(b, field), getattr(m, field), rtol=0, atol=0)
    assert_allclose(b.wrap_prm, m.wrap_prm, atol=0)
    assert b.tendon_damping[0] == m.tendon_damping[0] == 0.0  # d lives in the plant layer
    p = TwoMassParams()
    assert dataclasses.astuple(p) == (0.166, 0.333, 1000.0, 0.5, 1.0, 0.02, 0.02, 0.6)
    assert_allclose(m.dof_armature, [p.theta_m, p.theta_a], atol=0)
    assert_allclose(m.tendon_lengthspring, [[-p.a_bl, p.a_bl]], atol=0)


def test_build_model_with_gear_ratio_three() -> None:
    p = TwoMassParams(gr=3.0, theta_m=0.2, c=800.0, a_bl=0.01, m_nf=0.05)
    m = build_model(p, timestep=2e-4)
    assert m.opt.timestep == 2e-4
    assert_allclose(m.wrap_prm, [1.0 / 3.0, -1.0], rtol=1e-15)
    assert_allclose(m.dof_armature, [0.2, 0.333], atol=0)
    assert m.tendon_stiffness[0] == 800.0 and m.dof_damping[1] == 0.05
    d = mujoco.MjData(m)
    d.qpos[:] = [0.3, 0.05]
    d.qvel[:] = [3.0, 0.5]
    mujoco.mj_forward(m, d)
    forces = TwoMassForces(m, p)
    w_m, twist, w_a = forces.state(d)
    assert twist == pytest.approx(0.3 / 3 - 0.05, abs=1e-15)
    assert d.sensor("twist").data[0] == pytest.approx(twist, abs=1e-15)
    assert (w_m, w_a) == (d.sensor("omega_m").data[0], d.sensor("omega_a").data[0])


@pytest.mark.parametrize("implicit", [False, True])
def test_the_compiled_plant_terms_equal_the_numpy_equations(implicit: bool) -> None:
    """``plant_terms`` (the package's one definition, the compiled loop's) against the numpy
    oracle, bit for bit, inside and outside the gap and around Ω_A = 0."""
    p = TwoMassParams(gr=3.0, a_bl=0.02)
    rng = np.random.default_rng(11)
    for _ in range(200):
        q_m, q_l = rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05)
        w_m, w_a, m_l = rng.normal(0, 3), rng.normal(0, 1e-3), rng.normal(0, 2)
        x = q_m / 3.0 - q_l
        atan = float(np.arctan(1000.0 * w_a))
        got = plant_terms(implicit, 1.0 / 3.0, 3.0, p.d, p.a_bl, p.m_nf, p.m_nf0, 1000.0, 2.0,
                          q_m, q_l, w_m, w_a, atan, m_l)  # fmt: skip
        if implicit:
            tau_l, damp_l, damp_s = implicit_split(p, x, w_a)
            want = (0.0, float(tau_l) - m_l, float(damp_l), float(damp_s))
        else:
            tau_m, tau_l = explicit_forces(p, w_m, x, w_a)
            want = (float(tau_m), float(tau_l) - m_l, p.m_nf, 0.0)
        assert got == want


def test_explicit_forces_on_batches() -> None:
    p = TwoMassParams(gr=3.0)
    rng = np.random.default_rng(7)
    w_m, twist, w_a = rng.normal(0, 3, 64), rng.uniform(-0.05, 0.05, 64), rng.normal(0, 1e-3, 64)
    tau_m, tau_l = explicit_forces(p, w_m, twist, w_a)
    assert tau_m.shape == tau_l.shape == (64,)
    out = np.abs(twist) >= p.a_bl
    f_shaft = np.where(out, p.d * (w_m / 3.0 - w_a), 0.0)  # d * dBL/dt, zero inside the gap
    assert_allclose(tau_m, -f_shaft / 3.0, rtol=1e-14)
    assert_allclose(tau_l, f_shaft - np.arctan(1000 * w_a) * p.m_nf0, rtol=1e-14, atol=1e-15)
    # with the native m_NF damping the load sees exactly -NF(Omega_A)
    assert_allclose(tau_l - f_shaft - p.m_nf * w_a, -friction(p, w_a), rtol=1e-12, atol=1e-15)
    # implicit split: damping times speed plus remainder is the same force at this state
    rem, load_damp, shaft_damp = implicit_split(p, twist, w_a)
    assert_allclose(rem - load_damp * w_a, -friction(p, w_a), rtol=1e-12, atol=1e-15)
    assert_allclose(shaft_damp * (w_m / 3.0 - w_a), f_shaft, rtol=1e-14)
    assert_allclose(load_damp[np.abs(w_a) < 1e-12], p.m_nf + 600.0)


def test_apply_writes_qfrc_applied_and_implicit_damping() -> None:
    p = TwoMassParams()
    m = build_model(p)
    d = mujoco.MjData(m)
    d.qpos[:] = [0.05, 0.0]  # twist 0.05: outside the gap
    d.qvel[:] = [2.0, 1.5]
    TwoMassForces(m, p).apply(d, m_l=5.0)
    tau_m, tau_l = explicit_forces(p, 2.0, 0.05, 1.5)
    assert_allclose(d.qfrc_applied, [tau_m, tau_l - 5.0], rtol=1e-15)
    TwoMassForces(m, p, implicit_friction=True).apply(d)
    rem, load_damp, _ = implicit_split(p, 0.05, 1.5)
    assert_allclose(d.qfrc_applied, [0.0, float(rem)], rtol=1e-15)
    assert m.dof_damping[1] == load_damp and m.tendon_damping[0] == p.d
    d.qpos[:] = [0.01, 0.0]  # inside the gap: no shaft damping
    TwoMassForces(m, p, implicit_friction=True).apply(d)
    assert m.tendon_damping[0] == 0.0


def test_explicit_mode_refuses_an_unstable_step() -> None:
    p = TwoMassParams()
    # Theta_A / (1000 M_NF0 + m_NF), nudged by the shaft damping d
    assert explicit_step_limit(p) == pytest.approx(0.333 / 600.02, rel=2e-3)
    with pytest.raises(FunnelMjError, match=r"timestep = 0\.001: explicit friction chatters"):
        TwoMassForces(build_model(p, timestep=1e-3), p)
    TwoMassForces(build_model(p, timestep=1e-3), p, implicit_friction=True)  # fine
    assert explicit_step_limit(TwoMassParams(m_nf0=0.0, d=0.0)) == float("inf")
    with pytest.raises(FunnelMjError, match=r"shaft coefficients \[1\.0, -1\.0\] do not match"):
        TwoMassForces(build_model(p), TwoMassParams(gr=3.0))
    with pytest.raises(FunnelMjError, match=r"timestep = 0: allowed range is > 0"):
        build_model(p, timestep=0)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("theta_m", -1.0, r"TwoMassParams\.theta_m = -1\.0: allowed range is > 0"),
        ("theta_a", 0.0, r"TwoMassParams\.theta_a = 0\.0: allowed range is > 0"),
        ("c", float("inf"), r"TwoMassParams\.c = inf: allowed range is > 0"),
        ("d", -0.1, r"TwoMassParams\.d = -0\.1: allowed range is >= 0"),
        ("gr", 0.0, r"TwoMassParams\.gr = 0\.0: allowed range is > 0"),
        ("a_bl", float("nan"), r"TwoMassParams\.a_bl = nan: allowed range is >= 0"),
        ("m_nf", "0.1", r"TwoMassParams\.m_nf = '0\.1': expected a real number"),
        ("m_nf0", True, r"TwoMassParams\.m_nf0 = True: expected a real number"),
    ],
)
def test_invalid_params_raise(field: str, value: object, message: str) -> None:
    with pytest.raises(FunnelMjError, match=message):
        TwoMassParams(**{field: value})  # type: ignore[arg-type]


def test_params_are_frozen_and_zero_backlash_is_allowed() -> None:
    p = TwoMassParams(a_bl=0, m_nf0=0)
    assert p.a_bl == 0.0 and isinstance(p.a_bl, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.c = 1.0  # type: ignore[misc]
