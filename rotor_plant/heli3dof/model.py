"""Model (1) of the Quanser 3-DOF tandem-rotor helicopter (Ishitobi et al., 2010).

State ``x = (eps, eps_dot, theta, theta_dot, phi, phi_dot)``: elevation, pitch
and travel [rad] and their rates [rad/s]. Inputs ``u1 = Vf + Vb`` (collective)
and ``u2 = Vf - Vb`` (differential) [V]::

    eps''   = p1 cos eps + p2 sin eps + p3 eps' + p4 cos(theta) u1 + p11
    theta'' = p5 cos theta + p6 sin theta + p7 theta' + p8 u2       + p12
    phi''   = p9 phi' + p10 sin(theta) u1                           + p13

``p1..p10`` follow from the physical constants of Section 4.2
(:func:`derive_p`); ``p11..p13`` are the constant unmodelled accelerations of
Section 5.2 (a disturbance torque divided by the axis inertia), zero in the
nominal model. The arithmetic is :func:`rotor_plant.heli3dof.kernels.accelerations_k`,
which the rig's RK4 and the compiled loop call too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rotor_base.errors import ModelError
from rotor_base.paramspec import spec
from rotor_plant.heli3dof.kernels import accelerations_k

P_NAMES = tuple(f"p{i}" for i in range(1, 14))


@dataclass(frozen=True)
class HeliConstants:
    """Physical constants of the rig; defaults are the nominal values of Section 4.2.

    Upper bounds are those of a lab rig: a value beyond is a typo or a unit slip.
    """

    J_eps: float = spec(0.86, "moment of inertia about the elevation axis [kg m^2]",
                        positive=True, high=10.0)
    J_theta: float = spec(0.044, "moment of inertia about the pitch axis [kg m^2]",
                          positive=True, high=10.0)
    J_phi: float = spec(0.82, "moment of inertia about the travel axis [kg m^2]",
                        positive=True, high=10.0)
    L_a: float = spec(0.62, "distance AC, elevation axis to the helicopter body [m]",
                      positive=True, high=5.0)
    L_c: float = spec(0.44, "distance AB, elevation axis to the counterweight [m]",
                      positive=True, high=5.0)
    L_d: float = spec(0.05, "distance OA [m]", low=0.0, high=5.0)
    L_e: float = spec(0.02, "distance CD [m]", low=0.0, high=5.0)
    L_h: float = spec(0.177, "distance DE = DF, pitch axis to each rotor [m]",
                      positive=True, high=5.0)
    M_f: float = spec(0.69, "mass of the front section [kg]", positive=True, high=20.0)
    M_b: float = spec(0.69, "mass of the rear section [kg]", positive=True, high=20.0)
    M_c: float = spec(1.67, "mass of the counterbalance [kg]", low=0.0, high=20.0)
    K_m: float = spec(0.5, "rotor force constant, F = K_m V [N/V]", positive=True, high=10.0)
    g: float = spec(9.81, "gravitational acceleration [m/s^2]", positive=True, high=100.0)
    eta_eps: float = spec(0.001, "viscous friction, elevation [kg m^2/s]", low=0.0, high=10.0)
    eta_theta: float = spec(0.001, "viscous friction, pitch [kg m^2/s]", low=0.0, high=10.0)
    eta_phi: float = spec(0.005, "viscous friction, travel [kg m^2/s]", low=0.0, high=10.0)


def derive_p(c: HeliConstants) -> tuple[float, ...]:
    """The model parameters ``(p1, ..., p10)`` of (1) from the physical constants.

    The printed ``p6`` has ``(M_f + M_h)``; there is no ``M_h`` among the
    constants and the rear mass ``M_b`` is meant (it gives p6 = -6.154, as
    docs/models.md, 'Departures from the helicopter paper', records).
    """
    m = c.M_f + c.M_b
    tan_a = (c.L_d + c.L_e) / c.L_a
    tan_c = c.L_d / c.L_c
    tan_h = c.L_e / c.L_h
    return (
        (-m * c.g * c.L_a + c.M_c * c.g * c.L_c) / c.J_eps,
        -(m * c.g * c.L_a * tan_a + c.M_c * c.g * c.L_c * tan_c) / c.J_eps,
        -c.eta_eps / c.J_eps,
        c.K_m * c.L_a / c.J_eps,
        (c.M_b - c.M_f) * c.g * c.L_h / c.J_theta,
        -m * c.g * c.L_h * tan_h / c.J_theta,
        -c.eta_theta / c.J_theta,
        c.K_m * c.L_h / c.J_theta,
        -c.eta_phi / c.J_phi,
        -c.K_m * c.L_a / c.J_phi,
    )


def accelerations(p: tuple[float, ...], x: tuple[float, ...], u1: float, u2: float
                  ) -> tuple[float, float, float]:
    """Angular accelerations of (1) [rad/s^2].

    Parameters
    ----------
    p : tuple of float, length 13
        ``p1..p13`` (``p11..p13``: constant extra accelerations, 0 nominally).
    x : tuple of float, length 6
        State ``(eps, eps_dot, theta, theta_dot, phi, phi_dot)``.
    u1, u2 : float
        ``Vf + Vb`` and ``Vf - Vb`` [V].
    """
    eps, deps, th, dth, _, dphi = (float(v) for v in x)
    a = accelerations_k(np.asarray(p, dtype=np.float64), eps, deps, th, dth, dphi, u1, u2,
                        0.0, 0.0, 0.0)
    return float(a[0]), float(a[1]), float(a[2])


def rest_elevation(p: tuple[float, ...]) -> float:
    """Elevation [rad] where gravity alone holds the arm (motors off, no stops).

    The stable root of ``p1 cos eps + p2 sin eps = 0`` in (-pi/2, pi/2); with
    the nominal constants it is about -0.59 rad, below the rig's stop.
    """
    if p[1] >= 0:
        raise ModelError(f"p2 = {p[1]:g}: expected < 0 (the arm's weight restores elevation)")
    return math.atan(-p[0] / p[1])


def hover_voltage(p: tuple[float, ...], eps: float = 0.0) -> float:
    """Per-motor voltage ``Vf = Vb`` [V] that holds elevation ``eps`` at pitch 0.

    Raises
    ------
    ModelError
        When the rotors cannot lift (``p4 <= 0``).
    """
    if p[3] <= 0:
        raise ModelError(f"p4 = {p[3]:g}: expected > 0 (rotor thrust lifts the arm)")
    u1 = -(p[0] * math.cos(eps) + p[1] * math.sin(eps) + p[10]) / p[3]
    return u1 / 2.0
