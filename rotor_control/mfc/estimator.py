"""State estimation for the model-following law: angles and rates from the encoders.

The law needs ``(eps, eps', theta, theta', phi, phi')``; the rig measures the
three angles, quantised (12, 12, 13 bits). Three estimators, chosen by the
parameter ``estimator.kind`` (docs/chatter.md has what each gave):

- ``differentiator``: the paper's (16)/(17), ``alpha s / (s + alpha)`` with
  ``differentiator_alpha`` (1000 rad/s in the paper); the angles as read.
- ``levant``: Levant's robust exact differentiator of order 2 on each angle
  (``estimator.levant_lipschitz``); the angles as read.
- ``kalman``: per axis a Kalman filter (steady-state gain) on
  ``(angle, rate, b)``: ``angle'' = a(x, u; p) + b``, where ``a`` is model
  (1) with the controller's own parameters (the identifier's estimates when
  adapting), evaluated at the estimate and the command last sent, and ``b``
  a slowly varying acceleration (random walk) that takes up what the model
  lacks (the true plant's offsets, the elevation stop, disturbances). The
  measurement variance is the quantisation's, step^2 / 12. The law gets the
  filtered angles and rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rotor_base.differentiator import FilteredDifferentiator
from rotor_base.errors import ConfigError
from rotor_base.estimators import (
    ConstantGainObserver,
    LevantDifferentiator,
    estimator_kind_spec,
    sample_period_spec,
)
from rotor_base.jit import njit
from rotor_base.paramspec import spec

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MfcEstimatorParams:
    """Which state estimator the model-following controller runs, and its numbers."""

    kind: str = estimator_kind_spec()
    levant_lipschitz: tuple[float, ...] = spec((20.0, 200.0, 20.0), "levant: bounds on "
                                               "|angle'''| of elevation, pitch, travel "
                                               "[rad/s^3]")
    sample_period: float = sample_period_spec()
    encoder_steps: tuple[float, ...] = spec(
        (2 * math.pi / 4096, 2 * math.pi / 4096, 2 * math.pi / 8192),
        "kalman: quantisation steps of the elevation, pitch, travel encoders [rad] "
        "(generated)")
    accel_std: tuple[float, ...] = spec((0.3, 3.0, 0.3), "kalman: white acceleration the "
                                        "model misses, per axis [rad/s^2 per sqrt(Hz)]")
    bias_std: tuple[float, ...] = spec((1.0, 3.0, 0.3), "kalman: random-walk intensity of "
                                       "each axis' extra acceleration b [rad/s^2/sqrt(s)]")

    def __post_init__(self) -> None:
        for name in ("levant_lipschitz", "encoder_steps", "accel_std", "bias_std"):
            values = getattr(self, name)
            if len(values) != 3 or not all(math.isfinite(v) and v > 0 for v in values):
                raise ConfigError(f"parameter 'estimator.{name}' = {list(values)}: expected 3 "
                                  "finite numbers > 0 (elevation, pitch, travel)")


@njit
def heli_accel_k(p: Array, x: Array, u1: float, u2: float, acc: Array) -> None:
    """Model (1)'s accelerations ``acc`` (3,) at the filter state ``x`` (9,).

    ``x`` = (eps, eps', b_eps, theta, theta', b_theta, phi, phi', b_phi); the
    extra accelerations ``b`` are not included (the filter adds them).
    """
    eps, deps, th, dth, dphi = x[0], x[1], x[3], x[4], x[7]
    acc[0] = (p[0] * math.cos(eps) + p[1] * math.sin(eps) + p[2] * deps
              + p[3] * math.cos(th) * u1 + p[10])
    acc[1] = p[4] * math.cos(th) + p[5] * math.sin(th) + p[6] * dth + p[7] * u2 + p[11]
    acc[2] = p[8] * dphi + p[9] * math.sin(th) * u1 + p[12]


def kalman_observer(params: MfcEstimatorParams) -> ConstantGainObserver:
    """The three axis filters of kind ``kalman`` as one 9-state observer (block diagonal)."""
    T = params.sample_period
    F, G, H = np.zeros((9, 9)), np.zeros((9, 3)), np.zeros((3, 9))
    Q, R = np.zeros((9, 9)), np.zeros((3, 3))
    for i in range(3):
        b = 3 * i
        F[b:b + 3, b:b + 3] = [[1.0, T, T * T / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]]
        G[b:b + 3, i] = [T * T / 2, T, 0.0]
        H[i, b] = 1.0
        # White acceleration w over one sample (the discretised continuous noise),
        # and the random walk of b.
        qa, qb = params.accel_std[i] ** 2, params.bias_std[i] ** 2
        Q[b:b + 2, b:b + 2] = qa * np.array([[T ** 3 / 3, T ** 2 / 2], [T ** 2 / 2, T]])
        Q[b + 2, b + 2] = qb * T
        R[i, i] = params.encoder_steps[i] ** 2 / 12.0
    return ConstantGainObserver(F, G, H, Q, R, T)


class MfcEstimator:
    """``step(dt, angles, p, u)`` -> estimated angles (3,) and rates (3,).

    Parameters
    ----------
    params : MfcEstimatorParams
    alpha : float
        Bandwidth of the filtered differentiator [rad/s] (kind ``differentiator``).
    """

    def __init__(self, params: MfcEstimatorParams, alpha: float) -> None:
        self.params = params
        self.kind = params.kind
        self._acc = np.zeros(3)
        if self.kind == "kalman":
            self.observer = kalman_observer(params)
            heli_accel_k(np.ones(13), np.zeros(9), 0.0, 0.0, self._acc)   # compile now
        else:
            self.rates: FilteredDifferentiator | LevantDifferentiator = (
                FilteredDifferentiator(alpha, 3) if self.kind == "differentiator"
                else LevantDifferentiator(params.levant_lipschitz))

    def widen(self, factor: float) -> None:
        """Levant's bounds ``estimator.levant_lipschitz`` times ``factor`` from now on
        (1: as configured); the other kinds are left as they are."""
        rates = getattr(self, "rates", None)
        if isinstance(rates, LevantDifferentiator):
            rates.lipschitz = factor * np.asarray(self.params.levant_lipschitz, dtype=float)

    def step(self, dt: float, angles: Array, p: Array, u: tuple[float, float]
             ) -> tuple[Array, Array]:
        """Estimates after the sample taken ``dt`` [s] after the previous one.

        Parameters
        ----------
        dt : float
            Interval since the previous sample [s] (0 for the first).
        angles : ndarray, shape (3,)
            Elevation, pitch, travel readings [rad].
        p : ndarray, shape (13,)
            The model in use (kind ``kalman``).
        u : (float, float)
            ``(Vf + Vb, Vf - Vb)`` of the command sent since the previous sample [V].

        Returns
        -------
        angles : ndarray, shape (3,)
            The angles the law uses [rad] (the readings, or filtered).
        rates : ndarray, shape (3,)
            Their rates [rad/s].
        """
        if self.kind != "kalman":
            return np.asarray(angles, dtype=float), self.rates.step(angles, dt)
        x = self.observer.x
        if self.observer.started:
            # The model's accelerations at the estimate, before the prediction.
            heli_accel_k(p, x, u[0], u[1], self._acc)
        # The first sample starts the filter at the readings, at rest, with no b.
        self.observer.track(self._acc, angles, dt)
        return x[[0, 3, 6]].copy(), x[[1, 4, 7]].copy()
