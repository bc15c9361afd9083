"""Geared drives for imported arms, Manutec style: the default drive table and its scaling rules.

:func:`default_drive` derives a :class:`DriveSpec` for every joint from its effort and velocity
limits, with rules fitted to the Manutec r3 drive data (``shared/reference/manutec_r3.md``
§3.2–3.4). No URDF parsing here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import positive, scalar
from ..errors import FunnelMjError

# Manutec r3 drive data (reference §3.2–3.4) behind the default_drive scaling rules.
MOTOR_SPEED_MAX, CURRENT_LIMIT = 315.0, 9.0  # [rad/s], [A]
_J_REF, _TAU_REF, _J_EXP = 1.3e-3, 10.45, 1.3  # J = 1.3e-3·(τ_m/10.45)^1.3 fits all six motors
LOCKED_ROTOR_RATE = 150.0  # [rad/s] √(c·i²/I_link); Manutec coupled modes 130–300 rad/s
SPRING_DAMPING_RATIO = 0.05  # Manutec d·i²/(2√(c·i²·J·i²)) = 0.01–0.07
COULOMB_FRACTION, VISCOUS_FRACTION = 0.05, 0.03  # Manutec 0.04–0.16 and 0.02–0.15


@dataclass(frozen=True)
class DriveSpec:
    """A geared drive, Manutec style: motor J → spring (c, d) → gear i → link.

    Attributes:
        gear_ratio: i = motor angle / link angle [-]; its sign only flips the motor direction.
        rotor_inertia: motor rotor inertia J [kg·m²] (motor side); the armature is J·i².
        stiffness: gear spring c [N·m/rad] (motor side); ``None`` for a rigid axis.
        damping: gear spring damping d [N·m·s/rad] (motor side); unused when rigid.
        coulomb: Coulomb friction [N·m], link-referred (MuJoCo ``frictionloss``), on the motor
            DOF of an elastic axis and on the link joint of a rigid one.
        viscous: viscous friction [N·m·s/rad], link-referred (MuJoCo ``damping``), placed likewise.
        k_m: motor torque constant [N·m/A].
        current_limit: motor current limit [A] (the plant layer applies it, the model does not).
    """

    gear_ratio: float
    rotor_inertia: float
    stiffness: float | None
    damping: float
    coulomb: float
    viscous: float
    k_m: float
    current_limit: float

    def __post_init__(self) -> None:
        ratio = scalar("gear_ratio", self.gear_ratio)
        if ratio == 0:
            raise FunnelMjError("gear_ratio = 0: allowed is any finite non-zero ratio")
        fields = {"gear_ratio": ratio, "stiffness": None}
        if self.stiffness is not None:
            fields["stiffness"] = float(positive("stiffness", self.stiffness))
        for key in ("rotor_inertia", "k_m", "current_limit", "damping", "coulomb", "viscous"):
            zero_ok = key in ("damping", "coulomb", "viscous")
            fields[key] = float(positive(key, getattr(self, key), allow_zero=zero_ok))
        for key, value in fields.items():
            object.__setattr__(self, key, value)

    @property
    def elastic(self) -> bool:
        """True when the axis has a gear spring (two DOF)."""
        return self.stiffness is not None

    @property
    def armature(self) -> float:
        """Reflected rotor inertia J·i² [kg·m²]."""
        return self.rotor_inertia * self.gear_ratio**2

    @property
    def gear(self) -> float:
        """Actuator gear |i|·k_m [N·m/A]: link-referred torque per ampere."""
        return abs(self.gear_ratio) * self.k_m

    @property
    def torque_limit(self) -> float:
        """Link-referred torque at the current limit [N·m]."""
        return self.current_limit * self.gear


def default_drive(
    effort_limit: float, velocity_limit: float, elastic: bool, link_inertia: float | None = None
) -> DriveSpec:
    """A Manutec-like drive sized from a joint's effort [N·m] and velocity [rad/s] limits.

    Scaling rules (Manutec r3 data, reference §3):
    1. |i| = 315 rad/s / velocity_limit: the link speed limit is the motor speed limit.
    2. k_m = effort_limit / (9 A · |i|): 9 A of current gives the effort limit.
    3. J = 1.3e-3 kg·m² · (τ_m / 10.45 N·m)^1.3 with τ_m = 9 A · k_m (fits all six Manutec
       motors); the armature J·i² is then 0.67 kg·m² for an 87 N·m, 2.2 rad/s Panda joint.
    4. Elastic: c·i² = I_link · (150 rad/s)², a 150 rad/s locked-rotor mode of the link on the
       spring, with ``link_inertia`` I_link [kg·m²] (J·i² when not given); d = 0.1 · √(c·J).
    5. Coulomb = 0.05 · effort_limit, viscous = 0.03 · effort_limit / velocity_limit.
    A prismatic joint uses the same rules in N, m/s and kg (i then in rad/m).
    """
    tau = float(positive("effort_limit", effort_limit))
    speed = float(positive("velocity_limit", velocity_limit))
    ratio = MOTOR_SPEED_MAX / speed
    k_m = tau / (CURRENT_LIMIT * ratio)
    rotor = _J_REF * (k_m * CURRENT_LIMIT / _TAU_REF) ** _J_EXP
    inertia = rotor * ratio**2 if link_inertia is None else positive("link_inertia", link_inertia)
    c = float(inertia) * LOCKED_ROTOR_RATE**2 / ratio**2 if elastic else None
    d = 2 * SPRING_DAMPING_RATIO * float(np.sqrt(c * rotor)) if c is not None else 0.0
    coulomb, viscous = COULOMB_FRACTION * tau, VISCOUS_FRACTION * tau / speed
    return DriveSpec(ratio, rotor, c, d, coulomb, viscous, k_m, CURRENT_LIMIT)
