"""The model-following law of Section 3.2, derived from model (1).

Outputs ``y = (eps, phi)``; errors ``e1 = eps_M - eps``, ``e2 = phi_M - phi``.

Derivation (it replaces the printed (9)-(13), which carry garbled terms,
see docs/models.md, 'Departures from the helicopter paper'). Write
``a_eps = p1 cos eps + p2 sin eps + p3 eps' + p11`` and
``W = p4 cos(theta) u1``. Then ``eps'' = a_eps + W`` and

* step 1: impose ``e1'' = -s12 e1' - s11 e1``. This fixes ``eps''`` and
  therefore ``W = eps'' - a_eps`` and ``u1 = W / (p4 cos theta)``. Along the
  closed loop every higher derivative of ``e1`` is the imposed one, so
  ``eps^(k) = eps_M^(k) - e1^(k)`` are known functions of the state, and so
  are ``W'`` and ``W''``.
* step 2: ``phi'' = p9 phi' + p13 + p14 tan(theta) W`` (``p14 = p10 / p4``)
  has no input left. Differentiating twice,
  ``phi^(3) = p9 phi'' + p14 (sec^2 theta theta' W + tan theta W')`` and
  ``phi^(4) = p9 phi^(3) + p14 (2 sec^2 theta tan theta theta'^2 W
  + sec^2 theta theta'' W + 2 sec^2 theta theta' W' + tan theta W'')``,
  where ``theta'' = a_theta + p8 u2`` brings in ``u2``, with coefficient
  ``p14 p8 sec^2(theta) W = p8 p10 u1 / cos theta``.
* impose ``e2'''' = -s24 e2''' - s23 e2'' - s22 e2' - s21 e2`` and solve for ``u2``.

Relative degrees 2 and 4 add up to the plant order 6: no zero dynamics. The law
is singular where ``cos theta = 0`` and where ``u1 = 0`` (docs/models.md); both are
guarded here, and the guard is reported. ``W''`` contains ``eps_M^(4)``, which
contains ``u_M1``; the ``u_M2`` of ``phi_M^(4)`` enters the same way: these are
the ``S(x) u_M`` terms of (13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rotor_base.jit import njit

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LawGains:
    """Characteristic-polynomial coefficients of the error equations (14), (15).

    ``e1'' + s12 e1' + s11 e1 = 0`` and
    ``e2'''' + s24 e2''' + s23 e2'' + s22 e2' + s21 e2 = 0``.
    """

    s11: float
    s12: float
    s21: float
    s22: float
    s23: float
    s24: float


@dataclass(frozen=True)
class LawOutput:
    """The law's inputs ``u1, u2`` [V] and what it saw.

    ``cos_guard``: ``|cos theta|`` was below the guard and was replaced;
    ``thrust_guard``: ``u1`` was below the guard and ``u1_min`` stood in for it
    in the pitch channel. ``e``: ``(e1, e1', e2, e2', e2'', e2''')``.
    """

    u1: float
    u2: float
    e: tuple[float, float, float, float, float, float]
    cos_guard: bool
    thrust_guard: bool


def mfc_law(p: tuple[float, ...], k: LawGains, xp: tuple[float, ...],
            xm: tuple[float, ...], um: tuple[float, float], rows: tuple[tuple[float, ...],
                                                                           tuple[float, ...]],
            cos_min: float, u1_min: float) -> LawOutput:
    """Evaluate the model-following law at one state.

    Parameters
    ----------
    p : tuple of float, length 13
        Model parameters ``p1..p13`` (``p11..p13``: constant extra accelerations).
    k : LawGains
    xp : tuple of float, length 6
        Plant state ``(eps, eps', theta, theta', phi, phi')`` [rad, rad/s].
    xm : tuple of float, length 8
        Reference state ``(eps_M .. eps_M''', phi_M .. phi_M''')``.
    um : tuple of float, length 2
        Reference inputs ``(u_M1, u_M2)``.
    rows : pair of 4-tuples
        Last rows of ``K1`` and ``K2``.
    cos_min : float
        Smallest ``|cos theta|`` used (> 0).
    u1_min : float
        Smallest collective input [V] divided by in the pitch channel (> 0).
    """
    eps, deps, th, dth, phi, dphi = (float(v) for v in xp)
    r = mfc_law_k(np.asarray(p, dtype=np.float64), k.s11, k.s12, k.s21, k.s22, k.s23, k.s24,
                  eps, deps, th, dth, phi, dphi, np.asarray(xm, dtype=np.float64), um[0],
                  um[1], np.array([*rows[0], *rows[1]], dtype=np.float64), cos_min, u1_min)
    return LawOutput(r[0], r[1], (r[2], r[3], r[4], r[5], r[6], r[7]), bool(r[8]), bool(r[9]))


@njit
def mfc_law_k(p: Array, s11: float, s12: float, s21: float, s22: float, s23: float,
              s24: float, eps: float, deps: float, th: float, dth: float, phi: float,
              dphi: float, xm: Array, um0: float, um1: float, rows: Array, cos_min: float,
              u1_min: float) -> tuple[float, float, float, float, float, float, float, float,
                                      float, float]:
    """The law's arithmetic, flat arguments (compiled by numba when present).

    Returns u1, u2, the six errors of :class:`LawOutput` and the two guards
    (0.0 or 1.0).
    """
    p1, p2, p3, p4, p5, p6, p7, p8, p9, p10 = (p[0], p[1], p[2], p[3], p[4], p[5], p[6],
                                               p[7], p[8], p[9])
    p11, p12, p13 = p[10], p[11], p[12]
    # Reference derivatives: x_M4 is the third derivative of eps_M; the fourth
    # comes from the chain.
    m4_e = 0.0
    m4_p = 0.0
    for i in range(4):
        m4_e += rows[i] * xm[i]
        m4_p += rows[4 + i] * xm[4 + i]
    m4_e += um0
    m4_p += um1
    # Elevation: imposed error derivatives.
    e1, e1d = xm[0] - eps, xm[1] - deps
    e1dd = -s12 * e1d - s11 * e1
    e1d3 = -s12 * e1dd - s11 * e1d
    e1d4 = -s12 * e1d3 - s11 * e1dd
    eps2, eps3, eps4 = xm[2] - e1dd, xm[3] - e1d3, m4_e - e1d4
    c_e, s_e = math.cos(eps), math.sin(eps)
    w = eps2 - (p1 * c_e + p2 * s_e + p3 * deps + p11)
    w1 = eps3 - (-p1 * s_e * deps + p2 * c_e * deps + p3 * eps2)
    w2 = eps4 - (-p1 * c_e * deps ** 2 - p1 * s_e * eps2 - p2 * s_e * deps ** 2
                 + p2 * c_e * eps2 + p3 * eps3)
    c_t = math.cos(th)
    cos_guard = abs(c_t) < cos_min
    if cos_guard:
        c_t = math.copysign(cos_min, c_t)
    t_t = math.sin(th) / c_t
    sec2 = 1.0 / (c_t * c_t)
    u1 = w / (p4 * c_t)
    # Travel: derivatives of phi along the closed loop (no input up to the third).
    p14 = p10 / p4
    phi2 = p9 * dphi + p13 + p14 * t_t * w
    phi3 = p9 * phi2 + p14 * (sec2 * dth * w + t_t * w1)
    e2, e2d, e2dd, e2d3 = xm[4] - phi, xm[5] - dphi, xm[6] - phi2, xm[7] - phi3
    v2 = -s24 * e2d3 - s23 * e2dd - s22 * e2d - s21 * e2
    phi4 = m4_p - v2
    # Pitch channel: divide by the thrust term, guarded where u1 -> 0.
    thrust_guard = u1 < u1_min
    w_eff = p4 * c_t * max(u1, u1_min)
    rest = (phi4 - p9 * phi3) / p14 - 2 * sec2 * t_t * dth ** 2 * w - 2 * sec2 * dth * w1 \
        - t_t * w2
    th2 = rest / (sec2 * w_eff)
    u2 = (th2 - (p5 * c_t + p6 * math.sin(th) + p7 * dth + p12)) / p8
    return (u1, u2, e1, e1d, e2, e2d, e2dd, e2d3, 1.0 if cos_guard else 0.0,
            1.0 if thrust_guard else 0.0)


def gains_from_poles(elevation: tuple[float, ...], travel: tuple[float, ...]) -> LawGains:
    """Error-equation coefficients with the given (real) characteristic roots."""
    a = np.real(np.poly(elevation))
    b = np.real(np.poly(travel))
    return LawGains(s11=float(a[2]), s12=float(a[1]), s21=float(b[4]), s22=float(b[3]),
                    s23=float(b[2]), s24=float(b[1]))
