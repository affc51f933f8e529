"""``rotor_analysis``: operating point and linear analysis of a rig model.

    rotor_analysis trms [--params-file config/trms.yaml] [--json]

Everything printed is computed from the model code and the parameter file:
the hover point (rotor speeds, torques and the motor voltages that hold it),
the rest pitch, the linearisation (3) about hover with the motor torques as
inputs, its eigenvalues, the controllability rank and the zero-dynamics
eigenvalues of the outputs (pitch, yaw), plus the terminal sliding mode design
computed from that linearisation (``tsmc``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import control
import numpy as np

from rotor_control.tsmc_design import design_tsmc
from rotor_plant.dc_motor import voltage_for_torque
from rotor_plant.errors import ConfigError, ModelError
from rotor_plant.paramspec import build, load_ros_params
from rotor_plant.trms_model import (
    TrmsModel,
    hover_point,
    linearize,
    rest_pitch,
    zero_dynamics_jacobian,
)
from rotor_plant.trms_rig import TrmsRigParams


def default_config(name: str) -> Path:
    """Path of a shipped config file: the source tree's, else the installed share/."""
    here = Path(__file__).resolve().parent.parent / "config" / name
    if here.exists():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("rotor_plant")) / "config" / name
    except (ImportError, LookupError) as err:
        raise ConfigError(f"config file '{name}' not found in the source tree or the "
                          "installed package share") from err


def load_trms_params(path: str | Path | None = None) -> TrmsRigParams:
    """TRMS rig parameters from a ROS parameter file (default: config/trms.yaml).

    Node-level keys (rates, mode, seed) are skipped; the rig's sections are
    validated strictly.
    """
    flat = load_ros_params(path or default_config("trms.yaml"), "trms_node")
    sections = {f.split(".", 1)[0] for f in flat if "." in f}
    rig = {k: v for k, v in flat.items() if k.split(".", 1)[0] in sections}
    return build(TrmsRigParams, rig)


def _complex_list(values: np.ndarray) -> list[list[float]]:
    order = np.lexsort((np.imag(values), np.real(values)))
    return [[float(np.real(v)), float(np.imag(v))] for v in np.asarray(values)[order]]


def trms_analysis(params: TrmsRigParams) -> dict[str, Any]:
    """All figures of ``rotor_analysis trms`` as one JSON-ready mapping."""
    model = TrmsModel(params.model)
    hp = hover_point(model)
    A, B = linearize(model)
    C = np.zeros((2, 6))
    C[0, 0] = C[1, 1] = 1.0
    sys_lin = control.ss(A, B, C, np.zeros((2, 2)))
    zd = np.linalg.eigvals(zero_dynamics_jacobian(model))
    design = design_tsmc(A, B)
    return {
        "hover": {
            "omega_m": hp.omega_m, "omega_r": hp.omega_r, "tau_m": hp.tau_m, "tau_r": hp.tau_r,
            "voltage_main": voltage_for_torque(params.motor_main, hp.tau_m, hp.omega_m),
            "voltage_tail": voltage_for_torque(params.motor_tail, hp.tau_r, hp.omega_r),
        },
        "rest_pitch": rest_pitch(model),
        "A": A.tolist(),
        "B": B.tolist(),
        "eigenvalues": _complex_list(sys_lin.poles()),
        "controllability_rank": int(np.linalg.matrix_rank(control.ctrb(A, B))),
        "zero_dynamics_eigenvalues": sorted(float(np.real(v)) for v in zd),
        "tsmc": {"C1": design.C[0].tolist(), "C2": design.C[1].tolist(),
                 "CA2B": design.CA2B.tolist()},
    }


def _format(result: dict[str, Any]) -> str:
    np.set_printoptions(precision=5, suppress=False, linewidth=110)
    h = result["hover"]
    lines = [
        "TRMS hover point (pitch = yaw = 0)",
        f"  main rotor  omega_m* = {h['omega_m']:.4f} rad/s   tau_m* = {h['tau_m']:.6g} N m"
        f"   voltage = {h['voltage_main']:.4f} V",
        f"  tail rotor  omega_r* = {h['omega_r']:.4f} rad/s   tau_r* = {h['tau_r']:.6g} N m"
        f"   voltage = {h['voltage_tail']:.4f} V",
        f"rest pitch with rotors stopped: {result['rest_pitch']:.4f} rad",
        "linearisation about hover, states (pitch, yaw, pitch', yaw', omega_m, omega_r), "
        "inputs (tau_m, tau_r):",
        "A =", str(np.array(result["A"])), "B =", str(np.array(result["B"])),
        "eigenvalues of A: " + ", ".join(f"{re:.6g}{im:+.6g}j" for re, im in
                                         result["eigenvalues"]),
        f"controllability rank: {result['controllability_rank']} of 6",
        "zero-dynamics eigenvalues (outputs pitch, yaw): "
        + ", ".join(f"{v:.4f}" for v in result["zero_dynamics_eigenvalues"]),
        "terminal sliding mode design (left null space of [B AB] by SVD):",
        "C1 = " + str(np.array(result["tsmc"]["C1"])),
        "C2 = " + str(np.array(result["tsmc"]["C2"])),
        "CA^2B =", str(np.array(result["tsmc"]["CA2B"])),
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``rotor_analysis``."""
    ap = argparse.ArgumentParser(prog="rotor_analysis", description=__doc__.split("\n\n")[0])
    ap.add_argument("rig", choices=["trms"], help="which rig model to analyse")
    ap.add_argument("--params-file", help="ROS parameter YAML (default: config/trms.yaml)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    try:
        result = trms_analysis(load_trms_params(args.params_file))
    except (ConfigError, ModelError) as err:
        sys.stderr.write(f"rotor_analysis: {err}\n")
        sys.exit(2)
    sys.stdout.write((json.dumps(result, indent=2) if args.json else _format(result)) + "\n")


if __name__ == "__main__":
    main()
