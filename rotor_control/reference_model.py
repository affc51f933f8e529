"""Reference model (4) and reference inputs (23) of the helicopter paper.

Two decoupled 4th-order chains ``x' = K x + i1 u`` in companion form, one for
elevation (``x_M1..x_M4 = eps_M .. eps_M'''``) and one for travel
(``x_M5..x_M8``). "All the eigenvalues of K1 and K2 are -1" gives the
characteristic polynomial (s + 1)^4, so the last row of each K is
``(-1, -4, -6, -4)`` and the DC gain is 1: the reference output settles at the
square wave's level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from rotor_plant.errors import ConfigError
from rotor_plant.jit import njit
from rotor_plant.paramspec import spec

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SquareWave:
    """A square wave that holds ``initial`` until ``start``, then alternates.

    From ``start`` on it is ``first`` for ``half_period`` seconds, then
    ``second`` for ``half_period``, and so on. Our reading of (23) for t >= 0:
    elevation -0.1 on [0, 15), 0.3 on [15, 37.5), -0.1 on [37.5, 60), ...;
    travel 0 on [0, 7.5), -0.8 on [7.5, 30), 0.8 on [30, 52.5), ...
    """

    initial: float = spec(0.0, "value before 'start' [rad]", low=-10.0, high=10.0)
    start: float = spec(0.0, "time of the first switch [s]", low=0.0)
    half_period: float = spec(22.5, "time between switches [s]", positive=True)
    first: float = spec(0.0, "value after the first switch [rad]", low=-10.0, high=10.0)
    second: float = spec(0.0, "value after the second switch [rad]", low=-10.0, high=10.0)

    def value(self, t: float) -> float:
        """The wave at time ``t`` [s] (``t`` from the start of the run)."""
        if t < self.start:
            return self.initial
        return self.first if math.floor((t - self.start) / self.half_period) % 2 == 0 \
            else self.second


@dataclass(frozen=True)
class ReferenceParams:
    """Reference model poles and inputs (Section 4.2)."""

    poles_elevation: tuple[float, ...] = spec((-1.0,) * 4, "eigenvalues of K1 (real, < 0), "
                                              "4 numbers [1/s]", high=-1e-6)
    poles_travel: tuple[float, ...] = spec((-1.0,) * 4, "eigenvalues of K2 (real, < 0), "
                                           "4 numbers [1/s]", high=-1e-6)
    elevation: SquareWave = field(default_factory=lambda: SquareWave(
        initial=-0.1, start=15.0, half_period=22.5, first=0.3, second=-0.1))
    travel: SquareWave = field(default_factory=lambda: SquareWave(
        initial=0.0, start=7.5, half_period=22.5, first=-0.8, second=0.8))

    def __post_init__(self) -> None:
        for name in ("poles_elevation", "poles_travel"):
            if len(getattr(self, name)) != 4:
                raise ConfigError(f"parameter 'reference.{name}' has "
                                  f"{len(getattr(self, name))} numbers: expected 4")


def chain_row(poles: tuple[float, ...]) -> tuple[float, ...]:
    """Last row ``(k1, k2, k3, k4)`` of a companion matrix with these eigenvalues."""
    coeffs = np.real(np.poly(poles))       # s^4 + a3 s^3 + a2 s^2 + a1 s + a0
    return tuple(float(-c) for c in coeffs[:0:-1])


def companion(row: tuple[float, ...]) -> Array:
    """The 4x4 companion matrix ``K`` of (4) with last row ``row``."""
    k = np.diag(np.ones(3), 1)
    k[3, :] = row
    return k


@njit
def ref_advance_k(ad: Array, bd: Array, x: Array, u0: float, u1: float) -> None:
    """``x <- Ad x + Bd u`` in place (sums in index order; compiled when numba is here)."""
    out = np.empty(x.size)
    for i in range(x.size):
        acc = 0.0
        for j in range(x.size):
            acc += ad[i, j] * x[j]
        out[i] = acc + (bd[i, 0] * u0 + bd[i, 1] * u1)
    for i in range(x.size):
        x[i] = out[i]


class ReferenceModel:
    """The 8-state reference model, advanced exactly over each sample interval.

    The reference input is held over an interval (zero-order hold), so the
    discrete step is the exact solution of the linear ODE, not an Euler step.
    """

    def __init__(self, params: ReferenceParams) -> None:
        self.params = params
        self.rows = (chain_row(params.poles_elevation), chain_row(params.poles_travel))
        a = np.zeros((8, 8))
        a[:4, :4] = companion(self.rows[0])
        a[4:, 4:] = companion(self.rows[1])
        b = np.zeros((8, 2))
        b[3, 0] = b[7, 1] = 1.0
        self.A, self.B = a, b
        self.x = np.zeros(8)
        self._cache: dict[float, tuple[Array, Array]] = {}

    def inputs(self, t: float) -> tuple[float, float]:
        """``(u_M1, u_M2)`` at run time ``t`` [s]."""
        return self.params.elevation.value(t), self.params.travel.value(t)

    def reset(self, eps: float, phi: float) -> None:
        """Start at rest at the given outputs [rad]."""
        self.x = np.zeros(8)
        self.x[0], self.x[4] = eps, phi

    def _discrete(self, dt: float) -> tuple[Array, Array]:
        key = round(dt, 12)
        if key not in self._cache:
            m = np.zeros((10, 10))
            m[:8, :8], m[:8, 8:] = self.A * dt, self.B * dt
            e = expm(m)
            if len(self._cache) > 64:       # irregular stamps: do not grow without bound
                self._cache.clear()
            self._cache[key] = (e[:8, :8], e[:8, 8:])
        return self._cache[key]

    def advance(self, dt: float, u: tuple[float, float]) -> None:
        """Advance ``dt`` seconds with ``u`` held."""
        if dt > 0:
            ad, bd = self._discrete(dt)
            ref_advance_k(ad, bd, self.x, float(u[0]), float(u[1]))
