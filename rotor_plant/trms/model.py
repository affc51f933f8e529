"""Lagrangian model of the Twin Rotor MIMO System (Ekbote et al., Section 2).

State ``x`` (shape (6,)) is ``(alpha_v, alpha_h, alpha_v', alpha_h', omega_m,
omega_r)``: pitch [rad], yaw [rad], their rates [rad/s], main and tail rotor
speeds [rad/s]. Inputs are the motor torques ``tau = (tau_m, tau_r)`` [N m];
the motor (voltage -> torque) model is in :mod:`rotor_plant.trms.dc_motor`.

The equations of motion are the paper's (1): ``D(alpha_v) q'' + Phi = F_ext``
with generalised accelerations ``q'' = (alpha_v'', alpha_h'', omega_m',
omega_r')``. The printed Lagrangian has its potential terms inside the
half-braces (docs/models.md, 'Departures from the TRMS paper'); the equations
of motion are used as printed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rotor_base.errors import ModelError
from rotor_base.paramspec import spec
from rotor_plant.trms.kernels import accelerations_k, pack_model

Vector = NDArray[np.float64]


@dataclass(frozen=True)
class TrmsModelParams:
    """Physical parameters: Table 1 of the paper, plus what it leaves out.

    The upper bounds are those of a bench-top rig (kilograms, metres); a value
    beyond is a typo or a unit slip. The rotor inertias are bounded below too:
    under 1e-6 kg m^2 the rotor's time constant falls under the 1 ms RK4 step
    and the integration diverges (2e-8 killed the simulation).
    """

    m_mr: float = spec(0.405, "mass of the main DC motor with main rotor [kg] (Table 1)",
                       positive=True, high=5.0)
    m_m: float = spec(0.014, "mass of the beam from the centre towards the main rotor [kg] "
                      "(Table 1)", positive=True, high=5.0)
    m_tr: float = spec(0.36, "mass of the tail DC motor with tail rotor [kg] (Table 1)",
                       positive=True, high=5.0)
    m_t: float = spec(0.016, "mass of the beam from the centre towards the tail rotor [kg] "
                      "(Table 1)", positive=True, high=5.0)
    m_cb: float = spec(0.068, "mass of the counterweight [kg] (Table 1)", positive=True, high=5.0)
    m_b: float = spec(0.022, "mass of the counterweight beam [kg] (Table 1)",
                      positive=True, high=5.0)
    m_ms: float = spec(0.165, "mass of the main shield [kg] (Table 1)", positive=True, high=5.0)
    m_ts: float = spec(0.095, "mass of the tail shield [kg] (Table 1)", positive=True, high=5.0)
    m_h: float = spec(0.0, "mass of the pivoted beam [kg]; not in Table 1, and 0 reproduces "
                      "the printed A (docs/models.md)", low=0.0, high=5.0)
    l_m: float = spec(0.246, "length of the beam from the centre to the main rotor [m]",
                      positive=True, high=2.0)
    l_t: float = spec(0.282, "length of the beam from the centre to the tail rotor [m]",
                      positive=True, high=2.0)
    l_b: float = spec(0.25, "length of the counterweight beam [m]", positive=True, high=2.0)
    l_cb: float = spec(0.24, "distance between counterweight and joint [m]",
                       positive=True, high=2.0)
    h: float = spec(0.06, "offset between base and joint [m]", low=0.0, high=2.0)
    r_ms: float = spec(0.155, "radius of the main rotor shield [m]", positive=True, high=2.0)
    r_ts: float = spec(0.1, "radius of the tail rotor shield [m]", positive=True, high=2.0)
    g: float = spec(9.81, "acceleration due to gravity [m/s^2]", positive=True, high=100.0)
    J_mr: float = spec(2e-4, "moment of inertia of the main rotor [kg m^2]",
                       low=1e-6, high=0.1)
    J_tr: float = spec(2.6e-5, "moment of inertia of the tail rotor [kg m^2]",
                       low=1e-6, high=0.1)
    k_fv: float = spec(1.13e-5, "thrust coefficient of the main rotor [kg m]",
                       positive=True, high=1.0)
    k_fh: float = spec(2.23e-6, "thrust coefficient of the tail rotor [kg m]",
                       positive=True, high=1.0)
    B_mr: float = spec(2.0972e-5, "main motor friction coefficient [kg m^2/s]", low=0.0, high=1.0)
    B_tr: float = spec(1.1817e-5, "tail motor friction coefficient [kg m^2/s]", low=0.0, high=1.0)
    k_tm: float = spec(3.6457e-7, "main rotor drag coefficient [kg m^2]", low=0.0, high=1.0)
    k_tr: float = spec(2.436e-8, "tail rotor drag coefficient [kg m^2]", low=0.0, high=1.0)
    f_rv: float = spec(0.0, "viscous friction on pitch [N m s/rad]; the paper neglects it",
                       low=0.0, high=10.0)
    f_rh: float = spec(0.0, "viscous friction on yaw [N m s/rad]; the paper neglects it",
                       low=0.0, high=10.0)


@dataclass(frozen=True)
class TrmsConstants:
    """The lumped constants a1..a7, b1, b2 of Section 2, derived from the parameters."""

    a1: float
    a2: float
    a3: float
    a4: float
    a5: float
    a6: float
    a7: float
    b1: float
    b2: float


def derive_constants(p: TrmsModelParams) -> TrmsConstants:
    """Compute a1..a7, b1, b2 from the physical parameters (paper, Section 2).

    Parameters
    ----------
    p : TrmsModelParams
        Physical parameters.

    Returns
    -------
    TrmsConstants
        Inertias [kg m^2] and gravity moments [N m].
    """
    J1 = (p.m_t * p.l_t**2 / 3 + p.m_tr * p.l_t**2 + p.m_ts * p.l_t**2
          + p.m_m * p.l_m**2 / 3 + p.m_mr * p.l_m**2 + p.m_ms * p.l_m**2
          + p.m_ms * p.r_ms**2 / 2 + p.m_ts * p.r_ts**2)
    m_T1 = p.m_t + p.m_tr + p.m_ts + p.m_m + p.m_mr + p.m_ms
    l_T1 = ((p.m_m / 2 + p.m_mr + p.m_ms) * p.l_m - (p.m_t / 2 + p.m_tr + p.m_ts) * p.l_t) / m_T1
    J2 = p.m_b * p.l_b**2 / 3 + p.m_cb * p.l_cb**2
    m_T2 = p.m_b + p.m_cb
    l_T2 = (p.m_b * p.l_b / 2 + p.m_cb * p.l_cb) / m_T2
    J3 = p.m_h * p.h**2 / 3
    return TrmsConstants(
        a1=J1 + J2 + p.J_tr, a2=p.h * m_T2 * l_T2, a3=p.h * m_T1 * l_T1,
        a4=J1 + p.J_mr - J2, a5=m_T1 * p.h**2 + m_T2 * p.h**2 + J3 + J2,
        a6=p.J_tr, a7=p.J_mr, b1=m_T1 * l_T1 * p.g, b2=m_T2 * l_T2 * p.g)


@dataclass(frozen=True)
class TrmsModel:
    """The model: parameters with their derived constants, ready to evaluate."""

    params: TrmsModelParams
    c: TrmsConstants = dataclasses.field(init=False)
    k: Vector = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "c", derive_constants(self.params))
        # The coefficients as the compiled kernels take them (rotor_plant.trms.kernels).
        object.__setattr__(self, "k", pack_model(self.params, self.c))


def accelerations(model: TrmsModel, x: Vector, tau_m: float, tau_r: float,
                  torque_pitch: float = 0.0, torque_yaw: float = 0.0
                  ) -> tuple[float, float, float, float]:
    """Solve (1) for the generalised accelerations.

    Parameters
    ----------
    model : TrmsModel
    x : ndarray, shape (6,)
        State (rad, rad, rad/s, rad/s, rad/s, rad/s).
    tau_m, tau_r : float
        Motor torques [N m].
    torque_pitch, torque_yaw : float
        External torques on pitch and yaw [N m] (disturbances, cable).

    Returns
    -------
    tuple of float
        ``(alpha_v'', alpha_h'', omega_m', omega_r')`` [rad/s^2].
    """
    av, _, dav, dah, wm, wr = (float(v) for v in x)
    return accelerations_k(model.k, av, dav, dah, wm, wr, tau_m, tau_r, torque_pitch,
                           torque_yaw)


def dynamics(t: float, x: Vector, tau: Vector, model: TrmsModel,
             ext: tuple[float, float] = (0.0, 0.0)) -> Vector:
    """State derivative ``x' = f(x) + g1(x) tau_m + g2(x) tau_r`` of (2).

    Parameters
    ----------
    t : float
        Time [s] (the model is time invariant; kept for ``solve_ivp``).
    x : ndarray, shape (6,)
    tau : ndarray, shape (2,)
        Motor torques [N m].
    model : TrmsModel
    ext : tuple of float
        External torques on pitch and yaw [N m].

    Returns
    -------
    ndarray, shape (6,)
    """
    del t
    acc = accelerations(model, x, float(tau[0]), float(tau[1]), ext[0], ext[1])
    return np.array([x[2], x[3], *acc])


@dataclass(frozen=True)
class HoverPoint:
    """Equilibrium at pitch = yaw = 0 (Section 3)."""

    omega_m: float
    omega_r: float
    tau_m: float
    tau_r: float

    @property
    def state(self) -> Vector:
        """The operating point ``x*``, shape (6,)."""
        return np.array([0.0, 0.0, 0.0, 0.0, self.omega_m, self.omega_r])


def hover_point(model: TrmsModel) -> HoverPoint:
    """Rotor speeds and torques that hold the beam at pitch = yaw = 0.

    Raises
    ------
    ModelError
        When the parameters admit no hover (thrust cannot outweigh drag
        coupling, or gravity pulls the wrong way).
    """
    p, c = model.params, model.c
    den = p.l_m * p.k_fv * p.l_t * p.k_fh - p.k_tr * p.k_tm
    if den <= 0 or c.b1 < 0:
        raise ModelError(f"no hover point: l_m k_fv l_t k_fh - k_tr k_tm = {den:g} and "
                         f"b1 = {c.b1:g} must both be positive")
    wm = math.sqrt(c.b1 * p.l_t * p.k_fh / den)
    wr = math.sqrt(c.b1 * p.k_tm / den)
    return HoverPoint(wm, wr, p.k_tm * wm * wm + p.B_mr * wm, p.k_tr * wr * wr + p.B_tr * wr)


def rest_pitch(model: TrmsModel) -> float:
    """Pitch [rad] at which the beam rests with the rotors stopped.

    Gravity alone: ``b1 cos(av) + b2 sin(av) = 0`` on (-pi/2, pi/2).
    """
    return math.atan2(-model.c.b1, model.c.b2)


def linearize(model: TrmsModel, step: float = 1e-6) -> tuple[Vector, Vector]:
    """Linearisation (3) about hover, inputs the motor torques.

    Central differences of :func:`dynamics`; relative error about ``step**2``.

    Returns
    -------
    A : ndarray, shape (6, 6)
    B : ndarray, shape (6, 2)
    """
    hp = hover_point(model)
    x0 = hp.state
    u0 = np.array([hp.tau_m, hp.tau_r])
    A = np.zeros((6, 6))
    B = np.zeros((6, 2))
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = step * max(1.0, abs(x0[j]))
        A[:, j] = (dynamics(0, x0 + dx, u0, model) - dynamics(0, x0 - dx, u0, model)) / (2 * dx[j])
    for j in range(2):
        du = np.zeros(2)
        du[j] = step
        B[:, j] = (dynamics(0, x0, u0 + du, model) - dynamics(0, x0, u0 - du, model)) / (2 * step)
    return A, B


def zero_dynamics_jacobian(model: TrmsModel) -> Vector:
    """Jacobian of the zero dynamics of the outputs (pitch, yaw) at hover.

    With ``alpha_v = alpha_h = 0`` held (all their derivatives zero), rows 1
    and 2 of (1) contain no input and leave ``a6 omega_r' = l_m k_fv
    omega_m|omega_m| - k_tr omega_r|omega_r| - b1`` and ``a7 omega_m' = l_t
    k_fh omega_r|omega_r| - k_tm omega_m|omega_m|``. The printed matrix (4) mixes
    up a6/a7 and l_m/l_t (docs/models.md, 'Departures from the TRMS paper'); this
    is derived from (1).

    Returns
    -------
    ndarray, shape (2, 2)
        Jacobian in the coordinates ``(omega_m, omega_r)`` [1/s].
    """
    p, c = model.params, model.c
    hp = hover_point(model)
    return np.array([
        [-2 * p.k_tm * hp.omega_m / c.a7, 2 * p.l_t * p.k_fh * hp.omega_r / c.a7],
        [2 * p.l_m * p.k_fv * hp.omega_m / c.a6, -2 * p.k_tr * hp.omega_r / c.a6],
    ])
