"""The fitting machinery both rigs' calibrations share: least squares in log-parameters,
confidence intervals from the Jacobian, identifiable combinations from its SVD.

Parameters are fitted as ``theta = log(p / p_nominal)``: positive by
construction, and of one scale whatever their unit. A weak prior pulls
``theta`` towards 0 (the nominal file): a direction the data say nothing about
stays at its nominal value instead of wandering, and the SVD names it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from rotor_base.errors import ModelError

Array = NDArray[np.float64]
Z95 = 1.959963984540054          # two-sided 95 % quantile of the normal distribution
# A combination whose 95 % interval is wider than a factor of this is "not identified".
IDENTIFIED_FACTOR = 1.5


@dataclass(frozen=True)
class Combination:
    """One right singular vector of the Jacobian: ``prod p_j ** exponents_j``.

    Attributes
    ----------
    exponents : ndarray, shape (n,)
        Unit vector in log-parameter space.
    singular_value : float
    std_log : float
        Standard deviation of the log of the combination.
    identified : bool
        Its 95 % interval is narrower than a factor :data:`IDENTIFIED_FACTOR`.
    """

    exponents: Array
    singular_value: float
    std_log: float
    identified: bool

    def describe(self, names: Sequence[str], threshold: float = 0.15) -> str:
        """``k_fv^0.71 m_cb^-0.70`` (terms with |exponent| >= threshold)."""
        terms = [f"{n.rsplit('.', 1)[-1]}^{e:+.2f}"
                 for n, e in zip(names, self.exponents, strict=True)
                 if abs(e) >= threshold]
        return " ".join(terms) or "(none)"


@dataclass(frozen=True)
class FitResult:
    """A least-squares fit in log-parameters.

    Attributes
    ----------
    names : tuple of str
        Dotted parameter names (as in the plant's parameter file).
    nominal, value, low, high : ndarray, shape (n,)
        Starting values, fitted values and their 95 % interval.
    std_log : ndarray, shape (n,)
        Standard deviation of ``log(value)``.
    combinations : list of Combination
        From the best to the worst determined.
    cost_nominal, cost : float
        Half the sum of squared weighted residuals at the start and at the end.
    inflation : float
        Factor applied to the covariance for correlated residuals (>= 1).
    nfev : int
    linear : bool
        A linear least squares in the parameters themselves (the helicopter's regressors)
        rather than a nonlinear one in their logarithms: what the report says of the
        combinations.
    """

    names: tuple[str, ...]
    nominal: Array
    value: Array
    low: Array
    high: Array
    std_log: Array
    combinations: list[Combination]
    cost_nominal: float
    cost: float
    inflation: float
    nfev: int
    linear: bool = False

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON."""
        return {
            "parameters": {n: {"nominal": float(a), "fitted": float(b), "low95": float(lo),
                               "high95": float(hi), "std_rel": float(s)}
                           for n, a, b, lo, hi, s in zip(self.names, self.nominal,
                                                         self.value, self.low, self.high,
                                                         self.std_log, strict=True)},
            "combinations": [{"combination": c.describe(self.names),
                              "exponents": [float(e) for e in c.exponents],
                              "singular_value": c.singular_value, "std_log": c.std_log,
                              "identified": c.identified} for c in self.combinations],
            "cost_nominal": self.cost_nominal, "cost": self.cost,
            "covariance_inflation": self.inflation, "evaluations": self.nfev,
        }


def ar1_inflation(residuals: Array, channels: int) -> float:
    """Variance inflation ``(1 + rho) / (1 - rho)`` of AR(1)-correlated residuals.

    Parameters
    ----------
    residuals : ndarray, shape (N * channels,)
        Sample-major residuals (sample 0's channels first).
    channels : int

    Returns
    -------
    float
        The mean factor over channels, at least 1. Simulation errors are
        strongly correlated in time: without it the intervals would claim N
        independent samples.
    """
    r = residuals.reshape(-1, channels)
    out = []
    for c in range(channels):
        x = r[:, c] - r[:, c].mean()
        den = float(x @ x)
        rho = float(x[1:] @ x[:-1]) / den if den > 0 else 0.0
        rho = min(max(rho, 0.0), 0.999)
        out.append((1 + rho) / (1 - rho))
    return max(1.0, float(np.mean(out)))


def fit_log_params(names: Sequence[str], nominal: Sequence[float] | Array,
                   residuals: Callable[[Array], Array], channels: int,
                   prior_std: float = 1.0, max_factor: float = 20.0) -> FitResult:
    """Minimise ``|residuals(p)|^2 + |log(p/p0)/prior_std|^2`` over ``p``.

    Parameters
    ----------
    names : sequence of str, length n
    nominal : sequence of float, length n
        Start and prior centre (all > 0).
    residuals : callable
        Weighted residuals, shape (N * channels,), of the parameter values (n,).
    channels : int
        Residuals per sample (for the correlation correction).
    prior_std : float
        Prior standard deviation of ``log(p / p0)``.
    max_factor : float
        Bounds: each parameter within ``p0 / max_factor .. p0 * max_factor``.

    Raises
    ------
    ModelError
        A nominal value that is not > 0, or residuals that are not finite at the start.
    """
    p0 = np.asarray(nominal, dtype=float)
    if np.any(~(p0 > 0)):
        bad = [n for n, v in zip(names, p0, strict=True) if not v > 0]
        raise ModelError(f"parameters {bad} have nominal values <= 0: the fit works on "
                         "log(p / p0) and needs them > 0")
    r0 = residuals(p0)
    if not np.all(np.isfinite(r0)):
        raise ModelError("the model's prediction with the nominal parameters is not finite")

    def fun(theta: Array) -> Array:
        r = residuals(p0 * np.exp(theta))
        if not np.all(np.isfinite(r)):
            # A diverging simulation: a large, finite penalty keeps the optimiser away.
            r = np.where(np.isfinite(r), r, 1e6)
        return np.concatenate([r, theta / prior_std])

    bound = np.log(max_factor)
    sol = least_squares(fun, np.zeros(len(p0)), bounds=(-bound, bound), x_scale=1.0,
                        method="trf", xtol=1e-10, ftol=1e-10, max_nfev=200)
    m = len(r0)
    data_res = sol.fun[:m]
    J = sol.jac
    dof = max(1, m - len(p0))
    s2 = float(data_res @ data_res) / dof
    inflation = ar1_inflation(data_res, channels)
    # Posterior covariance of theta with the prior rows (unit weight) kept as they are.
    Jd = J[:m]
    H = Jd.T @ Jd + np.eye(len(p0)) / prior_std**2 * s2
    cov = s2 * inflation * np.linalg.pinv(H)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    theta = sol.x
    value = p0 * np.exp(theta)
    _, sv, vt = np.linalg.svd(Jd, full_matrices=False)
    combos = []
    for s, v in zip(sv, vt, strict=True):
        v = v * (1 if v[np.argmax(np.abs(v))] > 0 else -1)
        sd = float(np.sqrt(s2 * inflation) / s) if s > 0 else float("inf")
        # Compared in logs: a combination the data do not determine has an sd whose
        # exponential overflows (the RuntimeWarning a fit without excitation printed).
        combos.append(Combination(v, float(s), sd,
                                  bool(Z95 * sd < np.log(IDENTIFIED_FACTOR))))
    # The interval's ends in logs first, clipped to what a float holds: inf, not a warning.
    span = np.minimum(Z95 * std, 700.0)
    return FitResult(tuple(names), p0, value, value * np.exp(-span),
                     value * np.exp(span), std, combos, 0.5 * float(r0 @ r0),
                     0.5 * float(data_res @ data_res), inflation, int(sol.nfev))
