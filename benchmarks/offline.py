"""Offline speed: real-time factor of rotor_sim's closed loops, and how cost grows.

    python benchmarks/offline.py [--json]

Real-time factor = simulated seconds per wall second, 1 kHz plant integration
(RK4), 500 Hz control, one process, no ROS, after a warm-up run (numba
compiles once per machine and caches; the compile time is reported apart).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import best_of, emit

from rotor_base.paramspec import load_ros_params
from rotor_base.resources import default_config
from rotor_base.scenarios import load_scenarios, pick
from rotor_compose.simulation.heli_loop import run_closed_loop as heli_run
from rotor_compose.simulation.heli_loop import setup_run as heli_setup
from rotor_compose.simulation.trms_loop import run_closed_loop, setup_run


def trms_setup(duration: float):
    sc = pick(load_scenarios(default_config("trms_scenarios.yaml")), "pitch_disturbance",
              duration)
    return setup_run(load_ros_params(default_config("trms.yaml"), "trms_node"),
                     load_ros_params(default_config("tsmc.yaml"), "tsmc_node"), sc, 0)


def heli(duration: float, adaptation: str):
    sc = pick(load_scenarios(default_config("heli3dof_scenarios.yaml")), "paper_comparison",
              duration)
    return heli_setup(load_ros_params(default_config("heli3dof.yaml"), "heli3dof_node"),
                      load_ros_params(default_config("mfc.yaml"), "mfc_node"),
                      load_ros_params(default_config("rls.yaml"), "rls_node"), sc, 0,
                      adaptation)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    t0 = time.perf_counter()
    run_closed_loop(trms_setup(1.0), "compiled")
    rows.append({"figure": "numba compile + first run, TRMS (s; cached afterwards)",
                 "value": f"{time.perf_counter() - t0:.2f}"})
    s60 = trms_setup(60.0)
    wall, _ = best_of(lambda: run_closed_loop(s60, "compiled"))
    rows.append({"figure": "TRMS + TSMC, compiled loop, real-time factor",
                 "value": f"{60.0 / wall:.0f}x", "goal": ">= 1000x", "rtf": 60.0 / wall})
    wall_ref, _ = best_of(lambda: run_closed_loop(s60, "reference"), 1)
    rows.append({"figure": "TRMS + TSMC, reference path (the nodes' objects)",
                 "value": f"{60.0 / wall_ref:.0f}x", "rtf": 60.0 / wall_ref})
    h = heli(60.0, "integral_disturbance")
    heli_run(heli(1.0, "integral_disturbance"), "compiled")        # compile / load the cache
    wall_h, _ = best_of(lambda: heli_run(h, "compiled"))
    rows.append({"figure": "helicopter + MFC + RLS (integral_disturbance), compiled loop",
                 "value": f"{60.0 / wall_h:.0f}x", "goal": ">= 1000x", "rtf": 60.0 / wall_h})
    wall_hr, _ = best_of(lambda: heli_run(h, "reference"), 1)
    rows.append({"figure": "helicopter, reference path (the nodes' objects)",
                 "value": f"{60.0 / wall_hr:.0f}x", "rtf": 60.0 / wall_hr})
    # Cost against simulated duration (linear: fixed per-sample work).
    durations = [15.0, 30.0, 60.0, 120.0]
    walls = [best_of(lambda d=d: run_closed_loop(trms_setup(d), "compiled"))[0]
             for d in durations]
    slope, icpt = np.polyfit(durations, walls, 1)
    resid = max(abs(w - (slope * d + icpt)) / w for d, w in zip(durations, walls, strict=True))
    rows.append({"figure": "TRMS compiled: wall vs simulated duration 15..120 s",
                 "value": f"{slope * 1e3:.3f} ms/s", "walls": walls,
                 "max_relative_residual": resid})
    rows.append({"figure": "  largest deviation from the straight line",
                 "value": f"{100 * resid:.1f} %"})
    hd = [15.0, 30.0, 60.0, 120.0]
    hw = [best_of(lambda d=d: heli_run(heli(d, "integral"), "compiled"))[0] for d in hd]
    hs, hi = np.polyfit(hd, hw, 1)
    hres = max(abs(w - (hs * d + hi)) / w for d, w in zip(hd, hw, strict=True))
    rows.append({"figure": "helicopter compiled: wall vs simulated duration 15..120 s",
                 "value": f"{hs * 1e3:.3f} ms/s", "walls": hw, "max_relative_residual": hres})
    rows.append({"figure": "  largest deviation from the straight line",
                 "value": f"{100 * hres:.1f} %"})
    emit("offline speed (rotor_sim cores, one process)", rows, args.json)


if __name__ == "__main__":
    main()
