"""Grey-box calibration of the TRMS model from bags (simulation error in segments).

The project's own model (:mod:`rotor_plant.trms.model`, the rig's RK4 kernel
with its motors and stops) replays the recorded motor voltages open loop,
segment by segment: each segment of ``segment`` seconds starts from the state
measured at its start (encoder angles and tachometer speeds, smoothed; rates
from the smoothed angles) and is predicted from there. Short segments keep
the yaw integrator from drifting on the initial-rate error, long enough ones
carry the slow physics (gravity, friction). The residuals are the predicted
minus the recorded encoder and tachometer readings, weighted by
``angle_scale`` and ``speed_scale``.

Absolute pitch: incremental encoders read zero where the rig was switched
on. The identification experiment starts at rest (the rig switched on with
the beam hanging), so the pitch encoder's zero is the model's rest pitch,
which depends on the very parameters fitted (the counterweight). That is
what ``zero: rest`` says; ``zero: hover`` is for a bag started at pitch 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from rotor_base.errors import ConfigError
from rotor_base.jit import njit
from rotor_base.paramspec import build, split_params
from rotor_compose.calibration.data import RigRecord, split_record
from rotor_compose.calibration.fit import FitResult, fit_log_params
from rotor_plant.trms.dc_motor import pack_motor
from rotor_plant.trms.kernels import advance_k
from rotor_plant.trms.model import TrmsModel, rest_pitch
from rotor_plant.trms.rig import TrmsRigParams

Array = NDArray[np.float64]

# What differs from rig to rig (issue 17) and the data can tell apart.
DEFAULT_FIT = ("model.k_fv", "model.k_fh", "model.m_cb", "model.f_rv", "model.f_rh",
               "model.B_mr", "model.B_tr", "model.k_tm", "model.k_tr")
CHANNELS = ("pitch", "yaw", "main_speed", "tail_speed")
# Start-state directions fitted per segment: (index into the state, finite-difference step).
NUISANCE = ((2, 1e-3), (3, 1e-3), (5, 1e-1))

# Lumped by the structure of the model, whatever the data (rotor_plant/trms/model.py).
STRUCTURAL = (
    "thrust: k_fv and k_fh enter only as l_m k_fv and l_t k_fh (the lever arms are kept)",
    "motors: the net rotor torque is (k_t K_a / R) u - (k_t k_e / R + B) omega - k omega|omega|,"
    " so B_mr (B_tr) is lumped with k_t k_e / R of its motor: it is fitted with the motor "
    "constants held at the file's values, and the fitted B absorbs any error in them",
    "counterweight: m_cb, l_cb, m_b, l_b enter only through m_b l_b / 2 + m_cb l_cb (gravity) "
    "and m_b l_b^2 / 3 + m_cb l_cb^2 (inertia): m_cb is fitted with the lengths kept",
    "inertias J_mr, J_tr scale the rotor equations together with the motor constants: kept",
)


@dataclass(frozen=True)
class TrmsFitOptions:
    """Choices of the TRMS fit (``rotor_calibrate trms`` options)."""

    fit: tuple[str, ...] = DEFAULT_FIT
    segment: float = 3.0            # [s]
    angle_scale: float = 0.01       # [rad] residual weight 1 / angle_scale
    speed_scale: float = 2.0        # [rad/s]
    zero: str = "rest"              # rest | hover: where the encoders read zero
    skip: float = 0.0               # [s] of each bag not used (e.g. before the motors start)


@njit
def simulate_segments_k(k: Array, mot: Array, cable: float, lim: Array, seg: Any,  # noqa: PLR0913, PLR0917 (numba kernel)
                        x0: Array, u: Array, dt: Array, max_step: float, pitch_zero: float,
                        tacho: Array, out: Array) -> None:
    """Replay the commands ``u`` (N, 2) from each segment's start state ``x0`` (S, 6).

    ``seg`` (S, 2) are the segments' first and one-past-last sample indices;
    ``out`` (N, 4) gets the predicted readings (pitch - pitch_zero, yaw, tacho
    gains times the rotor speeds) on the segments' samples.
    """
    empty = np.zeros(0)
    x = np.empty(6)
    for s in range(seg.shape[0]):
        for i in range(6):
            x[i] = x0[s, i]
        for j in range(seg[s, 0], seg[s, 1]):
            out[j, 0] = x[0] - pitch_zero
            out[j, 1] = x[1]
            out[j, 2] = tacho[0] * x[4]
            out[j, 3] = tacho[1] * x[5]
            advance_k(k, mot, empty, empty, cable, 0.0, lim, 0.0, x, u[j, 0], u[j, 1],
                      dt[j], max_step)


def _bridge(y: Array) -> Array:
    """``y`` with its missing (``nan``) readings interpolated (they carry no residual)."""
    out = np.array(y, dtype=float)
    k = np.arange(len(out))
    for c in range(out.shape[1]):
        bad = ~np.isfinite(out[:, c])
        if bad.any() and (~bad).any():
            out[bad, c] = np.interp(k[bad], k[~bad], out[~bad, c])
    return out


def _segments(valid: NDArray[np.bool_], n: int) -> NDArray[np.int64]:
    """Segments ``[first, end)`` (S, 2) of ``n`` samples within runs of valid samples.

    A run's last piece is kept when it is at least half a segment long.
    """
    out = []
    k, size = 0, len(valid)
    while k < size:
        if not valid[k]:
            k += 1
            continue
        end = k
        while end < size and valid[end]:
            end += 1
        for a in range(k, end, n):
            b = min(a + n, end)
            if b - a >= max(2, n // 2):
                out.append((a, b))
        k = end
    return np.array(out, dtype=np.int64).reshape(-1, 2)


class TrmsCalibration:
    """The TRMS calibration problem: recorded runs, the nominal file, what to fit.

    Parameters
    ----------
    records : sequence of RigRecord
        TRMS bags (``load_record(path, "trms")``).
    nominal_flat : mapping
        The nominal plant file, flat (``load_ros_params(file, "trms_node")``).
    options : TrmsFitOptions
    """

    def __init__(self, records: Sequence[RigRecord], nominal_flat: Mapping[str, Any],
                 options: TrmsFitOptions = TrmsFitOptions()) -> None:
        if options.zero not in ("rest", "hover"):
            raise ConfigError(f"zero '{options.zero}': expected rest or hover")
        rig_flat, node_flat = split_params(TrmsRigParams, dict(nominal_flat))
        self.base = build(TrmsRigParams, rig_flat)
        self.max_step = 1.0 / float(node_flat.get("plant_rate", 1000.0))
        self.options = options
        known = set(rig_flat) | {f"model.{n}" for n in self.base.model.__dataclass_fields__}
        unknown = [n for n in options.fit if n not in known or not n.startswith("model.")]
        if unknown:
            raise ConfigError(f"cannot fit {unknown}: expected names under 'model.' of "
                              "config/trms.yaml")
        self.records = list(records)
        b = self.base
        self.mot = np.array([*pack_motor(b.motor_main), *pack_motor(b.motor_tail)])
        self.lim = np.array([b.limits.pitch_min, b.limits.pitch_max, b.limits.yaw_min,
                             b.limits.yaw_max])
        self.tacho = np.array([b.tachometers.main_gain, b.tachometers.tail_gain])
        vl = (b.motor_main.voltage_limit, b.motor_tail.voltage_limit)
        self.runs = [self._prepare(r, vl) for r in self.records]

    def _prepare(self, rec: RigRecord, vlim: tuple[float, float]) -> dict[str, Any]:
        o = self.options
        t, u = rec.t, rec.u
        y = _bridge(rec.y)
        steps = np.diff(t)
        ts = float(np.median(steps)) if len(steps) else 0.0
        dt = np.append(steps, 0.0)
        valid = rec.valid & (t >= t[0] + o.skip)
        seg = _segments(valid, max(1, round(o.segment / ts)) if ts > 0 else 1)
        if len(seg) == 0:
            raise ConfigError(f"bag '{rec.path}': no run of {o.segment:g} s of usable samples "
                              "(readings, commands, nothing lost) after the skip")
        win = max(5, round(0.2 / ts) | 1)
        smooth = savgol_filter(y, win, 3, axis=0, mode="interp")
        # The rotor speeds change within tens of ms: a short window for the tachometers.
        smooth[:, 2:] = savgol_filter(y[:, 2:], max(5, round(0.02 / ts) | 1), 2,
                                      axis=0, mode="interp")
        rates = savgol_filter(y[:, :2], win, 3, deriv=1, delta=ts, axis=0, mode="interp")
        # The plant clamps what it is sent: replay what the rig saw.
        u = np.column_stack([np.clip(u[:, 0], -vlim[0], vlim[0]),
                             np.clip(u[:, 1], -vlim[1], vlim[1])])
        mask = np.zeros(len(t), dtype=bool)
        for a, b in seg:
            mask[a:b] = True
        return {"t": t, "y": y, "u": u, "dt": dt, "seg": seg, "mask": mask, "smooth": smooth,
                "rates": rates, "record": rec}

    def rig_params(self, values: Sequence[float] | Array) -> TrmsRigParams:
        """The nominal rig with the fitted parameters set to ``values``."""
        fields = {n.split(".", 1)[1]: float(v)
                  for n, v in zip(self.options.fit, values, strict=True)}
        return replace(self.base, model=replace(self.base.model, **fields))

    def nominal_values(self) -> Array:
        """Values of the fitted parameters in the nominal file, shape (n,)."""
        return np.array([getattr(self.base.model, n.split(".", 1)[1])
                         for n in self.options.fit])

    def _simulate(self, model: TrmsModel, zero: float, run: dict[str, Any],
                  x0: Array) -> Array:
        pred = np.array(run["y"], dtype=float)      # outside the segments: no residual
        simulate_segments_k(model.k, self.mot, self.base.disturbance.cable_stiffness,
                            self.lim, run["seg"], x0, run["u"], run["dt"], self.max_step,
                            zero, self.tacho, pred)
        return pred

    def predict(self, values: Sequence[float] | Array) -> list[Array]:
        """Predicted readings of each run, shape (N, 4) each (columns :data:`CHANNELS`).

        Each segment's start state is the measured one, corrected along the
        directions of :data:`NUISANCE` (pitch and yaw rates, tail rotor speed: the three
        the smoothed data give least well) by the linear least-squares step
        that fits the segment best (variable projection, linearised: one
        extra simulation per direction, all segments at once). Without it
        the start-rate error of the yaw integrator dominates the residual.
        """
        model = TrmsModel(self.rig_params(values).model)
        zero = rest_pitch(model) if self.options.zero == "rest" else 0.0
        w = self._weights()
        out = []
        for run in self.runs:
            s, st = run["smooth"], run["seg"][:, 0]
            x0 = np.column_stack([s[st, 0] + zero, s[st, 1], run["rates"][st, 0],
                                  run["rates"][st, 1], s[st, 2] / self.tacho[0],
                                  s[st, 3] / self.tacho[1]])
            base = self._simulate(model, zero, run, x0)
            sens = []
            for index, step in NUISANCE:
                x1 = x0.copy()
                x1[:, index] += step
                sens.append((self._simulate(model, zero, run, x1) - base) / step)
            y = run["y"]
            pred = base.copy()
            for a, b in run["seg"]:
                A = np.column_stack([(d[a:b] * w).ravel() for d in sens])
                r = ((y[a:b] - base[a:b]) * w).ravel()
                c, *_ = np.linalg.lstsq(A, r, rcond=None)
                pred[a:b] += sum(ci * d[a:b] for ci, d in zip(c, sens, strict=True))
            out.append(pred)
        return out

    def _weights(self) -> Array:
        o = self.options
        return np.array([1 / o.angle_scale, 1 / o.angle_scale, 1 / o.speed_scale,
                         1 / o.speed_scale])

    def residuals(self, values: Array) -> Array:
        """Weighted prediction errors of every run, sample-major, shape (sum N * 4,)."""
        w = self._weights()
        return np.concatenate([((p - run["y"])[run["mask"]] * w).ravel()
                               for p, run in zip(self.predict(values), self.runs, strict=True)])

    def fit(self) -> FitResult:
        """Fit the parameters named in the options (see :func:`fit_log_params`)."""
        return fit_log_params(self.options.fit, self.nominal_values(), self.residuals,
                              len(CHANNELS))


def holdout_costs(records: Sequence[RigRecord], nominal_flat: Mapping[str, Any],
                  options: TrmsFitOptions, share: float) -> tuple[float, float]:
    """Fit the first ``1 - share`` of each bag; return half the sum of squared weighted
    prediction errors on the rest with the nominal and with that fit's values.

    Raises
    ------
    ConfigError
        A held-out part without a whole segment of usable samples.
    """
    heads, tails = zip(*(split_record(r, share) for r in records), strict=True)
    fitted = TrmsCalibration(heads, nominal_flat, options).fit()
    held = TrmsCalibration(tails, nominal_flat, options)
    r_nom, r_fit = held.residuals(held.nominal_values()), held.residuals(fitted.value)
    return 0.5 * float(r_nom @ r_nom), 0.5 * float(r_fit @ r_fit)
