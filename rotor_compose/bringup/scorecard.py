"""``rig RIG --scorecard``: every controller through the rig's standard scenarios over
stated seeds, in lock-step over DDS, in one table an instructor can grade with.

    rig trms --scorecard --controller examples.trms_lqr:TrmsLqr --seeds 0,1 --out grades/
    rig heli3dof --scorecard --controller examples.heli_lqr:HeliLqr --out grades/

Each row is one controller on one scenario and seed. Our controller (``config/tsmc.yaml``,
``config/mfc.yaml``: the engineered estimation) and the paper's (``*_paper.yaml``) come
first, as references. Every run goes through the same door, ``rig RIG --controller``
(:mod:`rotor_compose.bringup.rig_user`): the same plant file, seed, scenario (start, disturbance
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rotor_base import registry
from rotor_base.errors import ConfigError
from rotor_base.resources import default_config
from rotor_compose.bringup.graph_run import graph_env, recorder_proc, run_graph
from rotor_compose.bringup.rig_user import (
    commands_taken,
    misbehaviour,
    user_contract_graph,
)
from rotor_compose.simulation.cli import scenario_for


def _ours(module: str, config: str) -> str:
    return (f"{sys.executable} -m {module} --ros-args --params-file "
            f"{default_config(config)}")


@dataclass(frozen=True)
class CardSpec:
    """A rig's scorecard (its registry entry's ``scorecard``).

    Attributes
    ----------
    scenarios : tuple of str
        Its standard scenarios (config/<rig>_scenarios.yaml), in the table's order.
    references : tuple of (str, str)
        The reference rows: label and command line (our controllers through the same
        door as a user's).
    outputs, motors : tuple of str
        The figures' outputs and the commands' names.
    regulation : bool
        The outputs regulate to a set point after an event (settling time, chatter while
        holding, the overlay about hover); else they track the scenario's reference (the
        overlay with it dotted).
    """

    scenarios: tuple[str, ...]
    references: tuple[tuple[str, str], ...]
    outputs: tuple[str, str]
    motors: tuple[str, str]
    regulation: bool


TRMS_CARD = CardSpec(("pitch_disturbance", "yaw_disturbance", "start_offset", "from_rest"),
                     (("tsmc", _ours("rotor_control.tsmc.node", "tsmc.yaml")),
                      ("tsmc_paper", _ours("rotor_control.tsmc.node", "tsmc_paper.yaml"))),
                     ("pitch", "yaw"), ("main", "tail"), regulation=True)
HELI_CARD = CardSpec(("nominal", "paper_comparison"),
                     (("mfc", _ours("rotor_control.mfc.node", "mfc.yaml")),
                      ("mfc_paper", _ours("rotor_control.mfc.node", "mfc_paper.yaml"))),
                     ("elevation", "travel"), ("front", "back"), regulation=False)
#: The TRMS's (kept by name: the tests and docs speak of them).
SCENARIOS = TRMS_CARD.scenarios
REFERENCES = TRMS_CARD.references


def card_spec(rig: str) -> CardSpec:
    """The scorecard of registered rig ``rig``.

    Raises
    ------
    rotor_base.registry.RegistryError
        An unknown rig, or one without a scorecard.
    """
    spec_: CardSpec = registry.served(rig, "scorecard", "rig --scorecard")
    return spec_


def columns(rig: str) -> tuple[tuple[str, str, str], ...]:
    """The table's columns of ``rig``: (key, heading, format)."""
    spec_ = card_spec(rig)
    out_a, out_b = spec_.outputs
    m_a, m_b = spec_.motors
    a, b, ma, mb = out_a[0], out_b[0], m_a[0], m_b[0]
    head = (("settling_time", "settle[s]", "{:.3f}"),) if spec_.regulation else ()
    return (*head, (f"rms_{out_a}", f"rms_{a}", "{:.4f}"), (f"rms_{out_b}", f"rms_{b}", "{:.4f}"),
            (f"peak_{out_a}", f"peak_{a}", "{:.4f}"), (f"peak_{out_b}", f"peak_{b}", "{:.4f}"),
            (f"effort_{m_a}", f"eff_{ma}[V]", "{:.3f}"),
            (f"effort_{m_b}", f"eff_{mb}[V]", "{:.3f}"),
            (f"chatter_{m_a}", f"hf_{ma}[V]", "{:.4f}"),
            (f"chatter_{m_b}", f"hf_{mb}[V]", "{:.4f}"),
            *((f"{prefix}_{m}", f"{head_}_{m[0]}[{unit}]", fmt)
              for prefix, head_, unit, fmt in (("dv_mean", "dV", "V", "{:.4f}"),
                                               ("dv_p99", "p99", "V", "{:.3f}"),
                                               ("dv_max", "max", "V", "{:.3f}"),
                                               ("big_steps", "big", "%", "{:.2f}"))
              for m in (m_a, m_b)),
            ("saturated", "sat[%]", "{:.1f}"),
            ("clamped", "clamped", "{:d}"), ("rejected", "rejected", "{:d}"),
            ("watchdog_trips", "watchdog", "{:d}"), ("unanswered", "unanswered", "{:d}"))


