"""What a bag says about a run: topic statistics and the control figures of the rig.

Pure functions on :class:`rotor_bag.reader.BagContents`; the review tool, the
plots and the tests use them. The rig is recognised by its namespace
(``/trms``, ``/heli3dof``); the run's own parameters, stored in the bag by the
recorder, give what the figures need (encoder offsets, disturbance times).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import yaml

from rotor_bag.metadata import METADATA_PARAMETERS, METADATA_PROVENANCE, METADATA_RUN
from rotor_bag.reader import BagContents, BagError, ContractTypeError, decode
from rotor_bag.series import (
    contract_closed_loop,
    heli_closed_loop,
    named_series,
    require,
    stored_offsets,
    trms_closed_loop,
)
from rotor_base import contract, registry
from rotor_base.bounded import brief, clip, load_yaml
from rotor_base.errors import ConfigError
from rotor_base.excitation import ExcitationParams
from rotor_base.faults import FaultParams
from rotor_base.metrics import (
    chatter_summary,
    contract_summary,
    holding_windows,
    regulation_summary,
    tracking_summary,
)
from rotor_base.stamps import msg_ns

BAND = 0.02        # rad: "settled" means every |error| stays within this


# Topics whose stamps lie on the sample grid: the contract's samples, the controllers'
# states (one per sample) and the lock-step clock. A diagnostics timer's stamps do not,
# nor do the identifier's estimates (no update on the elevation stop).
GRID_TOPICS = (contract.TOPIC_ENCODERS, contract.TOPIC_TACHOMETERS, "tsmc_state",
               contract.TOPIC_MFC_STATE, "clock")


def _grid_stamps(msgs: list[Any]) -> np.ndarray | None:
    """Sample stamps [ns] of a topic's messages (header stamp, or a Clock's time)."""
    if not msgs:
        return None
    first = msgs[0]
    if hasattr(first, "header"):
        return np.array([msg_ns(m.header.stamp) for m in msgs], dtype=np.int64)
    if hasattr(first, "clock") and hasattr(first.clock, "nanosec"):
        return np.array([int(m.clock.sec) * 1_000_000_000 + int(m.clock.nanosec)
                         for m in msgs], dtype=np.int64)
    return None


def lost_samples(stamps: np.ndarray, first: int | None = None,
                 last: int | None = None) -> int:
    """Samples missing on a stamp grid (``lost_samples`` of :mod:`rotor_base.vocabulary`).

    The grid runs from the first stamp to the last, or from ``first`` and to ``last``
    [ns] when they lie beyond (the first and the last sample the plant says it sent):
    samples missing before the first or after the last recorded stamp are lost too.
    """
    grid = np.unique(stamps)
    if len(grid) < 3:
        return 0
    period = float(np.median(np.diff(grid)))
    lo = int(grid[0]) if first is None else min(int(grid[0]), first)
    hi = int(grid[-1]) if last is None else max(int(grid[-1]), last)
    expected = round((hi - lo) / period) + 1
    return max(0, expected - len(grid))


# Topics the plant itself publishes, one message per sample: its own account of them
# (diagnostics ``first_stamp``, ``last_stamp``) bounds their grid.
PLANT_TOPICS = (contract.TOPIC_ENCODERS, contract.TOPIC_TACHOMETERS)


def plant_stream(bag: BagContents, ns: str) -> dict[str, int] | None:
    """What the plant in namespace ``ns`` says it sent: ``first`` and ``last`` stamp [ns]
    and ``samples``, from its diagnostics in the bag (the largest span any status gives);
    ``None`` without them (a bag of a plant that does not report them)."""
    topic = f"{ns}/{contract.TOPIC_DIAGNOSTICS}"
    if topic not in bag.messages:
        return None
    out: dict[str, int] | None = None
    for _, msg in decode(bag, topic):
        for st in msg.status:
            if not st.name.endswith(": plant"):
                continue
            kv = {k.key: k.value for k in st.values}
            try:
                first, last = int(kv["first_stamp"]), int(kv["last_stamp"])
                samples = int(kv.get("samples", "0"))
            except (KeyError, ValueError):
                continue
            if samples <= 0 or last < first:
                continue
            out = ({"first": first, "last": last, "samples": samples} if out is None else
                   {"first": min(out["first"], first), "last": max(out["last"], last),
                    "samples": max(out["samples"], samples)})
    return out


def topic_table(bag: BagContents) -> dict[str, dict[str, Any]]:
    """Per topic: type, count, mean receive rate [Hz], ``lost_samples`` on the stamp grid
    (stamped topics; ``None`` for the others; the plant's topics from the first to the
    last sample it says it sent) and ``max_receive_gap`` [s]."""
    out = {}
    spans: dict[str, dict[str, int] | None] = {}
    for topic, msgs in sorted(bag.messages.items()):
        t = np.array([m[0] for m in msgs], dtype=np.int64)
        entry: dict[str, Any] = {"type": bag.types.get(topic, ""), "count": len(msgs)}
        stamps = None
        ns, _, name = topic.rpartition("/")
        span = None
        if name in GRID_TOPICS:
            try:
                stamps = _grid_stamps([m for _, m in decode(bag, topic)])
                if name in PLANT_TOPICS:
                    if ns not in spans:
                        spans[ns] = plant_stream(bag, ns)
                    span = spans[ns]
            except ContractTypeError:   # contradicts the contract: not reviewed
                raise
            except BagError:            # a type we cannot decode: counts only
                stamps = None
        entry["lost_samples"] = None if stamps is None else lost_samples(
            stamps, *((span["first"], span["last"]) if span else (None, None)))
        if len(t) >= 2:
            span_s = (t[-1] - t[0]) * 1e-9
            entry.update(rate=(len(t) - 1) / span_s if span_s > 0 else None,
                         max_receive_gap=float(np.diff(t).max() * 1e-9))
        else:
            entry.update(rate=None, max_receive_gap=None)
        out[topic] = entry
    return out


def node_parameters(bag: BagContents) -> dict[str, dict[str, Any]]:
    """Parameters of each node as stored by the recorder, by fully qualified name."""
    out = {}
    for name, data in bag.metadata:
        if name == METADATA_PARAMETERS and "node" in data:
            try:
                params = load_yaml(data.get("parameters", "")) or {}
            except yaml.YAMLError as err:
                raise BagError(f"metadata '{name}' of node '{clip(data['node'])}' is not "
                               f"YAML ({str(err).splitlines()[0][:200]})") from err
            if not isinstance(params, dict):
                raise BagError(f"metadata '{name}' of node '{clip(data['node'])}' is a "
                               f"{type(params).__name__}: expected a mapping of parameters")
            out[data["node"]] = params
    return out


def _numbers(params: dict[str, Any], key: str, node: str) -> list[float]:
    value = params.get(key) or []
    if not isinstance(value, list) or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise BagError(f"stored parameter '{key}' of {node} is {brief(value)}: expected a "
                       "list of numbers")
    return [float(v) for v in value]


def provenance(bag: BagContents) -> dict[str, str]:
    """The project version and command line stored by the recorder."""
    for name, data in bag.metadata:
        if name == METADATA_PROVENANCE:
            return dict(data)
    return {}


def run_info(bag: BagContents) -> dict[str, Any]:
    """What the run was (rig, scenario, seed, event time, mode), as ``rig --bag`` stored
    it; empty for a bag recorded otherwise."""
    for name, data in bag.metadata:
        if name == METADATA_RUN:
            out: dict[str, Any] = dict(data)
            for key in ("seed",):
                if key in out:
                    out[key] = int(out[key])
            for key in ("event_time", "duration"):
                if key in out:
                    out[key] = float(out[key])
            return out
    return {}


def rigs(bag: BagContents) -> list[str]:
    """The registered rigs whose encoder topic is in the bag (``rotor_base.registry``)."""
    return [name for name, e in registry.rigs().items()
            if f"{e.contract.namespace}/{contract.TOPIC_ENCODERS}" in bag.messages]


def contract_figures(bag: BagContents, entry: registry.RigEntry) -> dict[str, Any]:
    """The figures of a run of any rig from its contract's topics alone
    (:func:`rotor_base.metrics.contract_summary`: each encoder angle's regulation to the
    rig's zero, the effort, the saturation and the chatter of ``motor_voltage``), as
    ``rotor_sim`` and ``rig`` compute them for a rig whose entry names no figures."""
    rig = entry.contract
    loop = contract_closed_loop(bag, rig, run_info(bag))
    if isinstance(loop, str):
        return {"error": loop}
    diag = last_diagnostics(bag, rig.namespace, ": plant")
    return {"rig": entry.name, "commands_from": "motor_voltage",
            **contract_summary(loop.t, loop.angles, loop.volts, loop.saturated,
                               rig.encoder_joints, rig.command_names),
            "watchdog_trips": int(diag.get("watchdog_trips", 0) or 0),
            "faults": fault_windows(bag, entry.node_name), "plant_counters": diag}


def last_diagnostics(bag: BagContents, ns: str, status_suffix: str) -> dict[str, str]:
    """Key-values of the last diagnostic status whose name ends with ``status_suffix``."""
    topic = f"{ns}/{contract.TOPIC_DIAGNOSTICS}"
    last: dict[str, str] = {}
    for _, msg in decode(bag, topic) if topic in bag.messages else ():
        for st in msg.status:
            if st.name.endswith(status_suffix):
                last = {kv.key: kv.value for kv in st.values}
    return last


def _params_of(params: dict[str, dict[str, Any]], node: str) -> dict[str, Any]:
    return next((v for k, v in params.items() if k.rsplit("/", 1)[-1] == node), {})


def fault_windows(bag: BagContents, plant_node: str) -> list[dict[str, Any]]:
    """The injected-fault windows of the run, from the plant's stored parameters."""
    plant = _params_of(node_parameters(bag), plant_node)
    try:
        flat = {k.split(".", 1)[1]: tuple(_numbers(plant, k, plant_node)) for k in plant
                if k.startswith("faults.")}
        return FaultParams(**flat).windows()
    except (TypeError, ConfigError):
        return []


def disturbance_events(plant: dict[str, Any]) -> list[dict[str, Any]]:
    """The disturbance pulses of a plant's stored parameters: axis, time, duration, torque."""
    out = []
    for axis in ("pitch", "yaw", "elevation", "travel"):
        p = _numbers(plant, f"disturbance.{axis}", "the plant")
        for k in range(0, len(p) - 2, 3):
            out.append({"axis": axis, "time": float(p[k]), "duration": float(p[k + 1]),
                        "torque": float(p[k + 2])})
    return sorted(out, key=lambda e: e["time"])


def event_time(bag: BagContents, events: list[dict[str, Any]]) -> float:
    """The run's event: the scenario's (stored by ``rig --bag``), else the first
    disturbance pulse, else 0."""
    info = run_info(bag)
    if "event_time" in info:
        return float(info["event_time"])
    return events[0]["time"] if events else 0.0


def excitation_info(bag: BagContents, controller_node: str) -> dict[str, Any] | None:
    """The identification signal the controller added to its commands (None when off).

    From the controller's stored ``excitation.*`` parameters (docs/calibration.md).
    """
    ctrl = _params_of(node_parameters(bag), controller_node)
    flat: dict[str, Any] = {k.split(".", 1)[1]: v for k, v in ctrl.items()
                            if k.startswith("excitation.")}
    try:
        fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                                  for k, v in flat.items()}
        params = ExcitationParams(**fields)
    except (TypeError, ConfigError):
        return None
    if params.kind == "none":
        return None
    # The band a fit can use: a random binary signal's spectrum is flat to within 3 dB
    # up to 0.44 / bit_time (rotor_base/excitation.py); a multisine's is its sines'.
    band = ([0.0, 0.44 / params.bit_time] if params.kind == "prbs"
            else [params.f_low, params.f_high])
    return {"kind": params.kind, "amplitude": list(params.amplitude), "start": params.start,
            "end": params.end, "ramp": params.ramp, "bit_time": params.bit_time,
            "f_low": params.f_low, "f_high": params.f_high, "n_sines": params.n_sines,
            "band_hz": band, "seed": params.seed}


