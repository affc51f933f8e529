"""Command chatter and tracking of every state-estimation candidate, with and without faults.

    python benchmarks/chatter.py [--json] [--quick] [--seed N] [--seeds N] [--rig RIG]
    python benchmarks/chatter.py --transient [--seeds N] [--set NAME=VALUE ...] [--only-set]

For each rig and each estimator candidate (docs/chatter.md), offline
(``rotor_sim``'s cores, no DDS): the chatter figure of
:func:`rotor_base.metrics.chatter_summary` (mean |dV| per sample, RMS above
25 Hz, per motor) and the tracking figures, on

- TRMS: ``pitch_disturbance`` and ``yaw_disturbance`` (holding phases: before
  the knock and once settled), and ``pitch_disturbance`` with sensor faults
  (an encoder glitch, a tachometer noise burst, a sensor delay, all in the
  holding phase after the knock);
- helicopter: ``paper_comparison`` with the integral identifier (the whole
  run, and the holding phases 10-15, 30-37, 60-67, 80-89 s of issue 16), the
  same with sensor faults, ``nominal`` with the integral identifier, and
  the identifier comparison table (none, differential, integral,
  integral_disturbance) re-run with each estimator,
  with the ordering of the four schemes by elevation and by travel RMS.

``--quick`` runs only the default and the paper configurations; ``--rig``
only one rig's candidates; ``--seeds N`` adds, per TRMS candidate, the mean
settling and the largest mean |dV| over seeds ``seed .. seed + N - 1``.

``--transient`` prints issue 27's table instead: for the paper's, the previous
and the default TRMS configuration (and any ``--set NAME=VALUE`` candidate), on
``pitch_disturbance``, ``yaw_disturbance``, ``from_rest`` and ``start_offset``
over seeds 0-7, the whole-run chatter per motor (mean, p99, max |dV|, share
of steps above 0.5 V), settling and peak error.
"""

from __future__ import annotations

import argparse
from typing import Any

from common import emit

from rotor_base.metrics import chatter_summary
from rotor_base.paramspec import load_ros_params
from rotor_base.resources import default_config
from rotor_base.scenarios import load_scenarios, pick
from rotor_compose.simulation import heli_loop, trms_loop

# Issue 27: the command while the beam recovers. Each candidate's overrides are on
# config/tsmc.yaml (all new knobs explicit, so "before" stays what it was).
BEFORE_27 = {"estimator.yaw_alpha": 120.0, "command.lowpass_hz": 0.0,
             "command.rate_limit": 0.0}
