"""docs/my_pid.py's PID written to the compiled protocol: the engine calls it at full speed."""

import numpy as np
from numba import carray, cfunc

from funnel_mj.controllers.compiled_law import STEP_SIGNATURE, CompiledLaw


@cfunc(STEP_SIGNATURE, cache=True)
def pid_step(t, dt, n, y, r, sat, p, x, u):
    y, r, sat = carray(y, 2 * n), carray(r, 2 * n), carray(sat, n)
    p, x, u = carray(p, 4), carray(x, n), carray(u, n)  # p = kp, ki, kd, anti_windup; x = ∫e
    for i in range(n):
        e = r[i] - y[i]  # motor position error [rad]; y[n + i], r[n + i] are the speeds
        u[i] = p[0] * e + p[1] * x[i] + p[2] * (r[n + i] - y[n + i])  # motor current [A]
        if not (p[3] != 0.0 and sat[i] != 0.0 and e * u[i] > 0.0):  # anti-windup: hold ∫e
            x[i] = x[i] + dt * e
    return 0


class CompiledMotorPID(CompiledLaw):
    compiled_step = pid_step

    def __init__(self, n_channels, dt, *, anti_windup, kp, ki, kd):
        super().__init__(n_channels, dt)
        self.params = np.array([kp, ki, kd, anti_windup], dtype=np.float64)
        self.reset()

    def reset(self, nsim=1, u0=None):
        self.nsim = nsim
        ki = self.params[1]
        self.state = np.zeros((nsim, self.n_channels)) if u0 is None else u0 / ki