def trms_figures(bag: BagContents, entry: registry.RigEntry | None = None) -> dict[str, Any]:
    """Regulation figures of a TRMS run, as ``rig`` and ``rotor_sim`` compute them
    (errors from the encoders and the controller's offsets, figures after the run's
    event), the disturbance pulses and fault windows of the plant's parameters."""
    del entry                  # the registry's signature; the rig is known
    ns = contract.TRMS.namespace
    params = node_parameters(bag)
    tsmc, plant = _params_of(params, "tsmc_node"), _params_of(params, "trms_node")
    loop = trms_closed_loop(bag, tsmc, run_info(bag), stored_offsets(params, contract.TRMS))
    if isinstance(loop, str):
        return {"error": loop}
    t = (loop.stamps - loop.stamps[0]) * 1e-9
    errors, volts, sat = loop.errors, loop.volts, loop.saturated
    events = disturbance_events(plant)
    s = regulation_summary(t, errors, volts, sat, event_time(bag, events), BAND)
    diag = last_diagnostics(bag, ns, ": plant")
    # Chatter over the holding phases: before the event and from settling on (as rig).
    hold = holding_windows(t, [(s["event_time"], s["settling_time"])])
    return {"rig": "trms", **s, "commands_from": loop.source, "disturbances": events,
            "chatter": chatter_summary(t, volts, ("main", "tail"), hold),
            "watchdog_trips": int(diag.get("watchdog_trips", 0) or 0),
            "faults": fault_windows(bag, "trms_node"), "plant_counters": diag,
            "excitation": excitation_info(bag, "tsmc_node")}