#: The TRMS table's columns.
COLUMNS = columns("trms")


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


def figures(s: dict[str, Any], info: dict[str, Any], rig: str = "trms") -> dict[str, Any]:
    """One table row's figures from a run's summary and run info."""
    c = info.get("plant_counters", {})
    answered = commands_taken(c)
    spec_ = card_spec(rig)
    motors = spec_.motors
    chatter = (s.get("chatter") or {}).get("hf_rms") or dict.fromkeys(motors)
    run = (s.get("chatter") or {}).get("whole_run") or {}
    head = {"settling_time": s["settling_time"]} if spec_.regulation else {}
    return {**head,
            **{f"{k}_{o}": s[f"{k}_error"][o] for k in ("rms", "peak")
               for o in spec_.outputs},
            **{f"effort_{m}": s["control_effort_rms"][i] for i, m in enumerate(motors)},
            **{f"chatter_{m}": chatter[m] for m in motors},
            **_whole_run_chatter(run, motors),
            "saturated": 100.0 * s["saturation_fraction"],
            "clamped": c.get("clamped", 0),
            "rejected": c.get("rejected_length", 0) + c.get("rejected_nonfinite", 0),
            "watchdog_trips": c.get("watchdog_trips", 0),
            "unanswered": max(0, c.get("samples", 0) - answered)}


#: The whole run's chatter columns (docs/chatter.md, issue 27): key prefix, the figure of
#: :func:`rotor_base.metrics.chatter_summary` and its scale (the share is printed in %).
WHOLE_RUN_CHATTER = (("dv_mean", "mean_abs_dv", 1.0), ("dv_p99", "p99_abs_dv", 1.0),
                     ("dv_max", "max_abs_dv", 1.0), ("big_steps", "large_step_fraction", 100.0))


def _whole_run_chatter(run: dict[str, Any], motors: tuple[str, ...]
                       ) -> dict[str, float | None]:
    """The whole run's chatter per motor, transients included, as the table's columns."""
    out: dict[str, float | None] = {}
    for prefix, key, scale in WHOLE_RUN_CHATTER:
        for motor in motors:
            value = (run.get(key) or {}).get(motor)
            out[f"{prefix}_{motor}"] = None if value is None else scale * value
    return out


def _cell(value: Any, fmt: str) -> str:
    return "-" if value is None or (isinstance(value, float) and np.isnan(value)) \
        else fmt.format(value)


def format_table(card: dict[str, Any]) -> str:
    """The scorecard as text: what makes it fair, then one line per run."""
    head = card["fair"]
    rig = head.get("rig", "trms")
    lines = [f"scorecard {rig}: {len(card['rows'])} runs in lock-step over DDS, every row on "
             f"plant file {head['plant_file']} (sha256 {head['plant_sha256'][:16]}), seeds "
             f"{head['seeds']}, scenarios {', '.join(head['scenarios'])} (start and "
             "disturbance theirs, "
             + (f"every run {head['duration']:g} s" if head["duration"] else "duration theirs")
             + f"), rotor_rig {head['version']}",
             "  figures from the contract's topics alone (docs/figures.md); "
             + ("settle: '-' never settled within the run; hf: rms above 25 Hz while "
                "holding; " if card_spec(rig).regulation else
                "errors: the scenario's reference minus the readings, the whole run; hf: "
                "rms above 25 Hz; ")
             + "dV, p99, max: the "
             "command's steps |V(k) - V(k-1)| over the whole run, mean per sample, 99th "
             "percentile, largest; big: share of steps above 0.5 V"]
    names = [r["controller"] for r in card["rows"]]
    width = max(10, *(len(n) for n in names))
    cols = [(k, h, f, max(8, len(h))) for k, h, f in columns(rig)]
    lines.append(f"{'controller':{width}s} {'scenario':17s} seed " +
                 " ".join(f"{h:>{w}s}" for _, h, _, w in cols))
    for r in card["rows"]:
        lines.append(f"{r['controller']:{width}s} {r['scenario']:17s} {r['seed']:4d} " +
                     " ".join(f"{_cell(r[k], f):>{w}s}" for k, _, f, w in cols))
        lines.extend(f"{'':{width}s}   {fault}" for fault in r["faults"])
    return "\n".join(lines)


