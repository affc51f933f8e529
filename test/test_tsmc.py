"""Terminal sliding mode design and law (paper Sections 4-5), and the controller core."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, load_ros_params
from rotor_control.tsmc.controller import TsmcController, TsmcParams
from rotor_control.tsmc.design import TsmcGains, design_tsmc, finite_time_input, tsmc_input
from rotor_plant.trms.model import TrmsModel, TrmsModelParams, linearize

C1_PAPER = [-0.9908, 2.813e-3, -0.0165, -0.1344, -3.414e-4, -4.792e-6]
C2_PAPER = [1.156e-3, -0.9841, -0.1773, -7.346e-3, -1.206e-5, -5.849e-5]
CA2B_PAPER = [[-70.57, 4.8011], [10.3827, -98.1095]]


def _align(C: np.ndarray, C_ref: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotate/reflect the basis ``C`` (2x6) onto ``C_ref`` (orthogonal Procrustes).

    A basis of a 2-D null space is unique up to an orthogonal 2x2 transform
    ``Q``; the ``Q`` minimising ``||Q C - C_ref||`` is ``U V^T`` from the SVD of
    ``C_ref C^T``. Returns ``Q`` and its rotation angle [rad].
    """
    U, _, Vt = np.linalg.svd(C_ref @ C.T)
    Q = U @ Vt
    return Q, math.atan2(Q[1, 0], Q[0, 0])


@pytest.fixture
def paper_design():
    A, B = linearize(TrmsModel(TrmsModelParams(f_rv=0.0, f_rh=0.0)))
    return A, B, design_tsmc(A, B)


def test_null_space_and_CA2B_match_section_5(paper_design) -> None:
    A, B, d = paper_design
    assert_allclose(d.C @ np.hstack([B, A @ B]), 0.0, atol=1e-9)
    assert_allclose(d.C @ d.C.T, np.eye(2), atol=1e-12)
    Q, angle = _align(d.C, np.array([C1_PAPER, C2_PAPER]))
    # The SVD basis is the paper's: the aligning rotation is tiny.
    assert abs(angle) < 5e-4
    C = Q @ d.C
    # About three significant digits of unit vectors (docs/models.md, 'Departures
    # from the TRMS paper': the printed B has misprinted entries, so the paper's C
    # carries their error).
    assert_allclose(C[0], C1_PAPER, atol=5e-4)
    assert_allclose(C[1], C2_PAPER, atol=5e-4)
    assert_allclose(Q @ d.CA2B, CA2B_PAPER, rtol=1e-2, atol=0.05)


def test_brunovsky_transform_makes_triple_integrators(paper_design) -> None:
    A, B, d = paper_design
    # xi' = T A z + T B v must be (xi2, xi3, s1''', xi5, xi6, s2''').
    TA, TB = d.T @ A, d.T @ B
    assert_allclose(TA[[0, 1, 3, 4]], d.T[[1, 2, 4, 5]], atol=1e-9)
    assert_allclose(TB[[0, 1, 3, 4]], 0.0, atol=1e-9)
    assert_allclose(TB[[2, 5]], d.CA2B, rtol=1e-12)


def _simulate_triple(x0: list[float], l2: float, l3: float, T: float, h: float = 1e-4
                     ) -> tuple[np.ndarray, float]:
    """RK4 of the triple integrator under law (8): the state at ``T`` and the first time
    every state is below 1e-8 (inf if never). Plain floats: 80 000 steps of small numpy
    arrays took 10 s."""
    a, b, c = (float(v) for v in x0)
    u = finite_time_input
    t_reach = math.inf
    for k in range(round(T / h)):
        k1 = (b, c, u(a, b, c, l2, l3))
        a2, b2, c2 = a + h / 2 * k1[0], b + h / 2 * k1[1], c + h / 2 * k1[2]
        k2 = (b2, c2, u(a2, b2, c2, l2, l3))
        a3, b3, c3 = a + h / 2 * k2[0], b + h / 2 * k2[1], c + h / 2 * k2[2]
        k3 = (b3, c3, u(a3, b3, c3, l2, l3))
        a4, b4, c4 = a + h * k3[0], b + h * k3[1], c + h * k3[2]
        k4 = (b4, c4, u(a4, b4, c4, l2, l3))
        a += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        b += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        c += h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        if t_reach == math.inf and max(abs(a), abs(b), abs(c)) < 1e-8:
            t_reach = (k + 1) * h
    return np.array([a, b, c]), t_reach


@pytest.mark.parametrize(("l2", "l3"), [(1.6, 6.0), (1.2, 8.0)])
def test_law_8_converges_in_finite_time(l2: float, l3: float) -> None:
    x0 = [0.5, -0.2, 0.1]
    x_end, t1 = _simulate_triple(x0, l2, l3, 8.0)
    assert t1 < 6.0
    assert np.max(np.abs(x_end)) < 1e-8          # stays at the origin (numerically)
    # Homogeneity: from the dilated start (lam x1, lam^7/9 x2, lam^5/9 x3) the
    # settling time is lam^(2/9) times shorter. An asymptotic (exponential)
    # law would instead need *longer*, log-growing, times to reach a fixed
    # small threshold from nearer starts; here time to 1e-8 shrinks as lam^(2/9).
    lam = 1e-3
    x0s = [lam * x0[0], lam ** (7 / 9) * x0[1], lam ** (5 / 9) * x0[2]]
    _, t2 = _simulate_triple(x0s, l2, l3, 8.0)
    assert t2 / t1 == pytest.approx(lam ** (2 / 9), rel=0.15)


