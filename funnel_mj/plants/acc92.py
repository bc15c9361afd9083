"""ACC robust-control benchmark plant (Wie & Bernstein 1992): two masses, one spring, |u| ≤ 1.

``m1 ẍ1 = k (x2 − x1) + u + w1``, ``m2 ẍ2 = k (x1 − x2) + w2``, ``y = x2`` (``shared/spec/
funnel-family.md`` §4, ``models/acc92/README.md``). MuJoCo carries the masses, the spring tendon and
the force input; this module adds the input limit (with a saturation flag) and the benchmark's unit
impulse on mass 2 at t = 0 as the initial velocity ``v2(0) = impulse/m2``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import positive_scalar, scalar
from ..errors import FunnelMjError
from ..resources import model_path
from .protocol import StateLayout
from .sensors import Sensor, SensorSpec

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: The state x = [x1, x2, v1, v2] [m, m, m/s, m/s], in this order.
STATE_KEYS = ("x1", "x2", "v1", "v2")
#: Measured signals: the state and an accelerometer on mass 2, a2 [m/s²].
SENSOR_KEYS = (*STATE_KEYS, "a2")


@dataclass(frozen=True)
class Acc92Params:
    """Benchmark parameters; defaults are the nominal plant m1 = m2 = k = 1.

    Attributes:
        k: spring stiffness [N/m], > 0 (the benchmark's uncertain parameter, 0.5 ≤ k ≤ 2).
        m1: mass 1 (force input) [kg], > 0.
        m2: mass 2 (measured, disturbed) [kg], > 0.

    Raises:
        FunnelMjError: a field is not a finite real number > 0.
    """

    k: float = 1.0
    m1: float = 1.0
    m2: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            raw = getattr(self, f.name)
            key = f"Acc92Params.{f.name} = {raw!r}"
            if isinstance(raw, bool) or not isinstance(raw, int | float | np.integer | np.floating):
                raise FunnelMjError(f"{key}: expected a real number > 0")
            value = float(raw)
            if not (np.isfinite(value) and value > 0):
                raise FunnelMjError(f"{key}: allowed range is > 0 and finite")
            object.__setattr__(self, f.name, value)


def accel(k: float, m2: float, x1: float, x2: float) -> float:
    """Mass 2's acceleration k (x1 − x2) / m2 [m/s²] (the compiled loop compiles this one)."""
    return k * (x1 - x2) / m2


def linear_model(params: Acc92Params) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """State-space model on x = [x1, x2, v1, v2].

    Returns:
        ``(A (4, 4), B_u (4, 1), B_w2 (4, 1), C (1, 4))`` with y = x2; fresh float64 arrays.
    """
    k, m1, m2 = params.k, params.m1, params.m2
    a = np.array(
        [[0, 0, 1, 0], [0, 0, 0, 1], [-k / m1, k / m1, 0, 0], [k / m2, -k / m2, 0, 0]], dtype=float
    )
    b_u = np.array([[0.0], [0.0], [1.0 / m1], [0.0]])
    b_w2 = np.array([[0.0], [0.0], [0.0], [1.0 / m2]])
    return a, b_u, b_w2, np.array([[0.0, 1.0, 0.0, 0.0]])


def transfer_u_to_x2(params: Acc92Params) -> tuple[FloatArray, FloatArray]:
    """``(num, den)`` of u → x2, ``k / (m1 m2 s⁴ + k (m1 + m2) s²)``, highest power first."""
    k, m1, m2 = params.k, params.m1, params.m2
    return np.array([k]), np.array([m1 * m2, 0.0, k * (m1 + m2), 0.0, 0.0])


def build_model(
    params: Acc92Params | None = None, *, timestep: float | None = None
) -> mujoco.MjModel:
    """Compile ``models/acc92/scene.xml`` with ``params`` written in through ``mujoco.MjSpec``.

    Args:
        params: plant parameters; defaults to the nominal ``Acc92Params()``.
        timestep: physics step [s], > 0; default: the file's 10 ms.

    Raises:
        FunnelMjError: ``timestep`` is not a positive finite number.
    """
    p = Acc92Params() if params is None else params
    spec = mujoco.MjSpec.from_file(str(model_path("acc92", "scene.xml")))
    spec.body("mass1").mass = p.m1
    spec.body("mass2").mass = p.m2
    spec.tendon("spring").stiffness = [p.k, 0.0, 0.0]
    if timestep is not None:
        spec.option.timestep = positive_scalar("timestep", timestep)
    return spec.compile()


class Acc92Plant:
    """The benchmark plant: MuJoCo model, |u| ≤ limit with a saturation flag, seeded sensors.

    Args:
        params: plant parameters.
        timestep: physics step [s] (None = the model file's).
        impulse: size of the impulse w2 on mass 2 at t = 0 [N·s], finite (the benchmark's 1).
        input_limit: |u| limit [N], > 0 (the benchmark's 1).
        sensors: ``{"x1", "x2", "v1", "v2", "a2"}`` sensor specs.
        rng: noise generator.
        model: a model with ``params`` and ``timestep`` already written in (a sweep writes them
            into a copy of the nominal's); default: :func:`build_model`.
        data: an ``MjData`` of ``model`` to reuse; default: a new one.
    """

    kind = "acc92"
    n_channels = 1

    def __init__(
        self,
        params: Acc92Params,
        *,
        timestep: float | None = None,
        impulse: float = 1.0,
        input_limit: float = 1.0,
        sensors: dict[str, SensorSpec] | None = None,
        rng: np.random.Generator | None = None,
        model: mujoco.MjModel | None = None,
        data: mujoco.MjData | None = None,
    ) -> None:
        self.params = params
        self.model = build_model(params, timestep=timestep) if model is None else model
        self.data = mujoco.MjData(self.model) if data is None else data
        self.impulse = float(scalar("plant.impulse", impulse))
        lim = float(scalar("plant.input_limit", input_limit))
        if not lim > 0:
            raise FunnelMjError(f"plant.input_limit = {input_limit!r}: allowed range is > 0")
        self.input_limit = lim
        self.act_id = int(self.model.actuator("u").id)
        m = self.model
        self._qpos = [int(m.joint(j).qposadr[0]) for j in ("x1", "x2")]
        self._dof = [int(m.joint(j).dofadr[0]) for j in ("x1", "x2")]
        rng = rng if rng is not None else np.random.default_rng(0)
        s = sensors or {}
        self.sensors = {key: Sensor(s.get(key, SensorSpec()), rng) for key in SENSOR_KEYS}

    def rest_state(self, q0: ArrayLike | None = None) -> FloatArray:
        """Both masses at rest at 0, then the impulse: v2(0) = impulse/m2; returns u0 = 0, (1,)."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qvel[self._dof[1]] = self.impulse / self.params.m2
        mujoco.mj_forward(self.model, self.data)
        return np.zeros(1)

    def state(self) -> FloatArray:
        """True state [x1, x2, v1, v2], shape (4,)."""
        d = self.data
        return np.array([*d.qpos[self._qpos], *d.qvel[self._dof]], dtype=np.float64)

    def truth(self) -> dict[str, FloatArray]:
        """True x1, x2 [m], v1, v2 [m/s] and a2 [m/s²], each (1,).

        a2 is mass 2's acceleration k (x1 − x2)/m2 at this instant: after t = 0 the spring is
        the only force on mass 2 (what an ideal accelerometer on it reads).
        """
        x = self.state()
        out = {key: x[i : i + 1].copy() for i, key in enumerate(STATE_KEYS)}
        out["a2"] = np.array([accel(self.params.k, self.params.m2, float(x[0]), float(x[1]))])
        return out

    def applied(self) -> FloatArray:
        """The force actually applied (after the limit) [N], (1,)."""
        return np.array([self.data.ctrl[self.act_id]])

    def measure(self, ideal: bool = False) -> dict[str, FloatArray]:
        """Measured x1, x2, v1, v2, a2 for the controller, each (1, 1) (``ideal``: no sensor)."""
        tr = self.truth()
        if ideal:
            return {key: tr[key][None] for key in SENSOR_KEYS}
        return {key: self.sensors[key](tr[key])[None] for key in SENSOR_KEYS}

    def actuate(self, u: FloatArray) -> BoolArray:
        """Write the force (1,) to ``ctrl``, clipped to ±input_limit; returns saturation."""
        val = float(u[0])
        if abs(val) > self.input_limit:
            self.data.ctrl[self.act_id] = np.sign(val) * self.input_limit
            return np.array([True])
        self.data.ctrl[self.act_id] = val
        return np.array([False])

    def state_layout(self) -> StateLayout:
        """What the compiled loop reads of this plant (:mod:`funnel_mj.plants.protocol`)."""
        return StateLayout(
            qadr=np.array(self._qpos, dtype=np.int64), vadr=np.array(self._dof, dtype=np.int64),
            act_id=self.act_id, input_limit=self.input_limit,
            spring=(self.params.k, self.params.m2),
            sensors=tuple(self.sensors[k] for k in SENSOR_KEYS),
            traces={"acc92/reference": ("x2_ref",)} | {f"acc92/{k}": (k,) for k in STATE_KEYS},
        )  # fmt: skip

    def before_step(self, t: float) -> None:
        """Nothing to add: spring, masses and input are native MuJoCo elements."""
