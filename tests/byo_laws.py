"""Laws for tests/test_compiled_law.py: a two-mass PI in plain numpy (the oracle) and to the
compiled protocol, and compiled laws that break the protocol one way each."""

import numpy as np
from numba import carray, cfunc, njit, types

from funnel_mj.controllers import ControlLaw
from funnel_mj.controllers.compiled_law import STEP_SIGNATURE, CompiledLaw, state_fields


class ServoPI(ControlLaw):
    """PI on the load speed error, plain numpy (the same arithmetic as CompiledServoPI)."""

    def __init__(self, n_channels, dt, *, anti_windup, kp, ki):
        super().__init__(n_channels, dt)
        self.kp, self.ki, self.anti_windup = kp, ki, anti_windup
        self.reset()

    def reset(self, nsim=1, u0=None):
        self.nsim = nsim
        self.integral = np.zeros((nsim, 1)) if u0 is None else u0 / self.ki

    def step(self, t, meas, ref, saturated=None):
        e = ref["omega_a"] - meas["omega_a"]
        u = self.kp * e + self.ki * self.integral
        hold = self.anti_windup & (saturated if saturated is not None else False) & (e * u > 0)
        self.integral = np.where(hold, self.integral, self.integral + self.dt * e)
        return u


@cfunc(STEP_SIGNATURE, cache=True)
def servo_pi_step(t, dt, n, y, r, sat, p, x, u):
    y, r, sat = carray(y, 3), carray(r, 1), carray(sat, 1)
    p, x, u = carray(p, 3), carray(x, 1), carray(u, 1)
    e = r[0] - y[2]  # y = [Ω_M, Δφ, Ω_A]
    u[0] = p[0] * e + p[1] * x[0]
    if not (p[2] != 0.0 and sat[0] != 0.0 and e * u[0] > 0.0):
        x[0] = x[0] + dt * e
    return 0


class CompiledServoPI(CompiledLaw):
    compiled_step = servo_pi_step

    def __init__(self, n_channels, dt, *, anti_windup, kp, ki):
        super().__init__(n_channels, dt)
        self.params = np.array([kp, ki, anti_windup], dtype=np.float64)
        self.reset()

    def reset(self, nsim=1, u0=None):
        self.nsim = nsim
        self.state = np.zeros((nsim, 1)) if u0 is None else u0 / self.params[1]


@cfunc(STEP_SIGNATURE)
def fail_at_half_second(t, dt, n, y, r, sat, p, x, u):
    u = carray(u, n)
    for i in range(n):
        u[i] = 0.0
    return 7 if t >= 0.5 else 0


class FailsLater(CompiledServoPI):
    compiled_step = fail_at_half_second


class NoStep(CompiledServoPI):
    compiled_step = None


@cfunc(types.int64(types.float64, types.float64, types.int64, types.CPointer(types.float64)))
def _short(t, dt, n, y):
    return 0


class WrongSignature(CompiledServoPI):
    compiled_step = _short


@njit
def _jitted(t, dt, n, y, r, sat, p, x, u):
    return 0


class NotACfunc(CompiledServoPI):
    compiled_step = _jitted


class ListParams(CompiledServoPI):
    def __init__(self, n_channels, dt, *, anti_windup, kp, ki):
        super().__init__(n_channels, dt, anti_windup=anti_windup, kp=kp, ki=ki)
        self.params = [kp, ki, anti_windup]


class TracedServoPI(CompiledServoPI):
    """CompiledServoPI with its integral state traced as the signal ``law/integral``."""

    outputs = state_fields(**{"law/integral": 1})


class ClashingOutput(CompiledServoPI):
    outputs = state_fields(**{"input/command": 1})  # a signal the engine writes


class Acc92Feedback(ControlLaw):
    """u = −(g1 x1 + g2 (x2 − x2*) + g3 v1 + g4 v2 + g5 a2) on the acc92 plant's measurement,
    plain numpy (the same arithmetic, in the same order, as CompiledAcc92Feedback)."""

    def __init__(self, n_channels, dt, *, anti_windup, g):
        super().__init__(n_channels, dt)
        self.g = [float(v) for v in g]
        self.reset()

    def reset(self, nsim=1, u0=None):
        self.nsim = nsim

    def step(self, t, meas, ref, saturated=None):
        g = self.g
        s = g[0] * meas["x1"]
        s = s + g[1] * (meas["x2"] - ref["x2"])
        s = s + g[2] * meas["v1"]
        s = s + g[3] * meas["v2"]
        s = s + g[4] * meas["a2"]
        return -s


@cfunc(STEP_SIGNATURE, cache=True)
def acc92_feedback_step(t, dt, n, y, r, sat, p, x, u):
    y, r, p, x, u = carray(y, 5), carray(r, 3), carray(p, 5), carray(x, 3), carray(u, 1)
    s = p[0] * y[0]  # y = [x1, x2, v1, v2, a2], r = [x2*, v2*, a2*]
    s = s + p[1] * (y[1] - r[0])
    s = s + p[2] * y[2]
    s = s + p[3] * y[3]
    s = s + p[4] * y[4]
    u[0] = -s
    x[0], x[1], x[2] = y[1], y[4], r[0]  # traced: what the law saw
    return 0


class CompiledAcc92Feedback(CompiledLaw):
    """Acc92Feedback to the compiled protocol; traces the measured x2, a2 and the x2 set-point."""

    compiled_step = acc92_feedback_step
    outputs = state_fields(**{"law/x2": 1, "law/a2": 1, "law/x2_ref": 1})

    def __init__(self, n_channels, dt, *, anti_windup, g):
        super().__init__(n_channels, dt)
        self.params = np.array(g, dtype=np.float64)
        self.reset()

    def reset(self, nsim=1, u0=None):
        self.nsim = nsim
        self.state = np.zeros((nsim, 3))


@cfunc(STEP_SIGNATURE)
def weigh_step(t, dt, n, y, r, sat, p, x, u):
    y, r, u = carray(y, 2), carray(r, 1), carray(u, 1)
    u[0] = y[0] + 10.0 * y[1] + 100.0 * r[0]  # tells y's order from its reverse
    return 0


class Weigh(CompiledLaw):
    """y = [a, b], r = [c]: a law of a plant kind with two measured signals and one reference."""

    compiled_step = weigh_step

    def __init__(self):
        super().__init__(1, 0.001)
        self.params = np.zeros(1)
        self.reset()

    def reset(self, nsim=1, u0=None):
        self.nsim = nsim
        self.state = np.zeros((nsim, 1))
