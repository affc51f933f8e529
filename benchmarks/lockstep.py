"""Lock-step over DDS: real-time factor of the closed loop, plant and controller as
separate processes, and composed in one process.

    python benchmarks/lockstep.py [--duration 20] [--json]

Real-time factor = rig time advanced per wall second over the run (from the
first to the last sample), measured by the plant itself (it is in the loop:
each sample waits for the controller's answer).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, emit

from rotor_compose.bringup.graph_run import graph_env, node_command


def _env(domain: int) -> dict[str, str]:
    env = graph_env()
    env["ROS_DOMAIN_ID"] = str(domain)
    env.setdefault("ROS_LOG_DIR", tempfile.mkdtemp())
    env["AMENT_PREFIX_PATH"] = env.get("AMENT_PREFIX_PATH", sys.prefix)
    return env


def _wall_of_plant(log: Path) -> float:
    """Wall time between the plant's start and its end, from its log lines."""
    start = end = None
    for line in log.read_text().splitlines():
        if "plant up" in line or "run finished" in line:
            stamp = float(line.split("[")[2].split("]")[0])
            if "plant up" in line:
                start = stamp
            else:
                end = stamp
    if start is None or end is None:
        raise RuntimeError(f"plant log {log} lacks its start or end")
    return end - start


def separate(duration: float, domain: int) -> float:
    """Wall seconds of ``duration`` rig seconds, two processes (the controller answers)."""
    env = _env(domain)
    cfg = ROOT / "config"
    with tempfile.TemporaryDirectory() as tmp:
        logs = [Path(tmp) / "plant.log", Path(tmp) / "ctrl.log"]
        ctrl = subprocess.Popen(node_command("rotor_control.tsmc.node", cfg / "tsmc.yaml",
                                             {"pitch_offset": 0.0}), env=env,
                                stdout=logs[1].open("w"), stderr=subprocess.STDOUT)
        plant = subprocess.Popen(node_command(
            "rotor_plant.trms.node", cfg / "trms.yaml",
            {"mode": "lockstep", "stop_after": duration, "initial.at_rest": False,
             "initial.rotors_at_hover": True}), env=env, stdout=logs[0].open("w"),
            stderr=subprocess.STDOUT)
        plant.wait(600)
        ctrl.terminate()
        ctrl.wait(30)
        return _wall_of_plant(logs[0])


def composed(duration: float, domain: int) -> float:
    """Wall seconds of ``duration`` rig seconds, both nodes in one process."""
    env = _env(domain)
    script = ROOT / "benchmarks" / "compose_lockstep.py"
    out = subprocess.run([sys.executable, str(script), str(duration)], env=env,
                         capture_output=True, text=True, timeout=600, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="rig seconds per run")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    domain = 150 + os.getpid() % 50
    t0 = time.perf_counter()
    wall = separate(args.duration, domain)
    rows = [{"figure": f"lock-step, plant and controller processes ({args.duration:g} s)",
             "value": f"{args.duration / wall:.1f}x", "goal": ">= 10x",
             "rtf": args.duration / wall}]
    wall_c = composed(args.duration, domain + 1)
    rows.append({"figure": "lock-step, both nodes composed in one process",
                 "value": f"{args.duration / wall_c:.1f}x", "rtf": args.duration / wall_c})
    rows.append({"figure": "benchmark wall time (s)", "value": f"{time.perf_counter() - t0:.1f}"})
    emit("lock-step over DDS (TRMS + TSMC)", rows, args.json)


if __name__ == "__main__":
    main()
