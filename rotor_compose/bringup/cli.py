"""``rig``: bring up a rig's graph as separate processes, run a scenario, summarise.

    rig trms [--scenario NAME] [--duration S] [--seed N] [--mode realtime|lockstep]
    rig heli3dof [--adaptation none|differential|integral|integral_disturbance] ...
    rig ... [--bag PATH [--overwrite]] [--foxglove [PORT]]

Starts the plant node, the controller node and (helicopter with adaptation)
the identifier node as separate processes, as a launch file would; watches
their topics from a monitor node in this process; lets the plant end the run
after the scenario's duration; stops the other nodes; and prints the figures
of what went over DDS. ``--bag`` records every topic of the run (the plant
starts only once the recorder is subscribed to everything, so that nothing is
missed); ``--foxglove`` serves the live graph to Foxglove.

The figures printed (settling time, rms and peak error after the scenario's
event, final error, control effort, saturation) are those of docs/figures.md,
under the same names as ``rotor_sim`` and ``bag_review`` print them.
"""

from __future__ import annotations

import argparse
import atexit
import json
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from rotor_bag.writer import EXIT_WRITE_FAILED
from rotor_base import contract, registry
from rotor_base.errors import ConfigError, ModelError
from rotor_base.paramspec import load_ros_params
from rotor_base.resources import default_config
from rotor_base.stamps import stamp_seconds
from rotor_compose.bringup.graph_run import (
    Graph,
    NodeProc,
    Summary,
    Text,
    graph_env,
    recorder_proc,
    reference_proc,
    run_graph,
)
from rotor_compose.bringup.recording_check import recording_gaps
from rotor_compose.bringup.rig_user import misbehaviour, user_contract_graph
from rotor_compose.simulation import heli_loop, trms_loop
from rotor_compose.simulation.cli import add_run_arguments, emit_run, format_summary, scenario_for
from rotor_compose.simulation.heli_report import format_heli_summary
from rotor_control.mfc.estimates import MfcNodeParams

#: rig's exit code for a run whose bag lacks samples the plant sent.
EXIT_INCOMPLETE_BAG = 3

if TYPE_CHECKING:
    from rotor_ros.monitor_node import Monitor


# ----------------------------------------------------------------------------- TRMS
def _trms_rows(m: Monitor) -> np.ndarray:
    """Samples seen on encoders, tachometers and tsmc_state, as trms COLUMNS (t from 0)."""
    enc, tach, state = (m.samples[t] for t in (contract.TOPIC_ENCODERS,
                                              contract.TOPIC_TACHOMETERS,
                                              contract.TOPIC_TSMC_STATE))
    stamps = sorted(set(enc) & set(tach) & set(state))
    if not stamps:
        return np.zeros((0, len(trms_loop.COLUMNS)))
    t0 = stamps[0]
    ix = [contract.TSMC_STATE_NAMES.index(n)
          for n in ("voltage_main", "voltage_tail", "s1", "s2", "saturated")]
    return np.array([[stamp_seconds(ns - t0), *enc[ns][:2], *tach[ns][:2],
                      *(state[ns][i] for i in ix)] for ns in stamps])


def trms_graph(args: argparse.Namespace) -> tuple[Graph, Summary, Text]:
    """The TRMS graph: trms_node and tsmc_node."""
    scenario = scenario_for("trms", args.scenario, args.duration)
    plant_file = Path(args.params_file or default_config("trms.yaml"))
    tsmc_file = Path(args.controller_params or default_config("tsmc.yaml"))
    setup = trms_loop.setup_run(load_ros_params(plant_file, "trms_node"),
                                       load_ros_params(tsmc_file, "tsmc_node"), scenario,
                                       args.seed)
    plant = NodeProc("rotor_plant.trms.node", plant_file,
                     {**scenario.plant, "seed": args.seed})
    ctrl = NodeProc("rotor_control.tsmc.node", tsmc_file,
                    {**scenario.controller, "pitch_offset": setup.tsmc.pitch_offset,
                     "yaw_offset": setup.tsmc.yaw_offset,
                     # the plant's watchdog time, as rotor_sim's loop takes it
                     "motors_held_after": setup.node.command_timeout})
    graph = Graph(contract.TRMS.namespace, plant, [ctrl],
                  {"encoders": "position", "tachometers": "velocity",
                   contract.TOPIC_TSMC_STATE: "position"}, _trms_rows, scenario.duration,
                  run={"rig": "trms", "scenario": scenario.name, "seed": args.seed,
                       "event_time": scenario.event_time, "duration": scenario.duration},
                  columns=trms_loop.COLUMNS)

    def summary(rows: np.ndarray) -> dict[str, Any]:
        return {"scenario": scenario.name, "seed": args.seed,
                **trms_loop.summarize(setup, rows)}

    def text(s: dict[str, Any], info: dict[str, Any]) -> str:
        return format_summary(f"rig trms over DDS, scenario {scenario.name}, seed {args.seed}, "
                              f"{info['mode']} ({info['wall_time']:.1f} s wall)", s)

    return graph, summary, text


