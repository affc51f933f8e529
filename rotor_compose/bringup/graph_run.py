"""Running a rig's graph: its processes started in order, watched from a monitor node in
this process, stopped, and the run's account (``rig`` and the scorecard run graphs here).

What a graph is (:class:`Graph`, :class:`NodeProc`), how a process is started
(:func:`node_command`, :func:`graph_env`) and how a run goes (:func:`run_graph`): the
plant starts only once every reader is matched, lock-step runs as fast as the machine
allows and is given up when it stalls or its controller stops answering, and what is in
flight is drained before the processes are stopped (the recorder last).
"""

from __future__ import annotations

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

from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.hang_guard import HangGuard
from rotor_base.paramspec import load_ros_params
from rotor_base.processes import stop, stop_all
from rotor_base.resources import default_config
from rotor_plant.plant_params import PlantNodeParams

if TYPE_CHECKING:
    from rotor_ros.monitor_node import Monitor, MonitorSession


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
    keeps the fast-discovery profile without transports of its own. ``PYTHONFAULTHANDLER``
    is on, so that a node aborted because it did not exit in time says where it hung.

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
    # A node that does not exit when asked is aborted before it is killed: with this,
    # a Python node says where each thread was (rotor_base.processes.stop).
    env.setdefault("PYTHONFAULTHANDLER", "1")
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
    node: str = ""                  # the node's name where the module's does not say it

    @property
    def name(self) -> str:
        """The node's executable name (``tsmc_node`` for ``rotor_control.tsmc.node``;
        ``controller`` for a user's command; else ``node``): the key of its exit code and
        its parameter file's section. Each process of a graph has its own."""
        if self.command:
            return "controller"
        if self.node:
            return self.node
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
    columns: tuple[str, ...] = ()                         # the names of the rows' columns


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


def reference_proc(namespace: str, params: dict[str, Any]) -> NodeProc:
    """The reference node of a helicopter graph (``rotor_control.reference_node``), told
    the reference the controller is told: the ``reference.*`` and ``reference_start`` of
    the flat controller parameters ``params``. The plant waits for it to subscribe."""
    told = {k: v for k, v in params.items()
            if k.startswith("reference.") or k == "reference_start"}
    return NodeProc("rotor_control.reference_node", None, told,
                    fqn=f"{namespace}/reference_node")


RECORDER_NAME = "mcap_recorder"
STALL_S = 30.0       # lock-step past its nominal time: no new sample for this long = stalled
POLL_S = 0.02       # how often the run loop polls the processes [s]
DRAIN_QUIET_S = 0.3  # after the plant's exit: no new sample for this long = all arrived
DRAIN_MAX_S = 10.0   # ... and the monitor drains for at most this long [s]
# Any one step of a run (a turn of its loops, stopping, closing) that takes longer is hung:
# a turn spins at most 0.05 s; starved of CPU on a loaded machine, seconds, never minutes.
STEP_BOUND_S = 120.0
LOCKSTEP_PATIENCE = 10.0   # lock-step: the plant's lockstep_timeout is at least this [s]
GIVE_UP_WAITS = 3    # lock-step: samples that waited out lockstep_timeout before rig gives up


def _not_answering(monitor: Monitor, stalled_for: float) -> str:
    """Why a lock-step run cannot go on ("" while it can): each unanswered sample costs the
    plant its ``lockstep_timeout`` (at least 10 s), so a controller that never answers,
    or has stopped, would hold the run for hours instead of naming itself; and a plant
    with two command sources holds its clock (it cannot tell whose answer is the
    sample's) for as long as both publish. ``stalled_for``: seconds since the last new
    sample."""
    waits = monitor.counter("lockstep_timeouts")
    if waits and not monitor.commands:
        return ("no controller answered: the plant waited out its lockstep_timeout on the "
                "first sample and no motor_voltage command came")
    if waits >= GIVE_UP_WAITS:
        return (f"the controller stopped answering: {waits} samples waited out the plant's "
                f"lockstep_timeout ({monitor.commands} commands came)")
    sources = int(plant_status(monitor).get("command_publishers", "0") or 0)
    if sources > 1 and stalled_for > LOCKSTEP_PATIENCE:
        return (f"{sources} nodes publish motor_voltage: a lock-step plant takes one "
                "answer per sample and holds its clock while two could answer (a second "
                "controller, or a `ros2 topic pub` left running?)")
    return ""


def plant_status(monitor: Monitor) -> dict[str, str]:
    """The plant's newest diagnostics key-values ({} before the first)."""
    return next((v for k, v in monitor.diagnostics.items() if k.endswith(": plant")), {})


