"""The example controllers of docs/controllers.md: the volt linearisation they are designed
from, their generated gains, and what they do on the emulated rig."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import ROOT

from rotor_compose.analysis.lqr_design import design_lqr, lqr_config
from rotor_compose.analysis.trms import load_trms_params
from rotor_compose.simulation.any_controller import simulate
from rotor_plant.trms.dc_motor import motor_torque
from rotor_plant.trms.linear_volts import linearize_volts
from rotor_plant.trms.model import TrmsModel, dynamics


def test_the_volt_linearisation_is_the_derivative_of_the_plant_in_volts() -> None:
    """Independently: central differences of the model driven through the motors."""
    params = load_trms_params(None)
    lin = linearize_volts(params)
    model = TrmsModel(params.model)

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        tau = [motor_torque(params.motor_main, u[0], x[4]),
               motor_torque(params.motor_tail, u[1], x[5])]
        return dynamics(0.0, x, np.array(tau), model)

    assert np.allclose(f(lin.x0, lin.u0), 0.0, atol=1e-9)         # hover is an equilibrium
    h = 1e-6
    A = np.column_stack([(f(lin.x0 + h * e, lin.u0) - f(lin.x0 - h * e, lin.u0)) / (2 * h)
                         for e in np.eye(6)])
    B = np.column_stack([(f(lin.x0, lin.u0 + h * e) - f(lin.x0, lin.u0 - h * e)) / (2 * h)
                         for e in np.eye(2)])
    # Central differences of a smooth model: error O(h^2) plus rounding O(eps / h).
    np.testing.assert_allclose(lin.A, A, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(lin.B, B, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(lin.u0, [1.359, 0.620], atol=1e-3)  # docs/controllers.md


def test_the_lqr_design_is_stable_and_its_file_has_not_drifted() -> None:
    params = load_trms_params(None)
    d = design_lqr(params)
    assert d.K.shape == (2, 8)
    assert np.all(d.closed_loop.real < 0)
    _assert_not_drifted("trms_lqr.yaml", lqr_config(params), "trms")


def _assert_not_drifted(name: str, fresh: str, rig: str) -> None:
    """examples/NAME is what rotor_analysis RIG --lqr-config prints now."""
    text = (ROOT / "examples" / name).read_text(encoding="utf-8")
    why = f"regenerate: rotor_analysis {rig} --lqr-config > examples/{name}"
    # The comments (weights, eigenvalues to 3 decimals) to the letter; the gains to 1e-9:
    # another CPU's BLAS rounds the last digits of the Riccati solution differently
    # (seen: 1e-13 relative), which is no drift of the design.
    assert [ln for ln in text.splitlines() if ln.startswith("#")] == \
        [ln for ln in fresh.splitlines() if ln.startswith("#")], why
    stored, now = yaml.safe_load(text), yaml.safe_load(fresh)
    assert stored.keys() == now.keys(), why
    for key in stored:
        np.testing.assert_allclose(stored[key], now[key], rtol=1e-9, atol=1e-12,
                                   err_msg=f"{key}: {why}")


@pytest.mark.parametrize("scenario", ["pitch_disturbance", "yaw_disturbance", "start_offset",
                                      "from_rest"])
def test_the_example_lqr_regulates_every_standard_scenario(scenario) -> None:
    from examples.trms_lqr import TrmsLqr

    s = simulate(TrmsLqr, "trms", scenario, seed=0).summary
    # Measured (seed 0): settling 3.3-5.9 s, final |error| <= 2 mrad; the bounds leave
    # room for a retuned design, not for a controller that does not regulate.
    assert s["settling_time"] is not None
    assert s["settling_time"] < 8.0
    assert max(s["final_error"].values()) < 0.02
    assert (s["clamped_commands"], s["rejected_length"], s["watchdog_trips"]) == (0, 0, 0)


def _heli_fresh() -> str:
    from rotor_compose.analysis.heli import heli_analysis, load_heli_params
    from rotor_compose.analysis.lqr_design import heli_lqr_config

    heli, rate = load_heli_params(ROOT / "config" / "heli3dof.yaml")
    r = heli_analysis(heli, rate)
    return heli_lqr_config(np.array(r["A"]), np.array(r["B"]), r["hover_voltage_each"])


def test_the_helicopter_lqr_design_is_stable_and_its_file_has_not_drifted() -> None:
    from rotor_compose.analysis.heli import heli_analysis, load_heli_params
    from rotor_compose.analysis.lqr_design import design_heli_lqr

    heli, rate = load_heli_params(ROOT / "config" / "heli3dof.yaml")
    r = heli_analysis(heli, rate)
    d = design_heli_lqr(np.array(r["A"]), np.array(r["B"]), r["hover_voltage_each"])
    assert d.K.shape == (2, 8)
    assert np.all(d.closed_loop.real < 0)
    _assert_not_drifted("heli_lqr.yaml", _heli_fresh(), "heli3dof")


@pytest.mark.parametrize("scenario", ["nominal", "paper_comparison"])
def test_the_helicopter_example_lqr_tracks_the_reference(scenario) -> None:
    from examples.heli_lqr import HeliLqr

    s = simulate(HeliLqr, "heli3dof", scenario, seed=0, duration=40.0).summary
    # Measured over the full 90 s (seed 0): RMS elevation 0.018 rad, travel 0.019-0.031
    # rad, no command at a limit (our MFC: 0.0025/0.0042 nominal, 0.101/0.033 off the
    # model without adaptation). The bounds leave room for a retuned design.
    assert s["rms_error"]["elevation"] < 0.04
    assert s["rms_error"]["travel"] < 0.06
    assert s["saturation_fraction"] < 0.01
    assert (s["clamped_commands"], s["rejected_length"], s["watchdog_trips"]) == (0, 0, 0)
