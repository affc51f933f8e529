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
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rotor_bag.writer import EXIT_WRITE_FAILED
from rotor_base import contract
from rotor_base.errors import ConfigError, ModelError
from rotor_base.paramspec import load_ros_params
from rotor_base.resources import default_config
from rotor_base.stamps import stamp_seconds
from rotor_compose import heli_loop, trms_loop
from rotor_compose.heli_report import format_heli_summary
from rotor_compose.processes import stop, stop_all
from rotor_compose.sim import add_run_arguments, emit_run, format_summary, scenario_for
from rotor_control.mfc.estimates import MfcNodeParams
from rotor_plant.plant_params import PlantNodeParams

if TYPE_CHECKING:
    from rotor_compose.monitor_node import Monitor


def ros_value(value: Any) -> str:
    """A parameter value as ``-p name:=value`` takes it (YAML syntax)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(ros_value(float(v)) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        # A JSON string is a YAML double-quoted scalar: rcl reads it back as this string
        # (unquoted, "{...}" or "1" would be read as a mapping or a number).
        return json.dumps(value)
    return str(value)


def graph_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a graph's processes: discovery on this host only over UDP on
    127.0.0.1, fast announcements, 0.1 s writer heartbeats.

    What the caller set is kept, with one translation. Unless a Fast DDS profile file is
    set, discovery range LOCALHOST (the default) becomes the profile
    ``config/fastdds_localhost.xml`` with the range SYSTEM_DEFAULT: under LOCALHOST
    rmw_fastrtps puts in Fast DDS's shared-memory transport whatever the profile says, and
    that transport can leave a process restarted after a SIGKILL matched but deaf
    (eProsima/Fast-DDS#5053). Another range (SUBNET, to reach a rig on another computer)
    keeps the fast-discovery profile without transports of its own.

    Parameters
    ----------
    base : dict, optional
        Environment to start from; ``os.environ`` by default.

    Returns
    -------
    dict
        A new environment (``base`` is not changed).
    """
    env = dict(os.environ if base is None else base)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if env.get("FASTDDS_DEFAULT_PROFILES_FILE"):
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    elif env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST") == "LOCALHOST":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(default_config("fastdds_localhost.xml"))
    else:
        env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(
            default_config("fastdds_fast_discovery.xml"))
    return env


# What decides how a process's participants meet the graph's (read when rclpy starts).
TRANSPORT_KEYS = ("RMW_IMPLEMENTATION", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                  "FASTDDS_DEFAULT_PROFILES_FILE")


def node_command(module: str, params_file: Path | None, overrides: dict[str, Any],
                 command: Sequence[str] = (), namespace: str = "") -> list[str]:
    """Command line that runs a node module with a parameter file and overrides; or, given
    ``command`` (a user's controller), that command line with the overrides and its node
    put in ``namespace`` (``__ns``) as ROS arguments."""
    if command:
        cmd = [*command, "--ros-args", *(["-r", f"__ns:={namespace}"] if namespace else [])]
    else:
        cmd = [sys.executable, "-m", module, "--ros-args"]
    if params_file is not None:
        cmd += ["--params-file", str(params_file)]
    for name, value in overrides.items():
        cmd += ["-p", f"{name}:={ros_value(value)}"]
    return cmd


@dataclass
class NodeProc:
    """One process of the graph: module, parameter file, overrides."""

    module: str
    params_file: Path | None
    overrides: dict[str, Any] = field(default_factory=dict)
    fqn: str = ""                   # fully qualified node name, to await its subscriptions
    command: tuple[str, ...] = ()   # a user's command line instead of the module

    @property
    def name(self) -> str:
        """The node's executable name (``tsmc_node`` for ``rotor_control.tsmc.node``;
        ``controller`` for a user's command): the key of its exit code. Each process of a
        graph has its own."""
        if self.command:
            return "controller"
        parent, _, last = self.module.rpartition(".")
        return f"{parent.rpartition('.')[2]}_node" if last == "node" else last


