"""The chatter figure, the estimators and the boundary layer of law (8) (docs/chatter.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import CONFIG
from numpy.testing import assert_allclose

from rotor_base.differentiator import FilteredDifferentiator
from rotor_base.errors import ConfigError
from rotor_base.estimators import (
    ConstantGainObserver,
    LevantDifferentiator,
    LowPass,
    steady_state_gain,
)
from rotor_base.metrics import chatter_summary, holding_windows
from rotor_base.paramspec import build, load_ros_params
from rotor_base.powers import signed_power_k
from rotor_base.scenarios import load_scenarios, pick
from rotor_compose.simulation import heli_loop, trms_loop
from rotor_control.mfc.controller import MfcController, MfcParams
from rotor_control.tsmc.controller import TsmcController, TsmcParams
from rotor_control.tsmc.design import finite_time_input, signed_power
from rotor_control.tsmc.kernels import layered_power_k, shape_command_k

TS = 0.002


# ----------------------------------------------------------------------- the figure
@pytest.mark.parametrize(("freq", "amp"), [(100.0, 0.3), (60.0, 1.0), (200.0, 0.05)])
def test_hf_rms_of_a_sine_above_the_cutoff_is_its_rms(freq: float, amp: float) -> None:
    t = np.arange(2500) * TS                     # 5 s, a whole number of periods
    v = np.column_stack([1.5 + amp * np.sin(2 * np.pi * freq * t), np.full_like(t, 2.0)])
    c = chatter_summary(t, v, ("a", "b"))
    # (The least-squares line taken out first removes a few ppm of the sine.)
    assert_allclose(c["hf_rms"]["a"], amp / math.sqrt(2), rtol=1e-4)
    assert_allclose(c["hf_rms"]["b"], 0.0, atol=1e-12)
    expected = np.mean(np.abs(np.diff(v[:, 0])))
    assert_allclose(c["mean_abs_dv"]["a"], expected, rtol=1e-12)
    assert c["mean_abs_dv"]["b"] == 0.0


def test_slow_motion_is_not_chatter() -> None:
    """A ramp and a 2 Hz swing of a volt: no content above 25 Hz to speak of."""
    t = np.arange(3000) * TS
    v = (0.3 * t + np.sin(2 * np.pi * 2.0 * t))[:, None]
    c = chatter_summary(t, v, ("m",))
    assert c["hf_rms"]["m"] < 0.01
    assert c["mean_abs_dv"]["m"] < 0.02


def test_windows_select_the_samples_and_alternation_is_twice_its_amplitude() -> None:
    t = np.arange(1000) * TS
    v = np.where(np.arange(1000) % 2, 0.1, -0.1)[:, None]
    v[t >= 1.0] = 0.0                            # quiet in the second second
    c = chatter_summary(t, v, ("m",), [(0.0, 1.0)])
    assert_allclose(c["mean_abs_dv"]["m"], 0.2, rtol=1e-12)
    assert c["samples"] == 500
    quiet = chatter_summary(t, v, ("m",), [(1.0, 3.0)])
    assert quiet["mean_abs_dv"]["m"] == 0.0
    empty = chatter_summary(t, v, ("m",), [(5.0, 6.0)])
    assert empty["mean_abs_dv"]["m"] is None
    assert empty["hf_rms"]["m"] is None


def test_step_figures_count_the_large_steps_and_cover_the_whole_run() -> None:
    """p99, max and the share above 0.5 V (issue 27), over the windows and the whole run."""
    t = np.arange(1000) * TS
    v = np.where(np.arange(1000) % 2, 0.1, -0.1)[:, None].copy()
    v[t >= 1.0] = 0.0
    v[700:] += np.where(np.arange(300) % 2, 1.0, -1.0)[:, None]   # full swing, 1.4-2 s
    c = chatter_summary(t, v, ("m",), [(0.0, 1.0)])
    assert_allclose([c["p99_abs_dv"]["m"], c["max_abs_dv"]["m"]], [0.2, 0.2], rtol=1e-12)
    assert c["large_step_fraction"]["m"] == 0.0
    assert c["step_threshold"] == 0.5
    run = c["whole_run"]
    assert run["samples"] == 1000
    steps = np.abs(np.diff(v[:, 0]))
    assert_allclose(run["mean_abs_dv"]["m"], np.mean(steps), rtol=1e-12)
    assert_allclose(run["p99_abs_dv"]["m"], np.percentile(steps, 99), rtol=1e-12)
    assert run["max_abs_dv"]["m"] == pytest.approx(2.0)
    assert run["large_step_fraction"]["m"] == pytest.approx(300 / 999)
    # Without windows the holding figures are the whole run's.
    whole = chatter_summary(t, v, ("m",))
    for key in ("mean_abs_dv", "p99_abs_dv", "max_abs_dv", "large_step_fraction", "hf_rms"):
        assert whole[key] == whole["whole_run"][key], key


@pytest.mark.parametrize(("events", "expected"), [
    ([(2.0, 3.0)], [(0.0, 2.0), (5.0, 11.0)]),
    ([(2.0, None)], [(0.0, 2.0)]),
    ([(0.0, 1.5)], [(1.5, 11.0)]),
    ([(2.0, 1.0), (6.0, 0.5)], [(0.0, 2.0), (3.0, 6.0), (6.5, 11.0)]),
    ([], [(0.0, 11.0)]),
])
def test_holding_windows(events, expected) -> None:
    t = np.arange(0.0, 10.0 + 1e-9, TS)
    got = holding_windows(t, events)
    assert len(got) == len(expected)
    assert_allclose(np.array(got).reshape(-1, 2), np.array(expected).reshape(-1, 2),
                    atol=1e-9)


# ------------------------------------------------------------------- the estimators
def test_levant_differentiator_is_exact_on_smooth_signals_and_robust_to_quantisation() -> None:
    t = np.arange(5000) * TS
    f = np.sin(1.3 * t) + 0.2 * t
    df = 1.3 * np.cos(1.3 * t) + 0.2
    d = LevantDifferentiator([5.0])
    est = np.array([d.step([x], TS if i else 0.0)[0] for i, x in enumerate(f)])
    late = t > 2.0
    # Euler at 2 ms: the discrete differentiator's own chattering, a few mrad/s.
    assert np.max(np.abs(est[late] - df[late])) < 1e-2
    # Quantised to a 12-bit encoder's step: the error stays of the order
    # L^(1/3) e^(2/3) (Levant 2003), far below one count per sample (0.77 rad/s).
    q = 2 * np.pi / 4096
    d = LevantDifferentiator([5.0])
    est = np.array([d.step([q * np.round(x / q)], TS if i else 0.0)[0]
                    for i, x in enumerate(f)])
    assert np.max(np.abs(est[late] - df[late])) < 10 * 5.0 ** (1 / 3) * (q / 2) ** (2 / 3)


def test_low_pass_is_the_first_order_lag() -> None:
    lp = LowPass(10.0, 1)
    lp.step([0.0], 0.0)
    out = [lp.step([1.0], TS)[0] for _ in range(100)]
    t = TS * np.arange(1, 101)
    assert_allclose(out, 1 - np.exp(-t * 2 * np.pi * 10.0), rtol=1e-12)
    assert_allclose(LowPass(0.0, 2).step([3.0, 4.0], TS), [3.0, 4.0])


def test_steady_state_gain_of_a_random_walk() -> None:
    """Scalar x+ = x + w, y = x + v: P solves P = (P r / (P + r)) + q."""
    q, r = 0.01, 0.25
    P = (q + math.sqrt(q * q + 4 * q * r)) / 2
    K = steady_state_gain([[1.0]], [[1.0]], [[q]], [[r]])
    assert_allclose(K[0, 0], P / (P + r), rtol=1e-9)
    with pytest.raises(ConfigError, match="expected"):
        steady_state_gain(np.eye(2), [[1.0]], np.eye(2), [[1.0]])


@pytest.mark.parametrize(("x", "a", "expected"), [(8.0, 1 / 3, 2.0), (-8.0, 1 / 3, -2.0),
                                               (0.25, 0.5, 0.5), (-0.25, 0.5, -0.5),
                                               (0.0, 0.6, 0.0), (-3.0, 1.0, -3.0)])
def test_signed_power_is_odd_and_the_power_of_the_magnitude(x: float, a: float,
                                                            expected: float) -> None:
    """The one kernel both the TSMC law (8) and Levant's differentiator call."""
    assert signed_power_k(x, a) == pytest.approx(expected, rel=1e-14)
    assert signed_power(x, a) == signed_power_k(x, a)


