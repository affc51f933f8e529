"""State estimators from sampled sensors, shared by the controllers.

Each is a plain object with ``step(...)`` whose arithmetic is a flat-argument
kernel (compiled by numba when present), so that a compiled closed loop can
chain the same kernel and give the same numbers.

- :class:`LowPass`: first-order low-pass of a vector of signals (tachometers).
- :class:`LevantDifferentiator`: Levant's robust exact differentiator of
  order 2 (A. Levant, "Higher-order sliding modes, differentiation and
  output-feedback control", Int. J. Control 76 (9/10), 2003, eq. (7) with
  lambda = 3, 1.5, 1.1), explicit Euler on the sample interval.
- :class:`ConstantGainObserver`: a linear Kalman filter run with its
  steady-state gain (:func:`steady_state_gain`, the discrete Riccati
  equation): ``x- = F x + G u``, ``x = x- + K (y - H x-)``; its
  :meth:`~ConstantGainObserver.track` runs it on a controller's samples
  (start at the first reading, bridge missed samples), for both controllers.

The estimator kinds and the Kalman filter's design period are spelled here
once (:data:`ESTIMATOR_KINDS`, :func:`estimator_kind_spec`,
:func:`sample_period_spec`) for both
controllers' estimator parameters.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from rotor_base.errors import ConfigError
from rotor_base.jit import njit
from rotor_base.paramspec import spec
from rotor_base.powers import signed_power_k

Array = NDArray[np.float64]
# The state estimators both controllers offer (docs/chatter.md).
ESTIMATOR_KINDS = ("differentiator", "levant", "kalman")


def estimator_kind_spec() -> str:
    """The ``kind`` field of a controller's estimator parameters (a dataclass field
    specification; typed as its value, as ``spec`` is)."""
    return spec("differentiator", "state estimator: 'differentiator' (the paper's filter), "
                "'levant' or 'kalman' (docs/chatter.md)", choices=ESTIMATOR_KINDS)


def sample_period_spec() -> float:
    """The ``sample_period`` field of a controller's estimator parameters [s].

    (A dataclass field specification; typed as its value, as ``spec`` is.)
    """
    return spec(0.002, "kalman: the sample interval the filter is designed for [s]",
                positive=True, high=1.0)


@njit
def lowpass_k(y: Array, u: Array, dt: float, tau: float) -> None:
    """``y`` (n,) <- one step of ``tau y' + y = u`` over ``dt`` (exact for ``u`` held)."""
    a = math.exp(-dt / tau) if tau > 0 else 0.0
    for i in range(y.shape[0]):
        y[i] = a * y[i] + (1.0 - a) * u[i]


class LowPass:
    """First-order low-pass filter with corner ``cutoff_hz`` on ``size`` signals.

    The first sample initialises the output (no start-up transient from 0).
    ``cutoff_hz = 0`` passes the signals through.
    """

    def __init__(self, cutoff_hz: float, size: int) -> None:
        if not cutoff_hz >= 0 or not math.isfinite(cutoff_hz):
            raise ConfigError(f"low-pass cutoff {cutoff_hz!r} Hz: expected a number >= 0")
        self.tau = 1.0 / (2 * math.pi * cutoff_hz) if cutoff_hz > 0 else 0.0
        self.y = np.zeros(size)
        self.started = False
        # Compile (or load from numba's cache) now, not at the first sample of a run.
        lowpass_k(np.zeros(size), np.zeros(size), 1.0, self.tau)

    def step(self, u: ArrayLike, dt: float) -> Array:
        """Filter sample ``u`` (n,), taken ``dt`` [s] after the previous one; returns (n,)."""
        u = np.asarray(u, dtype=float)
        if not self.started or dt <= 0:
            self.y[:] = u
            self.started = True
        else:
            lowpass_k(self.y, u, dt, self.tau)
        return self.y


