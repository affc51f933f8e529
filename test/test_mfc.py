"""Model-following control of the helicopter: reference model (4), law (13), guards."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, load_ros_params
from rotor_base.reference_model import (
    ReferenceModel,
    ReferenceParams,
    SquareWave,
    chain_row,
    companion,
)
from rotor_control.mfc.controller import MfcController, MfcParams, check_model
from rotor_control.mfc.law import gains_from_poles, mfc_law
from rotor_plant.heli3dof.model import HeliConstants, accelerations, derive_p

P = (*derive_p(HeliConstants()), 0.0, 0.0, 0.0)
GAINS = gains_from_poles((-2.0, -3.0), (-2.0, -2.2, -2.4, -2.6))
ROWS = (chain_row((-1.0,) * 4), chain_row((-1.0,) * 4))


def test_reference_chains_have_all_eigenvalues_minus_one_and_unit_dc_gain() -> None:
    assert ROWS[0] == (-1.0, -4.0, -6.0, -4.0)              # (s + 1)^4
    k = companion(ROWS[0])
    assert_allclose(np.linalg.eigvals(k), -1.0, atol=2e-3)   # a 4-fold root: ~eps^(1/4)
    b = np.array([0.0, 0.0, 0.0, 1.0])
    assert_allclose(-np.linalg.solve(k, b)[0], 1.0, rtol=1e-12)


def test_error_equation_coefficients_have_the_configured_roots() -> None:
    assert_allclose(np.roots([1, GAINS.s12, GAINS.s11]), [-3.0, -2.0], rtol=1e-12)
    assert_allclose(np.sort(np.roots([1, GAINS.s24, GAINS.s23, GAINS.s22, GAINS.s21])),
                    [-2.6, -2.4, -2.2, -2.0], rtol=1e-9)


@pytest.mark.parametrize(("t", "u1", "u2"), [(0.0, -0.1, 0.0), (7.4, -0.1, 0.0),
                                             (7.5, -0.1, -0.8), (15.0, 0.3, -0.8),
                                             (30.0, 0.3, 0.8), (37.5, -0.1, 0.8),
                                             (52.5, -0.1, -0.8), (60.0, 0.3, -0.8)])
def test_square_waves_23_as_read_in_docs_models(t: float, u1: float, u2: float) -> None:
    assert ReferenceModel(ReferenceParams()).inputs(t) == (u1, u2)


def test_discrete_reference_model_is_the_exact_zoh_solution() -> None:
    ref = ReferenceModel(ReferenceParams())
    ref.reset(-0.3, 0.1)
    x0 = ref.x.copy()
    for _ in range(500):
        ref.advance(0.002, (0.3, -0.8))
    # Continuous solution with the input held: augment with the constant input.
    m = np.zeros((10, 10))
    m[:8, :8], m[:8, 8:] = ref.A, ref.B
    expected = (expm(m * 1.0) @ np.r_[x0, 0.3, -0.8])[:8]
    assert_allclose(ref.x, expected, atol=1e-12)


def _exact_advance(ref: ReferenceModel, x: np.ndarray, dt: float,
                   u: tuple[float, float]) -> np.ndarray:
    m = np.zeros((10, 10))
    m[:8, :8], m[:8, 8:] = ref.A, ref.B
    return (expm(m * dt) @ np.r_[x, u])[:8]


def test_jittered_stamps_are_advanced_exactly_with_a_bounded_cache() -> None:
    """A driver's acquisition stamps: 2 ms +- 0.1 ms. At most one discretisation per
    microsecond of interval (201, not one per sample), and every step within 1e-12 of
    its own expm."""
    rng = np.random.default_rng(4)
    ref = ReferenceModel(ReferenceParams())
    ref.reset(-0.3, 0.1)
    x = ref.x.copy()
    t = 0.0
    for k in range(6000):
        dt = 0.002 + rng.uniform(-1e-4, 1e-4)
        u = ref.inputs(t)
        ref.advance(dt, u)
        x = _exact_advance(ref, x, dt, u)
        t += dt
        if k % 500 == 0:
            assert_allclose(ref.x, x, rtol=0.0, atol=1e-12)
    assert_allclose(ref.x, x, rtol=0.0, atol=1e-12)
    assert ref.discretisations == ref.cached_intervals <= 201


def test_any_intervals_keep_the_cache_within_its_bound() -> None:
    rng = np.random.default_rng(5)
    ref = ReferenceModel(ReferenceParams())
    ref.reset(0.1, -0.2)
    for dt in rng.uniform(1e-4, 0.05, 3000):
        ref.advance(float(dt), (0.3, -0.8))
        assert ref.cached_intervals <= ReferenceModel.CACHE_SIZE
    assert ref.cached_intervals == ReferenceModel.CACHE_SIZE
    assert np.all(np.isfinite(ref.x))


def _closed_loop(z0: np.ndarray, um: tuple[float, float], t_end: float):
    """Nominal plant + law in continuous time (the law inside the vector field)."""
    a_m = np.zeros((8, 8))
    a_m[:4, :4], a_m[4:, 4:] = companion(ROWS[0]), companion(ROWS[1])

    def law(z):
        return mfc_law(P, GAINS, tuple(z[:6]), tuple(z[6:]), um, ROWS, 0.05, 0.05)

    def f(_t, z):
        out = law(z)
        a = accelerations(P, tuple(z[:6]), out.u1, out.u2)
        dm = a_m @ z[6:]
        dm[3] += um[0]
        dm[7] += um[1]
        return np.r_[z[1], a[0], z[3], a[1], z[5], a[2], dm]

    sol = solve_ivp(f, (0, t_end), z0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    return sol, f, law


@pytest.mark.parametrize(("z0", "um"), [
    (np.r_[0.05, 0.02, 0.1, -0.05, 0.1, 0.01, np.zeros(8)], (0.2, -0.3)),
    (np.r_[-0.2, 0.0, -0.15, 0.1, -0.4, 0.05, 0.1, 0.05, 0, 0, 0.3, 0, 0, 0], (-0.1, 0.8)),
])
def test_tracking_errors_obey_the_linear_error_equations(z0: np.ndarray, um) -> None:
    """Nominal plant, exact states, continuous time: (14) and (15) hold.

    The reference is the analytic solution of the linear error ODEs from the
    initial errors. The initial e2'' and e2''' come from the plant's vector
    field (a central difference along the closed loop for e2'''), not from the
    law's own formulas.
    """
    t_end = 8.0
    sol, f, law = _closed_loop(z0, um, t_end)
    assert sol.success
    t = np.linspace(0, t_end, 401)
    z = sol.sol(t)
    e1, e2 = z[6] - z[0], z[10] - z[4]
    assert all(law(z[:, i]).u1 > 0.5 and not law(z[:, i]).cos_guard for i in range(len(t)))

    def phi_dd(state):
        out = law(state)
        return accelerations(P, tuple(state[:6]), out.u1, out.u2)[2]

    h = 1e-5
    fz = f(0.0, z0)
    phi3 = (phi_dd(z0 + h * fz) - phi_dd(z0 - h * fz)) / (2 * h)
    m1 = np.array([[0.0, 1.0], [-GAINS.s11, -GAINS.s12]])
    m2 = companion((-GAINS.s21, -GAINS.s22, -GAINS.s23, -GAINS.s24))
    e10 = np.array([e1[0], z0[7] - z0[1]])
    e20 = np.array([e2[0], z0[11] - z0[5], z0[12] - phi_dd(z0), z0[13] - phi3])
    ref1 = np.array([(expm(m1 * s) @ e10)[0] for s in t])
    ref2 = np.array([(expm(m2 * s) @ e20)[0] for s in t])
    assert np.max(np.abs(e1)) > 0.04
    assert np.max(np.abs(e2)) > 0.05
    # Measured: about 1e-12 (integration and finite-difference accuracy).
    assert_allclose(e1, ref1, atol=1e-9)
    assert_allclose(e2, ref2, atol=1e-9)


@pytest.mark.parametrize(("theta", "u_wanted", "guard"), [
    (math.pi / 2, 3.0, "cos_guard"), (math.pi / 2 - 1e-9, 3.0, "cos_guard"),
    (0.2, 0.0, "thrust_guard"), (0.2, 1e-12, "thrust_guard")])
def test_law_stays_finite_at_its_singularities(theta: float, u_wanted: float,
                                               guard: str) -> None:
    # Choose the reference so that the law asks for u1 = u_wanted at this state.
    xp = (0.0, 0.0, theta, 0.3, 0.0, 0.1)
    c = max(math.cos(theta), 0.2)
    x_m3 = P[0] + P[3] * c * u_wanted                     # eps'' = a_eps + W with e1 = 0
    xm = (0.0, 0.0, x_m3, 0.0, 0.2, 0.0, 0.0, 0.0)
    out = mfc_law(P, GAINS, xp, xm, (0.0, 0.5), ROWS, 0.2, 0.5)
    assert math.isfinite(out.u1)
    assert math.isfinite(out.u2)
    assert getattr(out, guard)
    assert abs(out.u1) < 1e3
    assert abs(out.u2) < 1e3


def _controller(**kw) -> MfcController:
    return MfcController(build(MfcParams, {**load_ros_params("config/mfc.yaml", "mfc_node"),
                                           **kw}))


def test_controller_bounds_its_command_near_the_singularities() -> None:
    ctrl = _controller()
    for k, theta in enumerate(np.linspace(0.0, math.pi / 2, 200)):
        out = ctrl.step(0.002 * k, -0.2, float(theta), 0.0)
        assert all(math.isfinite(v) and 0.0 <= v <= 5.0 for v in out.voltage)


def test_controller_holds_then_goes_safe_on_bad_samples() -> None:
    ctrl = _controller()
    good = ctrl.step(0.0, -0.336, 0.0, 0.0)
    assert good.status == "ok"
    held = ctrl.step(0.002, float("nan"), 0.0, 0.0)
    assert held.status == "hold"
    assert held.voltage == good.voltage
    stale = ctrl.step(0.0, -0.336, 0.0, 0.0)              # stamp not after the last one
    assert stale.status == "hold"
    late = ctrl.bad_sample(1.0)
    assert late.status == "safe"
    assert late.voltage == (0.0, 0.0)
    assert ctrl.step(1.002, -0.336, 0.0, 0.0).status == "ok"   # recovers with good data


def test_model_updates_are_validated() -> None:
    ctrl = _controller()
    with pytest.raises(ConfigError, match=r"p4 = 0.0: expected nonzero"):
        ctrl.set_model((*P[:3], 0.0, *P[4:]))
    with pytest.raises(ConfigError, match=r"p2 = nan"):
        ctrl.set_model((P[0], float("nan"), *P[2:]))
    assert ctrl.p == pytest.approx(P, rel=1e-12)
    ctrl.set_model((*P[:10], 0.1, 0.0, 0.0))
    assert ctrl.p[10] == 0.1
    assert ctrl.model_updates == 1
    with pytest.raises(ConfigError, match="expected 13"):
        check_model(P[:10])


def test_square_wave_parameters_are_validated() -> None:
    with pytest.raises(ConfigError, match=r"'reference\.elevation\.half_period' = 0\.0"):
        build(MfcParams, {"reference.elevation.half_period": 0.0})
    assert SquareWave(initial=1.0, start=2.0, half_period=1.0, first=3.0,
                      second=4.0).value(3.5) == 4.0


@pytest.mark.parametrize(("option", "node"), [("--mfc-config", "mfc.yaml"),
                                              ("--mfc-config --paper", "mfc_paper.yaml"),
                                              ("--rls-config", "rls.yaml")])
def test_generated_configs_have_not_drifted(option: str, node: str) -> None:
    """config/mfc.yaml and config/rls.yaml are generated from config/heli3dof.yaml."""
    from rotor_compose.analysis.heli import (
        heli_analysis,
        load_heli_params,
        mfc_config,
        rls_config,
    )

    params, rate = load_heli_params("config/heli3dof.yaml")
    result = heli_analysis(params, rate)
    text = (rls_config(params, result) if option == "--rls-config"
            else mfc_config(params, result, paper=option.endswith("--paper")))
    with open(f"config/{node}", encoding="utf-8") as f:
        assert f.read() == text, f"regenerate: rotor_analysis heli3dof {option} > config/{node}"


P_A = tuple(float(i) for i in range(1, 14))
P_B = tuple(float(-i) for i in range(1, 14))


def test_two_estimates_between_samples_are_neither_lost_nor_early() -> None:
    """The estimate made at sample k is used from k+1 on, whatever the arrival order."""
    from rotor_control.mfc.estimates import EstimateInbox

    box = EstimateInbox(wait=False)
    box.offer(10, P_A, 1.0)      # made at sample 10
    box.offer(12, P_B, 2.0)      # made at sample 12, arrived before sample 11 was answered
    assert box.due(10) is None                # not at its own sample
    assert box.due(11) == P_A                 # from the next sample on
    assert box.due(12) is None                # the newer one is kept for later ...
    assert box.due(13) == P_B                 # ... not dropped (the old inbox lost it)
    assert box.due(14) is None


def test_verdicts_without_an_update_are_not_applied_but_a_reset_is() -> None:
    from rotor_control.mfc.estimates import EstimateInbox

    box = EstimateInbox(wait=False)
    box.offer(1, P_A, 5.0)
    box.offer(2, P_A, 5.0)       # lock-step verdict: sample seen, no update
    assert box.due(3) == P_A     # only the first is an update
    box.offer(3, P_A, 5.0)
    assert box.due(4) is None
    box.offer(4, P_B, 0.0)       # the identifier was reset: its count went back
    assert box.due(5) == P_B
    box.offer(5, P_A, None)      # a third-party identifier without a count: every one counts
    assert box.due(6) == P_A


def test_lockstep_gate_waits_for_the_verdict_on_the_answered_sample() -> None:
    from rotor_control.mfc.estimates import EstimateInbox

    box = EstimateInbox(wait=True)
    assert box.ready()                        # the first sample needs no verdict
    box.answered(100)
    assert not box.ready()                    # sample 101 waits for the verdict on 100
    box.offer(98, P_A, 1.0)
    assert not box.ready()                    # an older verdict does not open the gate
    box.offer(100, P_A, 1.0)
    assert box.ready()
    assert EstimateInbox(wait=False).ready()