@dataclass
class Graph:
    """A rig's graph for one run, and how to read the run from the monitor."""

    namespace: str
    plant: NodeProc
    others: list[NodeProc]
    topics: dict[str, str]
    rows: Callable[[Monitor], np.ndarray]
    duration: float
    extra: Callable[[Monitor], dict[str, Any]] = lambda m: {}
    recorder: NodeProc | None = None
    run: dict[str, Any] = field(default_factory=dict)     # what the run is (for the bag)
    acked: bool = True         # lock-step with a recorder: the plant waits for its acks


# How a graph's rows become a summary, and a summary and run info a report.
Summary = Callable[[np.ndarray], dict[str, Any]]
Text = Callable[[dict[str, Any], dict[str, Any]], str]


def recorder_proc(path: str, overwrite: bool, run: dict[str, Any] | None = None) -> NodeProc:
    """The recorder process of a run (records every topic of the graph, and ``run``:
    what the run is, for the review)."""
    overrides: dict[str, Any] = {"path": path, "overwrite": overwrite}
    if run:
        overrides["run_info"] = json.dumps(run)
    return NodeProc("rotor_bag.recorder_node", None, overrides, fqn=f"/{RECORDER_NAME}")


RECORDER_NAME = "mcap_recorder"
#: rig's exit code for a run whose bag lacks samples the plant sent.
EXIT_INCOMPLETE_BAG = 3
STALL_S = 30.0       # lock-step past its nominal time: no new sample for this long = stalled
POLL_S = 0.02       # how often the run loop polls the processes [s]
DRAIN_QUIET_S = 0.3  # after the plant's exit: no new sample for this long = all arrived
DRAIN_MAX_S = 10.0   # ... and the monitor drains for at most this long [s]
LOCKSTEP_PATIENCE = 10.0   # lock-step: the plant's lockstep_timeout is at least this [s]
GIVE_UP_WAITS = 3    # lock-step: samples that waited out lockstep_timeout before rig gives up


def _not_answering(monitor: Monitor) -> str:
    """Why a lock-step run cannot go on ("" while it can): each unanswered sample costs the
    plant its ``lockstep_timeout`` (at least 10 s), so a controller that never answers,
    or has stopped, would hold the run for hours instead of naming itself."""
    waits = monitor.counter("lockstep_timeouts")
    if waits and not monitor.commands:
        return ("no controller answered: the plant waited out its lockstep_timeout on the "
                "first sample and no motor_voltage command came")
    if waits >= GIVE_UP_WAITS:
        return (f"the controller stopped answering: {waits} samples waited out the plant's "
                f"lockstep_timeout ({monitor.commands} commands came)")
    return ""


def _plant_status(monitor: Monitor) -> dict[str, str]:
    """The plant's newest diagnostics key-values ({} before the first)."""
    return next((v for k, v in monitor.diagnostics.items() if k.endswith(": plant")), {})


def _last_word(status: dict[str, str]) -> bool:
    """Whether the plant's diagnostics are its final ones (run finished, or failed)."""
    return status.get("finished") == "true" or "error" in status


