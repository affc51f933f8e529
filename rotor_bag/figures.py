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

from rotor_bag.provenance import METADATA_PARAMETERS, METADATA_PROVENANCE
from rotor_bag.reader import BagContents, decode
from rotor_plant import contract
from rotor_plant.errors import ConfigError
from rotor_plant.faults import FaultParams
from rotor_plant.metrics import regulation_summary

BAND = 0.02        # rad: "settled" means every |error| stays within this


def topic_table(bag: BagContents) -> dict[str, dict[str, Any]]:
    """Per topic: type, count, mean rate [Hz], largest gap [s] and gaps over 3x the median."""
    out = {}
    for topic, msgs in sorted(bag.messages.items()):
        t = np.array([m[0] for m in msgs], dtype=np.int64)
        entry: dict[str, Any] = {"type": bag.types.get(topic, ""), "count": len(msgs)}
        if len(t) >= 2:
            dt = np.diff(t) * 1e-9
            span = (t[-1] - t[0]) * 1e-9
            entry.update(rate=(len(t) - 1) / span if span > 0 else None,
                         max_gap=float(dt.max()),
                         gaps=int(np.sum(dt > 3 * max(float(np.median(dt)), 1e-9))))
        else:
            entry.update(rate=None, max_gap=None, gaps=0)
        out[topic] = entry
    return out


def node_parameters(bag: BagContents) -> dict[str, dict[str, Any]]:
    """Parameters of each node as stored by the recorder, by fully qualified name."""
    out = {}
    for name, data in bag.metadata:
        if name == METADATA_PARAMETERS and "node" in data:
            out[data["node"]] = yaml.safe_load(data.get("parameters", "")) or {}
    return out


def provenance(bag: BagContents) -> dict[str, str]:
    """The project version and command line stored by the recorder."""
    for name, data in bag.metadata:
        if name == METADATA_PROVENANCE:
            return dict(data)
    return {}


