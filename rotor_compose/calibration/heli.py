"""Calibration of the helicopter model from bags: the paper's integral regressors, whole bag.

Model (1) is linear in p1..p13, axis by axis (:mod:`rotor_ident.regressors`).
The integral form (24)-(30) needs no velocity or acceleration: each row is the
double window integral of the model over ``2 L`` of recorded encoder angles
and motor voltages. Where the on-line identifier runs RLS with forgetting,
this fit solves one batch least-squares problem per axis over every usable
window of the bags (ridge-regularised towards the nominal file, which only
matters along directions the data leave open), with its covariance.

Rows are taken every ``stride`` seconds; windows that touch a stop (where (1)
does not hold), a lost sample or a missing command are left out.

What the calibrated file holds: ``true_plant.p_scale`` (fitted p over the
constants' p) and ``true_plant.torque_*`` (p11..p13 times the axis inertias),
so the emulator reproduces the fitted p1..p13 exactly. p5 is 0 for equal front
and back masses, where no scale can move it: a fitted p5 is written as the
mass difference ``M_b - M_f`` (their sum kept, so no other p changes).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, split_params
from rotor_compose.calibration.data import RigRecord, load_record, split_record
from rotor_compose.calibration.fit import (
    IDENTIFIED_FACTOR,
    Z95,
    Combination,
    FitResult,
    ar1_inflation,
)
from rotor_ident.regressors import IntegralWindows
from rotor_plant.heli3dof.model import derive_p
from rotor_plant.heli3dof.rig import HeliRigParams, true_p

Array = NDArray[np.float64]

# The axes of (1): which of p1..p13 (0-based) each regression row estimates.
AXES = (("elevation", (0, 1, 2, 3, 10)), ("pitch", (4, 5, 6, 7, 11)), ("travel", (8, 9, 12)))
CHANNELS = ("elevation", "pitch", "travel")
STRUCTURAL = (
    "p1..p10 are ratios of the constants (Section 4.2): scaling every mass, inertia, "
    "friction and K_m by one factor leaves all p unchanged, so the constants themselves are "
    "not identifiable from motion; the file keeps them and stores the fit as "
    "true_plant.p_scale",
    "p1 (gravity and counterweight) and p11 (a constant elevation torque) act alike near "
    "level flight (cos eps ~ 1): only p1 + p11 is well determined unless the elevation "
    "swings far (docs/models.md); the same holds for p5 and p12 on pitch (cos theta ~ 1)",
    "p4, p8, p10 share K_m: K_m L_a / J_eps, K_m L_h / J_theta, -K_m L_a / J_phi",
)


def _stretches(records: Sequence[RigRecord]) -> str:
    """Per bag, its usable share and longest unbroken stretch of usable samples, in
    words (for a fit that found too few windows)."""
    out = []
    for r in records:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], r.valid.astype(int), [0]])))
        runs = edges[1::2] - edges[0::2]
        longest = float(runs.max()) * float(np.median(np.diff(r.t))) if len(runs) else 0.0
        out.append(f"{r.path.name}: {100 * r.valid.mean():.1f} % usable, longest stretch "
                   f"{longest:.2f} s")
    return "; ".join(out)


@dataclass(frozen=True)
class HeliFitOptions:
    """Choices of the helicopter fit (``rotor_calibrate heli3dof`` options)."""

    window: float = 1.0          # L [s] of the double window integral
    stride: float = 0.1          # [s] between regression rows
    stop_margin: float = 0.05    # [rad] windows within this of a stop are left out
    prior_rel: float = 1.0       # prior std of p1..p10, relative to the nominal value
    prior_disturbance: float = 1.0   # prior std of p11..p13 [rad/s^2]
    skip: float = 0.0            # [s] at the start of each bag not used


class HeliCalibration:
    """The batch integral-form fit of p1..p13 over one or more bags."""

    def __init__(self, records: Sequence[RigRecord], nominal_flat: Mapping[str, Any],
                 options: HeliFitOptions = HeliFitOptions()) -> None:
        rig_flat, _ = split_params(HeliRigParams, dict(nominal_flat))
        self.base = build(HeliRigParams, rig_flat)
        self.options = options
        self.records = list(records)
        self.nominal = np.array(true_p(self.base))
        lim = self.base.limits
        self.bounds = (lim.elevation_min + options.stop_margin,
                       lim.elevation_max - options.stop_margin,
                       lim.pitch_min + options.stop_margin, lim.pitch_max - options.stop_margin)

    def rows(self, rec: RigRecord) -> list[tuple[Array, Array]]:
        """Regression rows ``(V, w)`` of one bag for each axis of :data:`AXES`."""
        o = self.options
        t, y, u = rec.t, rec.y, rec.u
        ts = float(np.median(np.diff(t)))
        n = max(1, round(o.window / ts))
        stride = max(1, round(o.stride / ts))
        win = IntegralWindows(n)
        lo_e, hi_e, lo_t, hi_t = self.bounds
        ok = (rec.valid & np.all(np.isfinite(y), axis=1) & (t >= t[0] + o.skip)
              & (y[:, 0] > lo_e) & (y[:, 0] < hi_e) & (y[:, 1] > lo_t) & (y[:, 1] < hi_t))
        out: list[list[tuple[Array, float]]] = [[], [], []]
        run = 0
        for k in range(1, len(t)):
            # Sample k enters with the command held since k-1; a window is usable
            # when every sample in it, and the command before each, is.
            if not ok[k - 1]:
                win.reset()
                run = 0
                continue
            win.add(t[k] - t[k - 1], (y[k, 0], y[k, 1], y[k, 2]),
                    (u[k - 1, 0] + u[k - 1, 1], u[k - 1, 0] - u[k - 1, 1]))
            run += 1
            if win.full and run % stride == 0:
                for axis, (v, w) in enumerate(win.regressors(True)):
                    out[axis].append((v, w))
        return [(np.array([v for v, _ in r]).reshape(-1, len(AXES[i][1])),
                 np.array([w for _, w in r])) for i, r in enumerate(out)]

    def fit(self) -> FitResult:
        """Fit p1..p13 (names ``p1``..``p13``); intervals and combinations per axis."""
        o = self.options
        per_axis = [self.rows(r) for r in self.records]
        value = self.nominal.copy()
        std = np.zeros(13)
        combos: list[Combination] = []
        cost0 = cost = 0.0
        inflations = []
        for axis, (_, idx) in enumerate(AXES):
            V = np.concatenate([pa[axis][0] for pa in per_axis])
            w = np.concatenate([pa[axis][1] for pa in per_axis])
            if len(w) < 3 * len(idx):
                raise ConfigError(f"{len(w)} usable windows for the {AXES[axis][0]} axis: "
                                  f"expected many more ({_stretches(self.records)}; a "
                                  "window needs an unbroken stretch of samples, readings "
                                  "and commands; or is the rig on a stop all the time?)")
            p0 = self.nominal[list(idx)]
            prior = np.array([o.prior_disturbance if j >= 10 else
                              o.prior_rel * max(abs(self.nominal[j]), 1e-3) for j in idx])
            # Scale: columns by the prior std, rows by the window's magnitude (L^2).
            scale = 1.0 / max(float(np.std(w)), 1e-12)
            A = V * prior * scale
            b = (w - V @ p0) * scale
            r0 = b.copy()
            # Ridge towards the nominal values: unit-weight prior rows, as in calib_fit.
            sol, *_ = np.linalg.lstsq(np.vstack([A, np.eye(len(idx))]),
                                      np.concatenate([b, np.zeros(len(idx))]), rcond=None)
            res = b - A @ sol
            s2 = float(res @ res) / max(1, len(b) - len(idx))
            infl = ar1_inflation(res, 1)
            inflations.append(infl)
            cov = s2 * infl * np.linalg.pinv(A.T @ A + s2 * np.eye(len(idx)))
            value[list(idx)] = p0 + prior * sol
            std[list(idx)] = prior * np.sqrt(np.maximum(np.diag(cov), 0.0))
            cost0 += 0.5 * float(r0 @ r0)
            cost += 0.5 * float(res @ res)
            _, sv, vt = np.linalg.svd(A, full_matrices=False)
            for s, v in zip(sv, vt, strict=True):
                full = np.zeros(13)
                full[list(idx)] = v * (1 if v[np.argmax(np.abs(v))] > 0 else -1)
                sd = float(np.sqrt(s2 * infl) / s) if s > 0 else float("inf")
                # Here the combination is linear in prior-scaled units: identified when
                # its 95 % interval is a small part of the prior's.
                combos.append(Combination(full, float(s), sd,
                                          bool(Z95 * sd < np.log(IDENTIFIED_FACTOR))))
        names = tuple(f"p{i + 1}" for i in range(13))
        return FitResult(names, self.nominal, value, value - Z95 * std, value + Z95 * std,
                         std, sorted(combos, key=lambda c: -c.singular_value), cost0, cost,
                         float(np.mean(inflations)), len(self.records), linear=True)

    def file_values(self, p: Sequence[float] | Array,
                    p5_significant: bool = True) -> dict[str, Any]:
        """What the calibrated file gets: p_scale, torques and (for p5) the masses.

        ``p5_significant``: the fit's interval of p5 excludes 0 (else the
        masses are kept and p5 stays as the constants give it).
        """
        c = self.base.constants
        p_const = list(derive_p(c))
        out: dict[str, Any] = {}
        if abs(p_const[4]) < 1e-12 and p5_significant:
            # M_b - M_f from p5 = (M_b - M_f) g L_h / J_theta, the sum kept.
            diff = p[4] * c.J_theta / (c.g * c.L_h)
            total = c.M_f + c.M_b
            out["constants.M_f"] = (total - diff) / 2
            out["constants.M_b"] = (total + diff) / 2
            p_const[4] = p[4]
        scale = [float(p[i] / p_const[i]) if abs(p_const[i]) > 1e-12 else 1.0
                 for i in range(10)]
        out["true_plant.p_scale"] = scale
        out["true_plant.torque_elevation"] = float(p[10] * c.J_eps)
        out["true_plant.torque_pitch"] = float(p[11] * c.J_theta)
        out["true_plant.torque_travel"] = float(p[12] * c.J_phi)
        return out


def predict(p: Sequence[float] | Array, rec: RigRecord, base: HeliRigParams,
            segment: float = 3.0) -> Array:
    """Open-loop replay of the recorded voltages through (1) with ``p``, in segments.

    Each segment starts at the recorded angles with rates from a local fit;
    returns predicted angles, shape (N, 3) (``nan`` outside usable segments).
    For the report's picture and its prediction-error table.
    """
    from scipy.signal import savgol_filter

    from rotor_plant.heli3dof.kernels import advance_k

    t, y, u = rec.t, rec.y, rec.u
    ts = float(np.median(np.diff(t)))
    yf = np.where(np.isfinite(y), y, 0.0)
    rates = savgol_filter(yf, max(5, round(0.2 / ts) | 1), 3, deriv=1, delta=ts, axis=0,
                          mode="interp")
    c, lim = base.constants, base.limits
    zeros = np.zeros(0)
    args = (np.asarray(p, dtype=float), zeros, zeros, zeros,
            np.array([c.J_eps, c.J_theta, c.J_phi]),
            np.array([lim.elevation_min, lim.elevation_max, lim.pitch_min, lim.pitch_max]))
    m = base.motors
    out = np.full((len(t), 3), np.nan)
    n = max(2, round(segment / ts))
    k = 0
    while k < len(t) - 1:
        if not rec.valid[k]:
            k += 1
            continue
        x = np.array([yf[k, 0], rates[k, 0], yf[k, 1], rates[k, 1], yf[k, 2], rates[k, 2]])
        j = k
        while j < min(k + n, len(t) - 1) and rec.valid[j]:
            out[j] = (x[0], x[2], x[4])
            vf = min(max(u[j, 0], m.voltage_min), m.voltage_max)
            vb = min(max(u[j, 1], m.voltage_min), m.voltage_max)
            advance_k(*args, 0.0, x, vf, vb, t[j + 1] - t[j], 1e-3)
            j += 1
        k = max(j, k + 1)
    return out


def calibrate_heli(bags: Sequence[str], nominal_file: str, options: HeliFitOptions
                   ) -> tuple[FitResult, dict[str, Any], dict[str, str], dict[str, Any]]:
    """Fit the helicopter; return the fit, values to write, notes and the report's parts."""
    from rotor_base.paramspec import load_ros_params
    from rotor_compose.calibration.report import rms_table

    records = [load_record(b, "heli3dof") for b in bags]
    cal = HeliCalibration(records, load_ros_params(nominal_file, "heli3dof_node"), options)
    result = cal.fit()
    values = cal.file_values(result.value, bool(result.low[4] > 0 or result.high[4] < 0))
    names = ", ".join(r.path.name for r in records)
    fitted_p = ", ".join(f"p{i + 1} {v:.4g} ({lo:.4g} .. {hi:.4g})" for i, (v, lo, hi) in
                         enumerate(zip(result.value, result.low, result.high, strict=True)))
    notes = dict.fromkeys(values, f"fitted from {names}")
    notes["true_plant.p_scale"] = f"fitted from {names}: {fitted_p}"
    nominal_pred = [predict(result.nominal, r, cal.base) for r in records]
    fitted_pred = [predict(result.value, r, cal.base) for r in records]
    masks = [np.all(np.isfinite(p), axis=1) for p in fitted_pred]
    units = ("rad", "rad", "rad")
    parts = {"records": records, "structural": STRUCTURAL,
             "model": "rotor_plant.heli3dof.model (model (1) of Ishitobi et al.), equation "
                      "error of the integral regressors (24)-(30) of rotor_ident.regressors "
                      f"over the whole bag (L = {options.window:g} s)",
             "rms": rms_table(CHANNELS, units, [r.y[m] for r, m in zip(records, masks,
                                                                         strict=True)],
                              [p[m] for p, m in zip(nominal_pred, masks, strict=True)],
                              [p[m] for p, m in zip(fitted_pred, masks, strict=True)]),
             "plot": (CHANNELS, units, records[0].y, nominal_pred[0], fitted_pred[0], None)}
    return result, values, notes, parts


def holdout_costs(records: Sequence[RigRecord], nominal_flat: Mapping[str, Any],
                  options: HeliFitOptions, share: float) -> tuple[float, float]:
    """Fit the first ``1 - share`` of each bag; return half the sum of squared prediction
    errors [rad^2] on the rest (open-loop replay in segments, :func:`predict`) with the
    nominal and with that fit's p."""
    heads, tails = zip(*(split_record(r, share) for r in records), strict=True)
    cal = HeliCalibration(heads, nominal_flat, options)
    fitted = cal.fit()
    costs = []
    for p in (cal.nominal, fitted.value):
        err = [t.y - predict(p, t, cal.base) for t in tails]
        sq = np.concatenate([e[np.all(np.isfinite(e), axis=1)].ravel() for e in err])
        costs.append(0.5 * float(sq @ sq))
    return costs[0], costs[1]