def run_graph(graph: Graph, mode: str, env: dict[str, str],
              log: Any = None) -> tuple[np.ndarray, dict[str, Any]]:
    """Run the graph's processes for one scenario; return rows and run info."""
    # ROS only here, where the graph is watched: building and summarising a run need none.
    from rotor_compose.monitor_node import MonitorSession

    # The monitor's participant lives in this process: it must meet the graph as its
    # processes do (Fast DDS reads these when the process's first participant starts).
    os.environ.update({k: env[k] for k in TRANSPORT_KEYS if k in env})
    session = MonitorSession(int(env.get("ROS_DOMAIN_ID", "0")), graph.namespace,
                             graph.topics)
    monitor = session.monitor
    # The plant starts only once the monitor (and any identifier) is matched too:
    # they must see sample 0.
    waiters = [monitor.get_fully_qualified_name(), *(n.fqn for n in graph.others if n.fqn)]
    graph.plant.overrides.update({"mode": mode, "stop_after": graph.duration,
                                  "wait_for_controller": True})
    if mode == "lockstep" and graph.plant.params_file is not None:
        # A plant that advances without the answer (lockstep_timeout) takes the late
        # answer as the next sample's: every later command is one sample late. A node
        # starved of CPU for a second on a busy machine has not lost its answer.
        own = float(load_ros_params(graph.plant.params_file, graph.plant.name).get(
            "lockstep_timeout", PlantNodeParams().lockstep_timeout))
        graph.plant.overrides["lockstep_timeout"] = max(
            own, LOCKSTEP_PATIENCE, graph.plant.overrides.get("lockstep_timeout", 0.0))
    out = subprocess.DEVNULL if log is None else log

    def start(n: NodeProc) -> subprocess.Popen[bytes]:
        try:
            return subprocess.Popen(node_command(n.module, n.params_file, n.overrides,
                                                 n.command, graph.namespace),
                                    env=env, stdout=out, stderr=subprocess.STDOUT)
        except OSError as err:       # a user's command that is not there
            raise ConfigError(f"cannot start {' '.join(n.command) or n.module}: "
                              f"{err.strerror}") from err

    t_start = time.monotonic()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    try:
        if graph.recorder is not None:
            waiters.append(graph.recorder.fqn)
            procs["recorder"] = start(graph.recorder)
        procs.update({n.name: start(n) for n in graph.others})
        # The plant waits for the subscribers of its samples, but the monitor and the
        # recorder also read topics the other nodes publish: start the plant only once
        # they are matched with all of them, or the first seconds are lost. (Started beside
        # the others, gated by a subscription rig made once the monitor was matched, the
        # plant sent sample 0 before the controller's state writer had matched the monitor:
        # 2-4 of 500 rows lost in 1 of 5 runs. The plant's start-up is that margin here.)
        recorder = graph.recorder.fqn if graph.recorder is not None else None
        matched = time.monotonic() + 30.0
        while not monitor.all_matched(recorder) and time.monotonic() < matched:
            session.spin_once(0.05)
            if any(p.poll() is not None for p in procs.values()):
                break
        graph.plant.overrides["await_subscribers"] = ",".join(waiters)
        if recorder is not None and mode == "lockstep":
            # /clock appears with the plant: without this its first samples miss the bag.
            graph.plant.overrides["await_clock"] = recorder
            # The plant waits for its readers' acknowledgements before it outruns its
            # writers' history, so that the bag holds every sample (lockstep_acked;
            # graph.acked False: rig --no-ack). Unpaced, two 40 s helicopter bags at load
            # 6-8 lacked 4573 and 987 samples (docs/recording.md).
            graph.plant.overrides.setdefault("lockstep_acked", graph.acked)
        plant = procs[graph.plant.name] = start(graph.plant)
        # Real time: the run lasts its duration; lock-step at least 2x faster. The
        # margin covers discovery and start-up.
        deadline = t_start + graph.duration * (1.0 if mode == "realtime" else 2.0) + 30.0
        # Lock-step runs as fast as the machine allows, which on a loaded machine can be
        # slower than real time: past the deadline, a run that still makes progress (new
        # samples) goes on; one that has stalled for STALL_S is given up.
        seen, progress_at, timed_out, gave_up = 0, time.monotonic(), False, ""
        samples = monitor.samples[contract.TOPIC_ENCODERS]
        # The processes are polled every POLL_S, not after each message: at four messages a
        # lock-step sample, polling after each cost the monitor a third of its CPU.
        polled = 0.0
        while True:
            session.spin_once(0.05)
            now = time.monotonic()
            if now - polled < POLL_S:
                continue
            polled = now
            if plant.poll() is not None:
                break
            if len(samples) != seen:
                seen, progress_at = len(samples), now
            if now > deadline and (mode == "realtime" or now - progress_at > STALL_S):
                timed_out = True
                break
            if mode == "lockstep" and (gave_up := _not_answering(monitor)):
                break
            if any(p.poll() is not None for p in procs.values() if p is not plant):
                break
        # Drain what is still in flight: at least until the plant's last word (its final
        # diagnostics, what a recording is checked against; on a loaded machine it came
        # later than 0.5 s after the plant's exit, and the run's account was lost) and
        # until the samples stop coming (a monitor starved of CPU was a second behind
        # when the plant exited, and the run's last second was cut off). At most 10 s.
        t_drain = quiet_since = time.monotonic()
        held = len(samples)
        while time.monotonic() - t_drain < DRAIN_MAX_S:
            session.spin_once(0.05)
            now = time.monotonic()
            if len(samples) != held:
                held, quiet_since = len(samples), now
            if (now - t_drain >= 0.5 and now - quiet_since >= DRAIN_QUIET_S
                    and _last_word(_plant_status(monitor))):
                break
    finally:
        # The recorder last: it records the others' last words.
        codes = stop_all({k: p for k, p in procs.items() if k != "recorder"}, 5.0)
        if "recorder" in procs:
            codes["recorder"] = stop(procs["recorder"], 75.0)
        session.close()
    plant_status = _plant_status(monitor)
    info = {"mode": mode, "wall_time": time.monotonic() - t_start, "exit_codes": codes,
            "timed_out": timed_out, "gave_up": gave_up, "commands_seen": monitor.commands,
            "lockstep_timeouts": monitor.counter("lockstep_timeouts"),
            # The plant's own account of its stream (its last diagnostics): what a
            # recording of the run is checked against.
            "plant_stream": {k: plant_status[k] for k in ("samples", "first_stamp",
                                                          "last_stamp", "ack_waits",
                                                          "finished", "error")
                             if k in plant_status},
            # What a plant that never started was waiting for (a controller that does not
            # subscribe every sample topic, say).
            "plant_waiting_for": plant_status.get("waiting_for", ""),
            **graph.extra(monitor)}
    return graph.rows(monitor), info


