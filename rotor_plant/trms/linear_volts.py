"""The TRMS linearised about hover with the motor *voltages* as inputs.

The paper's linearisation (3) (:func:`rotor_plant.trms.model.linearize`) takes the motor
torques as inputs; the rig takes volts. The DC motor, ``tau = k_t (K_a u - k_e omega) / R``
(:mod:`rotor_plant.trms.dc_motor`), adds back-EMF damping to the rotor-speed columns and
scales the input columns:

    A_V = A + B diag(-k_t k_e / R) on the (omega_m, omega_r) columns,
    B_V = B diag(k_t K_a / R).

This is what a controller designed in volts (docs/controllers.md) starts from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rotor_plant.trms.dc_motor import voltage_for_torque
from rotor_plant.trms.model import TrmsModel, hover_point, linearize
from rotor_plant.trms.rig import TrmsRigParams

Vector = NDArray[np.float64]


@dataclass(frozen=True)
class VoltLinearisation:
    """``x' = A (x - x0) + B (u - u0)`` about hover.

    Attributes
    ----------
    A : ndarray, shape (6, 6)
        State: pitch, yaw [rad], their rates [rad/s], main and tail rotor speeds [rad/s].
    B : ndarray, shape (6, 2)
        Inputs: main and tail motor voltages [V].
    x0 : ndarray, shape (6,)
        The hover state.
    u0 : ndarray, shape (2,)
        The hover voltages [V].
    """

    A: Vector
    B: Vector
    x0: Vector
    u0: Vector


def linearize_volts(params: TrmsRigParams) -> VoltLinearisation:
    """The linearisation about hover in volts (module docstring).

    Raises
    ------
    ModelError
        The parameters admit no hover.
    """
    model = TrmsModel(params.model)
    hp = hover_point(model)
    A_tau, B_tau = linearize(model)
    motors = (params.motor_main, params.motor_tail)
    d_tau_d_u = np.array([m.k_t * m.amplifier_gain / m.resistance for m in motors])
    d_tau_d_omega = np.array([-m.k_t * m.k_e / m.resistance for m in motors])
    A = A_tau.copy()
    A[:, 4:6] += B_tau * d_tau_d_omega
    B = B_tau * d_tau_d_u
    u0 = np.array([voltage_for_torque(params.motor_main, hp.tau_m, hp.omega_m),
                   voltage_for_torque(params.motor_tail, hp.tau_r, hp.omega_r)])
    return VoltLinearisation(A, B, hp.state, u0)