@njit
def levant_k(z: Array, f: Array, dt: float, lipschitz: Array) -> None:
    """One Euler step of Levant's order-2 differentiator on each signal.

    ``z`` (n, 3) holds the estimates of ``f, f', f''`` per signal and is
    updated in place; ``f`` (n,) is the new sample, ``lipschitz`` (n,) the
    bound ``L`` on ``|f'''|`` of each signal.
    """
    for i in range(z.shape[0]):
        L = lipschitz[i]
        v0 = -3.0 * L ** (1.0 / 3.0) * signed_power_k(z[i, 0] - f[i], 2.0 / 3.0) + z[i, 1]
        v1 = -1.5 * L ** 0.5 * signed_power_k(z[i, 1] - v0, 0.5) + z[i, 2]
        d = z[i, 2] - v1
        v2 = -1.1 * L * (0.0 if d == 0.0 else math.copysign(1.0, d))
        z[i, 0] += dt * v0
        z[i, 1] += dt * v1
        z[i, 2] += dt * v2


class LevantDifferentiator:
    """Levant's robust exact differentiator (order 2) on a vector of signals.

    Parameters
    ----------
    lipschitz : sequence of float, shape (n,)
        Bound on the third derivative of each signal [units/s^3], > 0. The
        error of the first derivative under measurement noise of size ``e``
        is of order ``L^(1/3) e^(2/3)`` (Levant 2003, Theorem 5).
    """

    def __init__(self, lipschitz: ArrayLike) -> None:
        lip = np.asarray(lipschitz, dtype=float).ravel()
        if not np.all(lip > 0) or not np.all(np.isfinite(lip)):
            raise ConfigError(f"Levant differentiator bounds {lip.tolist()}: expected "
                              "finite numbers > 0")
        self.lipschitz = lip
        self.z = np.zeros((lip.size, 3))
        self.started = False
        levant_k(np.zeros((lip.size, 3)), np.zeros(lip.size), 0.0, lip)   # compile now

    def step(self, f: ArrayLike, dt: float) -> Array:
        """Feed sample ``f`` (n,), ``dt`` [s] after the previous one; returns ``f'`` (n,)."""
        f = np.asarray(f, dtype=float)
        if not self.started or dt <= 0:
            self.z[:, 0] = f
            self.started = True
        else:
            levant_k(self.z, f, dt, self.lipschitz)
        return self.z[:, 1].copy()


def steady_state_gain(F: ArrayLike, H: ArrayLike, Q: ArrayLike, R: ArrayLike) -> Array:
    """Steady-state Kalman gain ``K`` (n, m) of ``x+ = F x + w``, ``y = H x + v``.

    ``Q`` (n, n) and ``R`` (m, m) are the covariances of ``w`` and ``v``. The
    gain is the one of the update step, ``K = P H^T (H P H^T + R)^-1`` with
    ``P`` the predicted covariance solving the discrete Riccati equation.

    Raises
    ------
    ConfigError
        If the shapes disagree or the Riccati equation has no stabilising
        solution (the pair is not detectable, or ``R`` is not positive definite).
    """
    F, H = np.asarray(F, dtype=float), np.asarray(H, dtype=float)
    Q, R = np.asarray(Q, dtype=float), np.asarray(R, dtype=float)
    n, m = F.shape[0], H.shape[0]
    if F.shape != (n, n) or H.shape != (m, n) or Q.shape != (n, n) or R.shape != (m, m):
        raise ConfigError(f"Kalman gain: F {F.shape}, H {H.shape}, Q {Q.shape}, R {R.shape}: "
                          "expected (n, n), (m, n), (n, n), (m, m)")
    try:
        P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise ConfigError(f"Kalman gain: no stabilising Riccati solution ({err})") from err
    return np.asarray(P @ H.T @ np.linalg.inv(H @ P @ H.T + R))


