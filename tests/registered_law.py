"""A law kind defined outside the package (tests/test_registry.py registers it): a motor-side PID
written to the compiled protocol, its scenario schema and its builder.

The step is docs/my_pid.py's ``MotorPID`` arithmetic in the same order, so the two give the same
traces bit for bit.
"""

from typing import Literal

import numpy as np
from numba import carray, cfunc
from pydantic import Field

from funnel_mj.controllers.compiled_law import STEP_SIGNATURE, CompiledLaw
from funnel_mj.scenario import LawCfg, LawContext


@cfunc(STEP_SIGNATURE, cache=True)
def motor_pid_step(t, dt, n, y, r, sat, p, x, u):
    y, r, sat = carray(y, 2 * n), carray(r, 2 * n), carray(sat, n)
    p, x, u = carray(p, 4), carray(x, n), carray(u, n)  # p = kp, ki, kd, anti_windup; x = ∫e
    for i in range(n):
        e = r[i] - y[i]  # motor position error [rad]
        u[i] = p[0] * e + p[1] * x[i] + p[2] * (r[n + i] - y[n + i])  # motor current [A]
        if not (p[3] != 0.0 and sat[i] != 0.0 and e * u[i] > 0.0):
            x[i] = x[i] + dt * e
    return 0


class RegisteredMotorPID(CompiledLaw):
    compiled_step = motor_pid_step

    def __init__(self, n_channels, dt, *, anti_windup, kp, ki, kd):
        super().__init__(n_channels, dt)
        self.params = np.array([kp, ki, kd, anti_windup], dtype=np.float64)
        self.reset()

    def reset(self, nsim=1, u0=None):
        self.nsim = nsim
        self.state = np.zeros((nsim, self.n_channels)) if u0 is None else u0 / self.params[1]


class MotorPIDCfg(LawCfg):
    """Motor-side PID per axis: gains [A/rad], [A/(rad·s)], [A·s/rad]."""

    kind: Literal["test_motor_pid"]
    kp: float = Field(gt=0)
    ki: float = Field(gt=0)
    kd: float = Field(ge=0)
    anti_windup: bool = True


def build_motor_pid(c: MotorPIDCfg, ctx: LawContext) -> RegisteredMotorPID:
    return RegisteredMotorPID(
        ctx.plant.n_channels, ctx.control_dt, anti_windup=c.anti_windup, kp=c.kp, ki=c.ki, kd=c.kd
    )