# ------------------------------------------------------------------------ helicopter
def _heli_rows(m: Monitor, nominal: tuple[float, ...]) -> np.ndarray:
    """Samples seen on encoders and mfc_state, as heli COLUMNS (t from 0).

    The model in use is the latest ``rls_estimates`` stamped before the sample
    (the controller applies an estimate from the next sample on), else nominal.
    """
    names = contract.MFC_STATE_NAMES
    ix = {n: i for i, n in enumerate(names)}
    enc, state = m.samples["encoders"], m.samples[contract.TOPIC_MFC_STATE]
    est = sorted(m.samples.get(contract.TOPIC_RLS_ESTIMATES, {}).items())
    stamps = sorted(set(enc) & set(state))
    rows = []
    j, p = 0, list(nominal)
    t0 = stamps[0] if stamps else 0
    for ns in stamps:
        while j < len(est) and est[j][0] < ns:
            p = est[j][1][:13]
            j += 1
        s = state[ns]
        guarded = float(s[ix["cos_guard"]] > 0 or s[ix["thrust_guard"]] > 0)
        rows.append([stamp_seconds(ns - t0), *enc[ns][:3],
                     *(s[ix[k]] for k in ("elevation_ref", "travel_ref", "u_m1", "u_m2",
                                          "voltage_front", "voltage_back", "e1", "e2",
                                          "saturated")), guarded, *p])
    return np.array(rows).reshape(-1, len(heli_loop.COLUMNS))


def heli_graph(args: argparse.Namespace) -> tuple[Graph, Summary, Text]:
    """The helicopter graph: heli3dof_node, mfc_node and (adaptation) rls_node."""
    scenario = scenario_for("heli3dof", args.scenario, args.duration)
    plant_file = Path(args.params_file or default_config("heli3dof.yaml"))
    mfc_file = Path(args.controller_params or default_config("mfc.yaml"))
    rls_file = Path(args.identifier_params or default_config("rls.yaml"))
    mfc_flat = load_ros_params(mfc_file, "mfc_node")     # read once: setup, waits, reference
    setup = heli_loop.setup_run(load_ros_params(plant_file, "heli3dof_node"), mfc_flat,
                                load_ros_params(rls_file, "rls_node"), scenario,
                                args.seed, args.adaptation)
    adaptive = args.adaptation != "none"
    plant = NodeProc("rotor_plant.heli3dof.node", plant_file,
                     {**scenario.plant, "seed": args.seed})
    # Lock-step with the identifier: the controller waits for its verdict on each sample,
    # as rotor_sim orders them, so the run is deterministic (rotor_control.mfc.estimates).
    in_step = adaptive and args.mode == "lockstep"
    if in_step:
        # The plant must outwait the controller's own wait for the identifier: a plant
        # that advances without an answer (lockstep_timeout) takes the late answer as the
        # next sample's, and every later command is applied one sample late.
        # (run_graph raises it further to LOCKSTEP_PATIENCE and the plant file's value.)
        wait = float(mfc_flat.get(
            "estimate_wait_timeout", MfcNodeParams().estimate_wait_timeout))
        plant.overrides["lockstep_timeout"] = 2.0 * wait
    others = [NodeProc("rotor_control.mfc.node", mfc_file,
                       {**scenario.controller, "adaptation": adaptive,
                        "motors_held_after": setup.node.command_timeout,
                        **({"wait_for_estimates": True} if in_step else {})}),
              # Any reader's reference, as the controller is told it.
              reference_proc(contract.HELI3DOF.namespace,
                             {**mfc_flat, **scenario.controller})]
    topics = {"encoders": "position", contract.TOPIC_MFC_STATE: "position",
              contract.TOPIC_REFERENCE: "position"}
    if adaptive:
        ns = contract.HELI3DOF.namespace
        others.append(NodeProc("rotor_ident.rls_node", rls_file,
                               {"form": args.adaptation,
                                **({"every_sample": True} if in_step else {})},
                               fqn=f"{ns}/rls_node"))
        topics[contract.TOPIC_RLS_ESTIMATES] = "position"
    nominal = (*setup.mfc.nominal_p, *setup.mfc.nominal_disturbance)
    updates_ix = contract.MFC_STATE_NAMES.index("model_updates")

    def extra(m: Monitor) -> dict[str, Any]:
        # How often the controller's law took new estimates, as the controller says, and
        # how often it answered without the identifier's verdict (lock-step).
        states = m.samples[contract.TOPIC_MFC_STATE].values()
        return {"controller_model_updates": int(max((s[updates_ix] for s in states),
                                                    default=0)),
                "estimate_waits_timed_out": m.counter("estimate_waits_timed_out")}

    graph = Graph(contract.HELI3DOF.namespace, plant, others, topics,
                  lambda m: _heli_rows(m, nominal), scenario.duration, extra,
                  run={"rig": "heli3dof", "scenario": scenario.name, "seed": args.seed,
                       "event_time": scenario.event_time, "duration": scenario.duration,
                       "adaptation": args.adaptation},
                  columns=heli_loop.COLUMNS)

    def summary(rows: np.ndarray) -> dict[str, Any]:
        return {"scenario": scenario.name, "seed": args.seed,
                **heli_loop.summarize(setup, rows)}

    def text(s: dict[str, Any], info: dict[str, Any]) -> str:
        return format_heli_summary(
            f"rig heli3dof over DDS, scenario {scenario.name}, seed {args.seed}, "
            f"{info['mode']} ({info['wall_time']:.1f} s wall)", s)

    return graph, summary, text


