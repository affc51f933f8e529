"""A model's prediction of a recorded run beside the measurement: what review shows of a fit.

The bag tools know no plant model (rank 2: ``rotor_bag`` never imports
``rotor_plant``). Whoever has one (``rotor_compose.review.cli``, behind the
``bag_review`` command) replays the bag's recorded commands through it and
hands the result here as a :class:`Prediction`; this module turns it into
the residual figures of :mod:`rotor_base.vocabulary` (``fit_samples``,
``fit_rms_residual``, ``fit_percent``) and their printed lines, and
:mod:`rotor_bag.plot` draws it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_base.vocabulary import BY_KEY

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Prediction:
    """One model's prediction of one bag's sensor readings.

    Attributes
    ----------
    label : str
        Which model, as printed (``recorded plant`` or the parameter file's name).
    source : str
        Where its parameters came from (``trms_node parameters stored in the bag``,
        a file path).
    channels : tuple of str
        Names of the predicted signals (TRMS ``pitch, yaw, main_speed,
        tail_speed``; helicopter ``elevation, pitch, travel``).
    units : tuple of str
        Their units (``rad``, ``rad/s``).
    t : ndarray, shape (N,)
        Sample times [s] from the first sample.
    measured : ndarray, shape (N, m)
        The recorded readings (``nan`` where none).
    predicted : ndarray, shape (N, m)
        The model's readings (``nan`` on samples it did not predict).
    note : str
        How it was predicted (segments, start states), for the report.
    """

    label: str
    source: str
    channels: tuple[str, ...]
    units: tuple[str, ...]
    t: Array
    measured: Array
    predicted: Array
    note: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def mask(self) -> NDArray[np.bool_]:
        """Samples where every channel is both measured and predicted, shape (N,)."""
        return np.all(np.isfinite(self.measured) & np.isfinite(self.predicted), axis=1)


def residual_figures(pred: Prediction) -> dict[str, Any]:
    """The fit figures of one prediction (JSON-ready).

    ``fit_rms_residual``: sqrt(mean((measured - predicted)^2)) per channel over
    the predicted samples, in the channel's unit; ``fit_percent``: 100 (1 -
    ||measured - predicted|| / ||measured - mean(measured)||) per channel, the
    share of the measured variation the model predicts (100 % exact, 0 % no
    better than the mean, negative worse); ``fit_samples``: how many samples.
    """
    m = pred.mask()
    out: dict[str, Any] = {"model": pred.label, "source": pred.source, "note": pred.note,
                           "units": dict(zip(pred.channels, pred.units, strict=True)),
                           "fit_samples": int(m.sum()), **pred.extra}
    if not m.any():
        out.update(fit_rms_residual=dict.fromkeys(pred.channels),
                   fit_percent=dict.fromkeys(pred.channels))
        return out
    y, p = pred.measured[m], pred.predicted[m]
    r = y - p
    rms = np.sqrt(np.mean(r ** 2, axis=0))
    spread = np.linalg.norm(y - y.mean(axis=0), axis=0)
    pct = [100.0 * (1.0 - float(np.linalg.norm(r[:, i])) / s) if s > 0 else None
           for i, s in enumerate(spread)]
    out["fit_rms_residual"] = {c: float(v) for c, v in zip(pred.channels, rms, strict=True)}
    out["fit_percent"] = dict(zip(pred.channels, pct, strict=True))
    return out


def format_fit(fit: dict[str, Any], indent: str = "  ") -> list[str]:
    """The printed lines of a rig's ``fit`` entry (names of :mod:`rotor_base.vocabulary`)."""
    if "error" in fit and not fit.get("predictions"):
        return [f"{indent}fit: {fit['error']}"]
    how = f", {fit['how']}" if fit.get("how") else ""
    lines = [f"{indent}fit (measured against predicted{how}):"]
    for f in fit.get("predictions", ()):
        if "error" in f:
            lines.append(f"{indent}  {f['model']}: {f['error']}")
            continue
        lines.append(f"{indent}  {f['model']} ({f['source']}), "
                     f"{f['fit_samples']} {BY_KEY['fit_samples'].label}"
                     + (f"; {f['in_sample']}" if f.get("in_sample") else ""))
        for key in ("fit_rms_residual", "fit_percent"):
            fig = BY_KEY[key]
            values = f[key]
            text = ", ".join(
                f"{c} " + ("-" if v is None else f"{v * fig.scale:{fig.fmt}}")
                + (f" {f['units'][c]}" if key == "fit_rms_residual" else " %")
                for c, v in values.items())
            lines.append(f"{indent}    {fig.label + ':':20s} {text}")
    for problem in fit.get("problems", ()):
        lines.append(f"{indent}  {problem}")
    return lines
