"""Nonlinear two-mass flexible servo: parameters, MuJoCo model and the plant-layer force terms.

Spec section 7, equations (25)-(27), states ``x = [Omega_M, dphi, Omega_A]``
(``models/two_mass/README.md``). MuJoCo carries the inertias, the backlash spring (a dead-band
tendon) and ``m_NF``; the shaft damping (zero inside the gap) and the arctan friction are applied
here each physics step, explicitly or (``implicit_friction=True``) through their local slopes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import positive_scalar
from ..errors import FunnelMjError
from ..resources import model_path

FloatArray = NDArray[np.float64]

#: Slope factor of the arctan friction term, arctan(FRICTION_SHARPNESS * Omega_A) [s/rad].
FRICTION_SHARPNESS = 1000.0

# field -> (lower bound, lower bound allowed?)
_RANGES: dict[str, tuple[float, bool]] = {
    "theta_m": (0.0, False),
    "theta_a": (0.0, False),
    "c": (0.0, False),
    "d": (0.0, True),
    "gr": (0.0, False),
    "a_bl": (0.0, True),
    "m_nf": (0.0, True),
    "m_nf0": (0.0, True),
}


@dataclass(frozen=True)
class TwoMassParams:
    """Two-mass servo parameters; defaults from ``models/two_mass/README.md``.

    Attributes:
        theta_m: motor inertia Theta_M [kg m^2], > 0.
        theta_a: load inertia Theta_A [kg m^2], > 0.
        c: shaft stiffness [N m/rad], > 0.
        d: shaft damping, acting on d/dt BL(dphi) [N m s/rad], >= 0.
        gr: gear ratio (motor angle / load-side angle), > 0.
        a_bl: backlash half-gap [rad], >= 0 (0 switches backlash off).
        m_nf: viscous load friction m_NF [N m s/rad], >= 0.
        m_nf0: arctan friction parameter M_NF0 [N m], >= 0 (level (pi/2) M_NF0).

    Raises:
        FunnelMjError: a field is not a finite real number in its allowed range.
    """

    theta_m: float = 0.166
    theta_a: float = 0.333
    c: float = 1000.0
    d: float = 0.5
    gr: float = 1.0
    a_bl: float = 0.02
    m_nf: float = 0.02
    m_nf0: float = 0.6

    def __post_init__(self) -> None:
        for f in fields(self):
            raw = getattr(self, f.name)
            low, closed = _RANGES[f.name]
            allowed = f"allowed range is {'>=' if closed else '>'} {low:g}"
            key = f"TwoMassParams.{f.name} = {raw!r}"
            if isinstance(raw, bool) or not isinstance(raw, int | float | np.integer | np.floating):
                raise FunnelMjError(f"{key}: expected a real number; {allowed}")
            value = float(raw)
            if not np.isfinite(value) or value < low or (value == low and not closed):
                raise FunnelMjError(f"{key}: {allowed} and finite")
            object.__setattr__(self, f.name, value)

    @property
    def resonance(self) -> float:
        """Free-free resonance sqrt(c (1/Theta_A + 1/(gr^2 Theta_M))) [rad/s]."""
        return float(np.sqrt(self.c * (1.0 / self.theta_a + 1.0 / (self.gr**2 * self.theta_m))))

    @property
    def antiresonance(self) -> float:
        """Anti-resonance sqrt(c / Theta_A) [rad/s]."""
        return float(np.sqrt(self.c / self.theta_a))


def backlash(params: TwoMassParams, twist: ArrayLike) -> FloatArray:
    """Dead-zone BL(dphi) of equation (26) [rad]."""
    x = np.asarray(twist, dtype=np.float64)
    a = params.a_bl
    return np.where(x >= a, x - a, np.where(x <= -a, x + a, 0.0))


def friction(params: TwoMassParams, omega_a: ArrayLike) -> FloatArray:
    """Load friction NF(Omega_A) of equation (27) [N m]."""
    w = np.asarray(omega_a, dtype=np.float64)
    return params.m_nf * w + np.arctan(FRICTION_SHARPNESS * w) * params.m_nf0


def explicit_step_limit(params: TwoMassParams) -> float:
    """Largest physics step [s] for applying the plant-layer terms explicitly.

    Forward Euler on the terms MuJoCo does not integrate implicitly in explicit mode, the
    arctan slope ``1000 M_NF0`` at Omega_A = 0 and the shaft damping ``d``, is non-oscillatory
    for ``h * lambda_max(M^-1 D) < 1`` (stable up to 2, but between 1 and 2 the friction
    chatters around Omega_A = 0). With the defaults the limit is Theta_A / 600 = 0.55 ms.
    """
    g = params.gr
    s0 = FRICTION_SHARPNESS * params.m_nf0
    damp = np.array([[params.d / g**2, -params.d / g], [-params.d / g, params.d + s0]])
    inv_m = np.diag([1.0 / params.theta_m, 1.0 / params.theta_a])
    lam = float(np.max(np.linalg.eigvals(inv_m @ damp).real))
    return float("inf") if lam <= 0.0 else 1.0 / lam


def build_model(
    params: TwoMassParams | None = None, *, timestep: float | None = None
) -> mujoco.MjModel:
    """Compile ``models/two_mass/scene.xml`` with ``params`` written in through ``mujoco.MjSpec``.

    Args:
        params: plant parameters; defaults to ``TwoMassParams()``.
        timestep: physics step [s], > 0; default: the file's 0.5 ms.

    Returns:
        The compiled model (shaft tendon without damping, load joint damping ``m_NF``).

    Raises:
        FunnelMjError: ``timestep`` is not a positive finite number.
    """
    p = TwoMassParams() if params is None else params
    spec = mujoco.MjSpec.from_file(str(model_path("two_mass", "scene.xml")))
    spec.joint("motor").armature = p.theta_m
    load = spec.joint("load")
    load.armature = p.theta_a
    load.damping = [p.m_nf, 0.0, 0.0]
    # MjsWrap.coef is read-only in mujoco 4.0.1: rebuild the shaft with the gear coefficient
    old = spec.tendon("shaft")
    style = {"default": old.default(), "width": old.width, "rgba": list(old.rgba)}
    spec.delete(old)
    shaft = spec.add_tendon(name="shaft", **style)
    shaft.wrap_joint("motor", 1.0 / p.gr)
    shaft.wrap_joint("load", -1.0)
    shaft.stiffness = [p.c, 0.0, 0.0]
    shaft.springlength = [-p.a_bl, p.a_bl]
    shaft.damping = [0.0, 0.0, 0.0]
    if timestep is not None:
        spec.option.timestep = positive_scalar("timestep", timestep)
    return spec.compile()


class TwoMassForces:
    """Applies the plant-layer terms of the two-mass servo once per physics step.

    Call :meth:`apply` after setting the state and control and before ``mujoco.mj_step``. It
    owns the motor and load entries of ``data.qfrc_applied``; with ``implicit_friction`` it
    also rewrites the model's load ``dof_damping`` and shaft ``tendon_damping`` every step (and
    resets them on construction), so give each instance its own model.

    Args:
        model: a model from :func:`build_model` with the same ``params``.
        params: plant parameters.
        implicit_friction: split the stiff terms into implicit damping (see
            :func:`~funnel_mj.plants.two_mass_terms.plant_terms`) instead of applying them
            explicitly.
    """

    def __init__(
        self, model: mujoco.MjModel, params: TwoMassParams, *, implicit_friction: bool = False
    ) -> None:
        self.model = model
        self.params = params
        self.implicit_friction = implicit_friction
        self._qm = int(model.joint("motor").qposadr[0])
        self._ql = int(model.joint("load").qposadr[0])
        self._vm = int(model.joint("motor").dofadr[0])
        self._vl = int(model.joint("load").dofadr[0])
        self._tendon = int(model.tendon("shaft").id)
        self._coef_m = 1.0 / params.gr
        adr = int(model.tendon_adr[self._tendon])
        coefs = model.wrap_prm[adr : adr + int(model.tendon_num[self._tendon])]
        if not np.allclose(sorted(coefs), sorted([self._coef_m, -1.0])):
            raise FunnelMjError(
                f"TwoMassForces: shaft coefficients {coefs.tolist()} do not match "
                f"gr = {params.gr} (expected {self._coef_m} and -1); build the model with the "
                "same TwoMassParams"
            )
        # start from the native split (m_NF on the load joint, no tendon damping) whatever a
        # previous user of this model left there
        model.dof_damping[self._vl] = params.m_nf
        model.tendon_damping[self._tendon] = 0.0
        limit = explicit_step_limit(params)
        if not implicit_friction and model.opt.timestep >= limit:
            raise FunnelMjError(
                f"timestep = {model.opt.timestep:g}: explicit friction chatters or diverges for "
                f"these parameters; allowed range is < {limit:.3g} s, or use "
                "implicit_friction=True"
            )

    def state(self, data: mujoco.MjData) -> tuple[float, float, float]:
        """Current ``(Omega_M [rad/s], dphi [rad], Omega_A [rad/s])`` from qpos and qvel."""
        twist = self._coef_m * data.qpos[self._qm] - data.qpos[self._ql]
        return float(data.qvel[self._vm]), float(twist), float(data.qvel[self._vl])

    def apply(self, data: mujoco.MjData, m_l: float = 0.0) -> None:
        """Write this step's terms of :func:`~funnel_mj.plants.two_mass_terms.plant_terms`.

        Args:
            data: the simulation data; its state must be the one about to be integrated.
            m_l: load torque disturbance M_L [N m], subtracted on the load joint.
        """
        from .two_mass_terms import plant_terms  # numba: imported when a step needs it

        p, w_a = self.params, float(data.qvel[self._vl])
        tau_m, tau_l, damp_l, damp_s = plant_terms(
            self.implicit_friction, self._coef_m, p.gr, p.d, p.a_bl, p.m_nf, p.m_nf0,
            FRICTION_SHARPNESS, 2.0, float(data.qpos[self._qm]), float(data.qpos[self._ql]),
            float(data.qvel[self._vm]), w_a, float(np.arctan(FRICTION_SHARPNESS * w_a)), float(m_l),
        )  # fmt: skip
        if self.implicit_friction:
            self.model.dof_damping[self._vl] = damp_l
            self.model.tendon_damping[self._tendon] = damp_s
        data.qfrc_applied[self._vm] = tau_m
        data.qfrc_applied[self._vl] = tau_l
