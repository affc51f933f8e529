"""``rotor_sim``: a closed-loop run in one process, without ROS.

    rotor_sim trms --scenario pitch_disturbance [--seed N] [--json] [--csv FILE]

Same plant core, controller core, sensors and sample times as the nodes; the
order of operations is the lock-step handshake's, so ``rig trms --lockstep``
gives the same trajectory for the same scenario and seed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence

import numpy as np

from rotor_plant.analysis import default_config
from rotor_plant.errors import ConfigError, ModelError
from rotor_plant.paramspec import load_ros_params
from rotor_plant.scenarios import load_scenarios, pick
from rotor_plant.trms_closed_loop import COLUMNS, run_closed_loop, setup_run, summarize


def format_summary(title: str, s: dict) -> str:
    """Human-readable summary of :func:`rotor_plant.metrics.regulation_summary`."""
    settle = "not settled" if s["settling_time"] is None else f"{s['settling_time']:.3f} s"
    lines = [title,
             f"  samples {s['samples']} over {s['duration']:.3f} s; settling time "
             f"(|error| <= {s['band']} rad after t = {s['event_time']} s): {settle}"]
    for key, label in (("peak_error", "peak |error|"), ("final_error", "final |error|"),
                       ("rms_error", "rms error")):
        lines.append(f"  {label:14s} " + ", ".join(f"{k} {v:.4f} rad"
                                                  for k, v in s[key].items()))
    lines.append("  control effort (rms) " + ", ".join(f"{v:.3f} V"
                                                     for v in s["control_effort_rms"]))
    lines.append(f"  saturated {100 * s['saturation_fraction']:.1f} % of samples")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``rotor_sim``."""
    ap = argparse.ArgumentParser(prog="rotor_sim", description=__doc__.split("\n\n")[0])
    ap.add_argument("rig", choices=["trms"], help="which rig")
    ap.add_argument("--scenario", default="pitch_disturbance",
                    help="scenario name from config/trms_scenarios.yaml")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    ap.add_argument("--duration", type=float, help="override the scenario's duration [s]")
    ap.add_argument("--params-file", help="plant parameters (default config/trms.yaml)")
    ap.add_argument("--controller-params", help="controller parameters "
                    "(default config/tsmc.yaml)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.add_argument("--csv", help="write the per-sample trajectory to this CSV file")
    args = ap.parse_args(argv)
    try:
        scenario = pick(load_scenarios(default_config("trms_scenarios.yaml")), args.scenario,
                        args.duration)
        setup = setup_run(
            load_ros_params(args.params_file or default_config("trms.yaml"), "trms_node"),
            load_ros_params(args.controller_params or default_config("tsmc.yaml"),
                            "tsmc_node"), scenario, args.seed)
        t0 = time.perf_counter()
        run = run_closed_loop(setup)
        wall = time.perf_counter() - t0
    except (ConfigError, ModelError) as err:
        sys.stderr.write(f"rotor_sim: {err}\n")
        sys.exit(2)
    summary = {"scenario": scenario.name, "seed": args.seed, **summarize(setup, run),
               "wall_time": wall}
    if args.csv:
        np.savetxt(args.csv, run, delimiter=",", header=",".join(COLUMNS), comments="")
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
    else:
        sys.stdout.write(format_summary(f"rotor_sim trms, scenario {scenario.name}, seed "
                                        f"{args.seed} ({wall:.2f} s wall)", summary) + "\n")


if __name__ == "__main__":
    main()