def _random_walk_observer(period: float | None, H=((1.0, 0.0),)) -> ConstantGainObserver:
    """Position and velocity with the input as acceleration; the position is measured."""
    T = 0.002
    return ConstantGainObserver([[1.0, T], [0.0, 1.0]], [[T * T / 2], [T]], H,
                                np.diag([1e-8, 1e-4]), [[1e-6]], period)


def test_observer_track_starts_at_the_reading_and_bridges_missed_samples() -> None:
    """Both controllers' Kalman filters run through ``track``."""
    obs = _random_walk_observer(0.002)
    assert_allclose(obs.track([5.0], [0.3], 0.0), [0.3, 0.0], rtol=0, atol=0)
    twin = _random_walk_observer(0.002)
    twin.x[:] = obs.x
    # One sample missed: 4 ms predicts over two intervals, as step(steps=2) does.
    assert_allclose(obs.track([1.0], [0.31], 0.004), twin.step([1.0], [0.31], 2), rtol=0,
                    atol=0)
    # An interval shorter than the period still predicts one interval.
    assert_allclose(obs.track([1.0], [0.32], 0.0005), twin.step([1.0], [0.32], 1), rtol=0,
                    atol=0)


@pytest.mark.parametrize(("period", "H", "match"), [
    (None, [[1.0, 0.0]], "sample period"),
    (0.002, [[0.5, 0.5]], "each pick one state")])
