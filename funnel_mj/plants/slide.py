"""One-DOF saturation plant: a mass on a slide joint, force limit, disturbance force profile.

``m ẍ = −b ẋ + sat(u) + F_d(t)`` (``models/slide/README.md``). MuJoCo carries the mass, the damping
and the force input; this module adds the limit F_max (with a saturation flag) and the piecewise
constant F_d(t), written to ``qfrc_applied`` before every physics step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import positive_scalar, scalar
from ..errors import FunnelMjError
from ..resources import model_path
from .protocol import AxisLayout
from .sensors import Sensor, SensorSpec

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class SlideParams:
    """Slide parameters; defaults from ``models/slide/README.md``.

    Attributes:
        mass_kg: m [kg], > 0.
        damping_ns_m: viscous damping b [N·s/m], ≥ 0.
    """

    mass_kg: float = 1.0
    damping_ns_m: float = 0.0

    def __post_init__(self) -> None:
        positive_scalar("plant.mass_kg", self.mass_kg)
        b = scalar("plant.damping_ns_m", self.damping_ns_m)
        if not b >= 0:
            raise FunnelMjError(
                f"plant.damping_ns_m = {self.damping_ns_m!r}: allowed range is >= 0"
            )


def check_profile(key: str, profile: Sequence[Sequence[float]]) -> FloatArray:
    """``[[t_s, F_N], …]`` as an (n, 2) array: finite, times strictly increasing.

    Raises:
        FunnelMjError: one line naming ``key``, the value as written and what is allowed.
    """
    rows = [list(r) for r in profile]
    allowed = "allowed: [[t_s, F_N], …] with finite values and strictly increasing times"
    if any(len(r) != 2 for r in rows):
        raise FunnelMjError(f"{key} = {rows!r}: {allowed}")
    arr = np.array(rows, dtype=np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(arr)):
        raise FunnelMjError(f"{key} = {rows!r}: not finite; {allowed}")
    if arr.shape[0] > 1 and not np.all(np.diff(arr[:, 0]) > 0):
        raise FunnelMjError(f"{key} = {rows!r}: not time-ordered; {allowed}")
    return arr


def build_model(
    params: SlideParams | None = None, *, timestep: float | None = None
) -> mujoco.MjModel:
    """Compile ``models/slide/scene.xml`` with ``params`` written in through ``mujoco.MjSpec``.

    Raises:
        FunnelMjError: ``timestep`` is not a positive finite number.
    """
    p = SlideParams() if params is None else params
    spec = mujoco.MjSpec.from_file(str(model_path("slide", "scene.xml")))
    spec.body("cart").mass = p.mass_kg
    spec.joint("joint1").damping = [p.damping_ns_m, 0.0, 0.0]
    if timestep is not None:
        spec.option.timestep = positive_scalar("timestep", timestep)
    return spec.compile()


class SlidePlant:
    """The slide: MuJoCo model, |u| ≤ F_max with a saturation flag, disturbance, seeded sensors.

    Measures ``pos`` [m] and ``vel`` [m/s] (each (1, 1)) like a one-axis arm, so the robot
    auxiliary output applies.

    Args:
        params: plant parameters.
        force_limit: F_max [N], > 0.
        disturbance: ``[[t_s, F_N], …]`` (see :func:`check_profile`).
        timestep: physics step [s] (None = the model file's).
        sensors: ``{"pos", "vel"}`` sensor specs.
        rng: noise generator.
    """

    kind = "slide"
    n_channels = 1
    joint_names = ("x",)

    def __init__(
        self,
        params: SlideParams,
        *,
        force_limit: float,
        disturbance: Sequence[Sequence[float]] = (),
        timestep: float | None = None,
        sensors: dict[str, SensorSpec] | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        lim = positive_scalar("plant.force_limit_n", force_limit)
        self.params = params
        self.input_limit = float(lim)
        prof = check_profile("plant.disturbance", disturbance)
        self._d_t, self._d_f = prof[:, 0].copy(), prof[:, 1].copy()
        self.model = build_model(params, timestep=timestep)
        self.data = mujoco.MjData(self.model)
        self.act_id = int(self.model.actuator("axis1").id)
        self._q = int(self.model.joint("joint1").qposadr[0])
        self._v = int(self.model.joint("joint1").dofadr[0])
        rng = rng if rng is not None else np.random.default_rng(0)
        s = sensors or {}
        self.sensors = {k: Sensor(s.get(k, SensorSpec()), rng) for k in ("pos", "vel")}
        self.disturbance_now = 0.0

    def disturbance(self, t: float) -> float:
        """F_d(t) [N]: the value of the last profile time ≤ t (0 before the first)."""
        k = int(np.searchsorted(self._d_t, t, side="right"))
        return float(self._d_f[k - 1]) if k > 0 else 0.0

    def disturbance_table(self, t: FloatArray) -> FloatArray:
        """F_d at each of the times ``t`` [s] [N] (:meth:`disturbance`, vectorised)."""
        k = np.searchsorted(self._d_t, t, side="right")
        f = self._d_f[np.maximum(k - 1, 0)] if self._d_f.size else np.zeros(t.size)
        return np.where(k > 0, f, 0.0)

    def compiled_layout(self) -> AxisLayout:
        """The compiled loop's view of the slide (:mod:`funnel_mj.plants.protocol`): one axis,
        measured and traced at ``joint1``, F_d(t) on its DOF."""
        one = np.array([self._q]), np.array([self._v])
        return AxisLayout(
            one[0], one[1], one[0], np.array([self.act_id]), np.array([self.input_limit]),
            self.sensors, None, None,
            {
                "slide/reference": ("reference", ("x",)),
                "slide/position": ("position", ("x",)),
                "slide/error": ("error", ("x",)),
                "slide/velocity": ("velocity", ("v",)),
                "slide/disturbance": ("force", ("F_d",)),
            },
            force_dof=self._v, force=self.disturbance_table,
        )  # fmt: skip

    def rest_state(self, q0: ArrayLike | None = None) -> FloatArray:
        """At rest at ``q0`` [m] (default 0); returns the holding force 0 (no disturbance yet)."""
        mujoco.mj_resetData(self.model, self.data)
        if q0 is not None:
            self.data.qpos[self._q] = float(np.asarray(q0, dtype=np.float64).reshape(-1)[0])
        mujoco.mj_forward(self.model, self.data)
        return np.zeros(1)

    def before_step(self, t: float) -> None:
        """Write F_d(t) to ``qfrc_applied`` for the step starting at ``t`` [s]."""
        self.disturbance_now = self.disturbance(t)
        self.data.qfrc_applied[self._v] = self.disturbance_now

    def truth(self) -> dict[str, FloatArray]:
        """True position [m], speed [m/s] and the disturbance acting now [N], each (1,)."""
        d = self.data
        return {
            "pos": np.array([d.qpos[self._q]]),
            "vel": np.array([d.qvel[self._v]]),
            "disturbance": np.array([self.disturbance_now]),
        }

    def measure(self, ideal: bool = False) -> dict[str, FloatArray]:
        """Measured position and speed for the controller, each (1, 1) (``ideal``: no sensor)."""
        tr = self.truth()
        if ideal:
            return {k: tr[k][None] for k in ("pos", "vel")}
        return {k: self.sensors[k](tr[k])[None] for k in ("pos", "vel")}

    def actuate(self, u: FloatArray) -> BoolArray:
        """Write the force (1,) to ``ctrl``, clipped to ±F_max; returns saturation."""
        val = float(u[0])
        if abs(val) > self.input_limit:
            self.data.ctrl[self.act_id] = np.sign(val) * self.input_limit
            return np.array([True])
        self.data.ctrl[self.act_id] = val
        return np.array([False])

    def applied(self) -> FloatArray:
        """The force actually applied (after the limit) [N], (1,)."""
        return np.array([self.data.ctrl[self.act_id]])