# Issue 16's candidates: on config/tsmc.yaml as it was then (BEFORE_27).
TRMS_CANDIDATES: dict[str, tuple[str, dict[str, Any]]] = {
    "paper (differentiator 100 rad/s)": ("tsmc_paper.yaml", {}),
    "default (diff 60/150 + tacho 25 Hz + layer 0.02 + command 7 Hz, 150 V/s)": (
        "tsmc.yaml", {}),
    "issue 16 default (diff 60/120 + tacho 25 Hz + layer 0.02)": ("tsmc.yaml", BEFORE_27),
    "diff 100 + tacho 10 Hz + layer 0.02 (before)": ("tsmc.yaml", {**BEFORE_27,
        "differentiator_alpha": 100.0, "estimator.yaw_alpha": 0.0,
        "estimator.tacho_cutoff": 10.0}),
    "diff 100 + tacho 25 Hz + layer 0.02": ("tsmc.yaml", {**BEFORE_27,
        "differentiator_alpha": 100.0, "estimator.yaw_alpha": 0.0}),
    "diff 60/120 + tacho 25 Hz, no layer": ("tsmc.yaml", {**BEFORE_27,
                                                         "gains.boundary_layer": 0.0}),
    "diff 60/120 + layer 0.02 only": ("tsmc.yaml", {**BEFORE_27,
                                                          "estimator.tacho_cutoff": 0.0}),
    "levant L=50 + tacho 10 Hz + layer 0.02": ("tsmc.yaml", {
        **BEFORE_27, "estimator.kind": "levant", "estimator.tacho_cutoff": 10.0}),
    "kalman + layer 0.001": ("tsmc.yaml", {**BEFORE_27, "estimator.kind": "kalman",
                                           "gains.boundary_layer": 0.001}),
    "kalman, no layer": ("tsmc.yaml", {**BEFORE_27, "estimator.kind": "kalman",
                                       "gains.boundary_layer": 0.0}),
}
HELI_CANDIDATES: dict[str, tuple[str, dict[str, Any]]] = {
    "paper (differentiator 1000 rad/s)": ("mfc_paper.yaml", {}),
    "default (levant L=2,20,2)": ("mfc.yaml", {}),
    "levant L=5,50,5": ("mfc.yaml", {"estimator.levant_lipschitz": [5.0, 50.0, 5.0]}),
    "kalman": ("mfc.yaml", {"estimator.kind": "kalman"}),
    "differentiator 20 rad/s": ("mfc_paper.yaml", {"differentiator_alpha": 20.0}),
    "differentiator 10 rad/s": ("mfc_paper.yaml", {"differentiator_alpha": 10.0}),
}
QUICK = ("paper", "default")
TRANSIENT_CANDIDATES: dict[str, tuple[str, dict[str, Any]]] = {
    "paper (differentiator 100 rad/s)": ("tsmc_paper.yaml", {}),
    "before (issue 16's default)": ("tsmc.yaml", BEFORE_27),
    "rate limit 150 V/s alone": ("tsmc.yaml", {**BEFORE_27, "command.rate_limit": 150.0}),
    "low-pass 10 Hz alone": ("tsmc.yaml", {**BEFORE_27, "command.lowpass_hz": 10.0}),
    "low-pass 7 Hz alone": ("tsmc.yaml", {**BEFORE_27, "command.lowpass_hz": 7.0}),
    "layer 0.03, no shaping": ("tsmc.yaml", {**BEFORE_27, "gains.boundary_layer": 0.03}),
    "diff 30/60, no shaping": ("tsmc.yaml", {**BEFORE_27, "differentiator_alpha": 30.0,
                                            "estimator.yaw_alpha": 60.0}),
    "low-pass 7 Hz + yaw filter 150 rad/s": ("tsmc.yaml", {"command.rate_limit": 0.0}),
    "kalman + layer 0.001, no shaping": ("tsmc.yaml", {**BEFORE_27, "estimator.kind": "kalman",
                                                       "gains.boundary_layer": 0.001}),
    "default": ("tsmc.yaml", {}),
}
TRANSIENT_SCENARIOS = ("pitch_disturbance", "yaw_disturbance", "from_rest", "start_offset")
TRANSIENT_GOAL = "p99 <= 0.3 V, <= 0.5 % > 0.5 V, knock settling <= 3.3 s, peak <= 1.1 x before"
TRMS_FAULTS = {"faults.encoder_glitch": [7.0, 7.2, 0, 0.01],
               "faults.tacho_noise": [8.0, 9.0, 5.0],
               "faults.sensor_delay": [10.0, 11.0, 0.01]}
HELI_FAULTS = {"faults.encoder_glitch": [40.0, 40.2, 0, 0.01],
               "faults.sensor_delay": [70.0, 72.0, 0.01]}
HELI_HOLDING = [(10.0, 15.0), (30.0, 37.0), (60.0, 67.0), (80.0, 89.0)]


def _fmt(d: dict[str, float | None]) -> str:
    return "/".join("-" if v is None else f"{v:.4f}" for v in d.values())


def trms_run(controller: str, overrides: dict[str, Any], scenario: str,
             plant: dict[str, Any], seed: int) -> dict[str, Any]:
    sc = pick(load_scenarios(default_config("trms_scenarios.yaml")), scenario, None)
    setup = trms_loop.setup_run(
        {**load_ros_params(default_config("trms.yaml"), "trms_node"), **plant},
        {**load_ros_params(default_config(controller), "tsmc_node"), **overrides}, sc, seed)
    return trms_loop.summarize(setup, trms_loop.run_closed_loop(setup))


def heli_run(controller: str, overrides: dict[str, Any], adaptation: str,
             plant: dict[str, Any], seed: int, scenario: str = "paper_comparison"
             ) -> dict[str, Any]:
    sc = pick(load_scenarios(default_config("heli3dof_scenarios.yaml")), scenario, None)
    setup = heli_loop.setup_run(
        {**load_ros_params(default_config("heli3dof.yaml"), "heli3dof_node"), **plant},
        {**load_ros_params(default_config(controller), "mfc_node"), **overrides},
        load_ros_params(default_config("rls.yaml"), "rls_node"), sc, seed, adaptation)
    run = heli_loop.run_closed_loop(setup)
    s = heli_loop.summarize(setup, run)
    col = heli_loop.COLUMNS
    v = run[:, [col.index("voltage_front"), col.index("voltage_back")]]
    s["chatter_holding"] = chatter_summary(run[:, 0], v, ("front", "back"), HELI_HOLDING)
    return s