def test_observer_track_refuses_what_it_cannot_start(period, H, match) -> None:
    obs = _random_walk_observer(period, H)
    with pytest.raises(ConfigError, match=match):
        obs.track([0.0], [1.0], 0.0)


@pytest.mark.parametrize("period", [0.0, -1.0, float("nan")])
def test_observer_period_is_validated(period: float) -> None:
    with pytest.raises(ConfigError, match="sample period"):
        _random_walk_observer(period)


@pytest.mark.parametrize("bad", [{"estimator.kind": "magic"},
                                 {"estimator.levant_lipschitz": [1.0, 0.0, 1.0]},
                                 {"estimator.accel_std": [1.0, 1.0]}])
def test_estimator_parameters_are_validated(bad) -> None:
    with pytest.raises(ConfigError, match="estimator"):
        build(MfcParams, {**load_ros_params(CONFIG / "mfc.yaml", "mfc_node"), **bad})


def test_helicopter_kalman_filter_follows_the_model_it_is_given() -> None:
    """Exact data from the controller's own model (1) at hover: rates within 1e-3 rad/s."""
    params = build(MfcParams, {**load_ros_params(CONFIG / "mfc.yaml", "mfc_node"),
                               "estimator.kind": "kalman"})
    ctrl = MfcController(params)
    est = ctrl.estimator
    p = np.array(ctrl.p)
    x = np.array([0.1, 0.0, 0.0, 0.0, 0.3])  # eps, eps', theta, theta', phi; phi' below
    dphi = 0.2
    u = (2 * 1.91, 0.0)
    angles = []
    for _ in range(2000):
        # Pitch and elevation held (the law would hold them); travel drifts at a
        # constant rate as model (1) says with theta = 0.
        x[4] += dphi * TS
        angles.append((x[0], x[2], x[4]))
    out = None
    for k, a in enumerate(angles):
        out = est.step(TS if k else 0.0, np.array(a), p, u)
    assert out is not None
    assert abs(out[1][2] - dphi) < 1e-3


# ------------------------------------------------------------- the boundary layer
@pytest.mark.parametrize(("a", "delta"), [(1 / 9, 1e-10), (3 / 5, 0.05)])
def test_layered_power_is_the_power_outside_and_its_chord_inside(a: float, delta: float
                                                                 ) -> None:
    for x in (delta, 2 * delta, -3 * delta, 1.0):
        assert layered_power_k(x, a, delta) == pytest.approx(math.copysign(abs(x) ** a, x))
    for x in (0.5 * delta, -0.1 * delta):
        assert layered_power_k(x, a, delta) == pytest.approx(delta ** (a - 1) * x)
    assert layered_power_k(0.0, a, delta) == 0.0


def test_layered_law_is_the_dilation_of_the_unit_layer() -> None:
    rho = 0.01
    for xi in ([0.003, -0.01, 0.02], [-0.5, 0.2, 0.1], [1e-4, 1e-4, -1e-3]):
        lhs = finite_time_input(*xi, 1.6, 6.0, rho)
        scaled = (xi[0] / rho, xi[1] / rho ** (7 / 9), xi[2] / rho ** (5 / 9))
        assert_allclose(lhs, rho ** (1 / 3) * finite_time_input(*scaled, 1.6, 6.0, 1.0),
                        rtol=1e-9)


