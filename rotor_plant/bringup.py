"""``rig``: bring up a rig's graph as separate processes, run a scenario, summarise.

    rig trms [--scenario NAME] [--duration S] [--seed N] [--mode realtime|lockstep]

Starts the plant node and the controller node as two processes (as a launch
file would), watches the contract topics from a monitor node in this process,
lets the plant end the run after the scenario's duration, stops the
controller, and prints the regulation figures of what went over DDS.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_plant import contract
from rotor_plant.analysis import default_config
from rotor_plant.errors import ConfigError, ModelError
from rotor_plant.paramspec import load_ros_params
from rotor_plant.plant_core import stamp_seconds
from rotor_plant.ros_common import contract_qos
from rotor_plant.scenarios import load_scenarios, pick
from rotor_plant.sim import format_summary
from rotor_plant.trms_closed_loop import COLUMNS, TrmsRunSetup, setup_run, summarize


def ros_value(value: Any) -> str:
    """A parameter value as ``-p name:=value`` takes it (YAML syntax)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(ros_value(float(v)) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def graph_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for the graph's processes: localhost discovery, fast announcements."""
    env = dict(os.environ if base is None else base)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("FASTDDS_DEFAULT_PROFILES_FILE",
                   str(default_config("fastdds_fast_discovery.xml")))
    return env


def node_command(module: str, params_file: Path, overrides: dict[str, Any]) -> list[str]:
    """Command line that runs a node module with a parameter file and overrides."""
    cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file)]
    for name, value in overrides.items():
        cmd += ["-p", f"{name}:={ros_value(value)}"]
    return cmd


class Monitor(Node):
    """Collects the contract topics and the controller state of one run."""

    def __init__(self, context: Context) -> None:
        super().__init__("rig_monitor", namespace=contract.TRMS.namespace, context=context)
        qos = contract_qos(depth=1000)
        self.enc: dict[int, list[float]] = {}
        self.tach: dict[int, list[float]] = {}
        self.state: dict[int, list[float]] = {}
        self.commands = 0
        self.create_subscription(JointState, contract.TOPIC_ENCODERS,
                                 lambda m: self._store(self.enc, m, "position"), qos)
        self.create_subscription(JointState, contract.TOPIC_TACHOMETERS,
                                 lambda m: self._store(self.tach, m, "velocity"), qos)
        self.create_subscription(JointState, "tsmc_state",
                                 lambda m: self._store(self.state, m, "position"), qos)
        self.create_subscription(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                 self._on_cmd, qos)

    def _on_cmd(self, msg: Float64MultiArray) -> None:
        del msg
        self.commands += 1

    @staticmethod
    def _store(into: dict[int, list[float]], msg: JointState, field: str) -> None:
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        into[ns] = [float(v) for v in getattr(msg, field)]

    def rows(self) -> np.ndarray:
        """Samples seen on all three topics, as rows of :data:`COLUMNS` (t from 0)."""
        stamps = sorted(set(self.enc) & set(self.tach) & set(self.state))
        if not stamps:
            return np.zeros((0, len(COLUMNS)))
        t0 = stamps[0]
        out = []
        for ns in stamps:
            s = self.state[ns]
            out.append([stamp_seconds(ns - t0), *self.enc[ns][:2], *self.tach[ns][:2], s[8], s[9],
                        s[0], s[3], s[10]])
        return np.array(out)