def trms_seeds(name: str, cfg: str, over: dict[str, Any], seeds: range) -> dict[str, Any]:
    """Mean settling [s] and the largest mean |dV| [V] over ``seeds``, per scenario."""
    fig: dict[str, Any] = {}
    for scenario, label in (("pitch_disturbance", "pitch"), ("yaw_disturbance", "yaw")):
        runs = [trms_run(cfg, over, scenario, {}, s) for s in seeds]
        settle = [r["settling_time"] for r in runs]
        fig[label] = {"settling_mean": None if None in settle else sum(settle) / len(settle),
                      "mean_abs_dv_max": max(max(r["chatter"]["mean_abs_dv"].values())
                                             for r in runs)}
    def settle_text(v: float | None) -> str:
        return "-" if v is None else f"{v:.4f}"

    text = "; ".join(f"{k} settle {settle_text(v['settling_mean'])} s, dV max "
                     f"{v['mean_abs_dv_max']:.4f} V" for k, v in fig.items())
    return {"figure": f"trms seeds {seeds.start}-{seeds.stop - 1} {name}", "value": text,
            "rig": "trms", "candidate": name, "scenario": "seeds", "seeds": list(seeds), **fig}


def transient_rows(name: str, cfg: str, over: dict[str, Any], seeds: range
                   ) -> list[dict[str, Any]]:
    """Issue 27's table for one candidate: per scenario of :data:`TRANSIENT_SCENARIOS`
    and motor, the whole-run chatter over ``seeds`` (mean |dV|: mean over the seeds;
    p99, max |dV| and the share of steps above 0.5 V: the worst seed), the settling
    (mean and worst) and the peak error per output (worst), and the holding-phase
    mean |dV| (worst seed)."""
    rows = []
    for scenario in TRANSIENT_SCENARIOS:
        runs = [trms_run(cfg, over, scenario, {}, s) for s in seeds]
        motors: dict[str, dict[str, float]] = {}
        for m in ("main", "tail"):
            whole = [r["chatter"]["whole_run"] for r in runs]
            motors[m] = {
                "mean_abs_dv": sum(w["mean_abs_dv"][m] for w in whole) / len(whole),
                "p99_abs_dv": max(w["p99_abs_dv"][m] for w in whole),
                "max_abs_dv": max(w["max_abs_dv"][m] for w in whole),
                "large_step_fraction": max(w["large_step_fraction"][m] for w in whole),
                "holding_mean_abs_dv": max(r["chatter"]["mean_abs_dv"][m] or 0.0
                                           for r in runs)}
        settle = [r["settling_time"] for r in runs]
        known = [x for x in settle if x is not None]
        peak = {o: max(r["peak_error"][o] for r in runs) for o in ("pitch", "yaw")}
        fig = {"settling_mean": sum(known) / len(known) if known else None,
               "settling_max": None if None in settle else max(known),
               "not_settled": settle.count(None), "peak_error": peak}
        text = "; ".join(f"{m} {v['mean_abs_dv']:.3f}/{v['p99_abs_dv']:.2f}/"
                         f"{v['max_abs_dv']:.2f} V {100 * v['large_step_fraction']:.1f} % "
                         f"hold {v['holding_mean_abs_dv']:.3f}" for m, v in motors.items())
        smax = fig["settling_max"]
        text += (f"; settle {fig['settling_mean'] or float('nan'):.3f}/"
                 f"{'-' if smax is None else f'{smax:.3f}'} s"
                 + (f" ({fig['not_settled']} not settled)" if fig["not_settled"] else "")
                 + f"; peak {peak['pitch']:.3f}/{peak['yaw']:.3f} rad")
        rows.append({"figure": f"trms {scenario:17s} {name}", "value": text, "rig": "trms",
                     "candidate": name, "scenario": scenario, "seeds": list(seeds),
                     "motors": motors, **fig})
    return rows


