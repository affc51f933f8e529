"""``rig trms --scorecard``: every controller through the rig's standard scenarios over
stated seeds, in lock-step over DDS, in one table an instructor can grade with.

    rig trms --scorecard --controller examples.trms_lqr:TrmsLqr --seeds 0,1 --out grades/

Each row is one controller on one scenario and seed. Our TSMC (``config/tsmc.yaml``, the
engineered estimation) and the paper's TSMC (``config/tsmc_paper.yaml``) come first, as
references. Every run goes through the same door, ``rig trms --controller``
(:mod:`rotor_compose.rig_user`): the same plant file, seed, scenario (start, disturbance
and duration), and figures computed from the contract's topics alone. Lock-step makes it
deterministic: the same command prints the same table to the digit. ``--out`` holds the
table (``scorecard.txt``, ``.json``, ``.csv``), one bag per run (``bags/``) and an overlay
plot of the angles (``overlay.png``).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from rotor_base.errors import ConfigError
from rotor_base.resources import default_config
from rotor_compose.graph_run import graph_env, recorder_proc, run_graph
from rotor_compose.rig_user import commands_taken, misbehaviour, user_trms_graph
from rotor_compose.sim import scenario_for

#: The rig's standard scenarios (config/trms_scenarios.yaml), in the table's order.
SCENARIOS = ("pitch_disturbance", "yaw_disturbance", "start_offset", "from_rest")
#: The reference rows: our controllers, as command lines through the same door.
REFERENCES = (
    ("tsmc", f"{sys.executable} -m rotor_control.tsmc.node --ros-args --params-file "
             f"{default_config('tsmc.yaml')}"),
    ("tsmc_paper", f"{sys.executable} -m rotor_control.tsmc.node --ros-args --params-file "
                   f"{default_config('tsmc_paper.yaml')}"),
)
#: The table's columns: (key, heading, format).
COLUMNS = (("settling_time", "settle[s]", "{:.3f}"), ("rms_pitch", "rms_p", "{:.4f}"),
           ("rms_yaw", "rms_y", "{:.4f}"), ("peak_pitch", "peak_p", "{:.4f}"),
           ("peak_yaw", "peak_y", "{:.4f}"), ("effort_main", "eff_m[V]", "{:.3f}"),
           ("effort_tail", "eff_t[V]", "{:.3f}"), ("chatter_main", "hf_m[V]", "{:.4f}"),
           ("chatter_tail", "hf_t[V]", "{:.4f}"),
           ("dv_mean_main", "dV_m[V]", "{:.4f}"), ("dv_mean_tail", "dV_t[V]", "{:.4f}"),
           ("dv_p99_main", "p99_m[V]", "{:.3f}"), ("dv_p99_tail", "p99_t[V]", "{:.3f}"),
           ("dv_max_main", "max_m[V]", "{:.3f}"), ("dv_max_tail", "max_t[V]", "{:.3f}"),
           ("big_steps_main", "big_m[%]", "{:.2f}"), ("big_steps_tail", "big_t[%]", "{:.2f}"),
           ("saturated", "sat[%]", "{:.1f}"),
           ("clamped", "clamped", "{:d}"), ("rejected", "rejected", "{:d}"),
           ("watchdog_trips", "watchdog", "{:d}"), ("unanswered", "unanswered", "{:d}"))


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0,1,2`` as seeds.

    Raises
    ------
    ConfigError
        Not comma-separated whole numbers, or none.
    """
    try:
        seeds = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError as err:
        raise ConfigError(f"--seeds '{text}': expected comma-separated whole numbers "
                          "(0,1,2)") from err
    if not seeds:
        raise ConfigError(f"--seeds '{text}': no seed given")
    return seeds