def last_word(status: dict[str, str]) -> bool:
    """Whether the plant's diagnostics are its final ones (run finished, or failed)."""
    return status.get("finished") == "true" or "error" in status


def run_graph(graph: Graph, mode: str, env: dict[str, str],
              log: Any = None) -> tuple[np.ndarray, dict[str, Any]]:
    """Run the graph's processes for one scenario; return rows and run info."""
    # ROS only here, where the graph is watched: building and summarising a run need none.
    from rotor_ros.monitor_node import MonitorSession

    # The monitor's participant lives in this process: it must meet the graph as its
    # processes do (Fast DDS reads these when the process's first participant starts).
    os.environ.update({k: env[k] for k in TRANSPORT_KEYS if k in env})
    procs: dict[str, subprocess.Popen[bytes]] = {}
    with HangGuard(lambda: procs) as guard:
        guard.arm(STEP_BOUND_S, "starting the monitor")
        session = MonitorSession(int(env.get("ROS_DOMAIN_ID", "0")), graph.namespace,
                                 graph.topics)
        try:
            return _run(graph, mode, env, log, session, procs, guard)
        finally:
            guard.arm(STEP_BOUND_S, "closing the monitor")
            session.close()


def set_mode(graph: Graph, mode: str) -> None:
    """Give the graph's nodes the settings of the time mode ``mode``: what ``rig`` and the
    launch files both start (:mod:`rotor_compose.bringup.launch_graph`). The plant runs in
    ``mode`` and waits for its controller; in lock-step it outwaits a starved node.

    Not here, since only ``rig``'s run has them: the run's bound (``stop_after``) and the
    waits for rig's monitor and recorder (``await_subscribers``, ``await_clock``,
    ``lockstep_acked``).
    """
    graph.plant.overrides.update({"mode": mode, "wait_for_controller": True})
    if mode == "lockstep" and graph.plant.params_file is not None:
        # A plant that advances without the answer (lockstep_timeout) takes the late
        # answer as the next sample's: every later command is one sample late. A node
        # starved of CPU for a second on a busy machine has not lost its answer.
        own = float(load_ros_params(graph.plant.params_file, graph.plant.name).get(
            "lockstep_timeout", PlantNodeParams().lockstep_timeout))
        graph.plant.overrides["lockstep_timeout"] = max(
            own, LOCKSTEP_PATIENCE, graph.plant.overrides.get("lockstep_timeout", 0.0))


def _rig_waits(graph: Graph, waiters: list[str], recorder: str | None, mode: str) -> None:
    """What only rig's run makes the plant wait for: its monitor, the identifier and the
    recorder to subscribe, and in lock-step the recorder's clock and acknowledgements."""
    graph.plant.overrides["await_subscribers"] = ",".join(waiters)
    if recorder is not None and mode == "lockstep":
        # /clock appears with the plant: without this its first samples miss the bag.
        graph.plant.overrides["await_clock"] = recorder
        # The plant waits for its readers' acknowledgements before it outruns its
        # writers' history, so that the bag holds every sample (lockstep_acked;
        # graph.acked False: rig --no-ack). Unpaced, two 40 s helicopter bags at load
        # 6-8 lacked 4573 and 987 samples (docs/recording.md).
        graph.plant.overrides.setdefault("lockstep_acked", graph.acked)


def _watch(session: MonitorSession, procs: dict[str, subprocess.Popen[bytes]],
           plant: subprocess.Popen[bytes], deadline: float, mode: str, guard: HangGuard
           ) -> tuple[bool, str]:
    """Watch the run until the plant ends it, a node exits, it stalls past its deadline
    or (lock-step) the controller stops answering; return (timed out, why given up)."""
    monitor = session.monitor
    samples = monitor.samples[contract.TOPIC_ENCODERS]
    seen, progress_at = len(samples), time.monotonic()
    # The processes are polled every POLL_S, not after each message: at four messages a
    # lock-step sample, polling after each cost the monitor a third of its CPU.
    polled = 0.0
    while True:
        guard.arm(STEP_BOUND_S, "watching the run")
        session.spin_once(0.05)
        now = time.monotonic()
        if now - polled < POLL_S:
            continue
        polled = now
        if plant.poll() is not None:
            return False, ""
        if len(samples) != seen:
            seen, progress_at = len(samples), now
        if now > deadline and (mode == "realtime" or now - progress_at > STALL_S):
            return True, ""
        if mode == "lockstep" and (gave_up := _not_answering(monitor, now - progress_at)):
            return False, gave_up
        if any(p.poll() is not None for p in procs.values() if p is not plant):
            return False, ""