def _overlay(card: dict[str, Any], runs: dict[tuple[str, str], np.ndarray],
             path: Path) -> None:
    """The outputs against time, every controller over each other, first seed, one row
    of plots per scenario: TRMS pitch and yaw from hover; helicopter elevation and travel
    with the reference model's outputs (the same for every row, dotted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = card["fair"]["scenarios"]
    spec_ = card_spec(card["fair"].get("rig", "trms"))
    heli = not spec_.regulation
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(11, 2.6 * len(scenarios)),
                             squeeze=False, sharex="row")
    for i, sc in enumerate(scenarios):
        for name in dict.fromkeys(r["controller"] for r in card["rows"]):
            rows = runs.get((name, sc))
            if rows is None or not len(rows):
                continue
            if heli:        # rows of HELI_COLUMNS: elevation 1, travel 3, references 4, 5
                for j, col in enumerate((1, 3)):
                    axes[i, j].plot(rows[:, 0], rows[:, col], lw=0.8, label=name)
                last = rows
                continue
            offsets = card["offsets"][sc]
            for j in range(2):
                axes[i, j].plot(rows[:, 0], rows[:, 1 + j] + offsets[j], lw=0.8, label=name)
        for j, axis in enumerate(spec_.outputs):
            if heli:
                axes[i, j].plot(last[:, 0], last[:, 4 + j], "k:", lw=0.8, label="reference")
                axes[i, j].set_title(f"{sc}: {axis} [rad]", fontsize=9)
            else:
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
    rig = getattr(args, "rig", "trms")
    spec_ = card_spec(rig)
    seeds = parse_seeds(args.seeds)
    scenarios = tuple(v for v in (args.scenarios or ",".join(spec_.scenarios)).split(",")
                      if v)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out '{out}' is a file; expected a folder")
    plant_file = Path(args.params_file or default_config(f"{rig}.yaml"))
    for sc in scenarios:
        scenario = scenario_for(rig, sc, args.duration)
        if spec_.regulation and scenario.duration < scenario.event_time + SETTLE_ROOM_S:
            sys.stderr.write(f"scorecard: {sc} ends {scenario.duration:g} s in, "
                             f"{scenario.duration - scenario.event_time:g} s after its "
                             f"event: likely too short to settle (settling: '-'); give "
                             f"--duration {scenario.event_time + SETTLE_ROOM_S + 3:g} or "
                             "more\n")
    entries = [*spec_.references, *((spec, spec) for spec in controllers)]
    entry = registry.rig_entry(rig)
    graph_of = (registry.resolve(entry.user_graph) if entry.user_graph
                else user_contract_graph)
    # Every graph first, so that a bad scenario or controller stops before any run.
    plans = []
    for label, spec in entries:
        for sc in scenarios:
            for seed in seeds:
                ns = argparse.Namespace(scenario=sc, seed=seed, duration=args.duration,
                                        params_file=str(plant_file), controller=spec,
                                        controller_params=None, adaptation="none")
                plans.append((label, sc, seed, graph_of(ns)))
    (out / "bags").mkdir(parents=True, exist_ok=True)
    card: dict[str, Any] = {
        "fair": {"rig": rig, "plant_file": str(plant_file),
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
        if spec_.regulation:
            card["offsets"][sc] = [float(told["pitch_offset"]), float(told["yaw_offset"])]
        if len(rows) < 2:
            raise ConfigError(f"{label} on {sc}, seed {seed}: no closed-loop samples "
                              f"(the plant waited for {info['plant_waiting_for'] or '?'})")
        s = summarize(rows)
        if seed == seeds[0]:
            runs[(label, sc)] = rows
        card["rows"].append({"controller": label, "scenario": sc, "seed": seed,
                             **figures(s, info, rig), "faults": misbehaviour(info),
                             "bag": str(bag)})
    (out / "scorecard.txt").write_text(format_table(card) + "\n", encoding="utf-8")
    (out / "scorecard.json").write_text(json.dumps(card, indent=2) + "\n", encoding="utf-8")
    with open(out / "scorecard.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        cols = columns(rig)
        w.writerow(["controller", "scenario", "seed", *(k for k, _, _ in cols)])
        for r in card["rows"]:
            w.writerow([r["controller"], r["scenario"], r["seed"],
                        *(r[k] for k, _, _ in cols)])
    _overlay(card, runs, out / "overlay.png")
    return card


def _safe(label: str) -> str:
    """A file-name form of a controller's label."""
    keep = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in label)
    return keep.strip("_")[:60] or "controller"


def _version() -> str:
    from rotor_plant import __version__
    return str(__version__)
