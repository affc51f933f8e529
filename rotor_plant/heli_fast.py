"""The helicopter + model-following controller + identifier loop, compiled (numba).

The same kernels as the reference path (``heli_closed_loop.run_closed_loop``
with ``engine="reference"``): the rig's RK4 (:mod:`rotor_plant.heli_kernels`),
the law (``mfc_law_k``), the reference model's step (``ref_advance_k``), the
running integrals and the RLS update (:mod:`rotor_ident.rls_kernels`), in the
order of the lock-step handshake. A test holds the two paths to bit-identical
trajectories. It covers runs without injected faults whose watchdog cannot
trip; the others take the reference path.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_control.mfc_controller import MfcController
from rotor_control.mfc_law import mfc_law_k
from rotor_control.reference_model import ref_advance_k
from rotor_ident.identifier import FORMS, HeliIdentifier
from rotor_ident.rls_kernels import STATE_SIZE, rls_update_k, second_difference_k, windows_add_k
from rotor_plant.heli_kernels import advance_k
from rotor_plant.heli_rig import HeliRig
from rotor_plant.jit import JIT, njit
from rotor_plant.plant_core import stamp_ns, stamp_seconds
from rotor_plant.trms_fast import _stamp_seconds
from rotor_plant.trms_kernels import quantise

Array = NDArray[np.float64]


def supported(setup: Any) -> bool:
    """Whether the compiled loop reproduces this run (no faults, watchdog quiet)."""
    n = setup.node
    return (JIT and not setup.rig.faults.windows()
            and n.command_timeout >= 1.0 / n.sensor_rate)


@njit
def _square(t: float, w: Array) -> float:
    # SquareWave.value: w = (initial, start, half_period, first, second).
    if t < w[1]:
        return w[0]
    return w[3] if math.floor((t - w[1]) / w[2]) % 2 == 0 else w[4]


@njit
def _loop(pk: Array, pe: Array, pp: Array, pt: Array, inertia: Array, lim: Array, x: Array,
          vmin_plant: float, vmax_plant: float, ts: float, max_step: float, stop_after: float,
          qenc: Array, n_max: int,
          p_ctrl: Array, gains: Array, ad: Array, bd: Array, rows_k: Array, wave_e: Array,
          wave_t: Array, measured_start: bool, alpha: float, cos_min: float, u1_min: float,
          vmin: float, vmax: float,
          form: int, every: int, n_win: int, alpha_id: float, valid_min: float,
          lam_base: float, lam_span: float, lam_rate: float, max_trace: float,
          thetas: Array, covs: Array, lows: Array, highs: Array, sizes: NDArray[np.int64],
          init_p: Array) -> Array:
    rows = np.empty((n_max, 27))
    xm = np.zeros(8)
    y = np.zeros(3)
    u_prev = np.zeros(3)
    ring = np.zeros((2 * n_win + 1, 14))
    wstate = np.zeros(STATE_SIZE)
    d2 = np.empty(14)
    vel = np.zeros(3)
    vel_prev = np.zeros(3)
    acc = np.zeros(3)
    acc_prev = np.zeros(3)
    v = np.empty(5)
    p = p_ctrl.copy()
    t_rig = 0.0
    t0 = 0.0
    t_last = 0.0
    um0, um1 = 0.0, 0.0
    u_held1, u_held2 = 0.0, 0.0
    err0, err1 = 0.0, 0.0
    count = 0                  # identifier: samples in the windows
    k_id = 0
    fresh = 0
    invalid_age = 1 << 60
    n = 0
    while n < n_max:
        eps = quantise(x[0], qenc[0])
        th = quantise(x[2], qenc[1])
        phi = quantise(x[4], qenc[2])
        t = _stamp_seconds(n * ts)
        # --- identifier (HeliIdentifier.observe), before the controller -------------
        updated = False
        if form >= 0:
            dt_id = 0.0 if n == 0 else t - t_last
            fresh += 1
            invalid_age = 0 if eps <= valid_min else invalid_age + 1
            ready = False
            if form == 0:          # differential: two filtered differentiators
                a3 = (eps, th, phi)
                if n > 0 and dt_id > 0:
                    for i in range(3):
                        vel[i] = (vel[i] + alpha_id * (a3[i] - vel_prev[i])) / \
                            (alpha_id * dt_id + 1.0)
                    for i in range(3):
                        acc[i] = (acc[i] + alpha_id * (vel[i] - acc_prev[i])) / \
                            (alpha_id * dt_id + 1.0)
                for i in range(3):
                    vel_prev[i] = a3[i]
                    acc_prev[i] = vel[i]
                ready = fresh > 10 and invalid_age > 10
            else:
                windows_add_k(ring, count, wstate, count > 0, dt_id, eps, th, phi, u_held1,
                              u_held2)
                count += 1
                ready = count >= 2 * n_win + 1 and invalid_age > 2 * n_win
            k_id += 1
            if k_id % every == 0 and ready:
                lam = lam_base + lam_span * math.exp(-lam_rate * math.hypot(err0, err1))
                if form > 0:
                    second_difference_k(ring, count, n_win, d2)
                for axis in range(3):
                    m = sizes[axis]
                    if form == 0:
                        if axis == 0:
                            v[0], v[1], v[2], v[3] = math.cos(eps), math.sin(eps), vel[0], \
                                u_held1 * math.cos(th)
                            w = acc[0]
                        elif axis == 1:
                            v[0], v[1], v[2], v[3] = math.cos(th), math.sin(th), vel[1], u_held2
                            w = acc[1]
                        else:
                            v[0], v[1] = vel[2], u_held1 * math.sin(th)
                            w = acc[2]
                    else:
                        if axis == 0:
                            v[0], v[1], v[2], v[3] = d2[6], d2[7], d2[3], d2[10]
                            w = d2[0]
                        elif axis == 1:
                            v[0], v[1], v[2], v[3] = d2[8], d2[9], d2[4], d2[12]
                            w = d2[1]
                        else:
                            v[0], v[1] = d2[5], d2[11]
                            w = d2[2]
                        if form == 2:
                            v[m - 1] = d2[13]
                    rls_update_k(thetas[axis, :m], covs[axis, :m, :m], v[:m], w, lam,
                                 lows[axis, :m], highs[axis, :m], max_trace)
                updated = True
        # --- controller (MfcController.step) -------------------------------------------
        if n == 0:
            t0 = t
            if measured_start:
                xm[0] = eps
                xm[4] = phi
            um0, um1 = _square(0.0, wave_e), _square(0.0, wave_t)
        else:
            ref_advance_k(ad, bd, xm, um0, um1)
            um0, um1 = _square(t - t0, wave_e), _square(t - t0, wave_t)
            dt = t - t_last
            a3 = (eps, th, phi)
            for i in range(3):
                y[i] = (y[i] + alpha * (a3[i] - u_prev[i])) / (alpha * dt + 1.0)
        u_prev[0], u_prev[1], u_prev[2] = eps, th, phi
        t_last = t
        law = mfc_law_k(p, gains[0], gains[1], gains[2], gains[3], gains[4], gains[5],
                        eps, y[0], th, y[1], phi, y[2], xm, um0, um1, rows_k, cos_min, u1_min)
        raw0 = (law[0] + law[1]) / 2
        raw1 = (law[0] - law[1]) / 2
        if math.isfinite(raw0) and math.isfinite(raw1):
            c0 = min(max(raw0, vmin), vmax)
            c1 = min(max(raw1, vmin), vmax)
            sat = 1.0 if (c0 != raw0 or c1 != raw1) else 0.0
        else:
            c0, c1, sat = vmin, vmin, 0.0
        err0, err1 = law[2], law[4]
        r = rows[n]
        r[0], r[1], r[2], r[3] = t, eps, th, phi
        r[4], r[5], r[6], r[7] = xm[0], xm[4], um0, um1
        r[8], r[9], r[10], r[11] = c0, c1, err0, err1
        r[12] = sat
        r[13] = 1.0 if (law[8] > 0 or law[9] > 0) else 0.0
        for i in range(13):
            r[14 + i] = p[i]
        if updated:         # HeliIdentifier.estimates -> MfcController.set_model
            for i in range(13):
                p[i] = init_p[i]
            for axis in range(3):
                base = 0 if axis == 0 else (4 if axis == 1 else 8)
                for j in range(4 if axis < 2 else 2):
                    p[base + j] = thetas[axis, j]
                if form == 2:
                    p[10 + axis] = thetas[axis, sizes[axis] - 1]
        n += 1
        # --- plant (PlantCore.command, step_sample) ------------------------------------
        vf = min(max(c0, vmin_plant), vmax_plant)
        vb = min(max(c1, vmin_plant), vmax_plant)
        u_held1, u_held2 = c0 + c1, c0 - c1
        t_rig = advance_k(pk, pe, pp, pt, inertia, lim, t_rig, x, vf, vb, n * ts - t_rig,
                          max_step)
        if stop_after > 0 and t_rig >= stop_after - 1e-12:
            break
    return rows[:n]


def run_closed_loop_fast(setup: Any) -> Array:
    """The run of ``setup`` (a ``HeliRunSetup``) in the compiled loop; rows of COLUMNS."""
    n = setup.node
    rig = HeliRig(setup.rig, np.random.default_rng(n.seed))
    ctrl = MfcController(setup.mfc)
    ts, duration = 1.0 / n.sensor_rate, setup.scenario.duration
    n_max = math.floor(duration / ts + 1e-9) + 1
    m = setup.mfc
    # The reference model's step for the stamps' interval, as the controller caches it.
    dt1 = stamp_seconds(stamp_ns(ts)) - stamp_seconds(stamp_ns(0.0))
    ad, bd = ctrl.ref._discrete(dt1)  # noqa: SLF001 (the same cache entry as the reference)
    g = ctrl.gains
    ref = m.reference
    waves = [np.array([w.initial, w.start, w.half_period, w.first, w.second])
             for w in (ref.elevation, ref.travel)]
    ident = HeliIdentifier(setup.ident) if setup.adaptation != "none" else None
    ip = setup.ident
    form = -1 if ident is None else FORMS.index(ip.form)
    thetas = np.zeros((3, 5))
    covs = np.zeros((3, 5, 5))
    lows = np.zeros((3, 5))
    highs = np.zeros((3, 5))
    sizes = np.zeros(3, dtype=np.int64)
    if ident is not None:
        for i, r in enumerate(ident.rls):
            k = r.theta.size
            sizes[i] = k
            thetas[i, :k], covs[i, :k, :k] = r.theta, r.P
            lows[i, :k], highs[i, :k] = r.low, r.high
    e = setup.rig.encoders
    qenc = np.array([2 * math.pi / e.elevation_counts_per_rev,
                     2 * math.pi / e.pitch_counts_per_rev, 2 * math.pi / e.travel_counts_per_rev])
    mot = setup.rig.motors
    return np.asarray(_loop(
        *rig.kernel_args, np.asarray(rig.x, dtype=float).copy(), mot.voltage_min,
        mot.voltage_max, ts, 1.0 / n.plant_rate, duration, qenc, n_max,
        np.array(ctrl.p), np.array([g.s11, g.s12, g.s21, g.s22, g.s23, g.s24]), ad, bd,
        np.array([*ctrl.ref.rows[0], *ctrl.ref.rows[1]]), waves[0], waves[1],
        m.reference_start == "measured", m.differentiator_alpha, m.guards.cos_min,
        m.guards.u1_min, m.voltage_min, m.voltage_max,
        form, round(ip.update_period / ip.sample_period), ip.window *
        round(ip.update_period / ip.sample_period), ip.differentiator_alpha,
        ip.valid_elevation_min, ip.lambda_base, ip.lambda_span, ip.lambda_rate, ip.max_trace,
        thetas, covs, lows, highs, sizes,
        np.array([*ip.initial_p, *ip.initial_disturbance])))