def figures(s: dict[str, Any], info: dict[str, Any]) -> dict[str, Any]:
    """One table row's figures from a run's summary and run info."""
    c = info.get("plant_counters", {})
    answered = commands_taken(c)
    chatter = (s.get("chatter") or {}).get("hf_rms") or {"main": None, "tail": None}
    run = (s.get("chatter") or {}).get("whole_run") or {}
    return {"settling_time": s["settling_time"],
            "rms_pitch": s["rms_error"]["pitch"], "rms_yaw": s["rms_error"]["yaw"],
            "peak_pitch": s["peak_error"]["pitch"], "peak_yaw": s["peak_error"]["yaw"],
            "effort_main": s["control_effort_rms"][0],
            "effort_tail": s["control_effort_rms"][1],
            "chatter_main": chatter["main"], "chatter_tail": chatter["tail"],
            **_whole_run_chatter(run),
            "saturated": 100.0 * s["saturation_fraction"],
            "clamped": c.get("clamped", 0),
            "rejected": c.get("rejected_length", 0) + c.get("rejected_nonfinite", 0),
            "watchdog_trips": c.get("watchdog_trips", 0),
            "unanswered": max(0, c.get("samples", 0) - answered)}


#: The whole run's chatter columns (docs/chatter.md, issue 27): key prefix, the figure of
#: :func:`rotor_base.metrics.chatter_summary` and its scale (the share is printed in %).
WHOLE_RUN_CHATTER = (("dv_mean", "mean_abs_dv", 1.0), ("dv_p99", "p99_abs_dv", 1.0),
                     ("dv_max", "max_abs_dv", 1.0), ("big_steps", "large_step_fraction", 100.0))


def _whole_run_chatter(run: dict[str, Any]) -> dict[str, float | None]:
    """The whole run's chatter per motor, transients included, as the table's columns."""
    out: dict[str, float | None] = {}
    for prefix, key, scale in WHOLE_RUN_CHATTER:
        for motor in ("main", "tail"):
            value = (run.get(key) or {}).get(motor)
            out[f"{prefix}_{motor}"] = None if value is None else scale * value
    return out


def _cell(value: Any, fmt: str) -> str:
    return "-" if value is None or (isinstance(value, float) and np.isnan(value)) \
        else fmt.format(value)


def format_table(card: dict[str, Any]) -> str:
    """The scorecard as text: what makes it fair, then one line per run."""
    head = card["fair"]
    lines = [f"scorecard trms: {len(card['rows'])} runs in lock-step over DDS, every row on "
             f"plant file {head['plant_file']} (sha256 {head['plant_sha256'][:16]}), seeds "
             f"{head['seeds']}, scenarios {', '.join(head['scenarios'])} (start and "
             "disturbance theirs, "
             + (f"every run {head['duration']:g} s" if head["duration"] else "duration theirs")
             + f"), rotor_rig {head['version']}",
             "  figures from the contract's topics alone (docs/figures.md); settle: '-' never "
             "settled within the run; hf: rms above 25 Hz while holding; dV, p99, max: the "
             "command's steps |V(k) - V(k-1)| over the whole run, mean per sample, 99th "
             "percentile, largest; big: share of steps above 0.5 V"]
    names = [r["controller"] for r in card["rows"]]
    width = max(10, *(len(n) for n in names))
    cols = [(k, h, f, max(8, len(h))) for k, h, f in COLUMNS]
    lines.append(f"{'controller':{width}s} {'scenario':17s} seed " +
                 " ".join(f"{h:>{w}s}" for _, h, _, w in cols))
    for r in card["rows"]:
        lines.append(f"{r['controller']:{width}s} {r['scenario']:17s} {r['seed']:4d} " +
                     " ".join(f"{_cell(r[k], f):>{w}s}" for k, _, f, w in cols))
        lines.extend(f"{'':{width}s}   {fault}" for fault in r["faults"])
    return "\n".join(lines)