def recording_gaps(path: str | Path, plant: dict[str, str], namespace: str, mode: str,
                   ts: float = 0.002) -> list[str]:
    """What the bag at ``path`` lacks of the run's samples, one text per topic (empty: it
    holds them all).

    The plant's topics (encoders, tachometers) must hold every sample the plant says it
    sent (``plant``: its diagnostics ``samples``, ``first_stamp``, ``last_stamp``),
    from the first to the last. Only the plant's last word counts (``finished`` true, or
    an ``error``): an earlier message undercounts, and a bag checked against it would be
    said to lack samples it holds. In lock-step the plant skips none, so the missing stamps
    are on the grid ``first + k Ts`` and named; in real time (the plant skips samples it
    could not take in time, ``missed_samples``) the count is compared. When ``plant`` is
    not the last word, the plant's final diagnostics recorded in the bag are used.
    """
    from rotor_bag.figures import last_diagnostics, named_series
    from rotor_bag.reader import BagError, read_bag

    try:
        bag = read_bag(path)
    except BagError as err:
        return [f"cannot be read: {err}"]
    if not _last_word(plant):
        # The monitor missed it (starved, or the plant's exit outran it): the plant's own
        # final message, recorded by the recorder, is as good; a bag cannot forge it.
        recorded = last_diagnostics(bag, namespace, ": plant")
        plant = recorded if _last_word(recorded) else plant
    try:
        samples, first, last = (int(plant[k]) for k in ("samples", "first_stamp",
                                                         "last_stamp"))
    except (KeyError, ValueError):
        return ["the plant's account of its samples (its diagnostics) was not seen: the bag "
                "could not be checked"]
    if not _last_word(plant):
        return [f"the plant's final account of its samples (its last diagnostics) was not "
                f"seen, only one of {samples} samples: the bag could not be checked"]
    out = [] if bag.complete else [f"not closed: {bag.problem}"]
    step = round(ts * 1e9)
    for name in (contract.TOPIC_ENCODERS, contract.TOPIC_TACHOMETERS):
        topic = f"{namespace}/{name}"
        if name == contract.TOPIC_TACHOMETERS and topic not in bag.types:
            continue                     # a rig without tachometers
        try:
            stamps, _ = named_series(bag, topic)
        except BagError as err:
            out.append(f"{topic}: {err}")
            continue
        held = {int(x) for x in stamps if first <= int(x) <= last}
        if len(held) >= samples:
            continue
        text = f"{topic} holds {len(held)} of the {samples} samples the plant sent"
        if mode == "lockstep":
            # The grid index of each held stamp (rig time: first + k Ts, none skipped).
            have = {round((x - first) / step) for x in held}
            runs: list[list[int]] = []
            for k in sorted(set(range(round((last - first) / step) + 1)) - have):
                if runs and k == runs[-1][1] + 1:
                    runs[-1][1] = k
                else:
                    runs.append([k, k])
            named = ", ".join(f"{(first + a * step) * 1e-9:.3f}-{(first + b * step) * 1e-9:.3f}"
                              f" s ({b - a + 1})" for a, b in runs[:4])
            text += f"; missing: {named}{', ...' if len(runs) > 4 else ''}"
        elif held:
            # Wall-clock stamps: said as time from the plant's first sample.
            if min(held) > first:
                text += f"; none in the first {(min(held) - first) * 1e-9:.3f} s"
            if max(held) < last:
                text += f"; none in the last {(last - max(held)) * 1e-9:.3f} s"
        out.append(text)
    return out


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
                     "yaw_offset": setup.tsmc.yaw_offset})
    graph = Graph(contract.TRMS.namespace, plant, [ctrl],
                  {"encoders": "position", "tachometers": "velocity",
                   contract.TOPIC_TSMC_STATE: "position"}, _trms_rows, scenario.duration,
                  run={"rig": "trms", "scenario": scenario.name, "seed": args.seed,
                       "event_time": scenario.event_time, "duration": scenario.duration})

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
    setup = heli_loop.setup_run(load_ros_params(plant_file, "heli3dof_node"),
                                       load_ros_params(mfc_file, "mfc_node"),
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
        wait = float(load_ros_params(mfc_file, "mfc_node").get(
            "estimate_wait_timeout", MfcNodeParams().estimate_wait_timeout))
        plant.overrides["lockstep_timeout"] = 2.0 * wait
    others = [NodeProc("rotor_control.mfc.node", mfc_file,
                       {**scenario.controller, "adaptation": adaptive,
                        **({"wait_for_estimates": True} if in_step else {})})]
    topics = {"encoders": "position", contract.TOPIC_MFC_STATE: "position"}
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
                       "adaptation": args.adaptation})

    def summary(rows: np.ndarray) -> dict[str, Any]:
        return {"scenario": scenario.name, "seed": args.seed,
                **heli_loop.summarize(setup, rows)}

    def text(s: dict[str, Any], info: dict[str, Any]) -> str:
        return format_heli_summary(
            f"rig heli3dof over DDS, scenario {scenario.name}, seed {args.seed}, "
            f"{info['mode']} ({info['wall_time']:.1f} s wall)", s)

    return graph, summary, text


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``rig``."""
    ap = argparse.ArgumentParser(prog="rig", description=__doc__.split("\n\n")[0],
                                 epilog="The figures, their names and definitions: "
                                 "docs/figures.md.")
    add_run_arguments(ap)
    ap.add_argument("--mode", choices=["realtime", "lockstep"],
                    help="plant time mode (default realtime; --scorecard: lockstep)")
    ap.add_argument("--controller", metavar="CMD", action="append", help="trms: run your "
                    "controller instead "
                    "of tsmc_node: a command line (run in the rig's domain with --ros-args "
                    "-r __ns:=/trms -p pitch_offset:=... -p yaw_offset:=... "
                    "appended), or module:Class, a law run by law_node; "
                    "the figures come from the contract's topics (docs/controllers.md); "
                    "with --scorecard, once per controller")
    card = ap.add_argument_group("scorecard (trms)")
    card.add_argument("--scorecard", action="store_true", help="run our TSMC, the paper's "
                      "TSMC and each --controller through the standard scenarios over "
                      "--seeds in lock-step; print one table; write it (txt, json, csv), "
                      "the bags and an overlay plot to --out")
    card.add_argument("--seeds", default="0", help="with --scorecard: comma-separated seeds "
                      "(default 0)")
    card.add_argument("--scenarios", help="with --scorecard: comma-separated scenarios "
                      "(default pitch_disturbance,yaw_disturbance,start_offset,from_rest)")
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
    args = ap.parse_args(argv)
    if args.bag and Path(args.bag).exists() and not args.overwrite:
        sys.stderr.write(f"rig: bag '{args.bag}' exists (pass --overwrite to replace it)\n")
        sys.exit(2)
    if args.rig == "trms" and (args.adaptation != "none" or args.identifier_params):
        ap.error("--adaptation and --identifier-params are for heli3dof")
    if args.rig == "heli3dof" and (args.controller or args.scorecard):
        ap.error("--controller and --scorecard run trms so far (the helicopter's reference "
                 "signals are published by mfc_node only; issue 22)")
    controllers = args.controller or []
    if args.scorecard:
        _scorecard(ap, args, controllers)
        return
    if len(controllers) > 1:
        ap.error("one --controller per run (several go with --scorecard)")
    args.mode = args.mode or "realtime"
    args.controller = controllers[0] if controllers else None
    try:
        if args.controller:
            from rotor_compose.rig_user import user_trms_graph
            graph, summarize, text = user_trms_graph(args)
        else:
            graph, summarize, text = (heli_graph if args.rig == "heli3dof"
                                      else trms_graph)(args)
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
    columns = heli_loop.COLUMNS if args.rig == "heli3dof" else trms_loop.COLUMNS
    log = open(args.log, "w", encoding="utf-8") if args.log else None  # noqa: SIM115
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
        if log is not None:
            log.close()
    if info["gave_up"]:
        sys.stderr.write(f"rig: gave up the run: {info['gave_up']} (see --log)\n")
        if len(rows) < 2:           # nothing to summarise: the run info is the account
            if args.json:
                sys.stdout.write(json.dumps(info, indent=2) + "\n")
            sys.exit(1)
    if len(rows) < 2:
        waited = (f"; the plant was waiting for {info['plant_waiting_for']}"
                  if info["plant_waiting_for"] else "")
        sys.stderr.write(f"rig: no closed-loop samples were seen over DDS{waited} ({info})\n")
        sys.exit(1)
    summary = {**summarize(rows), **info}
    if args.controller:
        from rotor_compose.rig_user import misbehaviour
        summary["controller_faults"] = misbehaviour(info)
    emit_run(args, summary, rows, columns, lambda: text(summary, info), prog="rig")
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
    if args.log:
        sys.stderr.write(f"rig: wrote the nodes' output to {args.log}\n")
    waits = {k: info.get(k, 0) for k in ("lockstep_timeouts", "estimate_waits_timed_out")}
    if args.mode == "lockstep" and any(waits.values()):
        sys.stderr.write(f"rig: lock-step was NOT deterministic: {waits} (a node did not "
                         "answer in time; the rows differ from rotor_sim's; see --log)\n")
    bad = {k: v for k, v in info["exit_codes"].items() if v not in (0, -2)}
    if bad:
        sys.stderr.write(f"rig: node exit codes {bad}\n")
        sys.exit(1)
    if info["gave_up"] or (args.controller and not info["commands_seen"]):
        sys.exit(1)
    if gaps:
        sys.exit(EXIT_INCOMPLETE_BAG)


def _scorecard(ap: argparse.ArgumentParser, args: argparse.Namespace,
               controllers: list[str]) -> None:
    """``rig trms --scorecard``: the table on stdout (JSON with --json)."""
    from rotor_compose.scorecard import format_table, run_scorecard

    if args.mode == "realtime" or args.bag or args.csv or args.foxglove is not None:
        ap.error("--scorecard runs in lock-step and writes its own bags and tables to --out "
                 "(no --mode, --bag, --csv or --foxglove)")
    if args.controller_params:
        ap.error("--controller-params does not go with --scorecard (its TSMC rows are "
                 "config/tsmc.yaml and config/tsmc_paper.yaml)")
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
