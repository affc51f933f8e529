"""The TSMC loop through the example UDP driver beside the emulator: settling per scenario.

    python benchmarks/udp_driver.py [--scenarios pitch_disturbance yaw_disturbance]
                                    [--seeds 0] [--json]

Each scenario runs in real time over DDS twice with tsmc_node unchanged: once on
``trms_node`` (the emulator), once on ``trms_udp_driver`` talking to
``trms_udp_firmware`` (the same emulated rig, the same scenario overrides and
seed, behind a UDP socket). The figures are rig's (``settling_time`` of
docs/figures.md, from the samples seen over DDS); the goal (issue 12) is the
driver's settling within 10 % of the emulator's. Also printed: the driver's
link counters from its last diagnostics.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from common import ROOT, emit
from lockstep import _env

from rotor_compose.bringup.cli import trms_graph
from rotor_compose.bringup.graph_run import NodeProc, ros_value, run_graph
from rotor_compose.bringup.udp_pair import bound_port

CFG = ROOT / "config"


def _args(scenario: str, seed: int) -> argparse.Namespace:
    return argparse.Namespace(scenario=scenario, duration=None, seed=seed, params_file=None,
                              controller_params=None)


def run(scenario: str, seed: int, udp: bool, env: dict[str, str]) -> dict[str, Any]:
    """One real-time run: rig's summary and exit codes."""
    graph, summarize, _ = trms_graph(_args(scenario, seed))
    firmware = None
    if udp:
        overrides = {**graph.plant.overrides}           # the scenario's and the seed
        port_file = Path(tempfile.mkdtemp(prefix="udp_bench_")) / "port"
        cmd = [sys.executable, "-m", "rotor_plant.trms.udp.firmware", "--port", "0",
               "--port-file", str(port_file), "--params-file", str(CFG / "trms.yaml")]
        for name, value in overrides.items():
            cmd += ["-p", f"{name}:={ros_value(value)}"]
        firmware = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.STDOUT)
        port = bound_port(port_file, firmware, 120.0)
        graph.plant = NodeProc("rotor_plant.trms.udp.driver_node", CFG / "trms_udp.yaml",
                               {"port": port})
    try:
        rows, info = run_graph(graph, "realtime", env)
    finally:
        if firmware is not None:
            firmware.send_signal(2)
            firmware.wait(10)
    return {**summarize(rows), **info,
            "firmware_exit": None if firmware is None else firmware.returncode}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=["pitch_disturbance", "yaw_disturbance"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    env = _env(170 + os.getpid() % 30)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    rows = []
    for scenario in args.scenarios:
        for seed in args.seeds:
            emu = run(scenario, seed, False, env)
            udp = run(scenario, seed, True, env)
            se, su = emu["settling_time"], udp["settling_time"]
            ratio = (su / se - 1.0) if se and su is not None else None
            rows.append({"figure": f"{scenario} seed {seed}: settling emulator / UDP driver (s)",
                         "value": f"{_f(se)} / {_f(su)}",
                         "goal": "UDP within 10 % of the emulator",
                         "emulator": se, "udp": su, "difference": ratio})
            rows.append({"figure": f"{scenario} seed {seed}: difference",
                         "value": "-" if ratio is None else f"{100 * ratio:+.2f} %"})
            late = [name for name, r in (("emulator", emu), ("UDP", udp)) if r["timed_out"]]
            rows.append({"figure": f"{scenario} seed {seed}: samples emulator / UDP",
                         "value": f"{emu['samples']} / {udp['samples']}"
                                  + (f" (timed out: {', '.join(late)})" if late else "")})
            rows.append({"figure": f"{scenario} seed {seed}: exit codes (UDP run)",
                         "value": " ".join(f"{k}={v}" for k, v in {
                             **udp["exit_codes"], "firmware": udp["firmware_exit"]}.items())})
    emit("TSMC loop through the UDP example driver vs the emulator (real time, DDS)", rows,
         args.json)


def _f(x: float | None) -> str:
    return "not settled" if x is None else f"{x:.3f}"


if __name__ == "__main__":
    main()