class _NodesSaid:
    """Shows, once, the end of the nodes' output that rig kept for itself (no --log)."""

    LINES = 20

    def __init__(self, path: str | None) -> None:
        self.path = path

    def __call__(self) -> None:
        if self.path is None:
            return
        lines = Path(self.path).read_text(encoding="utf-8", errors="replace").splitlines()
        self.path = None
        if lines:
            sys.stderr.write("rig: the nodes' last lines (all of them: --log FILE):\n"
                             + "".join(f"  {ln}\n" for ln in lines[-self.LINES:]))


def graph_builder(entry: registry.RigEntry, law: registry.LawEntry | None,
                  controller: str | None) -> Callable[[argparse.Namespace],
                                                      tuple[Graph, Summary, Text]]:
    """What builds the run's graph: a user's controller in the rig's user graph (the
    contract's generic one unless the entry names its own), else the law's own graph."""
    if controller or law is None or law.graph is None:
        return (registry.resolve(entry.user_graph) if entry.user_graph
                else user_contract_graph)
    builder: Callable[[argparse.Namespace], tuple[Graph, Summary, Text]] = registry.resolve(
        law.graph)
    return builder


def parser() -> argparse.ArgumentParser:
    """The command line of ``rig``."""
    ap = argparse.ArgumentParser(prog="rig", description=__doc__.split("\n\n")[0],
                                 epilog="The figures, their names and definitions: "
                                 "docs/figures.md. Exit codes: 0 the run as asked; 1 it "
                                 "failed (a node's exit code, no closed-loop samples, a "
                                 "controller that stopped answering); 2 bad input; 3 the "
                                 "bag lacks samples the plant sent; 5 rig itself hung (a "
                                 "step outlived its bound: where each thread was, on "
                                 "stderr); 130 interrupted.")
    add_run_arguments(ap)
    ap.add_argument("--mode", choices=["realtime", "lockstep"],
                    help="plant time mode (default realtime; --scorecard: lockstep)")
    ap.add_argument("--controller", metavar="CMD", action="append", help="run your "
                    "controller instead of ours: a command line (run in the rig's domain "
                    "with --ros-args -r __ns:=/RIG and, trms, -p pitch_offset:=... -p "
                    "yaw_offset:=..., heli3dof, -p reference.*:=... (the scenario's "
                    "reference) appended), or module:Class, a law run by law_node "
                    "(heli_law_node); the figures come from the contract's topics "
                    "(docs/controllers.md); with --scorecard, once per controller")
    card = ap.add_argument_group("scorecard")
    card.add_argument("--scorecard", action="store_true", help="run our controller (TSMC, "
                      "MFC), the paper's and each --controller through the standard "
                      "scenarios over --seeds in lock-step; print one table; write it (txt, "
                      "json, csv), the bags and an overlay plot to --out")
    card.add_argument("--seeds", default="0", help="with --scorecard: comma-separated seeds "
                      "(default 0)")
    card.add_argument("--scenarios", help="with --scorecard: comma-separated scenarios "
                      "(default trms pitch_disturbance,yaw_disturbance,start_offset,"
                      "from_rest; heli3dof nominal,paper_comparison)")
    card.add_argument("--out", default="scorecard", help="with --scorecard: the folder for "
                      "the table, bags and plot (default ./scorecard)")
    ap.add_argument("--csv", help="write the per-sample trajectory seen over DDS to this file")
    ap.add_argument("--log", help="write the nodes' output to this file (default: discard)")
    ap.add_argument("--bag", metavar="PATH", help="record every topic of the run to this "
                    "bag (mcap_recorder): a folder in rosbag2's layout (PATH/metadata.yaml, "
                    "PATH/PATH_0.mcap), or one file if PATH ends in .mcap; review it with "
                    "bag_review PATH")
    ap.add_argument("--overwrite", action="store_true", help="with --bag: replace an "
                    "existing bag")
    ap.add_argument("--no-ack", action="store_true", help="with --bag in lock-step: do not "
                    "make the plant wait for the recorder's acknowledgements (faster; a "
                    "starved recorder then loses samples, and rig says so)")
    ap.add_argument("--foxglove", metavar="PORT", type=int, nargs="?", const=8765,
                    help="serve the run live to Foxglove (foxglove_bridge) on "
                    "ws://127.0.0.1:PORT (default 8765); layout: config/foxglove_layout.json")
    return ap


