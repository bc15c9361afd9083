"""Plain reference implementations of the control laws, written from the spec, for the tests.

Straight numpy / Python, one sample and one simulation at a time, deliberately not in the
production code's form (Euclidean norm by ``np.linalg.norm``, products by ``@``, anti-windup as
``push·output > 0``), so they are an independent oracle for the compiled kernels behind the
classes (``/work/shared/spec/funnel-control.md`` §3 FC and its discrete-time guard, §4 auxiliary
outputs, §5 PI, §6 ERC; the PID and active damping (28) as their classes document them; the
P-PI cascade from ``/work/shared/reference/manutec_r3.md`` §3.5 in motor units; LQ+I designed
here by ZOH via the matrix exponential and the Riccati recursion iterated to its fixed point).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import scipy.linalg


def fc_gain(psi: float, f: float, norm: float, floor: float, alpha_max: float) -> float:
    """Gain (7) ``α = Ψ / d_V`` with the guard: d_V floored at ``floor·∂F``, α capped at
    ``alpha_max``; an infinite boundary gives α = 0."""
    if math.isinf(f):
        return 0.0
    d_v = max(f - norm, floor * f)
    return min(psi / d_v, alpha_max)


def fc_step(
    e: np.ndarray, f: np.ndarray, psi: np.ndarray, mimo: bool, floor: float, alpha_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One FC sample of one simulation: e (m,), f and psi per gain. Returns (‖e‖, α, u = α·e)."""
    if mimo:
        norm = np.array([np.linalg.norm(e)])
        alpha = np.array([fc_gain(psi[0], f[0], norm[0], floor, alpha_max)])
        return norm, alpha, alpha[0] * e
    norm = np.abs(e)
    alpha = np.array([fc_gain(psi[i], f[i], norm[i], floor, alpha_max) for i in range(e.size)])
    return norm, alpha, alpha * e


def exp_boundary(f0: float, f_inf: float, t_e: float, tau: float) -> float:
    """The exponential boundary (8) τ after its (re)start."""
    return (f0 - f_inf) * math.exp(-tau / t_e) + f_inf


def pi_run(
    u: np.ndarray, sat: np.ndarray, dt: float, t_i: np.ndarray, anti_windup: bool
) -> np.ndarray:
    """PI extension (§5) over a sequence u (K, m) of one simulation, integral starting at 0.

    ``I ← I + dt·u`` (the current sample included), ``u' = u + I/T_I``; with anti-windup a
    channel flagged saturated (previous sample) holds its integral when the increment pushes
    the output it would continue (``u + I/T_I``) further, i.e. ``du·(u + I/T_I) > 0``.
    """
    integral = np.zeros(u.shape[1])
    out = np.empty_like(u)
    for k in range(u.shape[0]):
        for i in range(u.shape[1]):
            du = dt * u[k, i]
            if anti_windup and sat[k, i] and du * (u[k, i] + integral[i] / t_i[i]) > 0:
                du = 0.0
            integral[i] += du
            out[k, i] = u[k, i] + integral[i] / t_i[i]
    return out


def pid_run(
    e: np.ndarray, de: np.ndarray | None, sat: np.ndarray, dt: float,
    kp: np.ndarray, ki: np.ndarray, kd: np.ndarray, bias: np.ndarray, integral0: np.ndarray,
    anti_windup: bool,
) -> np.ndarray:  # fmt: skip
    """PID ``u = kp·e + ki·∫e + kd·ė + bias`` over sequences e, ė (K, n) of one simulation.

    Forward rectangle: the integral the output uses excludes the current sample; with
    anti-windup it holds while the channel saturated (previous sample) and ``e·u > 0``.
    """
    integral = integral0.astype(float).copy()
    out = np.empty_like(e)
    for k in range(e.shape[0]):
        for i in range(e.shape[1]):
            u = kp[i] * e[k, i] + ki[i] * integral[i] + bias[i]
            if de is not None:
                u += kd[i] * de[k, i]
            out[k, i] = u
            if not (anti_windup and sat[k, i] and e[k, i] * u > 0):
                integral[i] += dt * e[k, i]
    return out