def _overlay(card: dict[str, Any], runs: dict[tuple[str, str], np.ndarray],
             path: Path) -> None:
    """Pitch and yaw from hover against time, every controller over each other, first
    seed, one row of plots per scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = card["fair"]["scenarios"]
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(11, 2.6 * len(scenarios)),
                             squeeze=False, sharex="row")
    for i, sc in enumerate(scenarios):
        for name in dict.fromkeys(r["controller"] for r in card["rows"]):
            rows = runs.get((name, sc))
            if rows is None or not len(rows):
                continue
            offsets = card["offsets"][sc]
            for j in range(2):
                axes[i, j].plot(rows[:, 0], rows[:, 1 + j] + offsets[j], lw=0.8, label=name)
        for j, axis in enumerate(("pitch", "yaw")):
            axes[i, j].set_title(f"{sc}: {axis} from hover [rad]", fontsize=9)
            axes[i, j].axhline(0.0, color="k", lw=0.4)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


#: A run shorter than its event time plus this is likely too short to show settling [s]
#: (TSMC settles 3.1-3.5 s after its event).
SETTLE_ROOM_S = 3.0


def run_scorecard(args: argparse.Namespace, controllers: list[str]) -> dict[str, Any]:
    """Run every controller (references first) over the scenarios and seeds; write
    ``args.out``; return the scorecard (``rows``, ``fair``, ``offsets``).

    Raises
    ------
    ConfigError
        A bad seed list, scenario or controller, or an --out that is a file.
    """
    seeds = parse_seeds(args.seeds)
    scenarios = tuple(v for v in (args.scenarios or ",".join(SCENARIOS)).split(",") if v)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out '{out}' is a file; expected a folder")
    plant_file = Path(args.params_file or default_config("trms.yaml"))
    for sc in scenarios:
        scenario = scenario_for("trms", sc, args.duration)
        if scenario.duration < scenario.event_time + SETTLE_ROOM_S:
            sys.stderr.write(f"scorecard: {sc} ends {scenario.duration:g} s in, "
                             f"{scenario.duration - scenario.event_time:g} s after its "
                             f"event: likely too short to settle (settling: '-'); give "
                             f"--duration {scenario.event_time + SETTLE_ROOM_S + 3:g} or "
                             "more\n")
    entries = [*REFERENCES, *((spec, spec) for spec in controllers)]
    # Every graph first, so that a bad scenario or controller stops before any run.
    plans = []
    for label, spec in entries:
        for sc in scenarios:
            for seed in seeds:
                ns = argparse.Namespace(scenario=sc, seed=seed, duration=args.duration,
                                        params_file=str(plant_file), controller=spec,
                                        controller_params=None)
                plans.append((label, sc, seed, user_trms_graph(ns)))
    (out / "bags").mkdir(parents=True, exist_ok=True)
    card: dict[str, Any] = {
        "fair": {"plant_file": str(plant_file),
                 "plant_sha256": hashlib.sha256(plant_file.read_bytes()).hexdigest(),
                 "seeds": list(seeds), "scenarios": list(scenarios),
                 "duration": args.duration, "version": _version(),
                 "controllers": dict(entries)},
        "rows": [], "offsets": {}}
    runs: dict[tuple[str, str], np.ndarray] = {}
    for k, (label, sc, seed, (graph, summarize, _)) in enumerate(plans, 1):
        sys.stderr.write(f"scorecard: run {k}/{len(plans)}: {label}, {sc}, seed {seed}\n")
        bag = out / "bags" / f"{_safe(label)}_{sc}_{seed}.mcap"
        graph.recorder = recorder_proc(str(bag), True, {**graph.run, "mode": "lockstep"})
        rows, info = run_graph(graph, "lockstep", graph_env())
        told = graph.others[0].overrides
        card["offsets"][sc] = [float(told["pitch_offset"]), float(told["yaw_offset"])]
        if len(rows) < 2:
            raise ConfigError(f"{label} on {sc}, seed {seed}: no closed-loop samples "
                              f"(the plant waited for {info['plant_waiting_for'] or '?'})")
        s = summarize(rows)
        if seed == seeds[0]:
            runs[(label, sc)] = rows
        card["rows"].append({"controller": label, "scenario": sc, "seed": seed,
                             **figures(s, info), "faults": misbehaviour(info),
                             "bag": str(bag)})
    (out / "scorecard.txt").write_text(format_table(card) + "\n", encoding="utf-8")
    (out / "scorecard.json").write_text(json.dumps(card, indent=2) + "\n", encoding="utf-8")
    with open(out / "scorecard.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["controller", "scenario", "seed", *(k for k, _, _ in COLUMNS)])
        for r in card["rows"]:
            w.writerow([r["controller"], r["scenario"], r["seed"],
                        *(r[k] for k, _, _ in COLUMNS)])
    _overlay(card, runs, out / "overlay.png")
    return card


def _safe(label: str) -> str:
    """A file-name form of a controller's label."""
    keep = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in label)
    return keep.strip("_")[:60] or "controller"


def _version() -> str:
    from rotor_plant import __version__
    return str(__version__)
