"""The TRMS model against the paper (Section 2-3, Table 1) and independent computations."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, load_ros_params
from rotor_plant.trms.model import (
    TrmsModel,
    TrmsModelParams,
    hover_point,
    linearize,
    rest_pitch,
    zero_dynamics_jacobian,
)
from rotor_plant.trms.rig import InitialParams, TrmsRig, TrmsRigParams

# The printed A of Section 3, as printed (strings keep the printed digits).
A_PRINTED = [
    ["0", "0", "1", "0", "0", "0"],
    ["0", "0", "0", "1", "0", "0"],
    ["-2.3778", "0", "0", "0", "0.01419", "0.00011"],
    ["0.03468", "0", "0", "0", "0.00006", "0.00245"],
    ["-0.03468", "0", "0", "0", "-0.8372", "-0.00245"],
    ["2.3778", "0", "0", "0", "-0.01419", "-0.7412"],
]


def _last_digit(text: str) -> float:
    # One unit of the last printed digit: the print truncates some entries
    # (-2.37785... is printed -2.3778) and rounds others.
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 10.0 ** (-decimals) * 1.0001


@pytest.fixture
def paper_model() -> TrmsModel:
    """Table 1 with the paper's simplifications (no viscous friction, m_h = 0)."""
    return TrmsModel(TrmsModelParams(f_rv=0.0, f_rh=0.0, m_h=0.0))


def test_A_matches_print_to_every_printed_digit(paper_model: TrmsModel) -> None:
    A, _ = linearize(paper_model)
    for i, row in enumerate(A_PRINTED):
        for j, text in enumerate(row):
            assert abs(A[i, j] - float(text)) <= _last_digit(text), (i, j, A[i, j], text)


def test_B_matches_print_except_known_misprints(paper_model: TrmsModel) -> None:
    _, B = linearize(paper_model)
    printed = np.array([[0, 0], [0, 0], [0.1854, -12.7106], [-12.7106, 0.1854],
                        [5.0128e3, 0.202], [0.202, 3.8474e4]])
    # docs/models.md, 'Departures from the TRMS paper': they come out -12.75 and -0.185
    misprinted = {(3, 0), (4, 1), (5, 0)}
    for (i, j), value in np.ndenumerate(printed):
        if (i, j) not in misprinted:
            assert_allclose(B[i, j], value, rtol=1e-4, atol=1e-9)
    assert_allclose(B[3, 0], -12.75, atol=0.005)
    assert_allclose([B[4, 1], B[5, 0]], [-0.185, -0.185], atol=0.001)


def test_open_loop_eigenvalues_and_controllability(paper_model: TrmsModel) -> None:
    A, B = linearize(paper_model)
    poles = control.ss(A, B, np.eye(6), np.zeros((6, 2))).poles()
    poles = poles[np.lexsort((poles.imag, poles.real))]
    expected = np.array([-0.8375, -0.7410, 0, 0, 4.065e-5 - 1.5420j, 4.065e-5 + 1.5420j])
    assert_allclose(poles, expected, atol=6e-5)
    assert np.linalg.matrix_rank(control.ctrb(A, B)) == 6


def test_hover_speeds(paper_model: TrmsModel) -> None:
    hp = hover_point(paper_model)
    assert_allclose([hp.omega_m, hp.omega_r], [200.88, 152.95], atol=0.005)


def test_zero_dynamics_eigenvalues_match_paper_and_transmission_zeros(
        paper_model: TrmsModel) -> None:
    zd = np.sort(np.linalg.eigvals(zero_dynamics_jacobian(paper_model)).real)
    assert_allclose(zd, [-6.9409, 5.9219], atol=1e-4)
    # Independent check: invariant zeros of the linearisation with outputs
    # (pitch, yaw), finite generalised eigenvalues of the Rosenbrock pencil.
    A, B = linearize(paper_model)
    C = np.zeros((2, 6))
    C[0, 0] = C[1, 1] = 1
    M = np.block([[A, B], [C, np.zeros((2, 2))]])
    N = scipy.linalg.block_diag(np.eye(6), np.zeros((2, 2)))
    z = scipy.linalg.eigvals(M, N)
    assert_allclose(np.sort(z[np.isfinite(z)].real), zd, rtol=1e-6)


def test_rest_pitch_balances_gravity(paper_model: TrmsModel) -> None:
    c = paper_model.c
    a = rest_pitch(paper_model)
    assert_allclose(c.b1 * np.cos(a) + c.b2 * np.sin(a), 0.0, atol=1e-12)
    assert -np.pi / 2 < a < 0


def test_rk4_at_plant_rate_matches_solve_ivp() -> None:
    params = TrmsRigParams(initial=InitialParams(at_rest=False, pitch=0.1, yaw=-0.2,
                                                 rotors_at_hover=True))
    rig = TrmsRig(params, np.random.default_rng(0))
    x0 = rig.x.copy()
    voltage = (1.5, 0.7)
    rig.set_voltage(*voltage)
    rig.advance(2.0, 1e-3)
    ref = solve_ivp(lambda t, x: rig.derivative(t, x, voltage), (0, 2.0), x0,
                    method="DOP853", rtol=1e-11, atol=1e-12)
    # RK4 at 1 ms: global error O(h^4); 1e-7 rad on angles, 1e-5 rad/s on speeds.
    assert_allclose(rig.x[:4], ref.y[:4, -1], atol=1e-7)
    assert_allclose(rig.x[4:], ref.y[4:, -1], atol=1e-5)


def test_beam_stops_at_mechanical_limit() -> None:
    params = TrmsRigParams(initial=InitialParams(at_rest=False, rotors_at_hover=True))
    rig = TrmsRig(params, np.random.default_rng(0))
    rig.set_voltage(2.5, 0.0)
    rig.advance(5.0, 1e-3)
    assert rig.x[0] == pytest.approx(params.limits.pitch_max)
    assert rig.x[2] <= 0.0


def test_encoders_quantised_and_zeroed_at_startup() -> None:
    rig = TrmsRig(TrmsRigParams(), np.random.default_rng(1))
    r0 = rig.read()
    assert (r0.pitch, r0.yaw) == (0.0, 0.0)
    rig.x[0] += 0.1234
    q = 2 * np.pi / 4096
    assert rig.read().pitch / q == pytest.approx(round(0.1234 / q), abs=1e-9)


def test_config_file_holds_table_1() -> None:
    flat = load_ros_params("config/trms.yaml", "trms_node")
    model = {k.split(".", 1)[1]: v for k, v in flat.items() if k.startswith("model.")}
    table = dataclasses.asdict(TrmsModelParams())
    for name in table:
        if name not in ("f_rv", "f_rh"):
            assert model[name] == pytest.approx(table[name], rel=1e-12), name


@pytest.mark.parametrize(("key", "value", "match"), [
    ("model.m_mr", -0.4, r"'model\.m_mr' = -0\.4: expected a finite number in \(0, 5\]"),
    ("model.l_m", float("nan"), r"'model\.l_m' = nan"),
    ("model.k_fv", "big", r"'model\.k_fv' = 'big'"),
    ("model.m_xx", 1.0, r"unknown parameter 'model\.m_xx'"),
    ("disturbance.pitch", [1.0, 2.0], r"triplets"),
])
def test_bad_parameters_are_refused(key: str, value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        build(TrmsRigParams, {key: value})
