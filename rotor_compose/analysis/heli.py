"""``rotor_analysis heli3dof``: the helicopter model's parameters and operating points.

Computes p1..p10 from the physical constants (Section 2), checks them against
the identification bounds (22), and writes the controller's and the
identifier's parameter files (config/mfc.yaml, config/rls.yaml): their only
knowledge of the plant, so that neither imports the plant model.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, load_ros_params, split_params
from rotor_base.resources import default_config
from rotor_ident.identifier import IdentParams
from rotor_plant.heli3dof.model import accelerations, derive_p, hover_voltage, rest_elevation
from rotor_plant.heli3dof.rig import HeliRigParams, true_p

# Margin above the elevation stop below which the identifier ignores samples [rad].
_STOP_MARGIN = 0.02


def load_heli_params(path: str | Path) -> tuple[HeliRigParams, float]:
    """Rig parameters and sensor rate [Hz] from a heli3dof_node parameter file."""
    flat = load_ros_params(path, "heli3dof_node")
    rig, node = split_params(HeliRigParams, flat)
    stray = sorted(k for k in node if "." in k)
    if stray:
        raise ConfigError(f"unknown parameter '{stray[0]}' (no such section of heli3dof_node)")
    return build(HeliRigParams, rig), float(node.get("sensor_rate", 500.0))


def linearize_heli(p: tuple[float, ...], v_hover: float, step: float = 1e-6
                   ) -> tuple[list[list[float]], list[list[float]]]:
    """Linearisation of (1) about hover: ``A`` (6, 6) and ``B`` (6, 2).

    States ``(eps, eps', theta, theta', phi, phi')`` [rad, rad/s], inputs the
    motor voltages ``(Vf, Vb)`` [V] about ``Vf = Vb = v_hover``; central
    differences of the model's accelerations (exact to rounding: (1) is smooth
    and the step is small).
    """
    def f(x: np.ndarray, vf: float, vb: float) -> np.ndarray:
        a = accelerations(p, tuple(x), vf + vb, vf - vb)
        return np.array([x[1], a[0], x[3], a[1], x[5], a[2]])

    x0 = np.zeros(6)
    A = np.zeros((6, 6))
    B = np.zeros((6, 2))
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = step
        A[:, j] = (f(x0 + dx, v_hover, v_hover) - f(x0 - dx, v_hover, v_hover)) / (2 * step)
    for j in range(2):
        du = np.zeros(2)
        du[j] = step
        B[:, j] = (f(x0, v_hover + du[0], v_hover + du[1])
                   - f(x0, v_hover - du[0], v_hover - du[1])) / (2 * step)
    return A.tolist(), B.tolist()


def heli_analysis(params: HeliRigParams, sensor_rate: float = 500.0) -> dict[str, Any]:
    """All figures of ``rotor_analysis heli3dof`` as one JSON-ready mapping.

    ``p``: p1..p10 of the constants (Section 4.2); ``true_p``: the file's model
    of the rig (the constants' p times ``true_plant.p_scale``, with its constant
    torques: a calibrated file's fit). The hover voltage, the rest elevation
    and the linearisation about hover are the file's model's, the one the
    generated controller takes (identical for config/heli3dof.yaml).
    """
    p = derive_p(params.constants)
    p13 = true_p(params)
    v_hover = hover_voltage(p13)
    A, B = linearize_heli(p13, v_hover)
    bounds = IdentParams()
    inside = [lo <= v <= hi for v, lo, hi in zip(p, bounds.low_p, bounds.high_p, strict=True)]
    return {
        "p": {f"p{i + 1}": v for i, v in enumerate(p)},
        "p_inside_bounds_22": all(inside),
        "p_outside_bounds_22": [f"p{i + 1}" for i, ok in enumerate(inside) if not ok],
        "true_p": {f"p{i + 1}": v for i, v in enumerate(true_p(params))},
        "hover_voltage_each": v_hover,
        "rest_elevation_free": rest_elevation(p13),
        "rest_elevation_stop": params.limits.elevation_min,
        "A": A, "B": B,
        "sensor_rate": sensor_rate,
    }


def _floats(values: Any) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def generated_from(rig: str, params_file: str | None) -> tuple[str, str]:
    """``(--params-file option, source)`` of a generated file's header: the nominal file
    by default, else the file given (a calibrated one)."""
    if params_file is None:
        return "", f"config/{rig}.yaml"
    return f" --params-file {params_file}", str(params_file)


def mfc_config(params: HeliRigParams, result: dict[str, Any], paper: bool = False,
               params_file: str | None = None) -> str:
    """The parameter file of ``mfc_node`` for this rig (config/mfc.yaml).

    The controller's model is the file's model of the rig: p1..p10 of the
    constants times ``true_plant.p_scale`` and the constant torques of
    ``true_plant`` (all identity in config/heli3dof.yaml; a file written by
    ``rotor_calibrate heli3dof`` holds its fit there). Scenarios that set
    ``true_plant`` at run time (``paper_comparison``) do not reach it.

    ``paper``: the paper's rate filter (16) exactly (config/mfc_paper.yaml); else
    the engineered estimation of docs/chatter.md (the default for running a rig).
    """
    m = params.motors
    model = list(result["true_p"].values())
    e = params.encoders
    steps = [2 * math.pi / c for c in (e.elevation_counts_per_rev, e.pitch_counts_per_rev,
                                       e.travel_counts_per_rev)]
    option, source = generated_from("heli3dof", params_file)
    if paper:
        kind, flag = "differentiator", " --paper"
        choice = ("# The paper's rate filter (16) exactly (docs/chatter.md);\n"
                  "# config/mfc.yaml is the engineered one, for running a rig.\n")
    else:
        kind, flag = "levant", ""
        choice = ("# Engineered estimation (docs/chatter.md): Levant's differentiator;\n"
                  "# config/mfc_paper.yaml is the paper's.\n")
    return (
        "# Parameters of mfc_node, the helicopter's model-following controller.\n"
        f"# GENERATED by `rotor_analysis heli3dof{option} --mfc-config{flag}` from "
        f"{source}:\n"
        "# the controller's own model of the rig. Regenerate after changing the rig.\n"
        + choice + "/**:\n  ros__parameters:\n"
        f"    nominal_p: {_floats(model[:10])}   # p1..p10 of (1)\n"
        f"    nominal_disturbance: {_floats(model[10:])}   # p11..p13 [rad/s^2]\n"
        "    poles_elevation: [-2.0, -3.0]          # error equation (14), Section 4.2\n"
        "    poles_travel: [-2.0, -2.2, -2.4, -2.6]  # error equation (15)\n"
        "    reference:\n"
        "      poles_elevation: [-1.0, -1.0, -1.0, -1.0]   # K1: all eigenvalues -1\n"
        "      poles_travel: [-1.0, -1.0, -1.0, -1.0]      # K2\n"
        "      elevation:   # u_M1 of (23): -0.1 until 15 s, then 0.3 / -0.1 every 22.5 s\n"
        "        {initial: -0.1, start: 15.0, half_period: 22.5, first: 0.3, second: -0.1}\n"
        "      travel:      # u_M2 of (23): 0 until 7.5 s, then -0.8 / 0.8 every 22.5 s\n"
        "        {initial: 0.0, start: 7.5, half_period: 22.5, first: -0.8, second: 0.8}\n"
        "    reference_start: measured   # reference starts at rest at the first sample\n"
        "    differentiator_alpha: 1000.0   # (17), Section 4.2\n"
        "    estimator:\n"
        f"      kind: {kind}   # differentiator | levant | kalman\n"
        "      levant_lipschitz: [2.0, 20.0, 2.0]   # bounds on the angles' 3rd derivatives\n"
        "      sample_period: 0.002\n"
        f"      encoder_steps: {_floats(steps)}   # kalman: from the counts [rad]\n"
        "      accel_std: [0.01, 0.1, 0.01]\n"
        "      bias_std: [0.3, 1.0, 0.1]\n"
        "    guards: {cos_min: 0.2, u1_min: 0.5}   # singularities cos(theta) = 0, u1 = 0\n"
        f"    voltage_min: {m.voltage_min!r}\n    voltage_max: {m.voltage_max!r}\n"
        "    hold_time: 0.05\n")


def rls_config(params: HeliRigParams, result: dict[str, Any],
               params_file: str | None = None) -> str:
    """The parameter file of ``rls_node`` for this rig (config/rls.yaml)."""
    option, source = generated_from("heli3dof", params_file)
    b = IdentParams()
    floor = params.limits.elevation_min + _STOP_MARGIN
    return (
        "# Parameters of rls_node, the helicopter's on-line identifier.\n"
        f"# GENERATED by `rotor_analysis heli3dof{option} --rls-config` from {source}.\n"
        "/**:\n  ros__parameters:\n"
        "    form: integral            # differential | integral | integral_disturbance\n"
        "    update_period: 0.01       # T (Section 4.2)\n"
        f"    sample_period: {1.0 / result['sensor_rate']!r}   # Ts of the encoders\n"
        "    window: 100               # n (Section 5.1.2): L = n T = 1 s\n"
        "    differentiator_alpha: 1000.0\n"
        f"    initial_p: {_floats(list(result['true_p'].values())[:10])}   # the nominal model\n"
        f"    low_p: {_floats(b.low_p)}    # bounds (22)\n"
        f"    high_p: {_floats(b.high_p)}\n"
        f"    initial_disturbance: {_floats(list(result['true_p'].values())[10:])}\n"
        f"    low_disturbance: {_floats(b.low_disturbance)}\n"
        f"    high_disturbance: {_floats(b.high_disturbance)}\n"
        f"    p0: {b.p0!r}\n    max_trace: {b.max_trace!r}\n"
        f"    lambda_base: {b.lambda_base!r}\n    lambda_span: {b.lambda_span!r}\n"
        f"    lambda_rate: {b.lambda_rate!r}\n"
        f"    valid_elevation_min: {floor!r}   # {_STOP_MARGIN} rad above the elevation stop\n")


def format_heli(result: dict[str, Any]) -> str:
    """Human-readable ``rotor_analysis heli3dof``."""
    p = result["p"]
    lines = ["3-DOF helicopter, model (1) from the constants of Section 4.2:"]
    lines += [f"  {k:4s}= {v: .6g}" for k, v in p.items()]
    inside = "yes" if result["p_inside_bounds_22"] else \
        "NO: " + ", ".join(result["p_outside_bounds_22"])
    lines += [f"all inside the identification bounds (22): {inside}",
              f"hover (elevation = pitch = 0): Vf = Vb = {result['hover_voltage_each']:.4f} V",
              f"rest with motors off: {result['rest_elevation_free']:.4f} rad without stops; "
              f"the arm rests on its stop at {result['rest_elevation_stop']:.4f} rad",
              "linearisation about hover, states (elevation, elevation', pitch, pitch', "
              "travel, travel'), inputs (Vf, Vb) [V]:", "  A ="]
    lines += ["    " + " ".join(f"{v: .5g}" for v in row) for row in result["A"]]
    lines.append("  B =")
    lines += ["    " + " ".join(f"{v: .5g}" for v in row) for row in result["B"]]
    return "\n".join(lines)


def run_heli(args: Any) -> str:
    """``rotor_analysis heli3dof`` (the registry's ``analysis``): what it prints.

    Raises
    ------
    ConfigError, ModelError
        A parameter file that does not load; an option of the TRMS's.
    """
    if args.tsmc_config:
        raise ConfigError("--tsmc-config is for trms")
    heli, rate = load_heli_params(args.params_file or default_config("heli3dof.yaml"))
    result = heli_analysis(heli, rate)
    if args.lqr_config:
        from rotor_compose.analysis.lqr_design import heli_lqr_config
        return heli_lqr_config(np.array(result["A"]), np.array(result["B"]),
                               result["hover_voltage_each"], args.params_file)
    if args.mfc_config:
        return mfc_config(heli, result, args.paper, args.params_file)
    if args.rls_config:
        return rls_config(heli, result, args.params_file)
    return json.dumps(result, indent=2) + "\n" if args.json else format_heli(result) + "\n"
