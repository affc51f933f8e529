"""Figures of a regulation run: settling, peak and final error, effort, saturation.

Pure functions on sampled arrays, shared by ``rotor_sim``, ``rig`` and the
bag review, so that every tool reports the same numbers for the same run. The
figures' names and definitions are :data:`rotor_base.vocabulary.FIGURES`
(docs/figures.md).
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
        ``control_effort_rms`` per motor [V], ``saturation_fraction`` [-],
        ``event_in_run`` (whether any sample lies at or after ``event_time``).
    """
    t = np.asarray(t, dtype=float)
    # Row-major whatever the caller's layout: numpy sums a column of a column-major array
    # pairwise and one of a row-major array in order, so the same run's figures differed
    # in the last bit between rig's rows (columns picked from a table) and a bag's.
    e = np.ascontiguousarray(np.asarray(errors, dtype=float).reshape(len(t), -1))
    v = np.ascontiguousarray(np.asarray(voltages, dtype=float).reshape(len(t), -1))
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
        "event_in_run": bool(np.any(after)),
        "band": band,
        "settling_time": settle,
        "peak_error": {n: stat(np.max, np.abs(e[after, i])) for i, n in enumerate(names)},
        "final_error": {n: stat(np.max, np.abs(e[last, i])) for i, n in enumerate(names)},
        "rms_error": {n: stat(lambda x: np.sqrt(np.mean(x)), e[after, i] ** 2)
                      for i, n in enumerate(names)},
        "control_effort_rms": [float(x) for x in np.sqrt(np.mean(v ** 2, axis=0))],
        "saturation_fraction": float(np.mean(sat)) if len(sat) else 0.0,
    }


# The figures of a tracking run (a square-wave reference has no one event to settle after).
TRACKING_FIGURES = ("samples", "duration", "event_time", "event_in_run", "rms_error",
                    "peak_error", "final_error", "control_effort_rms", "saturation_fraction")


def tracking_summary(t: ArrayLike, errors: ArrayLike, voltages: ArrayLike,
                     saturated: ArrayLike, names: tuple[str, ...] = ("elevation", "travel")
                     ) -> dict[str, Any]:
    """:func:`regulation_summary` of a whole tracking run (from t = 0), less settling.

    Parameters and returned figures as in :func:`regulation_summary`, with
    ``errors`` reference minus output [rad], shape (n, m).
    """
    s = regulation_summary(t, errors, voltages, saturated, 0.0, names=names)
    return {k: s[k] for k in TRACKING_FIGURES}


# The figures of the chatter summary that are per motor, in the order they are printed.
CHATTER_PARTS = ("mean_abs_dv", "p99_abs_dv", "max_abs_dv", "large_step_fraction", "hf_rms")