@pytest.mark.parametrize("x0", [(0.5, 0.0, 0.0), (-0.2, 0.3, -0.4), (0.05, -0.1, 0.2)])
def test_layered_law_reaches_the_stated_neighbourhood_in_the_exact_laws_time(x0) -> None:
    """Triple integrator, law (8) with and without the layer (rho = 0.01), RK4 at 1 ms.

    Outside the layers both are law (8): the layered loop is inside
    N = {|x1| + |x2|^(9/7) + |x3|^(9/5) <= 4 rho} for good no later than the
    exact loop (plus 2 %), as docs/chatter.md states; it need not go on to the
    origin (inside N it may circulate at the scale of rho).
    """
    rho, dt = 0.01, 1e-3

    def f(x: np.ndarray, r: float) -> np.ndarray:
        return np.array([x[1], x[2], finite_time_input(x[0], x[1], x[2], 1.6, 6.0, r)])

    def last_outside(r: float) -> float:
        x = np.array(x0, dtype=float)
        last = 0.0
        for k in range(int(10.0 / dt)):
            k1 = f(x, r)
            k2 = f(x + dt / 2 * k1, r)
            k3 = f(x + dt / 2 * k2, r)
            k4 = f(x + dt * k3, r)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if abs(x[0]) + abs(x[1]) ** (9 / 7) + abs(x[2]) ** (9 / 5) > 4 * rho:
                last = (k + 1) * dt
        return last

    t_exact, t_layer = last_outside(0.0), last_outside(rho)
    assert 0.3 < t_exact < 5.0
    assert t_layer <= 1.02 * t_exact


def test_command_shaping_is_a_low_pass_and_a_rate_limit_within_the_limits() -> None:
    tau = 1.0 / (2 * math.pi * 20.0)
    a = math.exp(-TS / tau)
    assert shape_command_k(1.0, 2.0, TS, tau, 0.0, 2.5) == pytest.approx(a + (1 - a) * 2.0)
    assert shape_command_k(1.0, 2.0, TS, 0.0, 100.0, 2.5) == pytest.approx(1.2)
    assert shape_command_k(1.0, -2.0, TS, 0.0, 100.0, 2.5) == pytest.approx(0.8)
    assert shape_command_k(2.4, 9.0, TS, 0.0, 100.0, 2.5) == 2.5
    assert shape_command_k(0.3, -9.0, TS, 0.0, 0.0, 2.5) == -2.5    # off: the clamp alone
    assert shape_command_k(0.3, 1.0, 0.0, tau, 100.0, 2.5) == 0.3   # no time, no change


# ------------------------------------------------------------- the closed loops
def _trms(config: str, scenario: str, seed: int = 0) -> dict:
    sc = pick(load_scenarios(CONFIG / "trms_scenarios.yaml"), scenario, None)
    setup = trms_loop.setup_run(load_ros_params(CONFIG / "trms.yaml", "trms_node"),
                                load_ros_params(CONFIG / config, "tsmc_node"), sc, seed)
    return trms_loop.summarize(setup, trms_loop.run_closed_loop(setup))


@pytest.mark.parametrize("scenario", ["pitch_disturbance", "yaw_disturbance"])
def test_default_tsmc_config_does_not_shake_the_rig_and_settles_in_time(scenario: str
                                                                       ) -> None:
    """The paper's Fig. 2 and 3 scenarios, seed 0 (offline: deterministic): issue 16's goal
    of 0.05 V/sample in the holding phases (the paper's config: above 0.2), settling
    after the knock within issue 27's 3.3 s (the command shaping costs yaw settling
    0.03 s against the paper's filter: docs/chatter.md)."""
    engineered, paper = _trms("tsmc.yaml", scenario), _trms("tsmc_paper.yaml", scenario)
    for motor in ("main", "tail"):
        assert engineered["chatter"]["mean_abs_dv"][motor] <= 0.05
        assert paper["chatter"]["mean_abs_dv"][motor] > 0.2
    assert paper["settling_time"] is not None
    assert engineered["settling_time"] is not None
    assert engineered["settling_time"] <= 3.3


# Issue 27: the worst peak error [rad] over seeds 0-7 of the default before the command
# shaping (benchmarks/chatter.py --transient, "before"); from_rest and start_offset
# start at their peak (the rest pitch, the 0.3 rad offset).
PEAK_BEFORE = {"pitch_disturbance": 0.284, "yaw_disturbance": 0.224, "from_rest": 0.555,
               "start_offset": 0.300}


