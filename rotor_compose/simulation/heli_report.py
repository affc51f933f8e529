"""Text reports of helicopter runs: one run's summary and the comparison table
of the identification schemes (Sections 4-5 of the paper)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rotor_base.vocabulary import format_figures


def format_heli_summary(title: str, s: dict[str, Any]) -> str:
    """Human-readable :func:`rotor_compose.simulation.heli_loop.summarize` (names of
    :mod:`rotor_base.vocabulary`)."""
    lines = [title, f"  adaptation {s['adaptation']}", *format_figures(s)]
    if s["adaptation"] != "none":
        lines.append("  final estimates (true): " + ", ".join(
            f"{k} {v:.4g} ({s['true_p'][k]:.4g})" for k, v in s["final_p"].items()))
    return "\n".join(lines)


def format_comparison(title: str, summaries: Sequence[dict[str, Any]]) -> str:
    """The table of tracking figures and final estimates, one column per scheme."""
    names = [s["adaptation"] for s in summaries]
    width = max(12, *(len(n) + 2 for n in names))
    head = f"{'':24s}" + "".join(f"{n:>{width}s}" for n in names)
    lines = [title, head]

    def row(label: str, values: Sequence[float], fmt: str) -> None:
        lines.append(f"{label:24s}" + "".join(f"{v:>{width}{fmt}}" for v in values))

    row("rms elevation [rad]", [s["rms_error"]["elevation"] for s in summaries], ".4f")
    row("rms travel [rad]", [s["rms_error"]["travel"] for s in summaries], ".4f")
    row("peak elevation [rad]", [s["peak_error"]["elevation"] for s in summaries], ".4f")
    row("peak travel [rad]", [s["peak_error"]["travel"] for s in summaries], ".4f")
    row("saturated [%]", [100 * s["saturation_fraction"] for s in summaries], ".1f")
    row("chatter front [V/sample]", [s["chatter"]["mean_abs_dv"]["front"] or 0.0
                                     for s in summaries], ".4f")
    row("chatter back [V/sample]", [s["chatter"]["mean_abs_dv"]["back"] or 0.0
                                    for s in summaries], ".4f")
    lines.append("")
    lines.append(f"{'final estimate':14s}{'true':>10s}" + "".join(f"{n:>{width}s}"
                                                                   for n in names))
    for k in summaries[0]["true_p"]:
        lines.append(f"{k:14s}{summaries[0]['true_p'][k]:>10.4g}"
                     + "".join(f"{s['final_p'][k]:>{width}.4g}" for s in summaries))
    return "\n".join(lines)
