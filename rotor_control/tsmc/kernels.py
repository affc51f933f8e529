"""The TSMC law's arithmetic as flat-argument kernels (compiled by numba when present).

:func:`rotor_control.tsmc.design.tsmc_input` and the compiled closed loop
(:mod:`rotor_compose.simulation.trms_compiled`) both call these, so they compute the same
numbers. The 2x2 solve of ``v = (CA^2B)^-1 (v_ft - CA^3 z)`` is written out
(Cramer's rule): exact to rounding for a well-conditioned 2x2, and the same
in compiled and plain code.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotor_base.jit import njit
from rotor_base.powers import signed_power_k

Array = NDArray[np.float64]


@njit
def layered_power_k(x: float, a: float, delta: float) -> float:
    """``sign(x) |x|^a`` for ``|x| >= delta``, the chord ``delta^(a-1) x`` inside (a < 1).

    Continuous, odd, and of finite slope ``delta^(a-1)``: the boundary layer of
    :func:`rotor_control.tsmc.design.finite_time_input`. ``delta = 0``: the plain power.
    """
    if abs(x) >= delta:
        return signed_power_k(x, a)
    return delta ** (a - 1.0) * x


@njit
def finite_time_k(x1: float, x2: float, x3: float, l2: float, l3: float,
                  rho: float) -> float:
    """One channel of law (8), boundary layer ``rho``; see ``design.finite_time_input``."""
    inner = layered_power_k(x1 ** 5 + signed_power_k(x2, 45.0 / 7.0), 1.0 / 9.0, rho ** 5)
    return -l3 * layered_power_k(l2 * inner + x3, 3.0 / 5.0, rho ** (5.0 / 9.0))


@njit
def tsmc_torque_k(T: Array, CA3: Array, CA2B: Array, l21: float, l22: float, l31: float,
                  l32: float, rho: float, z: Array, xi: Array) -> tuple[float, float]:
    """Torque deviation ``v`` for state deviation ``z`` (6,); ``xi`` (6,) is filled in."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += T[i, j] * z[j]
        xi[i] = acc
    r0 = finite_time_k(xi[0], xi[1], xi[2], l21, l31, rho)
    r1 = finite_time_k(xi[3], xi[4], xi[5], l22, l32, rho)
    for j in range(6):
        r0 -= CA3[0, j] * z[j]
        r1 -= CA3[1, j] * z[j]
    a, b, c, d = CA2B[0, 0], CA2B[0, 1], CA2B[1, 0], CA2B[1, 1]
    det = a * d - b * c
    return (r0 * d - b * r1) / det, (a * r1 - c * r0) / det


@njit
def inversion_voltage_k(resistance: float, k_t: float, k_e: float, gain: float, tau: float,
                        omega: float) -> float:
    """Control voltage [V] for torque ``tau`` [N m] at rotor speed ``omega`` [rad/s].

    The controller's DC-motor inversion ``(R tau / k_t + k_e omega) / K_a``, unclamped:
    :meth:`rotor_control.tsmc.controller.InversionMotor.voltage` and the compiled loop
    both call it, so they give the same voltage to the last bit.
    """
    return (resistance * tau / k_t + k_e * omega) / gain


@njit
def shape_command_k(prev: float, raw: float, dt: float, tau: float, rate: float,
                    limit: float) -> float:
    """The law's voltage ``raw`` [V] after the command shaping, clamped to +-``limit``.

    ``prev`` is the shaped voltage of the previous sample [V], ``dt`` the time
    since it [s]; ``tau`` > 0: a first-order low-pass of time constant ``tau``
    [s] (exact for ``raw`` held over ``dt``); ``rate`` > 0: then at most
    ``rate dt`` from ``prev`` [V/s]. ``tau = rate = 0``: ``raw`` clamped, as
    without shaping. :class:`rotor_control.tsmc.controller.TsmcController` and
    the compiled loop both call it.
    """
    out = raw
    if tau > 0.0:
        a = math.exp(-dt / tau)
        out = a * prev + (1.0 - a) * raw
    if rate > 0.0:
        step = rate * dt
        out = min(max(out, prev - step), prev + step)
    return min(max(out, -limit), limit)
