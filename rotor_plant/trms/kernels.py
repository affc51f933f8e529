"""The TRMS rig's arithmetic as flat-argument kernels (compiled by numba when present).

One implementation serves both paths: :class:`rotor_plant.trms.rig.TrmsRig`
(the plant node, ``rotor_sim``'s reference path) calls these kernels step by
step, and the compiled closed loop (:mod:`rotor_compose.simulation.trms_compiled`) calls them
in one compiled loop. Arguments are floats and float64 arrays only:

``k`` (:func:`pack_model`), the model's coefficients; ``mot``, shape (8,):
both motors as :func:`rotor_plant.trms.dc_motor.pack_motor` packs them (main,
then tail); ``pulses_p``/``pulses_y``, flat triplets ``(start, duration,
torque)``; ``lim``, shape (4,): the stops ``(pitch_min, pitch_max, yaw_min,
yaw_max)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rotor_base.jit import njit
from rotor_plant.integrate import rk4_combine, rk4_stage, stop_k, substeps
from rotor_plant.sensing import pulse_torque
from rotor_plant.trms.dc_motor import motor_torque_k

Array = NDArray[np.float64]

# Indices into the packed model coefficients.
K_LMKFV, K_KTR, K_FRV, K_LTKFH, K_KTM, K_FRH, K_BMR, K_BTR = range(8)
K_A1, K_A2, K_A3, K_A4, K_A5, K_A6, K_A7, K_B1, K_B2 = range(8, 17)


def pack_model(p: object, c: object) -> Array:
    """The model's coefficients, shape (17,), from the parameters and constants."""
    return np.array([p.l_m * p.k_fv, p.k_tr, p.f_rv, p.l_t * p.k_fh, p.k_tm,  # type: ignore[attr-defined]
                     p.f_rh, p.B_mr, p.B_tr, c.a1, c.a2, c.a3, c.a4, c.a5, c.a6,  # type: ignore[attr-defined]
                     c.a7, c.b1, c.b2], dtype=np.float64)  # type: ignore[attr-defined]


@njit
def accelerations_k(k: Array, av: float, dav: float, dah: float, wm: float, wr: float,
                    tau_m: float, tau_r: float, torque_pitch: float,
                    torque_yaw: float) -> tuple[float, float, float, float]:
    """``(alpha_v'', alpha_h'', omega_m', omega_r')`` of (1); see
    ``rotor_plant.trms.model.accelerations``."""
    s, co = math.sin(av), math.cos(av)
    fm, fr = wm * abs(wm), wr * abs(wr)
    a1, a2, a3, a4, a5, a6, a7 = k[K_A1], k[K_A2], k[K_A3], k[K_A4], k[K_A5], k[K_A6], k[K_A7]
    phi1 = s * (a4 * dah * dah * co + a7 * wm * dah + k[K_B2]) + k[K_B1] * co
    phi2 = dav * s * (-2 * a4 * dah * co - a2 * dav - a7 * wm) - a3 * dav * dav * co
    phi3 = -a7 * dah * dav * s
    r1 = k[K_LMKFV] * fm - k[K_KTR] * fr - k[K_FRV] * dav + torque_pitch - phi1
    r2 = (k[K_LTKFH] * fr - k[K_KTM] * fm) * co - k[K_FRH] * dah + torque_yaw - phi2
    r3 = tau_m - k[K_KTM] * fm - k[K_BMR] * wm - phi3
    r4 = tau_r - k[K_KTR] * fr - k[K_BTR] * wr
    # D has the sparsity of the printed inertia matrix: rows 3 and 4 give the
    # rotor accelerations in terms of the beam accelerations, which leaves a
    # 2x2 system in (alpha_v'', alpha_h''), solved in closed form.
    m12 = a2 * co - a3 * s
    k11 = a1 - a6
    k22 = a5 + (a4 - a7) * co * co
    q1 = r1 - r4
    q2 = r2 - co * r3
    det = k11 * k22 - m12 * m12
    ddav = (q1 * k22 - m12 * q2) / det
    ddah = (k11 * q2 - m12 * q1) / det
    return ddav, ddah, r3 / a7 - co * ddah, r4 / a6 - ddav


@njit
def derivative_k(k: Array, mot: Array, pulses_p: Array, pulses_y: Array, cable: float,
                 yaw0: float, t: float, x: Array, u_m: float, u_r: float, out: Array) -> None:
    """The rig's full vector field (motors, disturbances, cable) into ``out``, shape (6,)."""
    tau_m = motor_torque_k(mot[0], mot[1], mot[2], mot[3], u_m, x[4])
    tau_r = motor_torque_k(mot[4], mot[5], mot[6], mot[7], u_r, x[5])
    tp = pulse_torque(pulses_p, t)
    ty = pulse_torque(pulses_y, t) - cable * (x[1] - yaw0)
    a = accelerations_k(k, x[0], x[2], x[3], x[4], x[5], tau_m, tau_r, tp, ty)
    out[0] = x[2]
    out[1] = x[3]
    out[2] = a[0]
    out[3] = a[1]
    out[4] = a[2]
    out[5] = a[3]


@njit
def advance_k(k: Array, mot: Array, pulses_p: Array, pulses_y: Array, cable: float,
              yaw0: float, lim: Array, t: float, x: Array, u_m: float, u_r: float,
              dt: float, max_step: float) -> float:
    """Integrate ``x`` (in place) over ``dt`` with RK4 steps <= ``max_step``; return new t.

    Inelastic stops after each step (:func:`rotor_plant.integrate.stop_k`).
    """
    n, h = substeps(dt, max_step)
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    tmp = np.empty(6)
    for _ in range(n):
        derivative_k(k, mot, pulses_p, pulses_y, cable, yaw0, t, x, u_m, u_r, k1)
        rk4_stage(x, k1, h / 2, tmp)
        derivative_k(k, mot, pulses_p, pulses_y, cable, yaw0, t + h / 2, tmp, u_m, u_r, k2)
        rk4_stage(x, k2, h / 2, tmp)
        derivative_k(k, mot, pulses_p, pulses_y, cable, yaw0, t + h / 2, tmp, u_m, u_r, k3)
        rk4_stage(x, k3, h, tmp)
        derivative_k(k, mot, pulses_p, pulses_y, cable, yaw0, t + h, tmp, u_m, u_r, k4)
        rk4_combine(x, k1, k2, k3, k4, h)
        t = t + h
        stop_k(x, 0, 2, lim[0], lim[1])  # pitch
        stop_k(x, 1, 3, lim[2], lim[3])  # yaw
    return t