def _graph(args: argparse.Namespace) -> tuple[Graph, Summary, Text]:
    """The run's graph from the command line, its recorder and live view included
    (exit 2 on a bad rig, scenario, file or controller)."""
    try:
        entry = registry.rig_entry(args.rig)
        law = None if args.controller else entry.default_law()
        if law is not None and law.graph is None:   # a law without a node: law_node runs it
            args.controller = law.controller
        graph, summarize, text = graph_builder(entry, law, args.controller)(args)
    except (ConfigError, ModelError) as err:
        sys.stderr.write(f"rig: {err}\n")
        sys.exit(2)
    if args.bag:
        graph.recorder = recorder_proc(args.bag, args.overwrite,
                                       {**graph.run, "mode": args.mode})
        graph.acked = not args.no_ack
    if args.foxglove is not None:
        graph.others.insert(0, NodeProc("rotor_bag.foxglove_node", None,
                                        {"port": args.foxglove}))
        sys.stderr.write(f"rig: live view on ws://127.0.0.1:{args.foxglove} (Foxglove, "
                         "layout config/foxglove_layout.json)\n")
    return graph, summarize, text


def _run_logged(args: argparse.Namespace, graph: Graph
                ) -> tuple[np.ndarray, dict[str, Any], _NodesSaid]:
    """Run the graph, the nodes' output kept; exit 1 when there is nothing to summarise,
    2 on a controller that cannot start, 130 when interrupted."""
    # The nodes' output goes to --log, or else to a file of rig's own, whose end rig shows
    # when the run fails (a law's traceback, a node refusing to start) and which it
    # removes at exit: a node's last words are never lost to /dev/null.
    log: IO[str]
    if args.log:
        log = open(args.log, "w", encoding="utf-8")  # noqa: SIM115
        said = _NodesSaid(None)
    else:
        log = tempfile.NamedTemporaryFile(  # noqa: SIM115
            "w", encoding="utf-8", prefix="rig_nodes_", suffix=".log", delete=False)
        said = _NodesSaid(log.name)
        atexit.register(Path(log.name).unlink, missing_ok=True)
    try:
        names = ", ".join(n.name for n in [graph.plant, *graph.others])
        sys.stderr.write(f"rig: {args.rig} ({graph.duration:g} s, {args.mode}), starting "
                         f"{names}...\n")
        rows, info = run_graph(graph, args.mode, graph_env(), log)
    except ConfigError as err:        # a user's controller command that cannot start
        sys.stderr.write(f"rig: {err}\n")
        sys.exit(2)
    except KeyboardInterrupt:
        sys.stderr.write("rig: interrupted\n")
        sys.exit(130)
    finally:
        log.close()
    if info["gave_up"]:
        sys.stderr.write(f"rig: gave up the run: {info['gave_up']}\n")
        said()
        if len(rows) < 2:           # nothing to summarise: the run info is the account
            if args.json:
                sys.stdout.write(json.dumps(info, indent=2) + "\n")
            sys.exit(1)
    if len(rows) < 2:
        waited = (f"; the plant was waiting for {info['plant_waiting_for']}"
                  if info["plant_waiting_for"] else "")
        sys.stderr.write(f"rig: no closed-loop samples were seen over DDS{waited} ({info})\n")
        said()
        sys.exit(1)
    return rows, info, said


