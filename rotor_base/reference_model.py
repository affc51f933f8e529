"""Reference model (4) and reference inputs (23) of the helicopter paper.

Two decoupled 4th-order chains ``x' = K x + i1 u`` in companion form, one for
elevation (``x_M1..x_M4 = eps_M .. eps_M'''``) and one for travel
(``x_M5..x_M8``). "All the eigenvalues of K1 and K2 are -1" gives the
characteristic polynomial (s + 1)^4, so the last row of each K is
``(-1, -4, -6, -4)`` and the DC gain is 1: the reference output settles at the
square wave's level.

These are the helicopter scenario's reference signals, not only the model-following
law's: :class:`TrackingReference` gives them sample by sample to any controller
(``rotor_compose.simulation.any_controller.simulate``) and to the figures of any run, which measure
tracking against the reference model's outputs. It lives here, beside the foundation,
because the model-following law, the offline tools and a user's controller all use it
and none may import another.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from rotor_base.errors import ConfigError
from rotor_base.jit import njit
from rotor_base.paramspec import spec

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
        return float(square_k(t, self.packed()))

    def packed(self) -> Array:
        """``(initial, start, half_period, first, second)``, shape (5,), for :func:`square_k`."""
        return np.array([self.initial, self.start, self.half_period, self.first, self.second])


@njit
def square_k(t: float, w: Array) -> float:
    """:meth:`SquareWave.value` at ``t`` [s] of the wave packed as ``w`` (5,)."""
    if t < w[1]:
        return w[0]
    return w[3] if math.floor((t - w[1]) / w[2]) % 2 == 0 else w[4]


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

    The step's matrices ``exp([[A, B], [0, 0]] dt)`` are cached per interval
    quantised to :attr:`QUANTUM` (a least-recently-used cache of at most
    :attr:`CACHE_SIZE` intervals); the remainder ``d`` (|d| <= QUANTUM / 2)
    is applied as ``exp(M dt) = exp(M n QUANTUM) (I + M d + (M d)^2 / 2)``,
    whose neglected term ``(|M| d)^3 / 6`` is far below rounding for these
    poles. A driver whose stamps carry acquisition jitter (+-0.1 ms on 2 ms)
    so costs one 10x10 ``expm`` per distinct microsecond (at most 201), not
    one per sample, and advances as exactly as before.
    """

    QUANTUM = 1e-6       # [s] the interval's cache key resolution
    CACHE_SIZE = 256     # intervals kept (jitter of +-0.1 ms on 2 ms needs 201)

    def __init__(self, params: ReferenceParams) -> None:
        self.params = params
        self.rows = (chain_row(params.poles_elevation), chain_row(params.poles_travel))
        a = np.zeros((8, 8))
        a[:4, :4] = companion(self.rows[0])
        a[4:, 4:] = companion(self.rows[1])
        b = np.zeros((8, 2))
        b[3, 0] = b[7, 1] = 1.0
        self.A, self.B = a, b
        self._m = np.zeros((10, 10))
        self._m[:8, :8], self._m[:8, 8:] = a, b
        self.x = np.zeros(8)
        self._cache: OrderedDict[int, tuple[Array, Array, Array]] = OrderedDict()
        self.discretisations = 0    # expm computed so far (cache misses)
        # Compile the kernels now, not at the first sample of a real-time run.
        self.inputs(0.0)
        ref_advance_k(np.eye(8), np.zeros((8, 2)), np.zeros(8), 0.0, 0.0)

    @property
    def cached_intervals(self) -> int:
        """How many sample intervals' discretisations are cached (<= CACHE_SIZE)."""
        return len(self._cache)

    def inputs(self, t: float) -> tuple[float, float]:
        """``(u_M1, u_M2)`` at run time ``t`` [s]."""
        return self.params.elevation.value(t), self.params.travel.value(t)

    def reset(self, eps: float, phi: float) -> None:
        """Start at rest at the given outputs [rad]."""
        self.x = np.zeros(8)
        self.x[0], self.x[4] = eps, phi

    def _discrete(self, dt: float) -> tuple[Array, Array]:
        """``(Ad (8, 8), Bd (8, 2))`` of the zero-order hold over ``dt`` [s] > 0."""
        n = round(dt / self.QUANTUM)
        entry = self._cache.get(n)
        if entry is None:
            e = expm(self._m * (n * self.QUANTUM))
            self.discretisations += 1
            entry = (e, e[:8, :8].copy(), e[:8, 8:].copy())
            self._cache[n] = entry
            if len(self._cache) > self.CACHE_SIZE:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(n)
        d = dt - n * self.QUANTUM
        if abs(d) <= 1e-12:
            # Stamps on a fixed period (the emulator's): the cached step itself, so
            # every sample, and the compiled loop, use the very same matrices.
            return entry[1], entry[2]
        md = self._m * d
        e = entry[0] @ (np.eye(10) + md + 0.5 * (md @ md))
        return np.ascontiguousarray(e[:8, :8]), np.ascontiguousarray(e[:8, 8:])

    def advance(self, dt: float, u: tuple[float, float]) -> None:
        """Advance ``dt`` seconds with ``u`` held."""
        if dt > 0:
            ad, bd = self._discrete(dt)
            ref_advance_k(ad, bd, self.x, float(u[0]), float(u[1]))


@dataclass(frozen=True)
class ReferenceSignals:
    """The reference at one sample.

    Attributes
    ----------
    outputs : tuple of float
        ``(eps_M, phi_M)``, the reference model's elevation and travel [rad]: what the
        figures measure tracking against.
    rates : tuple of float
        ``(eps_M', phi_M')`` [rad/s].
    inputs : tuple of float
        ``(u_M1, u_M2)``, the square waves (23) in force from this sample on [rad]: the
        set-points.
    state : tuple of float
        The reference model's whole state ``x_M1..x_M8`` (outputs and their first three
        derivatives per chain), for a law that follows the model itself.
    """

    outputs: tuple[float, float]
    rates: tuple[float, float]
    inputs: tuple[float, float]
    state: tuple[float, ...]


class TrackingReference:
    """The scenario's reference signals, sample by sample, in the order the
    model-following law takes them (Section 4.2).

    The first sample starts the run's clock and (``start_measured``) the reference model
    at rest at its measured elevation and travel; each later sample advances the model
    exactly over the interval with the square waves of the previous sample held, then
    reads the waves at the run time of this one.

    Parameters
    ----------
    params : ReferenceParams
        The square waves (23) and the reference model's poles.
    start_measured : bool
        Start the model at the first sample's angles (the default, ``reference_start:
        measured``), else at zero.
    """

    def __init__(self, params: ReferenceParams, start_measured: bool = True) -> None:
        self.model = ReferenceModel(params)
        self.start_measured = start_measured
        self.t0: float | None = None
        self.t_last: float | None = None
        self.u_m = (0.0, 0.0)

    def step(self, t: float, eps: float, phi: float) -> ReferenceSignals:
        """The reference at the sample taken at ``t`` [s] (after the previous one), whose
        elevation and travel readings are ``eps``, ``phi`` [rad]."""
        if self.t0 is None:
            self.t0 = t
            if self.start_measured:
                self.model.reset(eps, phi)
            self.u_m = self.model.inputs(0.0)
        else:
            self.model.advance(t - float(self.t_last if self.t_last is not None else t),
                               self.u_m)
            self.u_m = self.model.inputs(t - self.t0)
        self.t_last = t
        x = tuple(float(v) for v in self.model.x)
        return ReferenceSignals((x[0], x[4]), (x[1], x[5]), self.u_m, x)
