"""``rig trms --controller CMD``: the rig's graph with the user's controller in place of ours.

The controller is a command line (``python my_node.py``, ``ros2 run my_pkg my_node``), or
``module:Class``, a ROS-free law run by ``law_node`` on the controller kit's shell. rig
runs it in the rig's domain and namespace with, as ROS arguments, ``-r __ns:=/trms`` and
the parameters ``pitch_offset`` and ``yaw_offset`` (where each encoder reading is zero,
from the scenario's start pose; ``law_node`` also gets ``sample_period``, the plant's
1/sensor_rate) (docs/controllers.md). A plain rclpy node that does not declare them
ignores them.

The figures are computed from the contract's topics alone (encoders, tachometers, the
``motor_voltage`` commands), as ``simulate()`` computes them offline, with the plant's own
counters of the commands it clamped or rejected and of the watchdog's trips: a controller
that answers too little, twice, with the wrong length or not at all is named in the
summary (and, in lock-step, given up on instead of holding the run for hours).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shlex
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rotor_base import contract, registry
from rotor_base.errors import ConfigError
from rotor_base.metrics import contract_summary
from rotor_base.paramspec import build, load_ros_params
from rotor_base.protocols import load_controller
from rotor_base.reference_model import ReferenceParams, TrackingReference
from rotor_base.resources import default_config
from rotor_base.stamps import stamp_seconds
from rotor_compose.bringup.graph_run import (
    Graph,
    NodeProc,
    Summary,
    Text,
    plant_status,
    reference_proc,
)
from rotor_compose.simulation import heli_loop, trms_loop
from rotor_compose.simulation.any_controller import (
    HELI_COLUMNS,
    TRMS_COLUMNS,
    contract_columns,
    heli_figures,
)
from rotor_compose.simulation.cli import format_summary, scenario_for
from rotor_compose.simulation.engine import plant_setup

if TYPE_CHECKING:
    from rotor_ros.monitor_node import Monitor

# ``module:Class`` (a law for law_node) rather than a command line.
_LAW = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
# The plant's counters a user's controller is judged by (docs/contract.md, diagnostics).
PLANT_COUNTERS = ("samples", "commands_valid", "rejected_length", "rejected_nonfinite",
                  "clamped", "watchdog_trips", "lockstep_timeouts", "extra_answers",
                  "command_publishers")


@contextlib.contextmanager
def _sys_path(path: list[str]) -> Iterator[None]:
    saved = sys.path
    sys.path = path
    try:
        yield
    finally:
        sys.path = saved


def controller_command(spec: str, rig: str = "trms") -> tuple[str, ...]:
    """The command line of ``--controller SPEC``: ``module:Class`` runs ``law_node``
    (``heli_law_node`` on the helicopter) with that law; anything else is a command line,
    split as a shell would.

    Raises
    ------
    ConfigError
        An empty command, unbalanced quotes, or a program that is not there.
    """
    if _LAW.match(spec):
        # Loaded here first, so that a typo is one line before anything starts (not a
        # plant waiting 14 s for a law_node that refused to start). law_node runs with
        # ``-m``, which puts the working folder on its path: so does the check.
        path = [*sys.path, os.getcwd()] if os.getcwd() not in sys.path else sys.path
        with _sys_path(path):
            load_controller(spec)
        node = registry.rig_entry(rig).law_node
        if node is None:
            raise ConfigError(f"--controller {spec}: rig '{rig}' has no law_node to run a "
                              "module:Class law; give a command line")
        return (sys.executable, "-m", node, "--ros-args", "-p", f"law:={spec}")
    try:
        cmd = tuple(shlex.split(spec))
    except ValueError as err:
        raise ConfigError(f"--controller {spec!r}: {err}") from err
    if not cmd:
        raise ConfigError("--controller '': expected a command line or module:Class")
    if cmd[0] in ("python", "python3"):
        # rig's own interpreter, the project's environment with rclpy: `.venv/bin/rig
        # --controller "python my_node.py"` without an activated venv ran the system
        # Python, which has no rclpy ("controller exited with code 1 before the run").
        cmd = (sys.executable, *cmd[1:])
    if shutil.which(cmd[0]) is None:
        raise ConfigError(f"--controller {spec!r}: no program '{cmd[0]}' (not on PATH, not "
                          "an executable file)")
    return cmd


def _taken(answer: list[float] | None, held: np.ndarray,
           limits: tuple[tuple[float, float], ...]) -> tuple[np.ndarray, float, float]:
    """What the plant holds after ``answer`` (the plant node's rule): a command of the
    wrong length or not finite is rejected (``held`` stays), one beyond ``limits`` is
    clamped; returns (held, beyond the limits, rejected) as the rows carry them."""
    if answer is None:
        return held, 0.0, 0.0
    a = np.array(answer, dtype=float)
    if a.shape != held.shape or not np.all(np.isfinite(a)):
        return held, 0.0, 1.0
    lo, hi = np.array(limits).T
    return np.clip(a, lo, hi), float(np.any((a < lo) | (a > hi))), 0.0


def user_trms_graph(args: argparse.Namespace) -> tuple[Graph, Summary, Text]:
    """The TRMS graph with ``args.controller`` as its controller."""
    if args.controller_params:
        raise ConfigError("--controller-params is for our controller (tsmc_node); a user's "
                          "controller takes its parameters in its own command line")
    cmd = controller_command(args.controller)
    scenario = scenario_for("trms", args.scenario, args.duration)
    plant_file = Path(args.params_file or default_config("trms.yaml"))
    plant = trms_loop.setup_plant(load_ros_params(plant_file, "trms_node"), scenario,
                                  args.seed)
    offsets = plant.encoder_zero
    told: dict[str, Any] = {"pitch_offset": offsets[0], "yaw_offset": offsets[1]}
    if _LAW.match(args.controller):     # law_node hands the law the plant's sample period
        told["sample_period"] = 1.0 / plant.node.sensor_rate
        # ... and its shell tells the law of the plant's watchdog by the plant's own time
        told["motors_held_after"] = plant.node.command_timeout
    ctrl = NodeProc("", None, told, command=cmd)
    graph = Graph(contract.TRMS.namespace,
                  NodeProc("rotor_plant.trms.node", plant_file,
                           {**scenario.plant, "seed": args.seed}),
                  [ctrl], {"encoders": "position", "tachometers": "velocity"},
                  lambda m: contract_rows(m, contract.TRMS), scenario.duration,
                  extra=_judged,
                  run={"rig": "trms", "scenario": scenario.name, "seed": args.seed,
                       "event_time": scenario.event_time, "duration": scenario.duration,
                       "controller": args.controller,
                       # What bag_review needs to judge any controller's run.
                       "pitch_offset": offsets[0], "yaw_offset": offsets[1]},
                  columns=TRMS_COLUMNS)

    def summary(rows: np.ndarray) -> dict[str, Any]:
        return {"scenario": scenario.name, "seed": args.seed, "controller": args.controller,
                **trms_loop.regulation_figures(offsets, scenario.event_time, rows[:, 0],
                                               rows[:, 1:3], rows[:, 5:7], rows[:, 7])}

    return graph, summary, _user_text("trms", args, scenario)


def contract_rows(m: Monitor, rig: contract.RigContract) -> np.ndarray:
    """The run's rows (:func:`rotor_compose.simulation.any_controller.contract_columns`;
    the TRMS's: ``TRMS_COLUMNS``; t from 0) from the contract's topics: each sample's
    encoders (and tachometers) and the command that answered it (the monitor's pairing).
    A sample without an answer holds the last one (0 V before the first), as the plant
    does; ``saturated`` marks a command at a limit, whoever clipped it (the law itself,
    as TSMC does, or the plant: the same test for every controller), ``clamped`` an
    answer beyond the limits, ``rejected`` one of the wrong length or not finite."""
    enc = m.samples[contract.TOPIC_ENCODERS]
    tach = m.samples.get(contract.TOPIC_TACHOMETERS, {})
    stamps = sorted(set(enc) & set(tach)) if rig.tacho_joints else sorted(enc)
    limits = rig.voltage_limits
    m_enc, m_tach = len(rig.encoder_joints), len(rig.tacho_joints)
    width = 1 + m_enc + m_tach + len(limits) + 3
    held = np.zeros(len(limits))
    rows = []
    for ns in stamps:
        held, beyond, rejected = _taken(m.answers.get(ns), held, limits)
        speeds = tach[ns][:m_tach] if m_tach else []
        rows.append([stamp_seconds(ns - stamps[0]), *enc[ns][:m_enc], *speeds, *held,
                     float(contract.at_limit(held, limits)), beyond, rejected])
    return np.array(rows, dtype=float).reshape(-1, width)


def user_contract_graph(args: argparse.Namespace) -> tuple[Graph, Summary, Text]:
    """The graph of any registered rig with ``args.controller`` as its controller: the
    rig's plant node and the controller, judged by the contract's topics alone
    (:func:`rotor_base.metrics.contract_summary`). The controller is told the encoder
    offsets of the scenario's start pose (``encoder_offsets``) and, for a law, the
    plant's sample period and watchdog time."""
    entry = registry.rig_entry(args.rig)
    if args.controller_params:
        raise ConfigError("--controller-params is for our controllers; a user's controller "
                          "takes its parameters in its own command line")
    cmd = controller_command(args.controller, entry.name)
    scenario = scenario_for(entry.name, args.scenario, args.duration)
    plant_file = Path(args.params_file or default_config(entry.params))
    kind = registry.resolve(entry.plant)
    plant = plant_setup(kind, load_ros_params(plant_file, entry.node_name), scenario,
                        args.seed)
    zero = getattr(kind.rig(plant.rig, np.random.default_rng(0)), "encoder_zero",
                   (0.0,) * len(entry.contract.encoder_joints))
    offsets = [float(z) for z in zero]
    told: dict[str, Any] = {"encoder_offsets": offsets}
    if _LAW.match(args.controller):
        told["sample_period"] = 1.0 / plant.node.sensor_rate
        told["motors_held_after"] = plant.node.command_timeout
    rig = entry.contract
    topics = {"encoders": "position"}
    if rig.tacho_joints:
        topics["tachometers"] = "velocity"
    graph = Graph(rig.namespace,
                  NodeProc(entry.node, plant_file, {**scenario.plant, "seed": args.seed},
                           node=entry.node_name),
                  [NodeProc("", None, told, command=cmd)], topics,
                  lambda m: contract_rows(m, rig), scenario.duration, extra=_judged,
                  run={"rig": entry.name, "scenario": scenario.name, "seed": args.seed,
                       "event_time": scenario.event_time, "duration": scenario.duration,
                       "controller": args.controller,
                       "encoder_offsets": ",".join(repr(o) for o in offsets)},
                  columns=contract_columns(rig, kind.reading))
    m_enc, k = len(rig.encoder_joints), len(rig.command_names)
    first_volt = 1 + m_enc + len(rig.tacho_joints)

    def summary(rows: np.ndarray) -> dict[str, Any]:
        return {"scenario": scenario.name, "seed": args.seed, "controller": args.controller,
                **contract_summary(rows[:, 0], rows[:, 1:1 + m_enc] + np.array(offsets),
                                   rows[:, first_volt:first_volt + k], rows[:, -3],
                                   rig.encoder_joints, rig.command_names)}

    return graph, summary, _user_text(entry.name, args, scenario)


def heli_contract_rows(m: Monitor, limits: tuple[tuple[float, float], ...],
                       reference: ReferenceParams) -> np.ndarray:
    """The helicopter run's rows (:data:`rotor_compose.simulation.any_controller.HELI_COLUMNS`, t
    from 0) from the contract's topics, with the scenario's reference built from the
    encoder readings as ``simulate`` builds it; commands as in :func:`contract_rows`."""
    enc = m.samples[contract.TOPIC_ENCODERS]
    stamps = sorted(enc)
    track = TrackingReference(reference)
    held = np.zeros(len(limits))
    rows = []
    for ns in stamps:
        t = stamp_seconds(ns - stamps[0])
        eps, theta, phi = enc[ns][:3]
        ref = track.step(t, eps, phi)
        held, beyond, rejected = _taken(m.answers.get(ns), held, limits)
        rows.append([t, eps, theta, phi, *ref.outputs, *ref.inputs, *held,
                     float(contract.at_limit(held, limits)), beyond, rejected])
    return np.array(rows).reshape(-1, len(HELI_COLUMNS))


def user_heli_graph(args: argparse.Namespace) -> tuple[Graph, Summary, Text]:
    """The helicopter graph with ``args.controller`` as its controller, told the
    scenario's reference (the paper's, ``reference.*`` of config/mfc.yaml) as parameters."""
    if args.controller_params:
        raise ConfigError("--controller-params is for our controller (mfc_node); a user's "
                          "controller takes its parameters in its own command line")
    if args.adaptation != "none":
        raise ConfigError("--adaptation is our identifier's, for mfc_node; a user's "
                          "controller runs without it")
    cmd = controller_command(args.controller, "heli3dof")
    scenario = scenario_for("heli3dof", args.scenario, args.duration)
    plant_file = Path(args.params_file or default_config("heli3dof.yaml"))
    plant = heli_loop.setup_plant(load_ros_params(plant_file, "heli3dof_node"), scenario,
                                  args.seed)
    limits = contract.HELI3DOF.voltage_limits
    mfc_flat = load_ros_params(default_config("mfc.yaml"), "mfc_node")
    told: dict[str, Any] = {k: v for k, v in mfc_flat.items() if k.startswith("reference.")}
    if _LAW.match(args.controller):
        told["sample_period"] = 1.0 / plant.node.sensor_rate
        told["motors_held_after"] = plant.node.command_timeout
    # The reference the figures measure against is the one the controller is told.
    reference = build(ReferenceParams, {k[len("reference."):]: v for k, v in told.items()
                                        if k.startswith("reference.")})
    graph = Graph(contract.HELI3DOF.namespace,
                  NodeProc("rotor_plant.heli3dof.node", plant_file,
                           {**scenario.plant, "seed": args.seed}),
                  [NodeProc("", None, told, command=cmd),
                   reference_proc(contract.HELI3DOF.namespace,
                                  {**told, "reference_start": mfc_flat.get("reference_start",
                                                                           "measured")})],
                  {"encoders": "position", contract.TOPIC_REFERENCE: "position"},
                  lambda m: heli_contract_rows(m, limits, reference), scenario.duration,
                  extra=_judged,
                  run={"rig": "heli3dof", "scenario": scenario.name, "seed": args.seed,
                       "event_time": scenario.event_time, "duration": scenario.duration,
                       "controller": args.controller,
                       # What bag_review needs to judge any controller's run: the
                       # reference, each value as JSON (the run info holds scalars).
                       **{k: json.dumps(v) for k, v in told.items()
                          if k.startswith("reference.")}},
                  columns=HELI_COLUMNS)

    def summary(rows: np.ndarray) -> dict[str, Any]:
        return {"scenario": scenario.name, "seed": args.seed, "controller": args.controller,
                **heli_figures(rows)}

    return graph, summary, _user_text("heli3dof", args, scenario)


def _user_text(rig: str, args: argparse.Namespace, scenario: Any) -> Text:
    """The printed summary of a user's controller's run: the figures, then what the
    controller did wrong (:func:`misbehaviour`)."""
    def text(s: dict[str, Any], info: dict[str, Any]) -> str:
        lines = [format_summary(f"rig {rig} over DDS, controller {args.controller!r}, "
                                f"scenario {scenario.name}, seed {args.seed}, "
                                f"{info['mode']} ({info['wall_time']:.1f} s wall)", s)]
        lines += [f"  controller: {line}" for line in misbehaviour(info)]
        return "\n".join(lines)
    return text


def _judged(m: Monitor) -> dict[str, Any]:
    """What the run info adds for a user's controller: the plant's counters of the
    samples it sent and of the commands it took, clamped or rejected."""
    return {"plant_counters": {k: int(v) for k, v in plant_status(m).items()
                               if k in PLANT_COUNTERS and v.lstrip("-").isdigit()}}


def commands_taken(counters: dict[str, int]) -> int:
    """How many commands the plant took, valid or rejected (its diagnostics' counters)."""
    return (counters.get("commands_valid", 0) + counters.get("rejected_length", 0)
            + counters.get("rejected_nonfinite", 0))


def misbehaviour(info: dict[str, Any]) -> list[str]:
    """What the controller did that a controller must not, in words (empty: nothing)."""
    c = info.get("plant_counters", {})
    out = []
    commands = commands_taken(c)
    if info.get("commands_seen", 0) == 0:
        out.append("sent no command at all (is it publishing motor_voltage in /trms?)")
    elif commands < c.get("samples", 0):
        out.append(f"answered {commands} of the plant's {c['samples']} samples")
    if info.get("gave_up"):
        out.append(f"rig gave up: {info['gave_up']}")
    if c.get("rejected_length") or c.get("rejected_nonfinite"):
        out.append(f"{c.get('rejected_length', 0)} commands of the wrong length and "
                   f"{c.get('rejected_nonfinite', 0)} not finite, rejected by the plant")
    if c.get("extra_answers"):
        out.append(f"answered {c['extra_answers']} samples more than once (lock-step)")
    if c.get("clamped"):
        out.append(f"{c['clamped']} commands beyond the limits, clamped by the plant")
    if c.get("watchdog_trips"):
        out.append(f"went silent: the plant's watchdog stopped the motors "
                   f"{c['watchdog_trips']} times")
    code = info.get("exit_codes", {}).get("controller", 0)
    if code in (-6, -9):
        out.append("did not exit within 5 s of SIGINT and was "
                   f"{'aborted' if code == -6 else 'killed'} (where it was: --log)")
    elif code not in (0, -2):
        out.append(f"exited with code {code} (what it printed: --log, or the nodes' last "
                   "lines rig shows without it)")
    if c.get("command_publishers", 0) > 1:
        out.append(f"{c['command_publishers']} nodes publish motor_voltage: the plant took "
                   "every one's commands (a second controller, or a `ros2 topic pub`?)")
    return out