def robot_aux(k_p: np.ndarray, k_d: np.ndarray, dq: np.ndarray, dqd: np.ndarray) -> np.ndarray:
    """Auxiliary error (13) ``K_P (q* − q) + K_D (q̇* − q̇)`` of one simulation (matrix products)."""
    return np.asarray(k_p @ dq + k_d @ dqd)


def two_mass_aux(
    k: tuple[float, float, float], gr: float, w_m: float, x: float, w_a: float, w_ref: float
) -> float:
    """Auxiliary error (32): ``y'* − kᵀ[Ω_M, Δφ, Ω_A]`` with ``y'* = (k1·gr + k3)·Ω_A*``."""
    return (k[0] * gr + k[2]) * w_ref - float(np.dot(k, [w_m, x, w_a]))


def damping(k_d: float, gr: float, w_m: float, w_a: float) -> float:
    """Active damping (28) ``u_D = −k_D·(Ω_M/gr − Ω_A)``."""
    return -k_d * (w_m / gr - w_a)


def computed_torque(law: object, q: np.ndarray, qd: np.ndarray, r: np.ndarray, rd: np.ndarray,
                    rd_prev: np.ndarray | None, dt: float) -> np.ndarray:  # fmt: skip
    """Computed torque (Lynch & Park §11.4, ``docs/saturation.md``) of one simulation through the
    MuJoCo bindings' ``mj_inverse`` on the law's own model:
    i = (M̂ q̈_cmd + ĥ + F̂_c tanh(q̇*/v_s)) / gear."""
    m, d = law.model, mujoco.MjData(law.model)  # type: ignore[attr-defined]
    p = law.law_params  # type: ignore[attr-defined]
    kp, kd = p.omega**2, 2.0 * p.zeta * p.omega
    rdd = (rd - rd_prev) / dt if rd_prev is not None else np.zeros_like(rd)
    qdd = rdd + kd * (rd - qd) + kp * (r - q)
    lq, lv, mq, mv = law.lq, law.lv, law.mq, law.mv  # type: ignore[attr-defined]
    d.qpos[lq], d.qpos[mq] = q, q
    d.qvel[lv], d.qvel[mv] = qd, qd
    d.qacc[lv], d.qacc[mv] = qdd, qdd
    mujoco.mj_inverse(m, d)
    f = d.qfrc_inverse
    tau = f[mv] + np.where(mv != lv, f[lv], 0.0)
    if p.friction_feedforward:
        tau = tau + law.coulomb * np.tanh(rd / p.friction_speed)  # type: ignore[attr-defined]
    return tau / law.gear  # type: ignore[attr-defined,no-any-return]


