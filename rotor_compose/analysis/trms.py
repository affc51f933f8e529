"""``rotor_analysis trms``: operating point and linear analysis of the TRMS model.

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
import math
from pathlib import Path
from typing import Any

import control
import numpy as np

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, load_ros_params, split_params
from rotor_base.resources import default_config
from rotor_compose.analysis.heli import (
    generated_from,
)
from rotor_control.tsmc.design import design_tsmc
from rotor_plant.trms.dc_motor import voltage_for_torque
from rotor_plant.trms.model import (
    TrmsModel,
    hover_point,
    linearize,
    rest_pitch,
    zero_dynamics_jacobian,
)
from rotor_plant.trms.rig import TrmsRigParams


def load_trms_params(path: str | Path | None = None) -> TrmsRigParams:
    """TRMS rig parameters from a ROS parameter file (default: config/trms.yaml).

    Node-level keys (rates, mode, seed) are skipped; the rig's sections are
    validated strictly.
    """
    flat = load_ros_params(path or default_config("trms.yaml"), "trms_node")
    rig, node = split_params(TrmsRigParams, flat)
    # Node-level parameters are flat names; a dotted one belongs to no section.
    stray = sorted(k for k in node if "." in k)
    if stray:
        raise ConfigError(f"unknown parameter '{stray[0]}' (no such section of trms_node)")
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


def tsmc_config(params: TrmsRigParams, result: dict[str, Any], paper: bool = False,
                params_file: str | None = None) -> str:
    """The parameter file of ``tsmc_node`` for this rig (config/tsmc.yaml).

    The controller's model of the rig (linearisation, hover point, motor
    constants for the torque-to-voltage inversion, encoder offset of a rig
    switched on at rest, the sensors' resolution and noise for its Kalman
    filter) is written out here, from the plant's model, so the controller
    itself never imports it. ``paper``: the paper's law and rate filter
    exactly (config/tsmc_paper.yaml); else the engineered estimation of
    docs/chatter.md (config/tsmc.yaml, the default for running a rig).
    """
    h = result["hover"]
    enc = params.encoders
    step = 2 * math.pi / min(enc.pitch_counts_per_rev, enc.yaw_counts_per_rev)
    # The filter needs a positive variance; a noise-free emulated tachometer gets a floor.
    tacho_std = max(params.tachometers.noise_std, 1e-3)
    option, source = generated_from("trms", params_file)
    if paper:
        flag, bl, cutoff, alpha, yaw_alpha = " --paper", 0.0, 0.0, 100.0, 0.0
        choice = ("# The paper's law (8) and rate filter exactly (docs/chatter.md);\n"
                  "# config/tsmc.yaml is the engineered one, for running a rig.\n")
        # No command shaping: the paper's file stays what it was, the shaping's
        # defaults are off.
        command = ""
    else:
        # Chosen by measurement (benchmarks/chatter.py, docs/chatter.md): the yaw
        # channel settles on its rate filter's lag, the pitch channel on noise; the
        # command shaping takes out what the encoders' counts put into the rates
        # while the beam moves (issue 27), and the yaw filter's bandwidth buys back
        # the low-pass's lag.
        flag, bl, cutoff, alpha, yaw_alpha = "", 0.02, 25.0, 60.0, 150.0
        choice = ("# Engineered estimation (docs/chatter.md): a rate filter per axis,\n"
                  "# tachometers low-passed, a boundary layer on law (8), the motor\n"
                  "# commands low-passed and rate limited; config/tsmc_paper.yaml is the\n"
                  "# paper's.\n")
        command = ("    command:   # shaping of the law's voltages (docs/chatter.md)\n"
                   "      lowpass_hz: 7.0   # first-order low-pass [Hz], 0: off\n"
                   "      rate_limit: 150.0   # [V/s] (0.3 V per 2 ms sample), 0: off\n")

    def motor(m: Any) -> str:
        return (f"      resistance: {m.resistance!r}\n      k_t: {m.k_t!r}\n"
                f"      k_e: {m.k_e!r}\n      amplifier_gain: {m.amplifier_gain!r}\n"
                f"      voltage_limit: {m.voltage_limit!r}\n")

    def rows(matrix: list[list[float]]) -> str:
        return "\n".join("        " + ", ".join(f"{v!r}" for v in row) + ","
                         for row in matrix).rstrip(",")

    return (
        "# Parameters of tsmc_node, the TRMS terminal sliding mode controller.\n"
        f"# GENERATED by `rotor_analysis trms{option} --tsmc-config{flag}` from {source}:\n"
        "# the controller's own model of the rig. Regenerate after changing the rig.\n"
        + choice + "/**:\n  ros__parameters:\n"
        "    gains: {l21: 1.6, l22: 1.2, l31: 6.0, l32: 8.0,   # law (8), paper Section 5\n"
        f"            boundary_layer: {bl!r}}}   # 0: law (8) exactly\n"
        f"    differentiator_alpha: {alpha!r}   # rate filter [rad/s]: pitch (yaw if 0 below)\n"
        "    estimator:\n"
        "      kind: differentiator   # differentiator | levant | kalman\n"
        f"      yaw_alpha: {yaw_alpha!r}   # yaw rate filter [rad/s], 0: differentiator_alpha\n"
        f"      tacho_cutoff: {cutoff!r}   # tachometer low-pass [Hz], 0: as read\n"
        "      levant_lipschitz: 50.0   # levant: |angle'''| bound [rad/s^3]\n"
        "      sample_period: 0.002\n"
        f"      encoder_step: {step!r}   # kalman: from the encoders' counts [rad]\n"
        f"      tacho_std: {tacho_std!r}   # kalman: the tachometers' noise [rad/s]\n"
        "      disturbance_std: 0.5\n"
        "      state_std: 0.01\n"
        "      speed_std: 0.1\n"
        + command +
        "    hold_time: 0.05               # hold last command after a bad sample [s]\n"
        f"    pitch_offset: {result['rest_pitch']!r}   # rest pitch: encoders zeroed at rest\n"
        "    yaw_offset: 0.0\n"
        "    linearization:\n"
        f"      omega_m: {h['omega_m']!r}\n      omega_r: {h['omega_r']!r}\n"
        f"      tau_m: {h['tau_m']!r}\n      tau_r: {h['tau_r']!r}\n"
        "      A: [\n" + rows(result["A"]) + "]\n"
        "      B: [\n" + rows(result["B"]) + "]\n"
        "    motor_main:\n" + motor(params.motor_main)
        + "    motor_tail:\n" + motor(params.motor_tail))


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


def run_trms(args: argparse.Namespace) -> str:
    """``rotor_analysis trms`` (the registry's ``analysis``): what it prints.

    Raises
    ------
    ConfigError, ModelError
        A parameter file that does not load or a model without a hover point; an option
        of the helicopter's.
    """
    if args.mfc_config or args.rls_config:
        raise ConfigError("--mfc-config and --rls-config are for heli3dof")
    params = load_trms_params(args.params_file)
    result = trms_analysis(params)
    if args.tsmc_config:
        return tsmc_config(params, result, args.paper, args.params_file)
    if args.lqr_config:
        from rotor_compose.analysis.lqr_design import lqr_config
        return lqr_config(params, args.params_file)
    return json.dumps(result, indent=2) + "\n" if args.json else _format(result) + "\n"
