"""The picture of a recorded run (``bag_review --plot``), drawn with matplotlib (Agg).

Made to be read at a glance: errors about the set point with the settling band,
the scenario's event and the disturbances as vertical lines, injected faults
shaded, the motor voltages raw (faint) under a 50 ms moving average with the
actuator limits, axis labels with units, and a title saying which rig,
scenario, seed and version. Several bags: the runs overlaid, one colour each.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rotor_bag.figures import BAND, named_series, node_parameters, run_info
from rotor_bag.prediction import Prediction
from rotor_bag.reader import BagContents, BagError
from rotor_bag.series import (
    contract_closed_loop,
    heli_closed_loop,
    stored_offsets,
    trms_closed_loop,
)
from rotor_base import contract, registry
from rotor_base.excitation import Excitation, ExcitationParams

SMOOTH_S = 0.05         # moving-average window of the drawn voltages [s]


def smooth(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (edges: over what exists), shape kept."""
    if n <= 1 or len(x) < n:
        return np.asarray(x, dtype=float)
    kernel = np.ones(n)
    num = np.convolve(np.nan_to_num(x), kernel, "same")
    den = np.convolve(np.ones(len(x)), kernel, "same")
    return num / den


def _window(t: np.ndarray) -> int:
    """Samples in :data:`SMOOTH_S` at the run's sample period."""
    if len(t) < 2:
        return 1
    return max(1, round(SMOOTH_S / max(float(np.median(np.diff(t))), 1e-6)))


def _params(bag: BagContents, node: str) -> dict[str, Any]:
    return next((v for k, v in node_parameters(bag).items() if k.rsplit("/", 1)[-1] == node),
                {})


@dataclass
class RunSeries:
    """What the plots draw of one run, on one time axis (s from the first closed-loop
    sample, as the figures)."""

    rig: str
    t: np.ndarray                        # sample times of the closed loop [s]
    outputs: dict[str, np.ndarray]       # TRMS: errors about hover; heli: angles [rad]
    references: dict[str, np.ndarray]    # heli: reference-model outputs [rad]
    errors: dict[str, np.ndarray]        # [rad]
    volts: dict[str, np.ndarray]         # [V]
    limits: tuple[float, float]          # actuator limits [V]
    sliding: dict[str, np.ndarray]       # TRMS: s1, s2
    t_est: np.ndarray                    # heli: estimate times [s]
    estimates: dict[str, np.ndarray]
    bounds: dict[str, tuple[float, float]]