def _steps(t: np.ndarray, u: np.ndarray) -> list[float]:
    idx = np.flatnonzero(np.diff(u) != 0) + 1
    return [float(t[i]) for i in idx]


def _settling(t: np.ndarray, e: np.ndarray, start: float, end: float) -> float | None:
    inside = (t >= start) & (t < end)
    if not np.any(inside):
        return None
    out = np.flatnonzero(inside & (np.abs(e) > BAND))
    if not out.size:
        return 0.0
    last = out[-1]
    if last + 1 >= len(t) or t[last + 1] >= end:
        return None
    return float(t[last + 1] - start)


def heli_figures(bag: BagContents, entry: registry.RigEntry | None = None) -> dict[str, Any]:
    """Tracking figures of a helicopter run: RMS and peak of e1, e2, settling after each
    reference step, effort, saturation, the identifier's estimates at the end."""
    del entry                  # the registry's signature; the rig is known
    ns = contract.HELI3DOF.namespace
    t_st, st = named_series(bag, f"{ns}/{contract.TOPIC_MFC_STATE}")
    if not len(t_st):
        return _heli_any_controller(bag)
    require(st, ("e1", "e2", "voltage_front", "voltage_back", "saturated", "u_m1", "u_m2",
                  "cos_guard", "thrust_guard"), f"{ns}/{contract.TOPIC_MFC_STATE}")
    t = (t_st - t_st[0]) * 1e-9
    e1, e2 = st["e1"], st["e2"]
    volts = np.column_stack([st["voltage_front"], st["voltage_back"]])
    steps = []
    for name, u, e in (("elevation", st["u_m1"], e1), ("travel", st["u_m2"], e2)):
        times = _steps(t, u)
        for start, end in zip(times, [*times[1:], float(t[-1]) + 1.0][:len(times)],
                              strict=True):
            steps.append({"output": name, "time": start,
                          "step_settling_time": _settling(t, e, start, end)})
    t_est, est = named_series(bag, f"{ns}/{contract.TOPIC_RLS_ESTIMATES}")
    final = {k: float(v[-1]) for k, v in est.items()} if len(t_est) else {}
    diag = last_diagnostics(bag, ns, ": plant")
    s = tracking_summary(t, np.column_stack([e1, e2]), volts, st["saturated"] > 0.5)
    return {"rig": "heli3dof", **s,
            "guarded_fraction": float(np.mean((st["cos_guard"] > 0.5)
                                              | (st["thrust_guard"] > 0.5))),
            "reference_steps": sorted(steps, key=lambda s: s["time"]),
            "chatter": chatter_summary(t, volts, ("front", "back")),
            "watchdog_trips": int(diag.get("watchdog_trips", 0) or 0),
            "final_estimates": final,
            "disturbances": disturbance_events(_params_of(node_parameters(bag),
                                                          "heli3dof_node")),
            "faults": fault_windows(bag, "heli3dof_node"),
            "excitation": excitation_info(bag, "mfc_node"), "plant_counters": diag}


