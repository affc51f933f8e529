"""The compiled closed loop and the Monte Carlo runners: same numbers as the reference.

Speed itself is measured by benchmarks/ (make bench), never asserted here.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import CONFIG

from rotor_base.errors import ConfigError
from rotor_base.jit import JIT
from rotor_base.paramspec import load_ros_params
from rotor_base.scenarios import Scenario, load_scenarios, pick
from rotor_compose.simulation import montecarlo as mc
from rotor_compose.simulation.trms_loop import run_closed_loop, setup_run

PLANT = load_ros_params(CONFIG / "trms.yaml", "trms_node")
TSMC = load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node")
SCENARIOS = load_scenarios(CONFIG / "trms_scenarios.yaml")


@pytest.mark.skipif(not JIT, reason="numba is not installed")
@pytest.mark.parametrize("controller", ["tsmc.yaml", "tsmc_paper.yaml"])
@pytest.mark.parametrize("scenario", ["pitch_disturbance", "yaw_disturbance", "start_offset",
                                      "from_rest"])
def test_compiled_loop_is_bit_identical_to_the_reference_path(scenario: str,
                                                               controller: str) -> None:
    """The default (engineered) and the paper's controller config alike."""
    tsmc = load_ros_params(CONFIG / controller, "tsmc_node")
    setup = setup_run(PLANT, tsmc, pick(SCENARIOS, scenario, 6.0), seed=11)
    ref = run_closed_loop(setup, "reference")
    fast = run_closed_loop(setup, "compiled")
    assert ref.shape == fast.shape == (3000, 10)
    np.testing.assert_array_equal(fast, ref)


def _excited(scenarios: dict[str, Scenario]) -> Scenario:
    """The identification scenario, 3 s long, its excitation from 0.5 s on."""
    sc = pick(scenarios, "identification", 3.0)
    return replace(sc, controller={**sc.controller, "excitation.start": 0.5})


@pytest.mark.parametrize(("scenario", "overrides", "why"), [
    ("faults", {}, "faults are injected"),
    ("pitch_disturbance", {"estimator.kind": "kalman"}, "estimator has no compiled kernels"),
    ("pitch_disturbance", {"estimator.kind": "levant"}, "estimator has no compiled kernels"),
    ("identification", {}, r"identification excitation is on \(excitation.kind prbs")])
def test_runs_the_compiled_loop_cannot_cover_take_the_reference_path(scenario, overrides,
                                                                      why) -> None:
    """Faults, the identification excitation and the estimators the compiled loop has no
    kernels for: refused with the reason, never silently different; ``auto`` (what
    rotor_sim runs) falls back to the reference path."""
    sc = _excited(SCENARIOS) if scenario == "identification" else pick(SCENARIOS, scenario,
                                                                         3.0)
    setup = setup_run(PLANT, {**TSMC, **overrides}, sc, seed=0)
    auto = run_closed_loop(setup, "auto")
    np.testing.assert_array_equal(auto, run_closed_loop(setup, "reference"))
    if scenario == "identification":     # the excitation is in the run auto gave
        plain = run_closed_loop(setup_run(PLANT, TSMC, pick(SCENARIOS, "from_rest", 3.0),
                                          seed=0), "reference")
        assert not np.array_equal(auto[:, 5:7], plain[:, 5:7])
    with pytest.raises(ConfigError, match=f"engine 'compiled' does not cover this run: .*{why}"):
        run_closed_loop(setup, "compiled")


def test_compiled_helicopter_loop_refuses_the_excitation_and_auto_takes_the_reference() -> None:
    from rotor_compose.simulation.heli_loop import run_closed_loop as heli_run
    from rotor_compose.simulation.heli_loop import setup_run as heli_setup

    setup = heli_setup(load_ros_params(CONFIG / "heli3dof.yaml", "heli3dof_node"),
                       load_ros_params(CONFIG / "mfc.yaml", "mfc_node"),
                       load_ros_params(CONFIG / "rls.yaml", "rls_node"),
                       _excited(load_scenarios(CONFIG / "heli3dof_scenarios.yaml")), 0, "none")
    np.testing.assert_array_equal(heli_run(setup, "auto"), heli_run(setup, "reference"))
    with pytest.raises(ConfigError, match="identification excitation is on"):
        heli_run(setup, "compiled")


def _specs(n: int) -> list[mc.RunSpec]:
    dist = mc.load_distributions(CONFIG / "trms_montecarlo.yaml")
    return mc.make_specs(n, 5, PLANT, TSMC, pick(SCENARIOS, "pitch_disturbance", 3.0), dist)


def test_draws_are_per_run_reproducible_and_within_their_distributions() -> None:
    a, b = _specs(50), _specs(50)
    assert [s.overrides for s in a] == [s.overrides for s in b]
    assert [s.seed for s in a] == list(range(5, 55))
    k_fv = np.array([s.overrides["model.k_fv"] for s in a])
    assert np.all(np.abs(k_fv / PLANT["model.k_fv"] - 1) <= 0.03)
    assert len(set(k_fv)) == 50


@pytest.mark.parametrize(("text", "match"), [
    ("model.k_fv: {gamma: 2}", "expected one of"),
    ("model.k_fv: {uniform: [1]}", "not a valid argument"),
    ("model.k_fv: {uniform_rel: -0.1}", "not a valid argument"),
])
def test_bad_distributions_are_refused(text: str, match: str, tmp_path) -> None:
    path = tmp_path / "d.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        mc.load_distributions(path)


@pytest.mark.process
def test_process_pool_and_dask_give_the_results_of_the_serial_runner() -> None:
    specs = _specs(6)
    quiet = mc.progress_bar(6, "", enabled=False)
    serial = mc.run_local(specs, 1, quiet)
    pool = mc.run_local(specs, 2, mc.progress_bar(6, "", enabled=False))
    dask = mc.run_dask(specs, None, 2, mc.progress_bar(6, "", enabled=False))

    def figures(rows):
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]

    assert figures(pool) == figures(serial)
    assert figures(dask) == figures(serial)
    assert len({r["rms_pitch"] for r in serial}) == 6       # the draws made a difference
    stats = mc.statistics(serial)
    assert stats["peak_pitch"]["count"] == 6
    assert stats["peak_pitch"]["min"] <= stats["peak_pitch"]["p50"] <= stats["peak_pitch"]["max"]


@pytest.mark.skipif(not JIT, reason="numba is not installed")
@pytest.mark.parametrize("controller", ["mfc.yaml", "mfc_paper.yaml"])
@pytest.mark.parametrize("adaptation", ["none", "differential", "integral",
                                        "integral_disturbance"])
def test_compiled_helicopter_loop_is_bit_identical_to_the_reference_path(adaptation,
                                                                         controller) -> None:
    from rotor_compose.simulation.heli_loop import run_closed_loop as heli_run
    from rotor_compose.simulation.heli_loop import setup_run as heli_setup

    sc = pick(load_scenarios(CONFIG / "heli3dof_scenarios.yaml"), "paper_comparison", 6.0)
    setup = heli_setup(load_ros_params(CONFIG / "heli3dof.yaml", "heli3dof_node"),
                       load_ros_params(CONFIG / controller, "mfc_node"),
                       load_ros_params(CONFIG / "rls.yaml", "rls_node"), sc, 0, adaptation)
    ref = heli_run(setup, "reference")
    fast = heli_run(setup, "compiled")
    assert ref.shape == fast.shape == (3000, 27)
    np.testing.assert_array_equal(fast, ref)
    if adaptation != "none":                 # the estimates did change the law's model
        assert len(np.unique(ref[:, 14])) > 10
