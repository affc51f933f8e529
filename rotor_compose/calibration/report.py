"""The calibration report: fitted values with intervals, what is lumped, the fit's picture."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_compose.calibration.data import RigRecord
from rotor_compose.calibration.fit import IDENTIFIED_FACTOR, FitResult

Array = NDArray[np.float64]


# RigRecord.unusable's reasons, as the report says them.
WHY = {"readings": "readings not finite", "next_sample": "next sample not recorded",
       "command": "no command paired"}


def report_text(rig: str, records: Sequence[RigRecord], model: str, nominal_file: str,  # noqa: PLR0913, PLR0917 (the report's parts)
                result: FitResult, structural: Sequence[str], rms: dict[str, Any],
                calibrated_by: str = "", nominal_sha256: str = "",
                verdict: dict[str, list[str]] | None = None) -> str:
    """The report as Markdown (``report.md``).

    ``verdict``: :meth:`rotor_compose.calibration.verdict.Verdict.as_dict`, said first
    (a refused fit's report is still written: it says why).

    Says which bags (path, SHA-256 of the content, the recorder's provenance),
    which version (of the recording and of this calibration: package.xml's
    version and the git commit) and which model (rig, model, parameter file).
    """
    lines = [f"# Calibration of the {rig} model", "",
             f"Rig: {rig}. Model: {model}. Starting point (nominal parameter file): "
             f"`{nominal_file}`" + (f", sha256 `{nominal_sha256}`" if nominal_sha256 else "")
             + "." + (f" Calibrated by {calibrated_by}." if calibrated_by else ""), "",
             *_verdict_lines(verdict),
             "## Bags", "",
             "| bag | sha256 | duration [s] | samples | usable | unusable: why (samples) | "
             "commands paired by | recorded by (version, git) | command |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        v = r.version
        why = ", ".join(f"{n} {WHY[k]}" for k, n in r.unusable.items() if n) or "-"
        lines.append(f"| `{r.path}` | `{r.sha256 or '-'}` | {r.duration:.1f} | {len(r.t)} | "
                     f"{100 * r.valid.mean():.1f} % | {why} | {r.paired_by or '-'} | "
                     f"{v.get('version', '?')}, {v.get('git', '?') or '-'} | "
                     f"`{v.get('command', '?')}` |")
    if any(not r.version for r in records):
        lines += ["", "A bag without the recorder's provenance record (recorded by another "
                  "tool) is named by its sha256 only."]
    lines += ["", "## Fitted parameters (95 % intervals)", "",
              "| parameter | nominal | fitted | 95 % interval | fitted / nominal |",
              "|---|---|---|---|---|"]
    for n, a, b, lo, hi in zip(result.names, result.nominal, result.value, result.low,
                               result.high, strict=True):
        ratio = f"{b / a:.3f}" if a != 0 else "-"
        lines.append(f"| {n} | {a:.5g} | {b:.5g} | [{lo:.5g}, {hi:.5g}] | {ratio} |")
    lines += ["", f"Weighted cost {result.cost_nominal:.4g} (nominal) -> {result.cost:.4g} "
              f"(fitted). Intervals: Gauss-Newton covariance "
              "from the Jacobian of the residuals at the optimum, with a weak prior "
              "(log(p / p_nominal) ~ N(0, 1)), inflated by "
              f"{result.inflation:.3g} for the time correlation of the residuals (AR(1)). "
              "They hold if the model's structure is right; they do not cover what the "
              "structure leaves out.", "",
              "## What the data determine (SVD of the Jacobian)", "",
              (("Each row is a combination prod p^e of the fitted parameters (exponents of "
                "the log-parameters") if not result.linear else
               ("Each row is a linear combination sum e_j p_j / s_j of the parameters, s_j "
                "their prior standard deviation (SVD of the regressor matrix")) +
              "; terms under 0.15 left out), from the best to the worst determined. 'not "
              f"identified': its 95 % interval is wider than a factor {IDENTIFIED_FACTOR} "
              "(helicopter: than log 1.5 in prior units); the prior holds it near the nominal "
              "file's value.", "",
              "| combination | singular value | std of log | identified |", "|---|---|---|---|"]
    for c in result.combinations:
        lines.append(f"| {c.describe(result.names)} | {c.singular_value:.4g} | "
                     f"{c.std_log:.3g} | {'yes' if c.identified else '**no**'} |")
    lines += ["", "## Lumped by the model's structure (whatever the data)", ""]
    lines += [f"- {s}" for s in structural]
    lines += ["", "## Prediction error (RMS, measured minus predicted)", "",
              "| signal | nominal | calibrated |", "|---|---|---|"]
    for name, (a, b) in rms.items():
        lines.append(f"| {name} | {a:.4g} | {b:.4g} |")
    lines += ["", "Plot: `fit.png` (measured, nominal and calibrated prediction, residuals)."]
    return "\n".join(lines) + "\n"


def _verdict_lines(verdict: dict[str, list[str]] | None) -> list[str]:
    """The verdict, first in the report: refused (no file written) and warnings."""
    if not verdict:
        return []
    out = []
    if verdict["refused"]:
        out += ["## Refused: no parameter file written", "",
                *(f"- {why}" for why in verdict["refused"]), "",
                "A fit that cannot serve is not written (docs/calibration.md, \"When a fit "
                "is refused\"): record the identification scenario, or a longer run.", ""]
    if verdict["warnings"]:
        out += ["## Warnings", "", *(f"- {why}" for why in verdict["warnings"]), ""]
    return out


def rms_table(names: Sequence[str], units: Sequence[str], y: Sequence[Array],
              nominal: Sequence[Array], fitted: Sequence[Array]) -> dict[str, Any]:
    """RMS of measured minus predicted per channel over all bags, ``{name [unit]: (nom, fit)}``."""
    ys, ns, fs = (np.concatenate(list(a)) for a in (y, nominal, fitted))
    return {f"{n} [{u}]": (float(np.sqrt(np.mean((ys[:, i] - ns[:, i]) ** 2))),
                           float(np.sqrt(np.mean((ys[:, i] - fs[:, i]) ** 2))))
            for i, (n, u) in enumerate(zip(names, units, strict=True))}


def plot_fit(path: Path, record: RigRecord, names: Sequence[str], units: Sequence[str],
             y: Array, nominal: Array, fitted: Array, starts: Array | None = None) -> None:
    """Measured vs predicted signals of one bag, with the residuals below each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = len(names)
    fig, axes = plt.subplots(2 * k, 1, figsize=(11, 2.1 * 2 * k), sharex=True,
                             gridspec_kw={"height_ratios": [2, 1] * k})
    t = record.t[-len(y):]
    for i, (n, u) in enumerate(zip(names, units, strict=True)):
        ax, axr = axes[2 * i], axes[2 * i + 1]
        ax.plot(t, y[:, i], "k", lw=0.8, label="measured")
        ax.plot(t, nominal[:, i], color="tab:orange", lw=0.7, label="nominal model")
        ax.plot(t, fitted[:, i], color="tab:blue", lw=0.7, label="calibrated model")
        ax.set_ylabel(f"{n} [{u}]")
        axr.plot(t, y[:, i] - nominal[:, i], color="tab:orange", lw=0.6)
        axr.plot(t, y[:, i] - fitted[:, i], color="tab:blue", lw=0.6)
        axr.set_ylabel("residual")
        if starts is not None:
            for s in starts:
                ax.axvline(t[s], color="0.85", lw=0.5, zorder=0)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{record.rig}: {record.path.name} (segments start at the grey lines)")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_json(path: Path, data: dict[str, Any]) -> None:
    """The report's data as JSON (``report.json``)."""
    path.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