@pytest.mark.parametrize("scenario", list(PEAK_BEFORE))
def test_default_tsmc_command_is_smooth_while_the_beam_recovers(scenario: str) -> None:
    """Issue 27 over the whole run, transients included, offline (deterministic), on
    three of the eight seeds benchmarks/chatter.py --transient covers: per motor p99
    |dV| at most 0.3 V and at most 0.5 % of the steps above 0.5 V; settling after a knock
    within 3.3 s; peak error at most 10 % above the default's before; and issue 16's
    0.05 V/sample in the holding phases kept."""
    for seed in (0, 3, 6):
        s = _trms("tsmc.yaml", scenario, seed)
        run = s["chatter"]["whole_run"]
        for motor in ("main", "tail"):
            assert run["p99_abs_dv"][motor] <= 0.3, (seed, motor, run)
            assert run["large_step_fraction"][motor] <= 0.005, (seed, motor, run)
            assert s["chatter"]["mean_abs_dv"][motor] <= 0.05, (seed, motor)
        assert s["settling_time"] is not None
        if scenario.endswith("_disturbance"):
            assert s["settling_time"] <= 3.3, seed
        assert max(s["peak_error"].values()) <= 1.1 * PEAK_BEFORE[scenario], seed


def test_paper_tsmc_config_is_the_papers() -> None:
    """config/tsmc_paper.yaml keeps law (8) and the rate filter (17) exactly: no boundary
    layer, no tachometer low-pass, one differentiator at 100 rad/s, no command shaping
    (the generator writes no command section for it, and the shaping's defaults are
    off)."""
    flat = load_ros_params(CONFIG / "tsmc_paper.yaml", "tsmc_node")
    assert not any(k.startswith("command.") for k in flat)
    p = build(TsmcParams, flat)
    assert p.gains.boundary_layer == 0.0
    assert (p.differentiator_alpha, p.estimator.yaw_alpha, p.estimator.tacho_cutoff) == \
        (100.0, 0.0, 0.0)
    assert p.estimator.kind == "differentiator"
    assert not p.command.active
    assert (p.gains.l21, p.gains.l22, p.gains.l31, p.gains.l32) == (1.6, 1.2, 6.0, 8.0)


@pytest.mark.parametrize(("alpha", "yaw_alpha"), [(60.0, 120.0), (100.0, 0.0)])
def test_each_axis_rate_is_the_filtered_differentiator_at_its_own_bandwidth(
        alpha: float, yaw_alpha: float) -> None:
    """``estimator.yaw_alpha`` > 0 filters the yaw rate alone; 0 keeps the paper's one
    filter for both axes (bit for bit what it was)."""
    params = build(TsmcParams, {**load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node"),
                                "differentiator_alpha": alpha,
                                "estimator.yaw_alpha": yaw_alpha,
                                "estimator.tacho_cutoff": 0.0})
    est = TsmcController(params).estimator
    t = np.arange(500) * TS
    angles = np.column_stack([0.2 * t, 0.1 * np.sin(3.0 * t)])
    pitch, yaw = FilteredDifferentiator(alpha, 1), FilteredDifferentiator(yaw_alpha or alpha, 1)
    both = FilteredDifferentiator(alpha, 2)
    speeds = np.array([params.linearization.omega_m, params.linearization.omega_r])
    for k, a in enumerate(angles):
        dt = TS if k else 0.0
        z, _ = est.step(dt, a, speeds, np.zeros(2))
        expected = np.array([pitch.step(a[:1], dt)[0], yaw.step(a[1:], dt)[0]])
        np.testing.assert_array_equal(z[2:4], expected)
        if not yaw_alpha:
            np.testing.assert_array_equal(z[2:4], both.step(a, dt))


def test_yaw_rate_bandwidth_is_validated() -> None:
    with pytest.raises(ConfigError, match="yaw_alpha"):
        build(TsmcParams, {**load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node"),
                           "estimator.yaw_alpha": -5.0})


def test_default_mfc_config_does_not_shake_the_rig_and_tracks_as_well() -> None:
    sc = pick(load_scenarios(CONFIG / "heli3dof_scenarios.yaml"), "paper_comparison", None)
    out = {}
    for config in ("mfc.yaml", "mfc_paper.yaml"):
        setup = heli_loop.setup_run(load_ros_params(CONFIG / "heli3dof.yaml", "heli3dof_node"),
                                    load_ros_params(CONFIG / config, "mfc_node"),
                                    load_ros_params(CONFIG / "rls.yaml", "rls_node"), sc, 0,
                                    "integral")
        out[config] = heli_loop.summarize(setup, heli_loop.run_closed_loop(setup))
    for motor in ("front", "back"):
        assert out["mfc.yaml"]["chatter"]["mean_abs_dv"][motor] <= 0.05
        assert out["mfc_paper.yaml"]["chatter"]["mean_abs_dv"][motor] > 0.5
    for axis in ("elevation", "travel"):
        assert out["mfc.yaml"]["rms_error"][axis] <= out["mfc_paper.yaml"]["rms_error"][axis]