class Erc:
    """ERC (§6) of one simulation on n independent channels, one sample at a time.

    e* (18) from e(0), the first error after a (re)start; tube (22)/(23); Ψ (24) with ė the
    derivative output ``(e − e_f)/T_f`` of the first-order low-pass ``e_f`` (exact ZOH update
    ``e_f ← a·e_f + (1 − a)·e``, a = exp(−dt/T_f), e_f = e(0) at a start); gain (21) on the
    nearer limit, guarded like FC: distance floored at ``floor·`` the tube half-width, α capped.
    """

    def __init__(
        self, n: int, dt: float, t_exp: np.ndarray, psi_0: np.ndarray, psi_d: np.ndarray,
        psi_d_max: np.ndarray, t_f: np.ndarray, mu: np.ndarray,
        kappa_upper: tuple[float, float], kappa_lower: tuple[float, float],
        floor: float, alpha_max: float,
    ) -> None:  # fmt: skip
        self.n, self.dt = n, dt
        self.t_exp, self.psi_0, self.psi_d, self.psi_d_max = t_exp, psi_0, psi_d, psi_d_max
        self.t_f, self.mu, self.ku, self.kl = t_f, mu, kappa_upper, kappa_lower
        self.floor, self.alpha_max = floor, alpha_max
        self.restart(0.0)

    def restart(self, t0: float) -> None:
        """e* and the tube start again at run time t0, from the error of the next sample."""
        self.t0, self.e0, self.e_f = t0, None, None

    def step(self, t: float, e: np.ndarray) -> dict[str, np.ndarray]:
        """One sample at run time t [s]: the signals e*, tube, Ψ, α, u = α·(e − e*)."""
        if self.e0 is None:
            self.e0, self.e_f = e.copy(), e.copy()
        tau = t - self.t0
        out = {k: np.empty(self.n) for k in ("e_star", "upper", "lower", "psi", "alpha", "u")}
        for i in range(self.n):
            e_star = self.e0[i] * math.exp(-tau / self.t_exp[i])
            de_star = -e_star / self.t_exp[i]
            ku = self.ku[0] * math.exp(-tau / self.ku[1])
            kl = self.kl[0] * math.exp(-tau / self.kl[1])
            upper, lower = e_star + self.mu[i] * (1 + ku), e_star - self.mu[i] * (1 + kl)
            psi = self.scaling(i, e[i] - e_star, self.rate(i, e[i]) - de_star)
            alpha = min(psi / self.distance(e[i], upper, lower), self.alpha_max)
            for k, v in zip(out, (e_star, upper, lower, psi, alpha, alpha * (e[i] - e_star)),
                            strict=True):  # fmt: skip
                out[k][i] = v
        return out

    def rate(self, i: int, e: float) -> float:
        """ė of channel i: the filter's derivative output; then the filter takes the sample."""
        de = (e - self.e_f[i]) / self.t_f[i]
        a = math.exp(-self.dt / self.t_f[i])
        self.e_f[i] = a * self.e_f[i] + (1 - a) * e
        return float(de)

    def scaling(self, i: int, dev: float, dev_rate: float) -> float:
        """Ψ (24) of channel i."""
        raw = self.psi_d[i] * dev * dev_rate
        return float(min(max(raw, 0.0), self.psi_d_max[i]) + self.psi_0[i])

    def distance(self, e: float, upper: float, lower: float) -> float:
        """The guarded distance to the nearer tube limit (21)."""
        return max(min(upper - e, e - lower), self.floor * (upper - lower) / 2)


def ppi_run(
    q_ref: np.ndarray, dq_ref: np.ndarray, theta: np.ndarray, dtheta: np.ndarray, sat: np.ndarray,
    dt: float, kp: float, ks: float, ts: float, gear: np.ndarray, u0: np.ndarray,
    anti_windup: bool,
) -> np.ndarray:  # fmt: skip
    """Modelica RobotR3 P-PI cascade over sequences (K, n) of one simulation; current [A].

    In motor units (|i| times the link-unit angles): commanded speed ``i·q̇* + kp·(i·q* − φ)``,
    speed error e_m, current ``ks·(e_m + ∫e_m/Ts)``. The integral is a forward rectangle (the
    output at sample k uses the samples before it), starting where the current is u0 at zero
    error; with anti-windup it holds while the channel saturated (previous sample) and
    ``e_m·current > 0``.
    """
    integral = u0 * ts / ks  # ∫e_m [motor rad]
    out = np.empty_like(theta)
    for k in range(theta.shape[0]):
        phi, omega = gear * theta[k], gear * dtheta[k]
        w_cmd = gear * dq_ref[k] + kp * (gear * q_ref[k] - phi)
        e_m = w_cmd - omega
        cur = ks * (e_m + integral / ts)
        out[k] = cur
        hold = anti_windup & sat[k] & (e_m * cur > 0)
        integral = np.where(hold, integral, integral + dt * e_m)
    return out


