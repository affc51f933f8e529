"""The TSMC law's arithmetic as flat-argument kernels (compiled by numba when present).

:func:`rotor_control.tsmc_design.tsmc_input` and the compiled closed loop
(:mod:`rotor_plant.trms_fast`) both call these, so they compute the same
numbers. The 2x2 solve of ``v = (CA^2B)^-1 (v_ft - CA^3 z)`` is written out
(Cramer's rule): exact to rounding for a well-conditioned 2x2, and the same
in compiled and plain code.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotor_plant.jit import njit

Array = NDArray[np.float64]


@njit
def signed_power_k(x: float, a: float) -> float:
    """``sign(x) |x|^a``."""
    if x == 0.0:
        return 0.0
    return math.copysign(abs(x) ** a, x)


@njit
def finite_time_k(x1: float, x2: float, x3: float, l2: float, l3: float) -> float:
    """One channel of law (8); see ``tsmc_design.finite_time_input``."""
    inner = signed_power_k(x1 ** 5 + signed_power_k(x2, 45.0 / 7.0), 1.0 / 9.0)
    return -l3 * signed_power_k(l2 * inner + x3, 3.0 / 5.0)


@njit
def tsmc_torque_k(T: Array, CA3: Array, CA2B: Array, l21: float, l22: float, l31: float,
                  l32: float, z: Array, xi: Array) -> tuple[float, float]:
    """Torque deviation ``v`` for state deviation ``z`` (6,); ``xi`` (6,) is filled in."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += T[i, j] * z[j]
        xi[i] = acc
    r0 = finite_time_k(xi[0], xi[1], xi[2], l21, l31)
    r1 = finite_time_k(xi[3], xi[4], xi[5], l22, l32)
    for j in range(6):
        r0 -= CA3[0, j] * z[j]
        r1 -= CA3[1, j] * z[j]
    a, b, c, d = CA2B[0, 0], CA2B[0, 1], CA2B[1, 0], CA2B[1, 1]
    det = a * d - b * c
    return (r0 * d - b * r1) / det, (a * r1 - c * r0) / det