def _drain(session: MonitorSession, guard: HangGuard) -> None:
    """Take what is still in flight: at least until the plant's last word (its final
    diagnostics, what a recording is checked against; on a loaded machine it came later
    than 0.5 s after the plant's exit, and the run's account was lost) and until the
    samples stop coming (a monitor starved of CPU was a second behind when the plant
    exited, and the run's last second was cut off). At most ``DRAIN_MAX_S``."""
    monitor = session.monitor
    samples = monitor.samples[contract.TOPIC_ENCODERS]
    t_drain = quiet_since = time.monotonic()
    held = len(samples)
    while time.monotonic() - t_drain < DRAIN_MAX_S:
        guard.arm(STEP_BOUND_S, "draining the last messages")
        session.spin_once(0.05)
        now = time.monotonic()
        if len(samples) != held:
            held, quiet_since = len(samples), now
        if (now - t_drain >= 0.5 and now - quiet_since >= DRAIN_QUIET_S
                and last_word(plant_status(monitor))):
            return


def _run(graph: Graph, mode: str, env: dict[str, str], log: Any, session: MonitorSession,
         procs: dict[str, subprocess.Popen[bytes]], guard: HangGuard
         ) -> tuple[np.ndarray, dict[str, Any]]:
    monitor = session.monitor
    monitor.pairing.lockstep = mode == "lockstep"
    # The plant starts only once the monitor (and any identifier) is matched too:
    # they must see sample 0.
    waiters = [monitor.get_fully_qualified_name(), *(n.fqn for n in graph.others if n.fqn)]
    set_mode(graph, mode)
    graph.plant.overrides["stop_after"] = graph.duration    # rig's run is bounded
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
            guard.arm(STEP_BOUND_S, "waiting for the nodes to match")
            session.spin_once(0.05)
            if any(p.poll() is not None for p in procs.values()):
                break
        _rig_waits(graph, waiters, recorder, mode)
        timed_out, gave_up = False, ""
        early = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
        if early:
            # A node that exited while the graph was being matched (a command that failed
            # at its start): the plant is not started and the run is given up, naming it
            # (was: the plant started and waited for it, 14 s to say nothing clear).
            gave_up = ", ".join(f"{n} exited with code {c} before the run"
                                for n, c in early.items())
        else:
            plant = procs[graph.plant.name] = start(graph.plant)
            # Real time: the run lasts its duration; lock-step at least 2x faster. The
            # margin covers discovery and start-up.
            deadline = t_start + graph.duration * (1.0 if mode == "realtime" else 2.0) + 30.0
            # Lock-step runs as fast as the machine allows, which on a loaded machine can be
            # slower than real time: past the deadline, a run that still makes progress (new
            # samples) goes on; one that has stalled for STALL_S is given up.
            timed_out, gave_up = _watch(session, procs, plant, deadline, mode, guard)
            _drain(session, guard)
    finally:
        # The recorder last: it records the others' last words. (Each stop is bounded:
        # its wait, SIGTERM and 2 s, SIGABRT and 2 s, then SIGKILL and 5 s more.)
        guard.arm(STEP_BOUND_S + 14.0 * len(procs) + 84.0, "stopping the nodes")
        codes = stop_all({k: p for k, p in procs.items() if k != "recorder"}, 5.0)
        if "recorder" in procs:
            codes["recorder"] = stop(procs["recorder"], 75.0)
    final = plant_status(monitor)
    info = {"mode": mode, "wall_time": time.monotonic() - t_start, "exit_codes": codes,
            "timed_out": timed_out, "gave_up": gave_up, "commands_seen": monitor.commands,
            "lockstep_timeouts": monitor.counter("lockstep_timeouts"),
            # The plant's watchdog trips, and the gaps or plant spans after which the
            # controller's law was told the motors had been off (rotor_base.motors_held).
            "watchdog_trips": monitor.counter("watchdog_trips"),
            "motors_held": monitor.counter("motors_held"),
            # The plant's own account of its stream (its last diagnostics): what a
            # recording of the run is checked against.
            "plant_stream": {k: final[k] for k in ("samples", "first_stamp",
                                                          "last_stamp", "ack_waits",
                                                          "finished", "error")
                             if k in final},
            # What a plant that never started was waiting for (a controller that does not
            # subscribe every sample topic, say).
            "plant_waiting_for": final.get("waiting_for", ""),
            **graph.extra(monitor)}
    return graph.rows(monitor), info
