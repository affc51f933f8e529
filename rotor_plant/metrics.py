"""Figures of a regulation run: settling, peak and final error, effort, saturation.

Pure functions on sampled arrays, shared by ``rotor_sim``, ``rig`` and the
bag review, so that every tool reports the same numbers for the same run.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike


def regulation_summary(t: ArrayLike, errors: ArrayLike, voltages: ArrayLike,
                       saturated: ArrayLike, event_time: float = 0.0,
                       band: float = 0.02, names: tuple[str, ...] = ("pitch", "yaw")
                       ) -> dict[str, Any]:
    """Summarise a regulation run.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], increasing.
    errors : array_like, shape (n, m)
        Regulation errors [rad] (angle minus set point) of ``m`` outputs.
    voltages : array_like, shape (n, k)
        Motor commands [V].
    saturated : array_like, shape (n,)
        Whether the command was clamped at each sample.
    event_time : float
        Settling is measured from here (disturbance or start) [s].
    band : float
        Settled means every |error| <= band from then on [rad].
    names : tuple of str
        Output names, for the per-output figures.

    Returns
    -------
    dict
        ``settling_time`` [s] after ``event_time`` (``None`` if not settled by
        the end), ``peak_error`` and ``final_error`` per output [rad] (final:
        max |error| over the last second), ``rms_error`` per output (``None``
        where no sample lies after ``event_time``),
        ``control_effort_rms`` per motor [V], ``saturation_fraction`` [-].
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(errors, dtype=float).reshape(len(t), -1)
    v = np.asarray(voltages, dtype=float).reshape(len(t), -1)
    sat = np.asarray(saturated, dtype=bool)
    after = t >= event_time
    outside = np.flatnonzero(after & (np.max(np.abs(e), axis=1) > band))
    if not np.any(after):
        settle: float | None = None
    elif outside.size == 0:
        settle = 0.0
    elif outside[-1] == len(t) - 1:
        settle = None
    else:
        settle = float(t[outside[-1] + 1] - event_time)
    last = t >= t[-1] - 1.0 if len(t) else np.zeros(0, dtype=bool)

    def stat(fn: Any, values: np.ndarray) -> float | None:
        # No sample in the span (a run shorter than its event time): no figure.
        return float(fn(values)) if values.size else None

    return {
        "duration": float(t[-1] - t[0]) if len(t) else 0.0,
        "samples": len(t),
        "event_time": event_time,
        "band": band,
        "settling_time": settle,
        "peak_error": {n: stat(np.max, np.abs(e[after, i])) for i, n in enumerate(names)},
        "final_error": {n: stat(np.max, np.abs(e[last, i])) for i, n in enumerate(names)},
        "rms_error": {n: stat(lambda x: np.sqrt(np.mean(x)), e[after, i] ** 2)
                      for i, n in enumerate(names)},
        "control_effort_rms": [float(x) for x in np.sqrt(np.mean(v ** 2, axis=0))],
        "saturation_fraction": float(np.mean(sat)) if len(sat) else 0.0,
    }
