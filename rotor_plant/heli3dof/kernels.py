"""The helicopter rig's arithmetic as flat-argument kernels (compiled by numba when present).

:class:`rotor_plant.heli3dof.rig.HeliRig` and the compiled closed loop
(:mod:`rotor_compose.simulation.heli_compiled`) both call these. ``p``: shape (13,), p1..p13;
``pe``, ``pp``, ``pt``: torque pulses ``(start, duration, torque)`` on
elevation, pitch, travel; ``inertia``: ``(J_eps, J_theta, J_phi)``; ``lim``:
``(elevation_min, elevation_max, pitch_min, pitch_max)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotor_base.jit import njit
from rotor_plant.integrate import rk4_combine, rk4_stage, stop_k, substeps
from rotor_plant.sensing import pulse_torque

Array = NDArray[np.float64]


@njit
def accelerations_k(p: Array, eps: float, deps: float, th: float, dth: float, dphi: float,
                    u1: float, u2: float, d1: float, d2: float,
                    d3: float) -> tuple[float, float, float]:
    """(1) with extra accelerations ``d1..d3`` added to ``p11..p13``."""
    c_th, s_th = math.cos(th), math.sin(th)
    return (p[0] * math.cos(eps) + p[1] * math.sin(eps) + p[2] * deps + p[3] * c_th * u1
            + (p[10] + d1),
            p[4] * c_th + p[5] * s_th + p[6] * dth + p[7] * u2 + (p[11] + d2),
            p[8] * dphi + p[9] * s_th * u1 + (p[12] + d3))


@njit
def derivative_k(p: Array, pe: Array, pp: Array, pt: Array, inertia: Array, t: float,
                 x: Array, vf: float, vb: float, out: Array) -> None:
    """The rig's vector field at the held voltages and time ``t`` into ``out`` (6,)."""
    a = accelerations_k(p, x[0], x[1], x[2], x[3], x[5], vf + vb, vf - vb,
                        pulse_torque(pe, t) / inertia[0], pulse_torque(pp, t) / inertia[1],
                        pulse_torque(pt, t) / inertia[2])
    out[0], out[1], out[2], out[3], out[4], out[5] = x[1], a[0], x[3], a[1], x[5], a[2]


@njit
def advance_k(p: Array, pe: Array, pp: Array, pt: Array, inertia: Array, lim: Array,
              t: float, x: Array, vf: float, vb: float, dt: float, max_step: float) -> float:
    """RK4 over ``dt`` in steps <= ``max_step``, inelastic stops; ``x`` in place, new t."""
    n, h = substeps(dt, max_step)
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    tmp = np.empty(6)
    for _ in range(n):
        derivative_k(p, pe, pp, pt, inertia, t, x, vf, vb, k1)
        rk4_stage(x, k1, h / 2, tmp)
        derivative_k(p, pe, pp, pt, inertia, t + h / 2, tmp, vf, vb, k2)
        rk4_stage(x, k2, h / 2, tmp)
        derivative_k(p, pe, pp, pt, inertia, t + h / 2, tmp, vf, vb, k3)
        rk4_stage(x, k3, h, tmp)
        derivative_k(p, pe, pp, pt, inertia, t + h, tmp, vf, vb, k4)
        rk4_combine(x, k1, k2, k3, k4, h)
        t = t + h
        stop_k(x, 0, 1, lim[0], lim[1])  # elevation
        stop_k(x, 2, 3, lim[2], lim[3])  # pitch
    return t