def _stop(proc: subprocess.Popen[bytes], timeout: float = 5.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait(timeout)
    return int(proc.returncode)


def run_graph(setup: TrmsRunSetup, mode: str, plant_file: Path, tsmc_file: Path,
              env: dict[str, str], log=None) -> tuple[np.ndarray, dict[str, Any]]:
    """Run plant and controller processes for one scenario; return rows and run info."""
    plant_over = {**setup.scenario.plant, "seed": setup.node.seed, "mode": mode,
                  "stop_after": setup.scenario.duration, "wait_for_controller": True}
    tsmc_over = {"pitch_offset": setup.tsmc.pitch_offset, "yaw_offset": setup.tsmc.yaw_offset}
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env.get("ROS_DOMAIN_ID", "0")))
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor(context=ctx)
    monitor = Monitor(ctx)
    executor.add_node(monitor)
    # The plant starts only once the monitor is matched too: it must see sample 0.
    plant_over["await_subscribers"] = monitor.get_fully_qualified_name()
    out = subprocess.DEVNULL if log is None else log
    plant = subprocess.Popen(node_command("rotor_plant.trms_node", plant_file, plant_over),
                             env=env, stdout=out, stderr=subprocess.STDOUT)
    ctrl = subprocess.Popen(node_command("rotor_control.tsmc_node", tsmc_file, tsmc_over),
                            env=env, stdout=out, stderr=subprocess.STDOUT)
    t_start = time.monotonic()
    # Real time: the run lasts its duration; lock-step at least 2x faster. The
    # margin covers discovery and start-up.
    deadline = t_start + setup.scenario.duration * (1.0 if mode == "realtime" else 2.0) + 30.0
    try:
        while plant.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if ctrl.poll() is not None:
                break
        # Drain what is still in flight.
        t_drain = time.monotonic()
        while time.monotonic() - t_drain < 0.5:
            executor.spin_once(timeout_sec=0.05)
    finally:
        codes = {"plant": _stop(plant), "controller": _stop(ctrl)}
        monitor.destroy_node()
        rclpy.shutdown(context=ctx)
    info = {"mode": mode, "wall_time": time.monotonic() - t_start, "exit_codes": codes,
            "timed_out": time.monotonic() > deadline, "commands_seen": monitor.commands}
    return monitor.rows(), info


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``rig``."""
    ap = argparse.ArgumentParser(prog="rig", description=__doc__.split("\n\n")[0])
    ap.add_argument("rig", choices=["trms"], help="which rig")
    ap.add_argument("--scenario", default="pitch_disturbance",
                    help="scenario name from config/trms_scenarios.yaml")
    ap.add_argument("--duration", type=float, help="override the scenario's duration [s]")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    ap.add_argument("--mode", choices=["realtime", "lockstep"], default="realtime",
                    help="plant time mode (default realtime)")
    ap.add_argument("--params-file", help="plant parameters (default config/trms.yaml)")
    ap.add_argument("--controller-params", help="controller parameters (default "
                    "config/tsmc.yaml)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.add_argument("--csv", help="write the per-sample trajectory seen over DDS to this file")
    ap.add_argument("--log", help="write the nodes' output to this file (default: discard)")
    args = ap.parse_args(argv)
    try:
        scenario = pick(load_scenarios(default_config("trms_scenarios.yaml")), args.scenario,
                        args.duration)
        plant_file = Path(args.params_file or default_config("trms.yaml"))
        tsmc_file = Path(args.controller_params or default_config("tsmc.yaml"))
        setup = setup_run(load_ros_params(plant_file, "trms_node"),
                          load_ros_params(tsmc_file, "tsmc_node"), scenario, args.seed)
    except (ConfigError, ModelError) as err:
        sys.stderr.write(f"rig: {err}\n")
        sys.exit(2)
    log = open(args.log, "w", encoding="utf-8") if args.log else None  # noqa: SIM115
    try:
        sys.stderr.write(f"rig: {scenario.name} ({scenario.duration:g} s, {args.mode}), "
                         "plant and controller starting...\n")
        rows, info = run_graph(setup, args.mode, plant_file, tsmc_file, graph_env(), log)
    except KeyboardInterrupt:
        sys.stderr.write("rig: interrupted\n")
        sys.exit(130)
    finally:
        if log is not None:
            log.close()
    if len(rows) < 2:
        sys.stderr.write(f"rig: no closed-loop samples were seen over DDS ({info})\n")
        sys.exit(1)
    summary = {"scenario": scenario.name, "seed": args.seed, **info,
               **summarize(setup, rows)}
    if args.csv:
        np.savetxt(args.csv, rows, delimiter=",", header=",".join(COLUMNS), comments="")
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
    else:
        sys.stdout.write(format_summary(
            f"rig trms over DDS, scenario {scenario.name}, seed {args.seed}, {args.mode} "
            f"({info['wall_time']:.1f} s wall)", summary) + "\n")
    bad = {k: v for k, v in info["exit_codes"].items() if v not in (0, -2)}
    if bad:
        sys.stderr.write(f"rig: node exit codes {bad}\n")
        sys.exit(1)


if __name__ == "__main__":
    main()
