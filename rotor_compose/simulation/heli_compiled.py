"""The helicopter + model-following controller + identifier loop, compiled (numba).

The same kernels as the reference path (``rotor_compose.simulation.heli_loop.run_closed_loop``
with ``engine="reference"``): the rig's RK4 (:mod:`rotor_plant.heli3dof.kernels`),
the law (``mfc_law_k``), the reference model's step (``ref_advance_k``), the
running integrals and the RLS update (:mod:`rotor_ident.rls_kernels`), in the
order of the lock-step handshake. A test holds the two paths to bit-identical
trajectories. It covers runs without injected faults whose watchdog cannot
trip, with the filtered differentiator or Levant's as the rate estimator
(``levant_k``); the others (faults, ``kalman``) take the reference path.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_base.differentiator import differentiate_k
from rotor_base.estimators import levant_k
from rotor_base.heli_inputs import collective_differential, motor_voltages
from rotor_base.jit import njit
from rotor_base.reference_model import ref_advance_k, square_k
from rotor_base.stamps import stamp_ns, stamp_seconds, time_seconds_k
from rotor_control.mfc.controller import MfcController
from rotor_control.mfc.law import mfc_law_k
from rotor_ident.ident_kernels import (
    DIFFERENTIAL,
    INTEGRAL_DISTURBANCE,
    differential_rows_k,
    estimates_k,
    forgetting_k,
    integral_rows_k,
    ready_k,
)
from rotor_ident.identifier import FORMS, HeliIdentifier
from rotor_ident.rls_kernels import STATE_SIZE, rls_update_k, second_difference_k, windows_add_k
from rotor_plant.heli3dof.kernels import advance_k
from rotor_plant.heli3dof.rig import HeliRig
from rotor_plant.sensing import quantise

Array = NDArray[np.float64]


def estimator_covered(setup: Any) -> bool:
    """Whether this loop has kernels for the run's state estimator (beside
    :func:`rotor_compose.simulation.engine.compiled_covers`); the others take the reference
    path."""
    return setup.mfc.estimator.kind in ("differentiator", "levant")


@njit
def _loop(rig: Any, x: Array, plant: Any, qenc: Array, n_max: int, ctrl: Any, gains: Any,
          ident: Any, rates: Any, est: Any, lev: Any) -> Array:
    """The lock-step order of ``heli_loop.run_closed_loop``, sample by sample.

    ``rig``: the rig's kernel arguments; ``plant``: (v_min, v_max, Ts, max_step, stop_after);
    ``ctrl``: the controller's arrays (p, gains, Ad, Bd, K rows, elevation and travel waves);
    ``gains``: (measured_start, alpha, cos_min, u1_min, v_min, v_max); ``ident``: (form,
    every, N); ``rates``: (alpha, valid_min, lambda base, span, rate, max_trace); ``est``:
    (thetas, covariances, lows, highs, sizes, initial p1..p13); ``lev``: (whether the
    controller's rates come from Levant's differentiator, its bounds L (3,)).
    """
    vmin_plant, vmax_plant, ts, max_step, stop_after = plant
    p_ctrl, law_gains, ad, bd, rows_k, wave_e, wave_t = ctrl
    measured_start, alpha, cos_min, u1_min, vmin, vmax = gains
    form, every, n_win = ident
    alpha_id, valid_min, lam_base, lam_span, lam_rate, max_trace = rates
    thetas, covs, lows, highs, sizes, init_p = est
    levant, lipschitz = lev
    zl = np.zeros((3, 3))      # Levant's differentiator (LevantDifferentiator)
    rows = np.empty((n_max, 27))
    xm = np.zeros(8)
    y = np.zeros(3)
    u_prev = np.zeros(3)
    angles = np.empty(3)
    ring = np.zeros((2 * n_win + 1, 14))
    wstate = np.zeros(STATE_SIZE)
    d2 = np.empty(14)
    vel = np.zeros(3)
    vel_prev = np.zeros(3)
    acc = np.zeros(3)
    acc_prev = np.zeros(3)
    v = np.zeros((3, 5))
    w = np.zeros(3)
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
    invalid_age = math.inf
    with_dist = form == INTEGRAL_DISTURBANCE
    n = 0
    while n < n_max:
        angles[0] = quantise(x[0], qenc[0])
        angles[1] = quantise(x[2], qenc[1])
        angles[2] = quantise(x[4], qenc[2])
        eps, th, phi = angles[0], angles[1], angles[2]
        t = time_seconds_k(n * ts)
        # --- identifier (HeliIdentifier.observe), before the controller -------------
        updated = False
        if form >= 0:
            dt_id = 0.0 if n == 0 else t - t_last
            fresh += 1
            invalid_age = 0.0 if eps <= valid_min else invalid_age + 1
            if form == DIFFERENTIAL:
                differentiate_k(vel, vel_prev, angles, alpha_id, dt_id, n > 0)
                differentiate_k(acc, acc_prev, vel, alpha_id, dt_id, n > 0)
            else:
                windows_add_k(ring, count, wstate, count > 0, dt_id, eps, th, phi, u_held1,
                              u_held2)
                count += 1
            ready = ready_k(form, fresh, invalid_age, count, n_win)
            k_id += 1
            if k_id % every == 0 and ready:
                lam = forgetting_k(lam_base, lam_span, lam_rate, err0, err1)
                if form == DIFFERENTIAL:
                    differential_rows_k(eps, th, vel, acc, u_held1, u_held2, False, v, w)
                else:
                    second_difference_k(ring, count, n_win, d2)
                    integral_rows_k(d2, with_dist, v, w)
                for axis in range(3):
                    m = sizes[axis]
                    rls_update_k(thetas[axis, :m], covs[axis, :m, :m], v[axis, :m], w[axis],
                                 lam, lows[axis, :m], highs[axis, :m], max_trace)
                updated = True
        # --- controller (MfcController.step) -------------------------------------------
        if n == 0:
            t0 = t
            if measured_start:
                xm[0] = eps
                xm[4] = phi
            um0, um1 = square_k(0.0, wave_e), square_k(0.0, wave_t)
        else:
            ref_advance_k(ad, bd, xm, um0, um1)
            um0, um1 = square_k(t - t0, wave_e), square_k(t - t0, wave_t)
        if levant:
            if n == 0:
                for i in range(3):
                    zl[i, 0] = angles[i]
            else:
                levant_k(zl, angles, t - t_last, lipschitz)
            for i in range(3):
                y[i] = zl[i, 1]
        else:
            differentiate_k(y, u_prev, angles, alpha, t - t_last, n > 0)
        t_last = t
        law = mfc_law_k(p, law_gains[0], law_gains[1], law_gains[2], law_gains[3],
                        law_gains[4], law_gains[5], eps, y[0], th, y[1], phi, y[2], xm, um0,
                        um1, rows_k, cos_min, u1_min)
        c0, c1, sat, _ = motor_voltages(law[0], law[1], vmin, vmax)
        err0, err1 = law[2], law[4]
        r = rows[n]
        r[0], r[1], r[2], r[3] = t, eps, th, phi
        r[4], r[5], r[6], r[7] = xm[0], xm[4], um0, um1
        r[8], r[9], r[10], r[11] = c0, c1, err0, err1
        r[12] = 1.0 if sat else 0.0
        r[13] = 1.0 if (law[8] > 0 or law[9] > 0) else 0.0
        for i in range(13):
            r[14 + i] = p[i]
        if updated:         # HeliIdentifier.estimates -> MfcController.set_model
            estimates_k(thetas, init_p, with_dist, p)
        n += 1
        # --- plant (PlantCore.command, step_sample) ------------------------------------
        vf = min(max(c0, vmin_plant), vmax_plant)
        vb = min(max(c1, vmin_plant), vmax_plant)
        u_held1, u_held2 = collective_differential(c0, c1)
        t_rig = advance_k(*rig, t_rig, x, vf, vb, n * ts - t_rig,  # type: ignore[call-arg]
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
    every = round(ip.update_period / ip.sample_period)
    return np.asarray(_loop(
        tuple(rig.kernel_args), np.asarray(rig.x, dtype=float).copy(),
        (mot.voltage_min, mot.voltage_max, ts, 1.0 / n.plant_rate, duration), qenc, n_max,
        (np.array(ctrl.p), np.array([g.s11, g.s12, g.s21, g.s22, g.s23, g.s24]), ad, bd,
         np.array([*ctrl.ref.rows[0], *ctrl.ref.rows[1]]), ref.elevation.packed(),
         ref.travel.packed()),
        (m.reference_start == "measured", m.differentiator_alpha, m.guards.cos_min,
         m.guards.u1_min, m.voltage_min, m.voltage_max),
        (form, every, ip.window * every),
        (ip.differentiator_alpha, ip.valid_elevation_min, ip.lambda_base, ip.lambda_span,
         ip.lambda_rate, ip.max_trace),
        (thetas, covs, lows, highs, sizes, np.array([*ip.initial_p, *ip.initial_disturbance])),
        (m.estimator.kind == "levant", np.array(m.estimator.levant_lipschitz, dtype=float))))
