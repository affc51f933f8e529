"""Helicopter model (1) and rig core against the paper's constants and docs/models.md."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rotor_base.errors import ConfigError, ModelError
from rotor_base.paramspec import build
from rotor_plant.heli3dof.model import (
    HeliConstants,
    accelerations,
    derive_p,
    hover_voltage,
    rest_elevation,
)
from rotor_plant.heli3dof.rig import (
    HeliInitial,
    HeliLimits,
    HeliRig,
    HeliRigParams,
    HeliTruePlant,
    true_p,
)

NOMINAL = (*derive_p(HeliConstants()), 0.0, 0.0, 0.0)

# p1..p10 from the nominal constants of Section 4.2, rounded as docs/models.md quotes
# them ('3-DOF helicopter', 'Equations of motion').
ERRATA_P = [(1, -1.378, 1e-3), (2, -2.054, 1e-3), (3, -0.00116, 3e-3), (4, 0.3605, 1e-3),
            (6, -6.154, 1e-3), (7, -0.0227, 3e-3), (8, 2.011, 1e-3), (9, -0.0061, 1e-2),
            (10, -0.378, 1e-3)]
# Bounds (22) of Section 4.2.
BOUNDS = [(-1.8, -0.8), (-2.2, -1.2), (-0.3, 0.0), (0.1, 0.6), (-0.5, 0.5), (-7.0, -5.2),
          (-0.6, 0.0), (1.8, 2.2), (-0.5, 0.0), (-0.5, -0.2)]


@pytest.mark.parametrize(("i", "value", "rtol"), ERRATA_P)
def test_p_from_the_constants_of_section_4_2(i: int, value: float, rtol: float) -> None:
    # The reference values are printed to 3-4 digits: the tolerance is their rounding.
    np.testing.assert_allclose(NOMINAL[i - 1], value, rtol=rtol)


def test_p5_is_zero_for_equal_front_and_rear_masses_and_all_p_inside_bounds_22() -> None:
    assert NOMINAL[4] == 0.0
    for v, (lo, hi) in zip(NOMINAL[:10], BOUNDS, strict=True):
        assert lo <= v <= hi


def test_hover_needs_1_91_volts_per_motor() -> None:
    v = hover_voltage(NOMINAL)
    np.testing.assert_allclose(v, 1.91, atol=0.005)
    acc = accelerations(NOMINAL, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 2 * v, 0.0)
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)


def test_free_rest_elevation_is_the_stable_root_below_the_stop() -> None:
    eps = rest_elevation(NOMINAL)
    np.testing.assert_allclose(eps, -0.59, atol=0.005)            # docs/models.md
    x = (eps, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert abs(accelerations(NOMINAL, x, 0.0, 0.0)[0]) < 1e-12
    # Stable: the restoring slope d(eps'')/d(eps) is negative.
    h = 1e-6
    slope = (accelerations(NOMINAL, (eps + h, *x[1:]), 0, 0)[0]
             - accelerations(NOMINAL, (eps - h, *x[1:]), 0, 0)[0]) / (2 * h)
    assert slope < 0
    assert eps < HeliLimits().elevation_min


def test_model_errors_name_the_parameter() -> None:
    with pytest.raises(ModelError, match="p4 = 0: expected > 0"):
        hover_voltage((-1.0, -2.0, 0.0, 0.0, *(0.0,) * 9))
    with pytest.raises(ConfigError, match=r"'constants\.J_eps' = -1\.0"):
        build(HeliRigParams, {"constants.J_eps": -1.0})
    with pytest.raises(ConfigError, match="expected 10"):
        HeliTruePlant(p_scale=(1.0, 1.0))


def test_motors_off_the_arm_stays_on_its_stop() -> None:
    rig = HeliRig(HeliRigParams(), np.random.default_rng(0))
    rig.advance(5.0, 1e-3)
    assert rig.x[0] == -0.336
    assert rig.x[1] == 0.0
    np.testing.assert_allclose(rig.read().elevation, -0.336, atol=math.pi / 4096)


def test_released_arm_falls_onto_the_stop_and_stops_there() -> None:
    params = HeliRigParams(initial=HeliInitial(at_rest=False, elevation=0.3))
    rig = HeliRig(params, np.random.default_rng(0))
    rig.advance(3.0, 1e-3)
    assert rig.x[0] == params.limits.elevation_min
    assert rig.x[1] == 0.0


def test_voltages_are_clamped_to_the_amplifier_range() -> None:
    rig = HeliRig(HeliRigParams(), np.random.default_rng(0))
    assert rig.set_voltage(7.0, -1.0) is True
    assert rig.voltage == (5.0, 0.0)
    assert rig.set_voltage(2.0, 3.0) is False


@pytest.mark.parametrize(("angle", "counts"), [(0.123456, 4096), (-0.7, 4096), (2.5, 8192)])
def test_encoders_quantise_to_their_counts(angle: float, counts: int) -> None:
    params = HeliRigParams(initial=HeliInitial(at_rest=False, elevation=0.0, pitch=0.0,
                                               travel=0.0),
                           limits=HeliLimits(elevation_min=-1.0))
    rig = HeliRig(params, np.random.default_rng(0))
    idx = 4 if counts == 8192 else 0
    x = list(rig.x)
    x[idx] = angle
    rig.x = tuple(x)
    q = 2 * math.pi / counts
    r = rig.read()
    value = r.travel if idx == 4 else r.elevation
    assert abs(value - angle) <= q / 2 + 1e-15
    np.testing.assert_allclose(value / q, round(value / q), atol=1e-9)


def test_true_plant_scales_p_and_turns_torques_into_p11_to_p13() -> None:
    params = HeliRigParams(true_plant=HeliTruePlant(
        p_scale=(1.15, 1, 1, 0.85, 1, 1, 1, 1, 1, 1), torque_elevation=-0.1,
        torque_travel=0.03))
    p = true_p(params)
    np.testing.assert_allclose(p[0], 1.15 * NOMINAL[0], rtol=1e-15)
    np.testing.assert_allclose(p[3], 0.85 * NOMINAL[3], rtol=1e-15)
    np.testing.assert_allclose(p[10:], (-0.1 / 0.86, 0.0, 0.03 / 0.82), rtol=1e-15)


def test_rk4_agrees_with_an_adaptive_reference_integration() -> None:
    """Away from the stops, 1 kHz RK4 matches DOP853 at tight tolerance to 1e-9."""
    params = HeliRigParams(initial=HeliInitial(at_rest=False, elevation=0.1, pitch=0.2))
    rig = HeliRig(params, np.random.default_rng(0))
    rig.set_voltage(2.3, 1.7)
    p = true_p(params)

    def f(_t: float, x: np.ndarray) -> list[float]:
        a = accelerations(p, tuple(x), 4.0, 0.6)
        return [x[1], a[0], x[3], a[1], x[5], a[2]]

    ref = solve_ivp(f, (0, 0.5), list(rig.x), method="DOP853", rtol=1e-12, atol=1e-12)
    rig.advance(0.5, 1e-3)
    assert -0.336 < rig.x[0] < 1.0
    assert abs(rig.x[2]) < 1.0
    np.testing.assert_allclose(rig.x, ref.y[:, -1], atol=1e-9)