def test_linear_closed_loop_reaches_manifold_and_origin_in_finite_time(paper_design) -> None:
    A, B, d = paper_design
    gains = TsmcGains()
    z = np.array([0.3, -0.3, 0.0, 0.0, 0.0, 0.0])
    h = 1e-4
    reached = math.inf
    for k in range(round(8.0 / h)):
        def f(z: np.ndarray) -> np.ndarray:
            return A @ z + B @ tsmc_input(d, gains, z)[0]
        k1 = f(z)
        k2 = f(z + h / 2 * k1)
        k3 = f(z + h / 2 * k2)
        k4 = f(z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if reached == math.inf and np.max(np.abs(d.T @ z)) < 1e-8:
            reached = (k + 1) * h
    assert reached < 6.0
    assert np.max(np.abs(z)) < 1e-6    # T is invertible: xi = 0 means z = 0


def _controller() -> TsmcController:
    return TsmcController(build(TsmcParams, load_ros_params("config/tsmc.yaml", "tsmc_node")))


@pytest.mark.parametrize("bad", [
    (0.01, math.nan, 0.0, 200.0, 150.0),
    (0.01, 0.0, math.inf, 200.0, 150.0),
    (0.01, 0.0, 0.0, math.nan, 150.0),
    (math.nan, 0.0, 0.0, 200.0, 150.0),
    (0.0, 0.0, 0.0, 200.0, 150.0),       # stale: not after the last sample
    (0.01, 0.0, 0.0, 1e100, 150.0),      # finite but absurd: the law overflows to NaN
    (0.01, 0.0, 0.0, 200.0, -1e100),
    (0.2, 0.0, 0.0, 1e100, 1e100),
])
def test_bad_samples_hold_then_go_safe_never_nan(bad: tuple[float, ...]) -> None:
    ctrl = _controller()
    good = ctrl.step(0.0, 0.0, 0.0, 200.0, 150.0)
    out = ctrl.step(*bad)
    assert all(math.isfinite(v) for v in out.voltage)
    if math.isfinite(bad[0]) and bad[0] - 0.0 <= ctrl.params.hold_time:
        assert out.status == "hold"
        assert out.voltage == good.voltage
    else:
        assert out.status == "safe"
        assert out.voltage == (0.0, 0.0)
    later = ctrl.step(1.0, math.nan, 0.0, 200.0, 150.0)
    assert later.status == "safe"
    assert later.voltage == (0.0, 0.0)
    assert ctrl.step(1.002, 0.0, 0.0, 200.0, 150.0).status == "ok"


def test_voltages_respect_limits() -> None:
    ctrl = _controller()
    for k, pitch in enumerate(np.linspace(-1.0, 1.0, 50)):
        out = ctrl.step(k * 0.002, float(pitch), -float(pitch), 0.0, 0.0)
        assert abs(out.voltage[0]) <= 2.5
        assert abs(out.voltage[1]) <= 2.5


def test_design_refuses_bad_shapes() -> None:
    with pytest.raises(ConfigError, match=r"A 6x6 and B 6x2"):
        design_tsmc(np.zeros((5, 5)), np.zeros((5, 2)))
    with pytest.raises(ConfigError, match="rank deficient"):
        design_tsmc(np.zeros((6, 6)), np.zeros((6, 2)))


def test_controller_config_matches_plant_model() -> None:
    """config/tsmc.yaml is generated from config/trms.yaml: they must not drift apart."""
    from rotor_compose.analysis.trms import load_trms_params, trms_analysis

    result = trms_analysis(load_trms_params("config/trms.yaml"))
    p = build(TsmcParams, load_ros_params("config/tsmc.yaml", "tsmc_node"))
    assert_allclose(np.array(p.linearization.A).reshape(6, 6), result["A"], rtol=1e-9,
                    atol=1e-12)
    assert_allclose(np.array(p.linearization.B).reshape(6, 2), result["B"], rtol=1e-9)
    assert p.pitch_offset == pytest.approx(result["rest_pitch"])


@pytest.mark.parametrize(("paper", "name"), [(False, "tsmc.yaml"), (True, "tsmc_paper.yaml")])
def test_generated_tsmc_configs_have_not_drifted(paper: bool, name: str) -> None:
    """The engineered and the paper's config are exactly what rotor_analysis writes."""
    from rotor_compose.analysis.trms import load_trms_params, trms_analysis, tsmc_config

    params = load_trms_params("config/trms.yaml")
    text = tsmc_config(params, trms_analysis(params), paper)
    with open(f"config/{name}", encoding="utf-8") as f:
        assert f.read() == text, ("regenerate: rotor_analysis trms --tsmc-config"
                                  f"{' --paper' if paper else ''} > config/{name}")


def test_node_treats_missing_joints_as_a_bad_sample() -> None:
    from sensor_msgs.msg import JointState

    from rotor_ros.controller_shell import pick as _pick

    msg = JointState(name=["yaw", "pitch"], position=[0.2, 0.1])
    assert _pick(msg, ("pitch", "yaw"), "position") == [0.1, 0.2]   # by name, not by index
    assert _pick(JointState(name=["pitch"], position=[0.1]), ("pitch", "yaw"), "position") is None
    assert _pick(JointState(name=["pitch", "yaw"], position=[0.1]), ("pitch", "yaw"),
                 "position") is None
    ctrl = _controller()
    ctrl.step(0.0, 0.0, 0.0, 200.0, 150.0)
    out = ctrl.bad_sample(0.2)
    assert out.status == "safe"
    assert out.voltage == (0.0, 0.0)