def _common(t_a: np.ndarray, t_b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.intersect1d(t_a, t_b, return_indices=True)


def _contract_series(bag: BagContents, entry: registry.RigEntry) -> RunSeries:
    """The drawn series of a rig without a plot of its own: its encoder angles from the
    rig's zero and its commands (:func:`rotor_bag.series.contract_closed_loop`)."""
    rig = entry.contract
    loop = contract_closed_loop(bag, rig, run_info(bag))
    if isinstance(loop, str):
        raise BagError(f"nothing to plot of {entry.name}: {loop}")
    angles = {n: loop.angles[:, i] for i, n in enumerate(rig.encoder_joints)}
    lows, highs = zip(*rig.voltage_limits, strict=True)
    return RunSeries(entry.name, loop.t, angles, {}, angles,
                     {n: loop.volts[:, i] for i, n in enumerate(rig.command_names)},
                     (min(lows), max(highs)), {}, np.zeros(0), {}, {})


def _trms_series(bag: BagContents, entry: registry.RigEntry) -> RunSeries:
    """The TRMS's drawn series: errors about hover, the commands, TSMC's sliding
    variables."""
    del entry
    ns = contract.TRMS.namespace
    tsmc = _params(bag, "tsmc_node")
    loop = trms_closed_loop(bag, tsmc, run_info(bag),
                            stored_offsets(node_parameters(bag), contract.TRMS))
    if isinstance(loop, str):
        raise BagError(f"nothing to plot of the TRMS: {loop}")
    t_st, st = named_series(bag, f"{ns}/tsmc_state")
    _, _, is_ = _common(loop.stamps, t_st)
    err = {"pitch": loop.errors[:, 0], "yaw": loop.errors[:, 1]}
    lim = float(tsmc.get("motor_main.voltage_limit", contract.TRMS.voltage_limits[0][1]))
    # The sliding variables are TSMC's own; any other controller has none to draw.
    sliding = ({"s1": st["s1"][is_], "s2": st["s2"][is_]}
               if loop.source == "tsmc_state" and "s1" in st else {})
    return RunSeries("trms", (loop.stamps - loop.stamps[0]) * 1e-9, err, {}, err,
                     {"main": loop.volts[:, 0], "tail": loop.volts[:, 1]},
                     (-lim, lim), sliding, np.zeros(0), {}, {})


def _heli_series(bag: BagContents, entry: registry.RigEntry) -> RunSeries:
    """The helicopter's drawn series: outputs with the reference, errors, commands, the
    identifier's estimates."""
    del entry
    ns = contract.HELI3DOF.namespace
    t_enc, enc = named_series(bag, f"{ns}/{contract.TOPIC_ENCODERS}")
    t_st, st = named_series(bag, f"{ns}/{contract.TOPIC_MFC_STATE}")
    if not len(t_st):
        # Any controller (rig heli3dof --controller): the reference the run info stores.
        heli = heli_closed_loop(bag, run_info(bag))
        if isinstance(heli, str):
            raise BagError(f"nothing to plot of the helicopter: {heli}")
        out = {"elevation": heli.angles[:, 0], "travel": heli.angles[:, 2]}
        ref = {"elevation": heli.reference[:, 0], "travel": heli.reference[:, 1]}
        return RunSeries("heli3dof", heli.t, out, ref,
                         {k: ref[k] - out[k] for k in out},
                         {"front": heli.volts[:, 0], "back": heli.volts[:, 1]},
                         contract.HELI3DOF.voltage_limits[0], {}, np.zeros(0), {}, {})
    t_est, est = named_series(bag, f"{ns}/{contract.TOPIC_RLS_ESTIMATES}")
    mfc, rls = _params(bag, "mfc_node"), _params(bag, "rls_node")
    common, ie, is_ = _common(t_enc, t_st)
    t0 = common[0] if len(common) else 0
    low = [*(rls.get("low_p") or []), *(rls.get("low_disturbance") or [])]
    high = [*(rls.get("high_p") or []), *(rls.get("high_disturbance") or [])]
    bounds = {f"p{i + 1}": (float(lo), float(hi))
              for i, (lo, hi) in enumerate(zip(low, high, strict=False))}
    return RunSeries(
        "heli3dof", (common - t0) * 1e-9,
        {"elevation": enc["elevation"][ie], "travel": enc["travel"][ie]},
        {"elevation": st["elevation_ref"][is_], "travel": st["travel_ref"][is_]},
        {"elevation": st["e1"][is_], "travel": st["e2"][is_]},
        {"front": st["voltage_front"][is_], "back": st["voltage_back"][is_]},
        (float(mfc.get("voltage_min", 0.0)), float(mfc.get("voltage_max", 5.0))), {},
        (t_est - t0) * 1e-9 if len(t_est) else np.zeros(0), est, bounds)


def run_series(bag: BagContents, rig: str) -> RunSeries:
    """The drawn series of one rig in a bag (its registry entry's plot, or the
    contract's)."""
    entry = registry.rig_entry(rig)
    return rig_plot(entry).series(bag, entry)


def title(report: dict[str, Any], rig: str) -> str:
    """Rig, scenario, seed, adaptation, mode and version of a run."""
    run, prov = report.get("run") or {}, report.get("provenance") or {}
    parts = [{"trms": "TRMS", "heli3dof": "3-DOF helicopter"}.get(rig, rig)]
    parts += [f"{k} {run[k]}" for k in ("scenario", "seed", "adaptation", "mode") if k in run]
    if not run:
        parts.append("scenario not recorded")
    version = prov.get("version", "?") + (f" ({prov['git']})" if prov.get("git") else "")
    return ", ".join(parts) + f"; rotor-rig {version}"


def headline(fig: dict[str, Any]) -> str:
    """The run's main figures in one line (names of docs/figures.md)."""
    parts = []
    if "settling_time" in fig:
        st = fig["settling_time"]
        parts.append("not settled" if st is None else f"settling time {st:.3f} s")
    rms = fig.get("rms_error") or {}
    after = " after the event" if fig.get("event_time") else ""
    parts.append(f"rms error{after} " + ", ".join(
        f"{k} {'-' if v is None else f'{v:.4f}'}" for k, v in rms.items()) + " rad")
    if "saturation_fraction" in fig:
        parts.append(f"saturated {100 * fig['saturation_fraction']:.1f} %")
    return "; ".join(parts)


def _events(ax: Any, fig: dict[str, Any], label: bool) -> None:
    """Disturbances and the scenario's event as vertical lines, faults shaded."""
    drawn = set()
    for d in fig.get("disturbances", ()):
        ax.axvline(d["time"], color="0.3", ls=":", lw=1.2)
        drawn.add(d["time"])
        if label:
            ax.text(d["time"], 1.0, f" {d['axis']} disturbance {d['torque']:g} N m, "
                    f"{d['duration']:g} s", transform=ax.get_xaxis_transform(),
                    fontsize="x-small", va="bottom", color="0.2")
    ev = fig.get("event_time") or 0.0
    if ev and ev not in drawn:
        ax.axvline(ev, color="0.3", ls=":", lw=1.2)
        if label:
            ax.text(ev, 1.0, " event", transform=ax.get_xaxis_transform(),
                    fontsize="x-small", va="bottom", color="0.2")
    for w in fig.get("faults", ()):
        ax.axvspan(w["start"], w["end"], color="red", alpha=0.10, lw=0)
        if label:
            ax.text(w["start"], 0.98, f" {w['fault']}", transform=ax.get_xaxis_transform(),
                    fontsize="x-small", color="darkred", va="top")


def _voltage_panel(ax: Any, s: RunSeries, colours: Sequence[str], tag: str = "",
                   raw: bool = True) -> None:
    n = _window(s.t)
    for (name, v), c in zip(s.volts.items(), colours, strict=False):
        if raw:
            ax.plot(s.t, v, color=c, lw=0.4, alpha=0.15)
        ax.plot(s.t, smooth(v, n), color=c, lw=1.4, label=f"{tag}{name}")
    for lim in s.limits:
        ax.axhline(lim, color="red", ls="--", lw=0.9)
    ax.text(1.0, s.limits[1], " limit", transform=ax.get_yaxis_transform(), color="red",
            fontsize="x-small", va="center")
    ax.set_ylabel("motor voltage [V]")


def _band(ax: Any) -> None:
    ax.axhspan(-BAND, BAND, color="green", alpha=0.12, lw=0, label=f"±{BAND} rad band")
    ax.axhline(0.0, color="k", lw=0.6)


def _excitation_signal(ex: dict[str, Any], t: np.ndarray, channels: int) -> np.ndarray:
    """The test signal recomputed from the controller's stored parameters, shape (N, n) [V]."""
    keys = ("kind", "start", "end", "ramp", "bit_time", "f_low", "f_high", "n_sines", "seed")
    signal = Excitation(ExcitationParams(amplitude=tuple(ex["amplitude"]),
                                         **{k: ex[k] for k in keys}), channels)
    return np.array([signal.value(float(x)) for x in t]).reshape(len(t), channels)


def _fit_panels(axes: Sequence[Any], predictions: Sequence[Prediction]) -> None:
    """Measured against predicted angles (one panel each), then the residuals."""
    names = [c for c, u in zip(predictions[0].channels, predictions[0].units, strict=True)
             if u == "rad"]
    styles = ("-", "--", "-.", ":")
    for ax, name in zip(axes, names, strict=False):
        first = predictions[0]
        i = first.channels.index(name)
        ax.plot(first.t, first.measured[:, i], color="k", lw=1.0, label=f"{name} measured")
        for k, p in enumerate(predictions):
            ax.plot(p.t, p.predicted[:, i], ls=styles[k % 4], lw=0.9,
                    label=f"predicted: {p.label}")
        ax.set_ylabel(f"{name} [rad]")
    ax = axes[len(names)]
    c = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, p in enumerate(predictions):
        for j, name in enumerate(names):
            i = p.channels.index(name)
            ax.plot(p.t, p.measured[:, i] - p.predicted[:, i], color=c[j % len(c)],
                    ls=styles[k % 4], lw=0.7, label=f"{name}, {p.label}")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel("measured - predicted [rad]")
    axes[0].set_title("fit: the recorded commands replayed through each model, open loop in "
                      "segments started from the measured state", fontsize="small",
                      loc="left")


def _contract_panels(axes: Any, s: RunSeries, c: Sequence[str]) -> None:
    """A rig without a plot of its own: one panel per encoder angle from the rig's zero,
    then the commands."""
    for k, (name, y) in enumerate(s.outputs.items()):
        axes[k].plot(s.t, y, color=c[k % len(c)], lw=1.0, label=name)
        axes[k].axhline(0.0, color="k", lw=0.6)
        axes[k].set_ylabel(f"{name} [rad]")
    _voltage_panel(axes[len(s.outputs)], s, [*c[len(s.outputs) % len(c):], *c])


def _trms_panels(axes: Any, s: RunSeries, c: Sequence[str]) -> None:
    """The TRMS's run panels: pitch and yaw about hover, the voltages, the sliding
    variables (TSMC's only)."""
    for ax, name, colour in ((axes[0], "pitch", c[0]), (axes[1], "yaw", c[1])):
        _band(ax)
        ax.plot(s.t, s.errors[name], color=colour, lw=1.0, label=f"{name} about hover")
        ax.set_ylabel(f"{name} - hover [rad]")
    _voltage_panel(axes[2], s, c[2:4])
    axes[2].set_title(f"raw (faint) and {SMOOTH_S * 1000:g} ms moving average",
                      fontsize="small", loc="left")
    if s.sliding:
        for (name, v), colour in zip(s.sliding.items(), c[4:6], strict=False):
            axes[3].plot(s.t, v, color=colour, lw=0.8, label=name)
        axes[3].axhline(0.0, color="k", lw=0.6)
        axes[3].set_ylabel("s = Cᵀ(x - x*) [-]")
        axes[3].set_title("sliding variables (C: orthonormal, mixed rad and rad/s)",
                          fontsize="small", loc="left")


def _heli_panels(axes: Any, s: RunSeries, c: Sequence[str]) -> None:
    """The helicopter's run panels: elevation and travel with the reference model, the
    voltages, the errors, the estimates (with the identifier)."""
    has_est = bool(s.estimates)
    for ax, name, colour in ((axes[0], "elevation", c[0]), (axes[1], "travel", c[1])):
        ax.plot(s.t, s.outputs[name], color=colour, lw=1.0, label=name)
        ax.plot(s.t, s.references[name], color="k", ls=":", lw=1.2,
                label="reference model")
        ax.set_ylabel(f"{name} [rad]")
    _voltage_panel(axes[2], s, c[2:4])
    _band(axes[3])
    for (name, e), colour in zip(s.errors.items(), c[:2], strict=False):
        axes[3].plot(s.t, e, color=colour, lw=0.8, label=f"{name} error")
    axes[3].set_ylabel("reference - output [rad]")
    if has_est:
        ax = axes[4]
        for name, colour in (("p1", c[4]), ("p11", c[5]), ("p13", c[6])):
            if name in s.estimates:
                ax.plot(s.t_est, s.estimates[name], color=colour, lw=1.0,
                        label=f"{name} estimate")
                for b in s.bounds.get(name, ()) if name == "p1" else ():
                    ax.axhline(b, color=colour, ls=":", lw=1.0)
        ax.set_ylabel("estimate [-]")
        ax.set_title("p1 with its bounds (22) dotted", fontsize="small", loc="left")


@dataclass(frozen=True)
class RigPlot:
    """How one rig's run is drawn (its registry entry's ``plot``).

    Attributes
    ----------
    series : callable
        ``series(bag, entry) -> RunSeries``.
    panels : callable
        ``panels(axes, series, colours)``: draws the run's panels.
    n_panels : callable
        ``n_panels(series) -> int``: how many the run takes.
    voltage_panel : callable
        ``voltage_panel(series) -> int``: the panel of the commands (the excitation's).
    regulation : bool
        The outputs are errors about a set point (the band, the settling mark, the
        overlay of the errors) rather than outputs tracking a reference.
    """

    series: Callable[[BagContents, registry.RigEntry], RunSeries]
    panels: Callable[[Any, RunSeries, Sequence[str]], None]
    n_panels: Callable[[RunSeries], int]
    voltage_panel: Callable[[RunSeries], int]
    regulation: bool


#: The TRMS's and the helicopter's plots, which their registry entries name.
TRMS_PLOT = RigPlot(_trms_series, _trms_panels, lambda s: 4 if s.sliding else 3,
                    lambda s: 2, regulation=True)
HELI_PLOT = RigPlot(_heli_series, _heli_panels, lambda s: 5 if s.estimates else 4,
                    lambda s: 2, regulation=False)
#: The plot of a rig whose entry names none: from the contract's topics alone.
CONTRACT_PLOT = RigPlot(_contract_series, _contract_panels, lambda s: len(s.outputs) + 1,
                        lambda s: len(s.outputs), regulation=False)


def rig_plot(entry: registry.RigEntry) -> RigPlot:
    """The plot of a rig: its entry's, or the contract's."""
    plot: RigPlot = registry.resolve(entry.plot) if entry.plot else CONTRACT_PLOT
    return plot


def plot_run(bag: BagContents, report: dict[str, Any], path: Path,
             predictions: Sequence[Prediction] = ()) -> None:
    """Draw the bag's rig into one PNG (its registry entry's plot, or the contract's).

    ``predictions``: models' predictions of the bag's readings (``bag_review``
    of an identification run), drawn as panels of measured against predicted
    angles and their residuals below the run's panels.
    """
    rig_names = [r for r in report["rigs"] if "error" not in report["rigs"][r]]
    if not rig_names:
        raise OSError(0, "nothing to plot: no rig's closed-loop samples in the bag", str(path))
    rig = rig_names[0]          # one rig per run is what rig --bag records
    entry = registry.rig_entry(rig)
    plot = rig_plot(entry)
    s, fig_data = plot.series(bag, entry), report["rigs"][rig]
    n_run = plot.n_panels(s)
    predictions = [p for p in predictions if p.mask().any()]
    n_fit = (sum(u == "rad" for u in predictions[0].units) + 1) if predictions else 0
    n_panels = n_run + n_fit
    fig, axes = plt.subplots(n_panels, 1, figsize=(11, 2.4 * n_panels + 0.8), sharex=True,
                             squeeze=False)
    axes = axes[:, 0]
    c = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    plot.panels(axes, s, c)
    volts_ax = axes[plot.voltage_panel(s)]
    ex = fig_data.get("excitation")
    if ex:                      # identification: the test signal's window on the voltages
        end = min(ex["end"], float(s.t[-1])) if len(s.t) else ex["end"]
        volts_ax.axvspan(ex["start"], end, color="green", alpha=0.08,
                         label=f"{ex['kind']} excitation +-{ex['amplitude']} V")
        sig = _excitation_signal(ex, s.t, len(s.volts))
        for j in range(len(s.volts)):
            volts_ax.plot(s.t, sig[:, j], color="green", lw=0.5, alpha=0.6,
                          label="excitation (from the stored parameters)" if j == 0 else None)
    if predictions:
        _fit_panels(list(axes[n_run:]), predictions)
    settle = fig_data.get("settling_time") if plot.regulation else None
    for k, ax in enumerate(axes):
        _events(ax, fig_data, label=k == 0)
        if settle is not None and k < len(s.errors):
            ax.axvline(fig_data["event_time"] + settle, color="green", ls="--", lw=1.0,
                       label=f"settled ({settle:.2f} s after)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small", ncol=3)
    axes[-1].set_xlabel("time from the first closed-loop sample [s]")
    fig.suptitle(title(report, rig) + "\n" + headline(fig_data), fontsize="medium")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_compare(bags: Sequence[BagContents], reports: Sequence[dict[str, Any]],
                 labels: Sequence[str], path: Path) -> None:
    """Overlay the runs of several bags (one rig): outputs, errors, smoothed voltages."""
    rigs = [next((r for r in rep["rigs"] if "error" not in rep["rigs"][r]), None)
            for rep in reports]
    if None in rigs or len(set(rigs)) != 1:
        raise OSError(0, f"cannot overlay: the bags hold {rigs} (expected one rig, the same "
                      "in every bag)", str(path))
    rig = str(rigs[0])
    entry = registry.rig_entry(rig)
    plot = rig_plot(entry)
    series = [plot.series(b, entry) for b in bags]
    names = list(series[0].errors)
    volt_names = list(series[0].volts)
    n = len(names) + len(volt_names)
    fig, axes = plt.subplots(n, 1, figsize=(11, 2.4 * n + 0.8), sharex=True, squeeze=False)
    axes = axes[:, 0]
    out_axes, volt_axes = axes[:len(names)], axes[len(names):]
    c = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (s, label, rep) in enumerate(zip(series, labels, reports, strict=True)):
        colour = c[k % len(c)]
        run = rep.get("run") or {}
        tag = f"[{k + 1}] {label}" + (f" ({run['scenario']}, seed {run['seed']})"
                                      if "scenario" in run else "")
        for ax, name in zip(out_axes, names, strict=True):
            y = s.errors[name] if plot.regulation else s.outputs[name]
            ax.plot(s.t, y, color=colour, lw=1.0, label=tag)
            if name in s.references and k == 0:
                ax.plot(s.t, s.references[name], color="k", ls=":", lw=1.2,
                        label="reference model [1]")
        for ax, vname in zip(volt_axes, volt_names, strict=True):
            ax.plot(s.t, smooth(s.volts[vname], _window(s.t)), color=colour, lw=1.2, label=tag)
    for ax, name in zip(out_axes, names, strict=True):
        if plot.regulation:
            _band(ax)
            ax.set_ylabel(f"{name} - hover [rad]")
        else:
            ax.set_ylabel(f"{name} [rad]")
    lo, hi = series[0].limits
    for ax, vname in zip(volt_axes, volt_names, strict=True):
        ax.axhline(lo, color="red", ls="--", lw=0.9)
        ax.axhline(hi, color="red", ls="--", lw=0.9)
        ax.set_ylabel(f"{vname} voltage [V]")
    volt_axes[0].set_title(f"{SMOOTH_S * 1000:g} ms moving average; limits dashed",
                           fontsize="small", loc="left")
    figs = [rep["rigs"][rig] for rep in reports]
    seen = {(d["axis"], d["time"], d["torque"]): d for f in figs
            for d in f.get("disturbances", ())}
    merged = {"disturbances": list(seen.values()), "event_time": figs[0].get("event_time"),
              "faults": [w for f in figs for w in f.get("faults", ())]}
    for k, ax in enumerate(axes):
        _events(ax, merged, label=k == 0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="x-small")
    axes[-1].set_xlabel("time from the first closed-loop sample [s]")
    fig.suptitle(f"{len(bags)} runs compared: " + title(reports[0], rig).split(";")[0]
                 .split(",")[0], fontsize="medium")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
