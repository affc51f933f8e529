"""The TRMS + TSMC closed loop compiled into one loop (numba), for speed.

Same arithmetic as the reference path (``rotor_compose.simulation.trms_loop.run_closed_loop``
with ``engine="reference"``): the plant's RK4 and stops, the law and the
motor model are the very kernels the rig and the controller call
(:mod:`rotor_plant.trms.kernels`, :mod:`rotor_control.tsmc.kernels`); the
sensor noise is the same generator's draws, taken in one block; the order of
operations is the lock-step handshake's. A test holds the two paths to
bit-identical trajectories. It covers fault-free runs whose watchdog cannot
trip (commands every sample), with the filtered differentiator as the rate
estimator (with or without the tachometer low-pass) and with or without the
command shaping (low-pass, rate limit); anything else (faults,
``levant``, ``kalman``) takes the reference path.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_base.differentiator import differentiate_k
from rotor_base.estimators import LowPass, lowpass_k
from rotor_base.jit import njit
from rotor_base.stamps import time_seconds_k
from rotor_control.tsmc.controller import TsmcController
from rotor_control.tsmc.kernels import inversion_voltage_k, shape_command_k, tsmc_torque_k
from rotor_plant.sensing import quantise
from rotor_plant.trms.kernels import advance_k
from rotor_plant.trms.rig import TrmsRig

Array = NDArray[np.float64]


def estimator_covered(setup: Any) -> bool:
    """Whether this loop has kernels for the run's state estimator (beside
    :func:`rotor_compose.simulation.engine.compiled_covers`); the others take the reference
    path."""
    return setup.tsmc.estimator.kind in ("differentiator",)


@njit
def _loop(k: Array, mot: Array, pp: Array, py: Array, cable: float, yaw0: float, lim: Array,
          x: Array, vlim: Array, ts: float, max_step: float, stop_after: float,
          zero: Array, qenc: Array, tacho_gain: Array, noise: Array,
          T: Array, CA3: Array, CA2B: Array, gains: Array, x_star: Array, tau_star: Array,
          offsets: Array, alpha: Array, inv: Array, ilim: Array, tach_tau: float,
          shaping: Array) -> Array:
    n_max = noise.shape[0]
    rows = np.empty((n_max, 10))
    z = np.empty(6)
    xi = np.empty(6)
    y = np.zeros(2)
    u_prev = np.zeros(2)
    ang = np.empty(2)
    t_rig = 0.0
    t_last = 0.0
    volt = np.zeros(2)
    wf = np.zeros(2)        # the tachometer low-pass (LowPass), when tach_tau > 0
    sh0 = sh1 = 0.0         # the shaped commands of the last sample (command shaping)
    w_in = np.zeros(2)
    n = 0
    while n < n_max:
        # Sample n (rig time n Ts): the sensors.
        pitch = quantise(x[0] - zero[0], qenc[0])
        yaw = quantise(x[1] - zero[1], qenc[1])
        wm = tacho_gain[0] * x[4] + noise[n, 0]
        wr = tacho_gain[1] * x[5] + noise[n, 1]
        t = time_seconds_k(n * ts)
        # The controller (TsmcController.step).
        a0, a1 = pitch + offsets[0], yaw + offsets[1]
        ang[0], ang[1] = a0, a1
        # Each axis its own bandwidth (TsmcEstimator's AxisDifferentiators).
        differentiate_k(y[0:1], u_prev[0:1], ang[0:1], alpha[0], t - t_last, n > 0)
        differentiate_k(y[1:2], u_prev[1:2], ang[1:2], alpha[1], t - t_last, n > 0)
        wc0, wc1 = wm, wr
        dt = t - t_last
        if tach_tau > 0:
            w_in[0], w_in[1] = wm, wr
            if n == 0:
                wf[0], wf[1] = wm, wr
            else:
                lowpass_k(wf, w_in, t - t_last, tach_tau)
            wc0, wc1 = wf[0], wf[1]
        t_last = t
        z[0], z[1], z[2], z[3] = a0 - x_star[0], a1 - x_star[1], y[0] - x_star[2], \
            y[1] - x_star[3]
        z[4], z[5] = wc0 - x_star[4], wc1 - x_star[5]
        v0, v1 = tsmc_torque_k(T, CA3, CA2B, gains[0], gains[1], gains[2], gains[3], gains[4],
                                z, xi)
        tau0, tau1 = tau_star[0] + v0, tau_star[1] + v1
        raw0 = inversion_voltage_k(inv[0], inv[1], inv[2], inv[3], tau0, wc0)
        raw1 = inversion_voltage_k(inv[4], inv[5], inv[6], inv[7], tau1, wc1)
        c0 = min(max(raw0, -ilim[0]), ilim[0])
        c1 = min(max(raw1, -ilim[1]), ilim[1])
        if shaping[0] > 0 or shaping[1] > 0:
            # The command shaping (TsmcController.step): from the last shaped voltages.
            if n == 0:
                sh0, sh1 = raw0, raw1
            c0 = shape_command_k(sh0, raw0, dt, shaping[0], shaping[1], ilim[0])
            c1 = shape_command_k(sh1, raw1, dt, shaping[0], shaping[1], ilim[1])
            sh0, sh1 = c0, c1
        rows[n, 0], rows[n, 1], rows[n, 2], rows[n, 3], rows[n, 4] = t, pitch, yaw, wm, wr
        rows[n, 5], rows[n, 6], rows[n, 7], rows[n, 8] = c0, c1, xi[0], xi[3]
        rows[n, 9] = 1.0 if (abs(raw0) > ilim[0] or abs(raw1) > ilim[1]) else 0.0
        n += 1
        # The plant takes the command (clamped to its motors' range) ...
        volt[0] = min(max(c0, -vlim[0]), vlim[0])
        volt[1] = min(max(c1, -vlim[1]), vlim[1])
        # ... and integrates to the next sample instant.
        t_rig = advance_k(k, mot, pp, py, cable, yaw0, lim, t_rig, x, volt[0], volt[1],
                          n * ts - t_rig, max_step)
        if stop_after > 0 and t_rig >= stop_after - 1e-12:
            break
    return rows[:n]


def run_closed_loop_fast(setup: Any) -> Array:
    """The run of ``setup`` (a ``TrmsRunSetup``) in the compiled loop; rows of COLUMNS."""
    n = setup.node
    rig = TrmsRig(setup.rig, np.random.default_rng(n.seed))
    ctrl = TsmcController(setup.tsmc)
    ts, duration = 1.0 / n.sensor_rate, setup.scenario.duration
    n_max = math.floor(duration / ts + 1e-9) + 1
    tp = setup.rig.tachometers
    # The reference path draws 2 normals per sample from the rig's generator.
    noise = (rig.rng.normal(0.0, tp.noise_std, (n_max, 2)) if tp.noise_std > 0
             else np.zeros((n_max, 2)))
    p = setup.tsmc
    d = ctrl.design
    lm, lt = setup.rig.motor_main.voltage_limit, setup.rig.motor_tail.voltage_limit
    inv = np.array([p.motor_main.resistance, p.motor_main.k_t, p.motor_main.k_e,
                    p.motor_main.amplifier_gain, p.motor_tail.resistance, p.motor_tail.k_t,
                    p.motor_tail.k_e, p.motor_tail.amplifier_gain])
    return np.asarray(_loop(*rig.kernel_args, rig.limits, rig.x.copy(), np.array([lm, lt]), ts,
                            1.0 / n.plant_rate, duration, np.array(rig.encoder_zero),
                            np.array(rig._q), np.array([tp.main_gain, tp.tail_gain]),  # noqa: SLF001
                            noise, d.T, d.CA3, d.CA2B,
                            np.array([p.gains.l21, p.gains.l22, p.gains.l31, p.gains.l32,
                                      p.gains.boundary_layer]),
                            ctrl.x_star, ctrl.tau_star,
                            np.array([p.pitch_offset, p.yaw_offset]),
                            np.array([p.differentiator_alpha,
                                      p.estimator.yaw_alpha or p.differentiator_alpha]),
                            inv, np.array([p.motor_main.voltage_limit,
                                           p.motor_tail.voltage_limit]),
                            LowPass(p.estimator.tacho_cutoff, 2).tau,
                            np.array([p.command.tau, p.command.rate_limit])))