@njit
def observer_step_k(F: Array, G: Array, H: Array, K: Array, x: Array, u: Array,  # noqa: PLR0913, PLR0917 (a numba kernel: flat arrays)
                    y: Array, steps: int, tmp: Array) -> None:
    """``x`` (n,) <- ``x- + K (y - H x-)``, ``x-``: ``steps`` times ``x <- F x + G u``.

    ``steps`` > 1 bridges missed samples (``u`` held); ``tmp`` (n,) is scratch.
    """
    n = x.shape[0]
    for _ in range(steps):
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += F[i, j] * x[j]
            for j in range(u.shape[0]):
                acc += G[i, j] * u[j]
            tmp[i] = acc
        for i in range(n):
            x[i] = tmp[i]
    for r in range(y.shape[0]):
        innov = y[r]
        for j in range(n):
            innov -= H[r, j] * tmp[j]
        for i in range(n):
            x[i] += K[i, r] * innov


class ConstantGainObserver:
    """Kalman filter with its steady-state gain on ``x+ = F x + G u``, ``y = H x``.

    Parameters
    ----------
    F, G, H : array_like, shapes (n, n), (n, p), (m, n)
        The discrete model over one sample interval.
    Q, R : array_like, shapes (n, n), (m, m)
        Process and measurement noise covariances (per sample).
    period : float, optional
        The sample interval the model is discretised for [s]; needed by
        :meth:`track`.
    """

    def __init__(self, F: ArrayLike, G: ArrayLike, H: ArrayLike, Q: ArrayLike,
                 R: ArrayLike, period: float | None = None) -> None:
        self.F = np.ascontiguousarray(F, dtype=float)
        self.G = np.ascontiguousarray(G, dtype=float)
        self.H = np.ascontiguousarray(H, dtype=float)
        if self.G.shape[0] != self.F.shape[0]:
            raise ConfigError(f"observer: G has {self.G.shape[0]} rows, F {self.F.shape[0]}")
        self.K = np.ascontiguousarray(steady_state_gain(self.F, self.H, Q, R))
        self.x = np.zeros(self.F.shape[0])
        self._tmp = np.zeros(self.F.shape[0])
        if period is not None and not (math.isfinite(period) and period > 0):
            raise ConfigError(f"observer: sample period {period!r} s: expected a number > 0")
        self.period = period
        self.started = False
        # The state each reading measures, where every row of H picks one state
        # (the start of :meth:`track`); None for any other H.
        picks = [np.flatnonzero(row) for row in self.H]
        self._measured = ([int(p[0]) for p in picks]
                          if all(p.size == 1 and row[p[0]] == 1.0
                                 for p, row in zip(picks, self.H, strict=True)) else None)
        observer_step_k(self.F, self.G, self.H, self.K, np.zeros_like(self.x),   # compile now
                        np.zeros(self.G.shape[1]), np.zeros(self.H.shape[0]), 1, self._tmp)

    def step(self, u: ArrayLike, y: ArrayLike, steps: int = 1) -> Array:
        """Predict ``steps`` sample intervals with input ``u`` (p,) held, correct with ``y`` (m,).

        Returns the estimate (n,) (the observer's own array: copy to keep it).
        """
        observer_step_k(self.F, self.G, self.H, self.K, self.x,
                        np.asarray(u, dtype=float), np.asarray(y, dtype=float), int(steps),
                        self._tmp)
        return self.x

    def track(self, u: ArrayLike, y: ArrayLike, dt: float) -> Array:
        """One sample of a run, taken ``dt`` [s] after the previous one.

        The first sample starts the filter at the reading: the measured states
        at their readings ``y`` (m,), the others (rates, disturbances) at 0, as
        for a rig at rest. Every later one predicts over ``round(dt / period)``
        intervals (at least one: a missed sample is bridged with ``u`` (p,)
        held) and corrects with ``y``. Returns the estimate (n,) (the
        observer's own array: copy to keep it).

        Raises
        ------
        ConfigError
            If the observer has no ``period``, or ``H`` does not pick one state
            per reading.
        """
        if self.period is None or self._measured is None:
            raise ConfigError("observer.track needs the sample period and an H whose rows "
                              f"each pick one state (period {self.period!r}, H {self.H.tolist()})")
        if not self.started:
            self.x[:] = 0.0
            self.x[self._measured] = np.asarray(y, dtype=float)
            self.started = True
            return self.x
        return self.step(u, y, max(1, round(dt / self.period)))
