"""Monte Carlo throughput: N runs of the TRMS closed loop, and how cost grows with N.

    python benchmarks/montecarlo.py [--runs 1000] [--duration 30] [--json]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from common import emit

from rotor_base.paramspec import load_ros_params
from rotor_base.resources import default_config
from rotor_base.scenarios import load_scenarios, pick
from rotor_compose.simulation import montecarlo as mc


def specs(n: int, duration: float) -> list[mc.RunSpec]:
    sc = pick(load_scenarios(default_config("trms_scenarios.yaml")), "pitch_disturbance",
              duration)
    return mc.make_specs(n, 0, load_ros_params(default_config("trms.yaml"), "trms_node"),
                         load_ros_params(default_config("tsmc.yaml"), "tsmc_node"), sc,
                         mc.load_distributions(default_config("trms_montecarlo.yaml")))


def timed(n: int, duration: float, jobs: int, dask: bool = False) -> float:
    s = specs(n, duration)
    quiet = mc.progress_bar(n, "", enabled=False)
    t0 = time.perf_counter()
    if dask:
        mc.run_dask(s, None, jobs, quiet)
    else:
        mc.run_local(s, jobs, quiet)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    jobs = os.cpu_count() or 1
    timed(4, 1.0, 1)                                   # warm the compiled kernels' cache
    wall = timed(args.runs, args.duration, jobs)
    rows = [{"figure": f"{args.runs} runs x {args.duration:g} s, {jobs} processes (wall s)",
             "value": f"{wall:.1f}", "goal": "<= 60 s for 1000 x 30 s", "wall": wall},
            {"figure": "  aggregate real-time factor",
             "value": f"{args.runs * args.duration / wall:.0f}x"}]
    counts = [100, 200, 400]
    walls = [timed(n, args.duration, jobs) for n in counts]
    slope, icpt = np.polyfit(counts, walls, 1)
    rows.append({"figure": "wall vs number of runs (100, 200, 400)",
                 "value": f"{1e3 * slope:.1f} ms/run", "walls": walls, "intercept": icpt})
    rows.append({"figure": "  fixed cost (pool start-up), from the fit (s)",
                 "value": f"{icpt:.2f}"})
    wd = timed(200, args.duration, jobs, dask=True)
    rows.append({"figure": f"200 runs on a local Dask cluster ({jobs} workers) (wall s)",
                 "value": f"{wd:.1f}", "dask_wall": wd, "local_wall": walls[1]})
    emit("Monte Carlo (rotor_sim trms --runs)", rows, args.json)


if __name__ == "__main__":
    main()
