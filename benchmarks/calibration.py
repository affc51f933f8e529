"""Calibration measured on plants it has never seen (issue 17).

    python benchmarks/calibration.py [--rig trms|heli3dof|all] [--source dds|offline]
                                     [--cases N] [--json] [--keep DIR]

For each case, a plant with perturbed parameters (written to a file the fitter
never reads) stands for a user's rig. Its identification scenario is recorded
to a bag (``--source dds``: ``rig ... --mode lockstep --bag``, over Fast DDS;
``offline``: the offline loop, the same samples without a bag), the bag is
calibrated (``rotor_calibrate``, starting from the nominal file), then the
nominal and the calibrated emulator run other scenarios closed loop, with the
same controller and seed as the perturbed plant, and their responses are
compared with the perturbed plant's. Printed per case and scenario: the RMS
prediction error of each and their ratio (the goal: <= 0.25), and the fitted
parameters with their 95 % intervals beside the true values.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from calibration_runner import RigCases, run_case
from common import ROOT, machine

from rotor_compose.calibration import check as calib_check
from rotor_compose.simulation import trms_loop

GOAL = 0.25
TRMS_CASES = [
    {"model.k_fv": 1.2, "model.k_fh": 0.85, "model.m_cb": 1.3, "model.f_rv": 3.0,
     "model.f_rh": 2.0, "model.B_mr": 1.5, "model.B_tr": 0.7},
    {"model.k_fv": 0.88, "model.k_fh": 1.15, "model.m_cb": 0.8, "model.f_rv": 0.5,
     "model.f_rh": 4.0, "model.B_mr": 0.7, "model.B_tr": 1.4},
    {"model.k_fv": 1.1, "model.k_fh": 1.1, "model.m_cb": 1.15, "model.f_rv": 2.0,
     "model.f_rh": 0.5, "model.B_mr": 1.25, "model.B_tr": 1.25, "model.k_tm": 1.1},
]
TRMS_VALIDATION = ("pitch_disturbance", "yaw_disturbance", "from_rest")


def _trms_offline_fit(truth: dict[str, Any], nominal: dict[str, Any], ctrl: list[Any],
                      scenario: Any, seed: int) -> tuple[dict[str, Any], dict[str, Any]]:
    from rotor_compose.calibration.trms import TrmsCalibration

    rows = trms_loop.run_closed_loop(trms_loop.setup_run(truth, ctrl[0], scenario, seed))
    res = TrmsCalibration([calib_check.trms_record(rows)], nominal).fit()
    return res.as_dict(), dict(zip(res.names, map(float, res.value), strict=True))


TRMS = RigCases(
    rig="trms", controllers=(("tsmc.yaml", "tsmc_node"),),
    validation=tuple((name, None) for name in TRMS_VALIDATION),
    file_values=lambda nominal, factors: {k: float(nominal[k]) * float(f)
                                          for k, f in factors.items()},
    offline_fit=_trms_offline_fit,
    response=lambda plant, ctrl, sc, seed: calib_check.trms_response(plant, ctrl[0], sc, seed),
    truth_of=lambda truth, names: [float(truth[n]) for n in names],
    factors=dict, timeout=900.0)


def format_case(c: dict[str, Any]) -> str:
    lines = [f"{c['rig']} case {c['case']} ({c['source']}, record + fit "
             f"{c['record_and_fit_wall']:.0f} s wall): perturbation "
             + ", ".join(f"{k.split('.')[-1]} x{v}" for k, v in c["factors"].items())]
    for v in c["validation"]:
        mark = "ok" if v["ratio"] <= GOAL else "ABOVE GOAL"
        lines.append(f"  {v['scenario']:18s} rms error nominal {v['error_nominal']:.5f} rad, "
                     f"calibrated {v['error_calibrated']:.5f} rad, ratio {v['ratio']:.4f} "
                     f"({mark}, goal <= {GOAL})")
    lines.append(f"  {'parameter':14s} {'true':>11s} {'fitted':>11s}  95 % interval")
    for n, p in c["parameters"].items():
        lines.append(f"  {n.split('.', 1)[-1]:14s} {p['true']:11.5g} {p['fitted']:11.5g}  "
                     f"[{p['low95']:.5g}, {p['high95']:.5g}]")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rig", choices=["trms", "heli3dof", "all"], default="all")
    ap.add_argument("--source", choices=["dds", "offline"], default="dds")
    ap.add_argument("--cases", type=int, default=3, help="cases per rig (default 3)")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--keep", help="keep bags, files and reports in this folder")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("AMENT_PREFIX_PATH", str(ROOT / ".venv"))
    results = []
    with tempfile.TemporaryDirectory(prefix="rotor_calib_") as tmp:
        work = Path(args.keep or tmp)
        work.mkdir(parents=True, exist_ok=True)
        if args.rig in ("trms", "all"):
            for i, f in enumerate(TRMS_CASES[:args.cases]):
                results.append(run_case(TRMS, i, f, args.source, work, args.seed))
                if not args.json:
                    sys.stdout.write(format_case(results[-1]) + "\n")
                    sys.stdout.flush()
        if args.rig in ("heli3dof", "all"):
            from calibration_heli import HELI, HELI_CASES

            for i, case in enumerate(HELI_CASES[:args.cases]):
                results.append(run_case(HELI, i, case, args.source, work, args.seed))
                r = results[-1]
                if not args.json:
                    sys.stdout.write(format_case(r) + "\n")
                    sys.stdout.flush()
    if args.json:
        sys.stdout.write(json.dumps({"benchmark": "calibration", "machine": machine(),
                                     "goal": GOAL, "cases": results}, indent=2) + "\n")


if __name__ == "__main__":
    main()
