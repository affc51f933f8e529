"""Identification of the helicopter: RLS (20)-(21), the integral form (24)-(30) and the
comparison of Sections 4-5."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, load_ros_params
from rotor_base.scenarios import load_scenarios
from rotor_compose.simulation.heli_loop import run_closed_loop, setup_run, summarize
from rotor_ident.identifier import HeliIdentifier, IdentParams
from rotor_ident.regressors import IntegralWindows
from rotor_ident.rls import Rls
from rotor_plant.heli3dof.model import HeliConstants, accelerations, derive_p

P = (*derive_p(HeliConstants()), 0.0, 0.0, 0.0)
TS = 0.002


@pytest.mark.parametrize("lam", [1.0, 0.98])
def test_rls_equals_the_batch_weighted_regularised_least_squares(lam: float) -> None:
    """(20)-(21) minimise sum lam^(N-k) (w_k - v_k^T zeta)^2 + lam^N |zeta|^2 / p0."""
    rng = np.random.default_rng(1)
    truth = np.array([0.7, -1.3, 2.0])
    rls = Rls(np.zeros(3), -5 * np.ones(3), 5 * np.ones(3), p0=100.0, max_trace=1e6)
    vs = rng.normal(size=(200, 3))
    ws = vs @ truth + 0.01 * rng.normal(size=200)
    for v, w in zip(vs, ws, strict=True):
        rls.update(v, float(w), lam)
    n = len(ws)
    weights = lam ** np.arange(n - 1, -1, -1)
    a = np.eye(3) * lam ** n / 100.0 + (vs * weights[:, None]).T @ vs
    assert_allclose(rls.theta, np.linalg.solve(a, (vs * weights[:, None]).T @ ws),
                    rtol=1e-9)
    assert_allclose(rls.theta, truth, atol=0.01)


def test_rls_projects_onto_the_bounds_and_skips_bad_data() -> None:
    rls = Rls(np.zeros(2), np.array([-1.0, -1.0]), np.array([1.0, 0.5]), 10.0, 1e4)
    for k in range(100):
        v = np.array([1.0, math.sin(k)])
        rls.update(v, float(np.array([3.0, 2.0]) @ v), 0.99)
        assert np.all(rls.theta <= [1.0, 0.5])
        assert np.all(rls.theta >= -1.0)
    before = rls.theta.copy()
    assert math.isnan(rls.update(np.array([float("nan"), 1.0]), 1.0, 0.99))
    assert_allclose(rls.theta, before)


def test_covariance_does_not_wind_up_without_excitation() -> None:
    rls = Rls(np.zeros(4), -np.ones(4), np.ones(4), p0=10.0, max_trace=1e3)
    for _ in range(100_000):                               # constant regressor for minutes
        rls.update(np.array([1.0, 0.0, 0.0, 0.0]), 0.0, 0.9995)
    assert np.trace(rls.P) <= 1e3 * (1 + 1e-9)
    assert np.all(np.isfinite(rls.P))
    rls.reset()
    assert_allclose(rls.P, 10.0 * np.eye(4))


def test_rls_bounds_are_validated() -> None:
    with pytest.raises(ConfigError, match="bound 1: low 2 > high 1"):
        Rls(np.zeros(2), np.array([0.0, 2.0]), np.array([1.0, 1.0]), 1.0, 10.0)
    with pytest.raises(ConfigError, match="whole multiple"):
        IdentParams(update_period=0.003)
    with pytest.raises(ConfigError, match="'form' = 'magic'"):
        build(IdentParams, {"form": "magic"})


def _trajectory(t_end: float):
    """A smooth excited motion of the nominal model, dense output, with its inputs."""
    def u(t: float) -> tuple[float, float]:
        return 3.9 + 0.8 * math.sin(1.3 * t), 0.3 * math.sin(2.1 * t) + 0.1 * math.cos(0.7 * t)

    def f(t: float, x: np.ndarray) -> list[float]:
        a = accelerations(P, tuple(x), *u(t))
        return [x[1], a[0], x[3], a[1], x[5], a[2]]

    sol = solve_ivp(f, (0, t_end), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], method="DOP853",
                    rtol=1e-11, atol=1e-11, dense_output=True)
    return sol, u


def test_integral_identity_25_holds_on_a_known_trajectory() -> None:
    """eps(t) - 2 eps(t - L) + eps(t - 2L) equals zeta^T v-bar, to the trapezoid's accuracy.

    The inputs are held over each 2 ms sample (as the rig holds them), so the
    trajectory is integrated with the held inputs.
    """
    n = 500                                          # L = 1 s at Ts = 2 ms
    win = IntegralWindows(n)
    x = np.zeros(6)
    u_prev = (3.9, 0.0)
    for k in range(2 * n + 1):
        t = k * TS
        if k:
            def f(_t, s, u=u_prev):
                a = accelerations(P, tuple(s), *u)
                return [s[1], a[0], s[3], a[1], s[5], a[2]]
            x = solve_ivp(f, (0, TS), x, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
        win.add(TS if k else 0.0, (x[0], x[2], x[4]), u_prev)
        u_prev = (3.9 + 0.8 * math.sin(1.3 * t), 0.3 * math.sin(2.1 * t))
    assert win.full
    rows = win.regressors(with_constant=True)
    zetas = [np.array([*P[0:4], 0.0]), np.array([*P[4:8], 0.0]), np.array([*P[8:10], 0.0])]
    for (v, w), zeta in zip(rows, zetas, strict=True):
        assert abs(w) > 1e-3                         # real motion in every axis
        # Trapezoid rule of a 2 ms grid on a 1 s window: error ~ (Ts^2/12) |f''| L^2.
        assert_allclose(zeta @ v, w, rtol=2e-4, atol=2e-7)
    assert_allclose(rows[0][0][-1], 1.0, rtol=1e-12)      # constant column: L^2 = 1 s^2


def test_forgetting_factor_of_section_4_2() -> None:
    ident = HeliIdentifier(IdentParams(form="integral", window=1))
    for k in range(40):
        ident.observe(k * TS, (0.0, 0.0, 0.0), (3.8, 0.0), (0.3, 0.4))
    assert_allclose(ident.lam, 0.9995 + 0.0005 * math.exp(-5 * 0.5), rtol=1e-15)


def test_samples_on_the_stop_and_gaps_are_not_used() -> None:
    ident = HeliIdentifier(IdentParams(form="integral", window=2))
    for k in range(200):
        ident.observe(k * TS, (-0.336, 0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    assert ident.counts["updates"] == 0
    assert ident.counts["skipped_invalid"] == 40
    ident.observe(1.0, (0.0, 0.0, 0.0), (0.0, 0.0), (0.0, 0.0))   # a gap in the stamps
    assert ident.counts["restarts"] == 1


@pytest.mark.parametrize("form", ["integral", "integral_disturbance"])
def test_integral_forms_find_the_true_parameters_from_exact_data(form: str) -> None:
    """Exact angles of an excited nominal-plant motion: the estimates go to the truth."""
    sol, u = _trajectory(30.0)
    init = tuple(v * 1.1 for v in P[:10])
    ident = HeliIdentifier(IdentParams(form=form, initial_p=init, p0=100.0,
                                       valid_elevation_min=-1.0))
    u_prev = u(0.0)
    for k in range(int(30.0 / TS) + 1):
        t = k * TS
        x = sol.sol(t)
        ident.observe(t, (x[0], x[2], x[4]), u_prev, (0.0, 0.0))
        u_prev = u(t)       # held by a real rig; here the input is continuous (smooth)
    est = ident.estimates()
    # Well-excited parameters: gravity, thrust and travel gains.
    for i in (0, 1, 3, 5, 7, 9):
        assert_allclose(est[i], P[i], rtol=0.02, err_msg=f"p{i + 1}")


def test_paper_comparison_reproduces_sections_4_and_5() -> None:
    """No adaptation vs the three schemes, 90 s, true plant off nominal, quantised encoders.

    The paper's qualitative result: the differential form does not help, the
    integral form does, and the disturbance terms help more. With the paper's
    rate filter (config/mfc_paper.yaml); with the engineered estimator the
    differential form stops hurting (docs/chatter.md).
    """
    sc = load_scenarios("config/heli3dof_scenarios.yaml")["paper_comparison"]
    rms = {}
    for scheme in ("none", "differential", "integral", "integral_disturbance"):
        setup = setup_run(load_ros_params("config/heli3dof.yaml", "heli3dof_node"),
                          load_ros_params("config/mfc_paper.yaml", "mfc_node"),
                          load_ros_params("config/rls.yaml", "rls_node"), sc, 0, scheme)
        s = summarize(setup, run_closed_loop(setup))
        rms[scheme] = (s["rms_error"]["elevation"], s["rms_error"]["travel"])
        if scheme == "integral_disturbance":
            # p13 (constant travel torque / J) has no other term to hide in.
            assert_allclose(s["final_p"]["p13"], s["true_p"]["p13"], rtol=0.1)
    assert rms["differential"][0] > rms["none"][0]
    assert rms["integral"][0] < 0.5 * rms["none"][0]
    assert rms["integral_disturbance"][1] < 0.5 * rms["integral"][1]
    assert rms["integral_disturbance"][0] <= 1.05 * rms["integral"][0]