def lqi_design(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, q: np.ndarray, r: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQ+I gains (K_x, K_i) for ``u = −K_x·x + K_i·z``, ``z ← z + dt·(r − C·x)``.

    ZOH by the exponential of [[A, B], [0, 0]]·dt; the augmented model [[A_d, 0], [−dt·C, I]];
    P from the Riccati recursion ``P ← Q + AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA`` run from Q to its fixed
    point; the gain ``(R + BᵀPB)⁻¹BᵀPA`` = [K_x, −K_i].
    """
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    phi = scipy.linalg.expm(big * dt)
    ad, bd = phi[:n, :n], phi[:n, n:]
    aa = np.block([[ad, np.zeros((n, m))], [-dt * c, np.eye(m)]])
    ba = np.vstack([bd, np.zeros((m, m))])
    p = q.copy()
    for _ in range(1_000_000):
        g = np.linalg.solve(r + ba.T @ p @ ba, ba.T @ p @ aa)
        p_next = q + aa.T @ p @ aa - aa.T @ p @ ba @ g
        p_next = (p_next + p_next.T) / 2
        if np.max(np.abs(p_next - p)) <= 1e-15 * np.max(np.abs(p_next)):
            p = p_next
            break
        p = p_next
    else:
        raise RuntimeError("Riccati recursion did not converge")
    k = np.linalg.solve(r + ba.T @ p @ ba, ba.T @ p @ aa)
    return k[:, :n], -k[:, n:]


def lqi_run(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, k_x: np.ndarray, k_i: np.ndarray,
    x: np.ndarray, ref: np.ndarray, sat: np.ndarray, dt: float, u0: np.ndarray,
    anti_windup: bool,
) -> np.ndarray:  # fmt: skip
    """LQ+I ``u = u_ss − K_x·(x − x_ss) + K_i·z`` over sequences x (K, n), ref (K, m).

    (x_ss, u_ss) solve ``A·x_ss + B·u_ss = 0, C·x_ss = r`` at each sample; z starts where
    ``K_i·z = u0`` and integrates ``dt·(r − C·x)`` after the output (forward rectangle). With
    anti-windup every integral holds when any channel saturated (previous sample) while the
    integral's push on it, ``K_i·(r − C·x)``, has the sign of its output.
    """
    n, m = b.shape
    big = np.block([[a, b], [c, np.zeros((m, m))]])
    z = np.linalg.solve(k_i, u0)
    out = np.empty((x.shape[0], m))
    for k in range(x.shape[0]):
        ss = np.linalg.solve(big, np.concatenate([np.zeros(n), ref[k]]))
        x_ss, u_ss = ss[:n], ss[n:]
        u = u_ss - k_x @ (x[k] - x_ss) + k_i @ z
        out[k] = u
        e = ref[k] - c @ x[k]
        if not (anti_windup and np.any(sat[k] & (k_i @ e * u > 0))):
            z = z + dt * e
    return out


def two_mass_model(
    theta_m: float, theta_a: float, c: float, d: float, gr: float, m_nf: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nominal linear two-mass servo (spec §7, no backlash, viscous friction m_nf) that the LQ
    design uses: x = [Ω_M, Δφ, Ω_A], u = motor torque, y = Ω_A; with the shaft torque
    ``d·Δφ̇ + c·Δφ``, ``Δφ̇ = Ω_M/gr − Ω_A``: ``Θ_M Ω̇_M = u − shaft/gr``,
    ``Θ_A Ω̇_A = shaft − m_nf·Ω_A``."""
    twist_rate = np.array([1 / gr, 0.0, -1.0])  # Δφ̇ as a row on x
    shaft = d * twist_rate + np.array([0.0, c, 0.0])
    a = np.vstack([-shaft / (gr * theta_m), twist_rate, (shaft - [0.0, 0.0, m_nf]) / theta_a])
    return a, np.array([[1 / theta_m], [0.0], [0.0]]), np.array([[0.0, 0.0, 1.0]])