def rigs(bag: BagContents) -> list[str]:
    """The rigs whose encoder topic is in the bag."""
    return [name for name, c in (("trms", contract.TRMS), ("heli3dof", contract.HELI3DOF))
            if f"{c.namespace}/{contract.TOPIC_ENCODERS}" in bag.messages]


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def named_series(bag: BagContents, topic: str, field: str = "position"
                 ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Stamps [ns] and the named values of a JointState topic (one array per name)."""
    msgs = [m for _, m in decode(bag, topic)] if topic in bag.messages else []
    if not msgs:
        return np.zeros(0, dtype=np.int64), {}
    names = list(msgs[0].name)
    stamps = np.array([_stamp(m) for m in msgs], dtype=np.int64)
    values = np.array([list(getattr(m, field)) if len(getattr(m, field)) == len(names)
                       else [np.nan] * len(names) for m in msgs], dtype=float)
    return stamps, {n: values[:, i] for i, n in enumerate(names)}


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
    flat = {k.split(".", 1)[1]: tuple(v or ()) for k, v in plant.items()
            if k.startswith("faults.")}
    try:
        return FaultParams(**flat).windows()
    except (TypeError, ConfigError):
        return []


def trms_figures(bag: BagContents) -> dict[str, Any]:
    """Regulation figures of a TRMS run (errors from the encoders and the controller's
    offsets; settling after each disturbance pulse of the plant's parameters)."""
    ns = contract.TRMS.namespace
    t_enc, enc = named_series(bag, f"{ns}/encoders")
    t_st, st = named_series(bag, f"{ns}/tsmc_state")
    if not len(t_enc) or not len(t_st):
        return {"error": "no encoder or tsmc_state samples"}
    params = node_parameters(bag)
    tsmc, plant = _params_of(params, "tsmc_node"), _params_of(params, "trms_node")
    common, ie, is_ = np.intersect1d(t_enc, t_st, return_indices=True)
    t = (common - common[0]) * 1e-9
    errors = np.column_stack([enc["pitch"][ie] + float(tsmc.get("pitch_offset", 0.0)),
                              enc["yaw"][ie] + float(tsmc.get("yaw_offset", 0.0))])
    volts = np.column_stack([st["voltage_main"][is_], st["voltage_tail"][is_]])
    sat = st["saturated"][is_] > 0.5
    pulses = sorted({float(p[k]) for key in ("disturbance.pitch", "disturbance.yaw")
                     for p in [plant.get(key) or []] for k in range(0, len(p), 3)})
    events = pulses or [0.0]
    ends = [*events[1:], float(t[-1]) + 1.0]
    per_event = []
    for start, end in zip(events, ends, strict=True):
        window = t < end
        s = regulation_summary(t[window], errors[window], volts[window], sat[window], start,
                               BAND)
        per_event.append({"event_time": start, "settling_time": s["settling_time"],
                          "peak_error": s["peak_error"], "rms_error": s["rms_error"]})
    whole = regulation_summary(t, errors, volts, sat, 0.0, BAND)
    diag = last_diagnostics(bag, ns, ": plant")
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return {"rig": "trms", "samples": len(t), "duration": float(t[-1]),
            "rms_error": whole["rms_error"], "peak_error": whole["peak_error"],
            "final_error": whole["final_error"], "events": per_event,
            "control_effort_rms": whole["control_effort_rms"],
            "saturation_time": float(np.sum(sat) * dt),
            "watchdog_trips": int(diag.get("watchdog_trips", 0) or 0),
            "faults": fault_windows(bag, "trms_node"), "plant_counters": diag}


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


def heli_figures(bag: BagContents) -> dict[str, Any]:
    """Tracking figures of a helicopter run: RMS and peak of e1, e2, settling after each
    reference step, effort, saturation, the identifier's estimates at the end."""
    ns = contract.HELI3DOF.namespace
    t_st, st = named_series(bag, f"{ns}/{contract.TOPIC_MFC_STATE}")
    if not len(t_st):
        return {"error": "no mfc_state samples"}
    t = (t_st - t_st[0]) * 1e-9
    e1, e2 = st["e1"], st["e2"]
    volts = np.column_stack([st["voltage_front"], st["voltage_back"]])
    sat = st["saturated"] > 0.5
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    steps = []
    for name, u, e in (("elevation", st["u_m1"], e1), ("travel", st["u_m2"], e2)):
        times = _steps(t, u)
        for start, end in zip(times, [*times[1:], float(t[-1]) + 1.0][:len(times)],
                              strict=True):
            steps.append({"output": name, "time": start,
                          "settling_time": _settling(t, e, start, end)})
    t_est, est = named_series(bag, f"{ns}/{contract.TOPIC_RLS_ESTIMATES}")
    final = {k: float(v[-1]) for k, v in est.items()} if len(t_est) else {}
    diag = last_diagnostics(bag, ns, ": plant")
    return {"rig": "heli3dof", "samples": len(t), "duration": float(t[-1]),
            "rms_error": {"elevation": float(np.sqrt(np.nanmean(e1 ** 2))),
                          "travel": float(np.sqrt(np.nanmean(e2 ** 2)))},
            "peak_error": {"elevation": float(np.nanmax(np.abs(e1))),
                           "travel": float(np.nanmax(np.abs(e2)))},
            "reference_steps": sorted(steps, key=lambda s: s["time"]),
            "control_effort_rms": [float(x) for x in np.sqrt(np.mean(volts ** 2, axis=0))],
            "saturation_time": float(np.sum(sat) * dt),
            "guarded_samples": int(np.sum((st["cos_guard"] > 0.5) | (st["thrust_guard"] > 0.5))),
            "watchdog_trips": int(diag.get("watchdog_trips", 0) or 0),
            "final_estimates": final, "faults": fault_windows(bag, "heli3dof_node"),
            "plant_counters": diag}


def review(bag: BagContents) -> dict[str, Any]:
    """Everything ``bag_review`` reports, as one JSON-ready mapping."""
    starts = [m[0][0] for m in bag.messages.values() if m]
    ends = [m[-1][0] for m in bag.messages.values() if m]
    figures = {}
    for rig in rigs(bag):
        figures[rig] = trms_figures(bag) if rig == "trms" else heli_figures(bag)
    return {"complete": bag.complete, "problem": bag.problem,
            "duration": (max(ends) - min(starts)) * 1e-9 if starts else 0.0,
            "messages": sum(len(m) for m in bag.messages.values()),
            "topics": topic_table(bag), "rigs": figures, "provenance": provenance(bag),
            "nodes": sorted(node_parameters(bag))}
