"""One case of benchmarks/calibration.py, for either rig: hide a plant, record, fit, compare.

What differs between the TRMS and the helicopter is a :class:`RigCases` (the
perturbation's file values and truth, the offline fit, the closed-loop
response, the validation scenarios); :func:`run_case` is the one runner.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import common  # noqa: F401 (puts the checkout on sys.path, as every benchmark)

from rotor_base.paramspec import load_ros_params
from rotor_base.resources import default_config
from rotor_base.scenarios import Scenario, load_scenarios, pick
from rotor_compose.calibration import check as calib_check
from rotor_compose.calibration import cli as calibrate
from rotor_compose.calibration.param_file import write_calibrated


@dataclass(frozen=True)
class RigCases:
    """What a rig's cases need beside the shared runner.

    ``file_values(nominal, case)``: the values the hidden plant file gets;
    ``offline_fit(truth, nominal, controllers, scenario, seed)``: ``(summary,
    values to write)`` of a fit on the offline identification run;
    ``response(plant, controllers, scenario, seed)``: closed-loop angles
    ``(t, ...)``; ``truth_of(truth, names)``: the true value of each fitted
    parameter; ``factors(case)``: the perturbation as printed.
    """

    rig: str
    controllers: tuple[tuple[str, str], ...]        # (config file, node)
    validation: tuple[tuple[str, float | None], ...]  # (scenario, duration or its own)
    file_values: Callable[[Mapping[str, Any], Mapping[str, Any]], dict[str, Any]]
    offline_fit: Callable[..., tuple[dict[str, Any], dict[str, Any]]]
    response: Callable[..., Any]
    truth_of: Callable[[Mapping[str, Any], list[str]], list[float]]
    factors: Callable[[Mapping[str, Any]], dict[str, Any]]
    timeout: float = 1200.0


def record_bag(rig: str, plant_file: Path, bag: Path, seed: int, log: Path,
               timeout: float) -> None:
    """The identification run of a plant, over DDS in lock-step, recorded to ``bag``."""
    env = {**os.environ, "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "77")}
    cmd = [sys.executable, "-m", "rotor_compose.bringup.cli", rig, "--scenario", "identification",
           "--mode", "lockstep", "--seed", str(seed), "--params-file", str(plant_file),
           "--bag", str(bag), "--overwrite", "--log", str(log), "--json"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout,
                          check=False)
    if not bag.exists():
        raise RuntimeError(f"no bag from {' '.join(cmd)}:\n{done.stderr[-2000:]}")


def run_case(spec: RigCases, index: int, case: Mapping[str, Any], source: str, work: Path,
             seed: int) -> dict[str, Any]:
    """Hide a perturbed plant, record (``dds``) or simulate (``offline``) its identification
    run, calibrate, and compare the nominal and calibrated emulators with it."""
    rig, node = spec.rig, f"{spec.rig}_node"
    nominal_file = default_config(f"{rig}.yaml")
    nominal = load_ros_params(nominal_file, node)
    ctrl = [load_ros_params(default_config(f), n) for f, n in spec.controllers]
    hidden = spec.file_values(nominal, case)
    truth = {**nominal, **hidden}
    stem = work / f"{rig}_case{index}"
    plant_file = Path(f"{stem}_hidden.yaml")
    write_calibrated(nominal_file, plant_file, node, hidden, dict.fromkeys(hidden, "perturbed"),
                     ["a perturbed plant for benchmarks/calibration.py (hidden from the fit)"])
    scenarios = load_scenarios(default_config(f"{rig}_scenarios.yaml"))
    out_file = Path(f"{stem}_calibrated.yaml")
    t0 = time.perf_counter()
    if source == "dds":
        bag = Path(f"{stem}_identification.mcap")
        record_bag(rig, plant_file, bag, seed, Path(f"{stem}_rig.log"), spec.timeout)
        summary = calibrate.run(calibrate.parse_args(
            [rig, str(bag), "--out", str(out_file), "--report", f"{stem}_report"]))
    else:
        summary, values = spec.offline_fit(truth, nominal, ctrl, scenarios["identification"],
                                           seed)
        write_calibrated(nominal_file, out_file, node, values, {}, [])
    t_fit = time.perf_counter() - t0
    calibrated = load_ros_params(out_file, node)
    checks = []
    for name, duration in spec.validation:
        sc: Scenario = pick(scenarios, name, duration) if duration else scenarios[name]
        ref = spec.response(truth, ctrl, sc, seed)
        e_nom = calib_check.prediction_error(ref, spec.response(nominal, ctrl, sc, seed))
        e_cal = calib_check.prediction_error(ref, spec.response(calibrated, ctrl, sc, seed))
        checks.append({"scenario": name, "error_nominal": e_nom, "error_calibrated": e_cal,
                       "ratio": e_cal / e_nom if e_nom > 0 else float("nan")})
    names = list(summary["parameters"])
    params = {n: {**summary["parameters"][n], "true": v}
              for n, v in zip(names, spec.truth_of(truth, names), strict=True)}
    return {"rig": rig, "case": index, "factors": spec.factors(case), "source": source,
            "record_and_fit_wall": t_fit, "validation": checks, "parameters": params,
            "worst_ratio": max(c["ratio"] for c in checks)}