def _value(text: str) -> Any:
    try:
        return float(text)
    except ValueError:
        return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="default and paper configs only")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=0, metavar="N",
                    help="TRMS: also the mean settling and largest mean |dV| over N seeds")
    ap.add_argument("--rig", choices=("trms", "heli3dof"), default=None,
                    help="only this rig's candidates (default: both)")
    ap.add_argument("--transient", action="store_true",
                    help="issue 27's table instead: whole-run chatter, settling and peak "
                    "error on the four TRMS scenarios over --seeds (default 8) seeds")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="with --transient: also a candidate config/tsmc.yaml with these "
                    "overrides (repeatable)")
    ap.add_argument("--only-set", action="store_true",
                    help="with --transient: only the --set candidate")
    args = ap.parse_args()
    rows: list[dict[str, Any]] = []
    if args.transient:
        seeds = range(args.seed, args.seed + (args.seeds or 8))
        cands = {} if args.only_set else dict(TRANSIENT_CANDIDATES)
        if args.set:
            over = {k: _value(v) for k, v in (a.split("=", 1) for a in args.set)}
            cands[" ".join(args.set)] = ("tsmc.yaml", over)
        for name, (cfg, over) in cands.items():
            rows += transient_rows(name, cfg, over, seeds)
        emit(f"chatter in transients, seeds {seeds.start}-{seeds.stop - 1} (per motor: "
             "whole-run mean/p99/max |dV| [V], share of steps > 0.5 V, holding mean |dV|; "
             f"settling mean/worst; peak error pitch/yaw; goal {TRANSIENT_GOAL})", rows,
             args.json)
        return

    def keep(name: str) -> bool:
        return not args.quick or name.startswith(QUICK)

    for name, (cfg, over) in TRMS_CANDIDATES.items():
        if not keep(name) or args.rig == "heli3dof":
            continue
        for scenario, plant, label in (("pitch_disturbance", {}, "pitch"),
                                       ("yaw_disturbance", {}, "yaw"),
                                       ("pitch_disturbance", TRMS_FAULTS, "pitch+faults")):
            s = trms_run(cfg, over, scenario, plant, args.seed)
            c = s["chatter"]
            settle = "-" if s["settling_time"] is None else f"{s['settling_time']:.3f}"
            rows.append({"figure": f"trms {label:12s} {name}",
                         "value": f"dV {_fmt(c['mean_abs_dv'])} V, hf {_fmt(c['hf_rms'])} V, "
                                  f"settle {settle} s, peak {_fmt(s['peak_error'])} rad",
                         "rig": "trms", "candidate": name, "scenario": label,
                         "mean_abs_dv": c["mean_abs_dv"], "hf_rms": c["hf_rms"],
                         "settling_time": s["settling_time"], "peak_error": s["peak_error"],
                         "goal": "dV <= 0.05, settle <= 3.14 (pitch) / 3.11 (yaw)"})
        if args.seeds > 0:
            rows.append(trms_seeds(name, cfg, over, range(args.seed, args.seed + args.seeds)))
    for name, (cfg, over) in HELI_CANDIDATES.items():
        if not keep(name) or args.rig == "trms":
            continue
        for plant, label in (({}, "integral"), (HELI_FAULTS, "integral+faults")):
            s = heli_run(cfg, over, "integral", plant, args.seed)
            c, h = s["chatter"], s["chatter_holding"]
            rows.append({"figure": f"heli {label:15s} {name}",
                         "value": f"dV hold {_fmt(h['mean_abs_dv'])} whole "
                                  f"{_fmt(c['mean_abs_dv'])} V, hf {_fmt(c['hf_rms'])} V, "
                                  f"rms {_fmt(s['rms_error'])} rad",
                         "rig": "heli3dof", "candidate": name, "scenario": label,
                         "mean_abs_dv_holding": h["mean_abs_dv"],
                         "mean_abs_dv": c["mean_abs_dv"], "hf_rms": c["hf_rms"],
                         "rms_error": s["rms_error"],
                         "goal": "dV <= 0.05, rms <= 0.0153/0.0334"})
        nominal = heli_run(cfg, over, "integral", {}, args.seed, "nominal")
        rows.append({"figure": f"heli {'nominal':15s} {name}",
                     "value": f"dV whole {_fmt(nominal['chatter']['mean_abs_dv'])} V, rms "
                              f"{_fmt(nominal['rms_error'])} rad",
                     "rig": "heli3dof", "candidate": name, "scenario": "nominal",
                     "mean_abs_dv": nominal["chatter"]["mean_abs_dv"],
                     "rms_error": nominal["rms_error"]})
        rms = {a: heli_run(cfg, over, a, {}, args.seed)["rms_error"]
               for a in heli_loop.ADAPTATIONS}
        order = {axis: " < ".join(sorted(rms, key=lambda a: rms[a][axis]))
                 for axis in ("elevation", "travel")}
        rows.append({"figure": f"heli compare {name}",
                     "value": "; ".join(f"{a} {rms[a]['elevation']:.4f}/{rms[a]['travel']:.4f}"
                                        for a in rms)
                     + f"; order elevation {order['elevation']}, travel {order['travel']}",
                     "rig": "heli3dof", "candidate": name, "scenario": "compare",
                     "rms_error": rms, "ordering": order})
    emit("chatter (mean |dV| per sample main/tail or front/back; rms above 25 Hz; "
         "tracking)", rows, args.json)


if __name__ == "__main__":
    main()
