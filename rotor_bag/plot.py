"""The picture of a recorded run (``bag_review --plot``), drawn with matplotlib (Agg)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rotor_bag.figures import named_series, node_parameters
from rotor_bag.reader import BagContents
from rotor_plant import contract


def _t(stamps: np.ndarray, t0: int) -> np.ndarray:
    return (stamps - t0) * 1e-9


def _trms(bag: BagContents, axes: Any) -> None:
    ns = contract.TRMS.namespace
    t_enc, enc = named_series(bag, f"{ns}/encoders")
    t_st, st = named_series(bag, f"{ns}/tsmc_state")
    tsmc = next((v for k, v in node_parameters(bag).items() if k.endswith("/tsmc_node")), {})
    t0 = int(t_enc[0]) if len(t_enc) else 0
    ax = axes[0]
    for name, off in (("pitch", "pitch_offset"), ("yaw", "yaw_offset")):
        ax.plot(_t(t_enc, t0), enc[name] + float(tsmc.get(off, 0.0)), label=f"{name} [rad]")
    ax.axhline(0.0, color="k", lw=0.8, ls="--", label="set point (hover)")
    ax.set_title("TRMS: angles about hover")
    axes[1].plot(_t(t_st, t0), st["voltage_main"], label="main [V]")
    axes[1].plot(_t(t_st, t0), st["voltage_tail"], label="tail [V]")
    axes[1].set_title("motor voltages")
    axes[2].plot(_t(t_st, t0), st["s1"], label="s1")
    axes[2].plot(_t(t_st, t0), st["s2"], label="s2")
    axes[2].set_title("sliding variables")


def _heli(bag: BagContents, axes: Any) -> None:
    ns = contract.HELI3DOF.namespace
    t_enc, enc = named_series(bag, f"{ns}/encoders")
    t_st, st = named_series(bag, f"{ns}/{contract.TOPIC_MFC_STATE}")
    t_est, est = named_series(bag, f"{ns}/{contract.TOPIC_RLS_ESTIMATES}")
    t0 = int(t_enc[0]) if len(t_enc) else 0
    ax = axes[0]
    ax.plot(_t(t_enc, t0), enc["elevation"], label="elevation [rad]")
    ax.plot(_t(t_st, t0), st["elevation_ref"], "--", label="elevation reference")
    ax.plot(_t(t_enc, t0), enc["travel"], label="travel [rad]")
    ax.plot(_t(t_st, t0), st["travel_ref"], "--", label="travel reference")
    ax.set_title("helicopter: outputs and reference model")
    axes[1].plot(_t(t_st, t0), st["voltage_front"], label="front [V]")
    axes[1].plot(_t(t_st, t0), st["voltage_back"], label="back [V]")
    axes[1].set_title("motor voltages")
    axes[2].plot(_t(t_st, t0), st["e1"], label="e1 (elevation) [rad]")
    axes[2].plot(_t(t_st, t0), st["e2"], label="e2 (travel) [rad]")
    if len(t_est):
        twin = axes[2].twinx()
        for name in ("p1", "p4", "p11", "p13"):
            twin.plot(_t(t_est, t0), est[name], ":", label=f"{name} estimate")
        twin.legend(loc="lower right", fontsize="small")
    axes[2].set_title("tracking errors" + (" and estimates" if len(t_est) else ""))


def plot_run(bag: BagContents, report: dict[str, Any], path: Path) -> None:
    """Draw every recognised rig of the bag into one PNG, three panels per rig."""
    rig_names = list(report["rigs"]) or []
    if not rig_names:
        raise OSError(0, "nothing to plot: no rig's encoder topic in the bag", str(path))
    fig, axes = plt.subplots(3 * len(rig_names), 1, figsize=(10, 8 * len(rig_names)),
                             sharex=True, squeeze=False)
    for k, rig in enumerate(rig_names):
        ax = axes[3 * k:3 * k + 3, 0]
        (_trms if rig == "trms" else _heli)(bag, ax)
        for w in report["rigs"][rig].get("faults", ()):
            for a in ax:        # injected faults: shaded where they were active
                a.axvspan(w["start"], w["end"], color="red", alpha=0.12)
            ax[0].text(w["start"], 1.0, w["fault"], transform=ax[0].get_xaxis_transform(),
                       fontsize="x-small", color="darkred", va="bottom")
        for a in ax:
            a.grid(True, alpha=0.3)
            a.legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel("time from the first sample [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
