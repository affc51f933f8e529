"""The compiled closed loop and the Monte Carlo runners: same numbers as the reference.

Speed itself is measured by benchmarks/ (make bench), never asserted here.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONFIG

from rotor_plant import montecarlo as mc
from rotor_plant.errors import ConfigError
from rotor_plant.jit import JIT
from rotor_plant.paramspec import load_ros_params
from rotor_plant.scenarios import load_scenarios, pick
from rotor_plant.trms_closed_loop import run_closed_loop, setup_run

PLANT = load_ros_params(CONFIG / "trms.yaml", "trms_node")
TSMC = load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node")
SCENARIOS = load_scenarios(CONFIG / "trms_scenarios.yaml")


@pytest.mark.skipif(not JIT, reason="numba is not installed")
@pytest.mark.parametrize("scenario", ["pitch_disturbance", "yaw_disturbance", "start_offset",
                                      "from_rest"])
def test_compiled_loop_is_bit_identical_to_the_reference_path(scenario: str) -> None:
    setup = setup_run(PLANT, TSMC, pick(SCENARIOS, scenario, 6.0), seed=11)
    ref = run_closed_loop(setup, "reference")
    fast = run_closed_loop(setup, "compiled")
    assert ref.shape == fast.shape == (3000, 10)
    np.testing.assert_array_equal(fast, ref)


def test_runs_with_faults_take_the_reference_path() -> None:
    setup = setup_run(PLANT, TSMC, pick(SCENARIOS, "faults", 3.0), seed=0)
    np.testing.assert_array_equal(run_closed_loop(setup, "auto"),
                                  run_closed_loop(setup, "reference"))
    with pytest.raises(ConfigError, match="compiled loop needs"):
        run_closed_loop(setup, "compiled")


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


def test_process_pool_and_dask_give_the_results_of_the_serial_runner() -> None:
    specs = _specs(6)
    quiet = mc.Progress(6, "", enabled=False)
    serial = mc.run_local(specs, 1, quiet)
    pool = mc.run_local(specs, 2, mc.Progress(6, "", enabled=False))
    dask = mc.run_dask(specs, None, 2, mc.Progress(6, "", enabled=False))

    def figures(rows):
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]

    assert figures(pool) == figures(serial)
    assert figures(dask) == figures(serial)
    assert len({r["rms_pitch"] for r in serial}) == 6       # the draws made a difference
    stats = mc.statistics(serial)
    assert stats["peak_pitch"]["count"] == 6
    assert stats["peak_pitch"]["min"] <= stats["peak_pitch"]["p50"] <= stats["peak_pitch"]["max"]


@pytest.mark.skipif(not JIT, reason="numba is not installed")
@pytest.mark.parametrize("adaptation", ["none", "differential", "integral",
                                        "integral_disturbance"])
def test_compiled_helicopter_loop_is_bit_identical_to_the_reference_path(adaptation) -> None:
    from rotor_plant.heli_closed_loop import run_closed_loop as heli_run
    from rotor_plant.heli_closed_loop import setup_run as heli_setup

    sc = pick(load_scenarios(CONFIG / "heli3dof_scenarios.yaml"), "paper_comparison", 6.0)
    setup = heli_setup(load_ros_params(CONFIG / "heli3dof.yaml", "heli3dof_node"),
                       load_ros_params(CONFIG / "mfc.yaml", "mfc_node"),
                       load_ros_params(CONFIG / "rls.yaml", "rls_node"), sc, 0, adaptation)
    ref = heli_run(setup, "reference")
    fast = heli_run(setup, "compiled")
    assert ref.shape == fast.shape == (3000, 27)
    np.testing.assert_array_equal(fast, ref)
    if adaptation != "none":                 # the estimates did change the law's model
        assert len(np.unique(ref[:, 14])) > 10
