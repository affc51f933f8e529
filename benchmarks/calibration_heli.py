"""The helicopter cases of benchmarks/calibration.py (perturbed p-scales and torques)."""

from __future__ import annotations

from typing import Any

from calibration_runner import RigCases

from rotor_base.paramspec import build, split_params
from rotor_compose.calibration import check as calib_check
from rotor_compose.simulation import heli_loop
from rotor_plant.heli3dof.rig import HeliRigParams, true_p

HELI_CASES = [
    {"true_plant.p_scale": [1.15, 1.1, 1.5, 0.85, 1.0, 0.9, 1.3, 1.1, 1.2, 0.9],
     "true_plant.torque_elevation": -0.1, "true_plant.torque_pitch": 0.01,
     "true_plant.torque_travel": 0.03},
    {"true_plant.p_scale": [0.9, 0.95, 0.7, 1.12, 1.0, 1.1, 0.8, 0.9, 0.8, 1.1],
     "true_plant.torque_elevation": 0.05, "true_plant.torque_pitch": -0.008,
     "true_plant.torque_travel": -0.02},
    {"true_plant.p_scale": [1.05, 1.0, 2.0, 0.95, 1.0, 1.0, 1.5, 0.95, 1.5, 1.05],
     "true_plant.torque_elevation": -0.05, "true_plant.torque_pitch": 0.0,
     "true_plant.torque_travel": 0.05},
]
# Validated on the references (23) without excitation (the fit saw them with it).
HELI_VALIDATION = (("nominal", 90.0),)


def _offline_fit(truth: dict[str, Any], nominal: dict[str, Any], ctrl: list[Any],
                 scenario: Any, seed: int) -> tuple[dict[str, Any], dict[str, Any]]:
    from rotor_compose.calibration.heli import HeliCalibration

    rows = heli_loop.run_closed_loop(heli_loop.setup_run(truth, ctrl[0], ctrl[1], scenario,
                                                         seed, "none"))
    cal = HeliCalibration([calib_check.heli_record(rows)], nominal)
    res = cal.fit()
    return res.as_dict(), cal.file_values(res.value, bool(res.low[4] > 0 or res.high[4] < 0))


def _truth_of(truth: dict[str, Any], names: list[str]) -> list[float]:
    p = true_p(build(HeliRigParams, split_params(HeliRigParams, truth)[0]))
    return [float(p[int(n[1:]) - 1]) for n in names]


HELI = RigCases(
    rig="heli3dof", controllers=(("mfc.yaml", "mfc_node"), ("rls.yaml", "rls_node")),
    validation=HELI_VALIDATION, file_values=lambda nominal, case: dict(case),
    offline_fit=_offline_fit,
    response=lambda plant, ctrl, sc, seed: calib_check.heli_response(plant, ctrl[0], ctrl[1],
                                                                     sc, seed),
    truth_of=_truth_of,
    factors=lambda case: {"p_scale": case["true_plant.p_scale"],
                          **{k: v for k, v in case.items() if k != "true_plant.p_scale"}})
