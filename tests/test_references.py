"""References: MSL KinematicPTP2 timing, exact derivatives, C² quintic, step sequences."""

from __future__ import annotations

import numpy as np
import pytest

from funnel_mj import FunnelMjError
from funnel_mj.controllers.references import (
    PTPReference,
    QuinticPTPReference,
    StepSequenceReference,
)

FULLROBOT = {
    "start": np.radians([-60, 20, 90, 0, -110, 0]),
    "end": np.radians([60, -70, -35, 45, 110, 45]),
    "speed_max": [3, 1.5, 5, 3.1, 3.1, 4.1],
    "acc_max": [15, 15, 15, 60, 60, 60],
}


def _fd(ref, t: float, k: int, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    return (ref.evaluate(t + h)[k] - ref.evaluate(t - h)[k]) / (2 * h)


def test_ptp_fullrobot_end_time_matches_msl_reference() -> None:
    ref = PTPReference(**FULLROBOT)  # type: ignore[arg-type]
    # manutec_r3.md §4: Te = 1.35605 s (REF log ends at Te + 0.5 s swing = 1.856045 s)
    assert ref.end_time == pytest.approx(1.35605, abs=1e-5)
    np.testing.assert_allclose(ref.evaluate(2.0)[0], FULLROBOT["end"], atol=1e-15)
    # only the limiting axes reach their bounds: axis 5 speed, axis 3 acceleration
    t = np.linspace(0, 1.4, 2801)
    vel = np.array([ref.evaluate(x)[1] for x in t])
    acc = np.array([ref.evaluate(x)[2] for x in t])
    assert np.abs(vel[:, 4]).max() == pytest.approx(3.1, rel=1e-12)
    assert np.abs(acc[:, 2]).max() == pytest.approx(15.0, rel=1e-12)
    assert np.all(np.abs(vel) <= np.asarray(FULLROBOT["speed_max"]) * (1 + 1e-12))


def test_ptp_derivatives_are_exact() -> None:
    ref = PTPReference(**FULLROBOT)  # type: ignore[arg-type]
    for t in (0.05, 0.3, 0.9, 1.3):  # inside phases (away from the acceleration jumps)
        np.testing.assert_allclose(ref.evaluate(t)[1], _fd(ref, t, 0), atol=1e-8)
        np.testing.assert_allclose(ref.evaluate(t)[2], _fd(ref, t, 1), atol=1e-6)


def test_ptp_triangular_profile() -> None:
    ref = PTPReference([0.0], [0.1], speed_max=10.0, acc_max=1.0)
    assert ref.end_time == pytest.approx(2 * np.sqrt(0.1 / 1.0))  # no cruise phase
    assert ref.evaluate(ref.end_time / 2)[0][0] == pytest.approx(0.05)


def test_quintic_is_c2_and_exact() -> None:
    ref = QuinticPTPReference([0.0, 1.0], [1.0, -1.0], duration=1.8, start_time=0.1)
    for t in (0.1, 1.9):  # zero speed and acceleration at both ends
        _, v, a = ref.evaluate(t)
        # τ = (1.9 − 0.1)/1.8 rounds to 1 − 1e-16, hence a rounding-level tolerance
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
        np.testing.assert_allclose(a, 0.0, atol=1e-12)
    for t in (0.3, 1.0, 1.7):
        np.testing.assert_allclose(ref.evaluate(t)[1], _fd(ref, t, 0), atol=1e-8)
        np.testing.assert_allclose(ref.evaluate(t)[2], _fd(ref, t, 1), atol=1e-6)
    np.testing.assert_allclose(ref.peak_speed(), 1.875 * np.array([1.0, 2.0]) / 1.8)


def test_steps() -> None:
    ref = StepSequenceReference([0.0, 2.0], [10.0, -10.0])
    assert ref.evaluate(1.999)[0][0] == 10.0 and ref.evaluate(2.0)[0][0] == -10.0
    assert ref.step_times == [2.0]
    with pytest.raises(FunnelMjError, match="must start at 0 and strictly increase"):
        StepSequenceReference([0.5, 2.0], [1.0, 2.0])
    with pytest.raises(FunnelMjError, match="finite"):
        QuinticPTPReference([float("nan")], [1.0], 1.0)