def _heli_any_controller(bag: BagContents) -> dict[str, Any]:
    """:func:`heli_figures` of a run without ``mfc_state`` (``rig heli3dof --controller``):
    from the encoders, ``motor_voltage`` and the reference the run info stores, as ``rig``
    computes them (``rotor_compose.simulation.any_controller.heli_figures``)."""
    loop = heli_closed_loop(bag, run_info(bag))
    if isinstance(loop, str):
        return {"error": loop}
    e = loop.reference - loop.angles[:, [0, 2]]
    steps = []
    for i, name in enumerate(("elevation", "travel")):
        times = _steps(loop.t, loop.inputs[:, i])
        for start, end in zip(times, [*times[1:], float(loop.t[-1]) + 1.0][:len(times)],
                              strict=True):
            steps.append({"output": name, "time": start,
                          "step_settling_time": _settling(loop.t, e[:, i], start, end)})
    diag = last_diagnostics(bag, contract.HELI3DOF.namespace, ": plant")
    return {"rig": "heli3dof", "commands_from": "motor_voltage",
            **tracking_summary(loop.t, e, loop.volts, loop.saturated),
            "reference_steps": sorted(steps, key=lambda s: s["time"]),
            "chatter": chatter_summary(loop.t, loop.volts, ("front", "back")),
            "watchdog_trips": int(diag.get("watchdog_trips", 0) or 0),
            "disturbances": disturbance_events(_params_of(node_parameters(bag),
                                                          "heli3dof_node")),
            "faults": fault_windows(bag, "heli3dof_node"), "plant_counters": diag}


def review(bag: BagContents) -> dict[str, Any]:
    """Everything ``bag_review`` reports, as one JSON-ready mapping."""
    starts = [m[0][0] for m in bag.messages.values() if m]
    ends = [m[-1][0] for m in bag.messages.values() if m]
    figures = {}
    for rig in rigs(bag):
        entry = registry.rig_entry(rig)
        figures[rig] = registry.resolve(entry.figures)(bag, entry)
    return {"complete": bag.complete, "problem": bag.problem,
            "recording_span": (max(ends) - min(starts)) * 1e-9 if starts else 0.0,
            "run": run_info(bag),
            "messages": sum(len(m) for m in bag.messages.values()),
            "topics": topic_table(bag), "rigs": figures, "provenance": provenance(bag),
            "nodes": sorted(node_parameters(bag))}
