"""Regressors of the helicopter model for identification, Sections 4 and 5.

Model (1), linear in the parameters, axis by axis::

    eps''   = [cos eps, sin eps, eps', u1 cos theta, 1] . (p1, p2, p3, p4, p11)
    theta'' = [cos theta, sin theta, theta', u2, 1]     . (p5, p6, p7, p8, p12)
    phi''   = [phi', u1 sin theta, 1]                   . (p9, p10, p13)

Differential form (18): the left sides and the rates come from filtered
differentiators of the encoder angles.

Integral form (24)-(30): apply the double window integral
``I2[f](t) = int_{t-L}^{t} int_{tau-L}^{tau} f(s) ds dtau`` (``L = n T``) to
both sides. With ``F`` a primitive of ``f`` and ``G`` a primitive of ``F``,
``I2[f](t) = G(t) - 2 G(t-L) + G(t-2L)``; for ``f = x''`` that is
``x(t) - 2 x(t-L) + x(t-2L)`` (25), and for ``f = x'`` it is the second
difference of the primitive of ``x``. So every column is a second difference
over 2L of a running integral, and no velocity or acceleration is needed.

The running integrals use *every* sample (trapezoid rule at Ts), not only the
update instants kT: sampling the inputs at kT alone injects the encoder noise
(docs/models.md, 'Departures from the helicopter paper'). The printed
windows mix ``n`` and ``n - 1``; here both windows are exactly ``L = n T``
long, so identity (25) holds exactly for exact data and the constant column
of Section 5.2 is ``L^2`` (printed ``T^2 (n-1)^2``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rotor_ident.ident_kernels import (
    AXIS_SIZES,
    differential_rows_k,
    integral_rows_k,
)
from rotor_ident.rls_kernels import STATE_SIZE, second_difference_k, windows_add_k

Array = NDArray[np.float64]

# Columns of the running double integrals, in this order.
_D_NAMES = ("cos_eps", "sin_eps", "cos_theta", "sin_theta", "u1_cos_theta", "u1_sin_theta",
            "u2", "one")


class IntegralWindows:
    """Running integrals of the model's signals, kept for the last 2N samples.

    Parameters
    ----------
    n_samples : int
        Samples per window, ``N = L / Ts`` (> 0).
    """

    def __init__(self, n_samples: int) -> None:
        self.n = n_samples
        self.reset()

    def reset(self) -> None:
        """Forget every sample (the windows fill again from the next one)."""
        self._ring = np.zeros((2 * self.n + 1, 3 + 3 + len(_D_NAMES)))
        self._count = 0
        self._state = np.zeros(STATE_SIZE)

    @property
    def count(self) -> int:
        """Samples added since the last reset."""
        return self._count

    @property
    def full(self) -> bool:
        """Two whole windows of samples are in: the regressors exist."""
        return self._count >= 2 * self.n + 1

    def add(self, dt: float, angles: tuple[float, float, float],
            u_held: tuple[float, float]) -> None:
        """Add a sample taken ``dt`` s after the previous one.

        ``u_held = (u1, u2)`` is the input held over that interval (the
        command that answered the previous sample).
        """
        windows_add_k(self._ring, self._count, self._state, self._count > 0, dt,
                      float(angles[0]), float(angles[1]), float(angles[2]),
                      float(u_held[0]), float(u_held[1]))
        self._count += 1

    def second_difference(self) -> Array:
        """``R(k) - 2 R(k - N) + R(k - 2N)`` of every running column, shape (14,)."""
        out = np.empty(self._ring.shape[1])
        second_difference_k(self._ring, self._count, self.n, out)
        return out

    def regressors(self, with_constant: bool) -> list[tuple[Array, float]]:
        """``(v_i, w_i)`` of the three axes (30)/(34) at the latest sample."""
        v, w = np.zeros((3, 5)), np.zeros(3)
        integral_rows_k(self.second_difference(), with_constant, v, w)
        return axis_rows(v, w, with_constant)


def axis_rows(v: Array, w: Array, with_constant: bool) -> list[tuple[Array, float]]:
    """The kernels' rows ``v`` (3, 5), ``w`` (3,) as ``(v_i, w_i)`` per axis, ``v_i`` of its
    own length."""
    extra = 1 if with_constant else 0
    return [(v[i, :m + extra].copy(), float(w[i])) for i, m in enumerate(AXIS_SIZES)]


def differential_regressors(angles: tuple[float, float, float],
                            rates: tuple[float, float, float],
                            accel: tuple[float, float, float], u_held: tuple[float, float],
                            with_constant: bool) -> list[tuple[Array, float]]:
    """``(v_i, w_i)`` of the differential form (18) from differentiated signals."""
    v, w = np.zeros((3, 5)), np.zeros(3)
    differential_rows_k(float(angles[0]), float(angles[1]), np.asarray(rates, dtype=float),
                        np.asarray(accel, dtype=float), float(u_held[0]), float(u_held[1]),
                        with_constant, v, w)
    return axis_rows(v, w, with_constant)
