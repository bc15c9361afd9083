"""Plant layer: scenario variations reach the compiled model; rest state; current limit."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from funnel_mj import FunnelMjError
from funnel_mj.plants.arm import ArmPlant, ArmVariation, arm_spec
from funnel_mj.resources import model_path

SCENE = model_path("manutec_r3")
Q0 = np.radians([-30, 80, 65, -20, -90, 10])


def _model(v: ArmVariation | None = None) -> mujoco.MjModel:
    return arm_spec(SCENE, v).compile()


def test_variations_reach_the_model() -> None:
    m0 = _model()
    v = ArmVariation(
        payload_mass_kg=5.0,
        payload_pos_m=(0.0, 0.0, 0.3),
        stiffness_scale=(0.5, 1.0, 2.0, 1.0, 1.0, 1.0),
        friction_scale=3.0,
        rotor_inertia_scale=1.5,
        gear_ratio_scale=2.0,
    )
    m = _model(v)
    assert m.body("load").mass[0] == 5.0
    np.testing.assert_array_equal(m.body("load").pos, [0.0, 0.0, 0.3])
    # springs: stiffness × scale × g² (stiffness c·i² is reflected through the gear)
    np.testing.assert_allclose(m.tendon_stiffness / m0.tendon_stiffness, [2.0, 4.0, 8.0])
    np.testing.assert_allclose(m.actuator_gear[:, 0] / m0.actuator_gear[:, 0], 2.0)
    rotor1, joint4 = m.joint("rotor1").dofadr[0], m.joint("joint4").dofadr[0]
    assert m.dof_armature[rotor1] == pytest.approx(m0.dof_armature[rotor1] * 1.5 * 4)
    assert m.dof_frictionloss[rotor1] == pytest.approx(m0.dof_frictionloss[rotor1] * 3 * 2)
    # a rigid axis's friction sits on the link side: not reflected through the gear
    assert m.dof_frictionloss[joint4] == pytest.approx(m0.dof_frictionloss[joint4] * 3)


def test_rest_state_holds_a_varied_plant() -> None:
    m = _model(ArmVariation(payload_mass_kg=12.0, stiffness_scale=0.5, gear_ratio_scale=0.8))
    plant = ArmPlant(m, current_limit=None)
    u0 = plant.rest_state(Q0)
    for _ in range(1000):  # 0.5 s
        mujoco.mj_step(m, plant.data)
    assert np.abs(plant.data.qvel).max() < 1e-8  # the holding currents balance gravity exactly
    np.testing.assert_allclose(plant.truth()["link_pos"], Q0, atol=1e-9)
    assert np.all(np.isfinite(u0))


def test_current_limit_clips_and_flags() -> None:
    plant = ArmPlant(_model(), current_limit=9.0)
    sat = plant.actuate(np.array([1.0, -12.0, 9.0, 0.0, 20.0, -3.0]))
    np.testing.assert_array_equal(sat, [False, True, False, False, True, False])
    np.testing.assert_array_equal(plant.applied(), [1.0, -9.0, 9.0, 0.0, 9.0, -3.0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gear_ratio_scale": 0.0}, r"plant\.gear_ratio_scale = 0\.0: allowed range is > 0"),
        ({"stiffness_scale": -1.0}, r"plant\.stiffness_scale = -1\.0"),
        ({"payload_mass_kg": float("nan")}, r"plant\.payload_mass_kg.*finite"),
    ],
)
def test_invalid_variation(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(FunnelMjError, match=match):
        ArmVariation(**kwargs)  # type: ignore[arg-type]


def test_wrong_axis_count_is_named() -> None:
    with pytest.raises(FunnelMjError, match=r"plant\.stiffness_scale: expected a scalar or 6"):
        arm_spec(SCENE, ArmVariation(stiffness_scale=(1.0, 2.0)))