def chatter_summary(t: ArrayLike, voltages: ArrayLike, names: tuple[str, ...],
                    windows: list[tuple[float, float]] | None = None,
                    cutoff_hz: float = 25.0, step_threshold: float = 0.5) -> dict[str, Any]:
    """Command chatter: how much the motor commands shake, per motor.

    The one definition of the figure (docs/chatter.md), used by ``rotor_sim``,
    ``rig``, ``bag_review`` and the benchmarks. The figures are taken twice:
    over ``windows`` (the holding phases, at the top level) and over the whole
    run (``whole_run``), since a command can be calm while the rig holds still
    and swing full range while it recovers from a knock.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], increasing, uniformly spaced (the median interval is
        taken as the sample interval for the spectrum).
    voltages : array_like, shape (n, k)
        Motor commands [V] of ``k`` motors.
    names : tuple of str, length k
        Motor names.
    windows : list of (start, end), optional
        Time spans [s] to measure over (samples with ``start <= t < end``);
        default: the whole run.
    cutoff_hz : float
        The spectrum above this frequency is chatter [Hz].
    step_threshold : float
        A step ``|V(k) - V(k-1)|`` above this is a large step [V].

    Returns
    -------
    dict
        Per motor, over the pairs of consecutive samples both inside a window:
        ``mean_abs_dv``, the mean of ``|V(k) - V(k-1)|`` [V per sample];
        ``p99_abs_dv``, its 99th percentile [V] (linear interpolation between
        order statistics); ``max_abs_dv``, its largest value [V];
        ``large_step_fraction``, the share of the steps above ``step_threshold``
        [-]; ``hf_rms``, the RMS of the command's content above ``cutoff_hz``
        [V]: each window's samples less their least-squares line, through a
        DFT, the power of the bins above the cutoff (Parseval), pooled over the
        windows by sample count (windows shorter than 4 periods of the cutoff
        are left out of it); ``None`` where no sample qualifies. Also
        ``windows``, ``samples`` (inside them), ``cutoff_hz``,
        ``step_threshold``, and ``whole_run``: the same five per-motor figures
        and ``samples`` over the whole run.
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(voltages, dtype=float).reshape(len(t), -1)
    whole = [(float(t[0]), float(t[-1]) + 1.0)] if len(t) else []
    spans = whole if windows is None else [(float(a), float(b)) for a, b in windows]
    held = _chatter_over(t, v, names, spans, cutoff_hz, step_threshold)
    run = _chatter_over(t, v, names, whole, cutoff_hz, step_threshold)
    return {"windows": [[a, b] for a, b in spans], "samples": held.pop("samples"),
            "cutoff_hz": cutoff_hz, "step_threshold": step_threshold, **held,
            "whole_run": run}


def _chatter_over(t: np.ndarray, v: np.ndarray, names: tuple[str, ...],
                  spans: list[tuple[float, float]], cutoff_hz: float,
                  step_threshold: float) -> dict[str, Any]:
    """:func:`chatter_summary`'s per-motor figures (and ``samples``) over ``spans``."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    steps: list[np.ndarray] = []
    power = np.zeros(v.shape[1])
    counted = 0
    inside_total = 0
    for a, b in spans:
        idx = np.flatnonzero((t >= a) & (t < b))
        inside_total += idx.size
        if idx.size < 2:
            continue
        seg = v[idx]
        steps.append(np.abs(np.diff(seg, axis=0)))
        if dt <= 0 or idx.size * dt < 4.0 / cutoff_hz:
            continue
        x = np.arange(idx.size, dtype=float)
        fit = np.polynomial.polynomial.polyfit(x, seg, 1)
        resid = seg - np.polynomial.polynomial.polyval(x, fit).T
        spec_ = np.fft.rfft(resid, axis=0)
        freq = np.fft.rfftfreq(idx.size, dt)
        # One-sided spectrum: every bin but DC and (even n) Nyquist stands for two.
        weight = np.where((freq == 0) | (np.arange(freq.size) * 2 == idx.size), 1.0, 2.0)
        high = freq > cutoff_hz
        power += np.sum(weight[high, None] * np.abs(spec_[high]) ** 2, axis=0) / idx.size
        counted += idx.size
    dv = np.concatenate(steps) if steps else np.zeros((0, v.shape[1]))

    def per_motor(fn: Any) -> dict[str, float | None]:
        return {name: (float(fn(dv[:, i])) if len(dv) else None)
                for i, name in enumerate(names)}

    return {"samples": inside_total,
            "mean_abs_dv": per_motor(np.mean),
            "p99_abs_dv": per_motor(lambda x: np.percentile(x, 99.0)),
            "max_abs_dv": per_motor(np.max),
            "large_step_fraction": per_motor(lambda x: np.mean(x > step_threshold)),
            "hf_rms": {name: (float(np.sqrt(power[i] / counted)) if counted else None)
                       for i, name in enumerate(names)}}


def holding_windows(t: ArrayLike, events: list[tuple[float, float | None]]
                    ) -> list[tuple[float, float]]:
    """The holding phases of a regulation run [s] (docs/chatter.md).

    Before the first event, and from each event's settling to the next event
    (or the end). ``t`` (n,) are the sample times [s]; ``events`` are
    ``(event_time, settling_time)`` pairs in time order, ``settling_time``
    after the event [s] or ``None`` (not settled: no window after that event).
    """
    t = np.asarray(t, dtype=float)
    if not len(t) or not events:
        return [(float(t[0]), float(t[-1]) + 1.0)] if len(t) else []
    out = [(float(t[0]), events[0][0])] if events[0][0] > t[0] else []
    ends = [e[0] for e in events[1:]] + [float(t[-1]) + 1.0]
    for (start, settle), end in zip(events, ends, strict=True):
        if settle is not None:
            out.append((start + settle, end))
    return out


def contract_summary(t: ArrayLike, angles: ArrayLike, voltages: ArrayLike,
                     saturated: ArrayLike, joints: tuple[str, ...],
                     commands: tuple[str, ...]) -> dict[str, Any]:
    """The figures of a run of any rig from the contract's signals alone: each encoder
    angle's regulation to the rig's zero from t = 0 (:func:`regulation_summary`, errors
    the angles themselves) and the command's chatter (:func:`chatter_summary`, whole
    run). What ``rotor_sim``, ``rig`` and ``bag_review`` report for a rig whose registry
    entry names no figures of its own.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times from the first sample [s].
    angles : array_like, shape (n, m)
        Encoder angles from the rig's zero [rad], in the order of ``joints``.
    voltages : array_like, shape (n, k)
        The command in force at each sample [V], in the order of ``commands``.
    saturated : array_like of bool, shape (n,)
    joints, commands : tuple of str
        The contract's encoder joints and command names.
    """
    s = regulation_summary(np.asarray(t, dtype=float), angles, voltages, saturated, 0.0,
                           names=joints)
    return {**{k: s[k] for k in TRACKING_FIGURES},
            "chatter": chatter_summary(t, voltages, commands)}