def _report_recording(args: argparse.Namespace, graph: Graph, info: dict[str, Any]
                      ) -> list[str]:
    """Say whether the bag holds the run; return what it lacks."""
    recorder_code = info["exit_codes"].get("recorder", 0)
    gaps = (recording_gaps(args.bag, info["plant_stream"], graph.namespace, args.mode)
            if args.bag and recorder_code in (0, -2) else [])
    if args.bag and recorder_code in (0, -2) and not gaps:
        sys.stderr.write(f"rig: recorded the run to {args.bag}, every sample the plant sent "
                         f"(review: bag_review {args.bag})\n")
    elif gaps:
        sys.stderr.write(f"rig: the recording is INCOMPLETE: {'; '.join(gaps)} "
                         f"({args.bag})\n")
    elif args.bag:
        # The run is not what was asked for: its record is incomplete or missing.
        why = ("a write failed (disk full?)" if recorder_code == EXIT_WRITE_FAILED
               else "it refused to start" if recorder_code == 2 else f"exit {recorder_code}")
        sys.stderr.write(f"rig: the recording FAILED: {why}; {args.bag} holds at most what "
                         f"reached the disk (the recorder's line is in --log)\n")
    return gaps


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``rig``."""
    ap = parser()
    args = ap.parse_args(argv)
    if args.bag and Path(args.bag).exists() and not args.overwrite:
        sys.stderr.write(f"rig: bag '{args.bag}' exists (pass --overwrite to replace it)\n")
        sys.exit(2)
    if args.rig != "heli3dof" and (args.adaptation != "none" or args.identifier_params):
        ap.error("--adaptation and --identifier-params are for heli3dof")
    controllers = args.controller or []
    if args.scorecard:
        _scorecard(ap, args, controllers)
        return
    if len(controllers) > 1:
        ap.error("one --controller per run (several go with --scorecard)")
    args.mode = args.mode or "realtime"
    args.controller = controllers[0] if controllers else None
    graph, summarize, text = _graph(args)
    rows, info, said = _run_logged(args, graph)
    summary = {**summarize(rows), **info}
    if args.controller:
        summary["controller_faults"] = misbehaviour(info)
    emit_run(args, summary, rows, graph.columns, lambda: text(summary, info), prog="rig")
    gaps = _report_recording(args, graph, info)
    if args.log:
        sys.stderr.write(f"rig: wrote the nodes' output to {args.log}\n")
    waits = {k: info.get(k, 0) for k in ("lockstep_timeouts", "estimate_waits_timed_out")}
    if args.mode == "lockstep" and any(waits.values()):
        sys.stderr.write(f"rig: lock-step was NOT deterministic: {waits} (a node did not "
                         "answer in time; the rows differ from rotor_sim's; see --log)\n")
    bad = {k: v for k, v in info["exit_codes"].items() if v not in (0, -2)}
    if bad:
        sys.stderr.write(f"rig: node exit codes {bad}\n")
        said()
        sys.exit(1)
    if info["gave_up"] or (args.controller and not info["commands_seen"]):
        sys.exit(1)
    if gaps:
        sys.exit(EXIT_INCOMPLETE_BAG)


def _scorecard(ap: argparse.ArgumentParser, args: argparse.Namespace,
               controllers: list[str]) -> None:
    """``rig RIG --scorecard``: the table on stdout (JSON with --json)."""
    from rotor_compose.bringup.scorecard import format_table, run_scorecard

    if registry.rig_entry(args.rig).scorecard is None:
        have = sorted(n for n, e in registry.rigs().items() if e.scorecard is not None)
        ap.error(f"--scorecard grades against our controllers on their standard scenarios, "
                 f"which rig '{args.rig}' has none of (scorecards: {', '.join(have)})")
    if args.mode == "realtime" or args.bag or args.csv or args.foxglove is not None:
        ap.error("--scorecard runs in lock-step and writes its own bags and tables to --out "
                 "(no --mode, --bag, --csv or --foxglove)")
    if args.controller_params:
        ap.error("--controller-params does not go with --scorecard (its reference rows are "
                 "our controller's config/<law>.yaml and config/<law>_paper.yaml)")
    try:
        card = run_scorecard(args, controllers)
    except ConfigError as err:
        sys.stderr.write(f"rig: {err}\n")
        sys.exit(2)
    except KeyboardInterrupt:
        sys.stderr.write("rig: interrupted\n")
        sys.exit(130)
    sys.stdout.write((json.dumps(card, indent=2) if args.json else format_table(card))
                     + "\n")
    sys.stderr.write(f"rig: wrote the scorecard to {args.out} (scorecard.txt, .json, .csv, "
                     "overlay.png, bags/)\n")


if __name__ == "__main__":
    main()
