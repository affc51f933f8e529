"""The emulated TRMS rig: model, motors, stops, sensors and disturbances.

:class:`TrmsRig` is the pure core behind ``trms_node`` and ``rotor_sim``: it
takes control voltages, integrates the model with fixed-step RK4, and gives
the sensor readings the real rig gives (quantised incremental encoders zeroed
at start-up, noisy tachometers). No ROS here; time is passed in explicitly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from rotor_base import contract
from rotor_base.faults import FaultParams
from rotor_base.paramspec import spec
from rotor_base.protocols import check_arity
from rotor_plant.emulated import PlantKind
from rotor_plant.plant_params import check_pulses
from rotor_plant.sensing import pulse_torque, quantise
from rotor_plant.trms.dc_motor import MotorParams, pack_motor
from rotor_plant.trms.kernels import advance_k, derivative_k
from rotor_plant.trms.model import (
    TrmsModel,
    TrmsModelParams,
    Vector,
    hover_point,
    rest_pitch,
)


@dataclass(frozen=True)
class LimitParams:
    """Mechanical stops. The paper keeps both angles in (-pi/2, pi/2) (Section 5)."""

    pitch_min: float = spec(-1.5, "pitch stop, lower [rad]", low=-math.pi / 2, high=0.0)
    pitch_max: float = spec(1.5, "pitch stop, upper [rad]", low=0.0, high=math.pi / 2)
    yaw_min: float = spec(-1.5, "yaw stop, lower [rad]", low=-math.pi, high=0.0)
    yaw_max: float = spec(1.5, "yaw stop, upper [rad]", low=0.0, high=math.pi)


@dataclass(frozen=True)
class EncoderParams:
    """Incremental encoders on pitch and yaw."""

    pitch_counts_per_rev: int = spec(4096, "pitch encoder resolution [counts/rev]",
                                     low=1, high=2**24)
    yaw_counts_per_rev: int = spec(4096, "yaw encoder resolution [counts/rev]",
                                   low=1, high=2**24)
    zero_at_startup: bool = spec(True, "encoders read zero at the start-up pose, as "
                                 "incremental encoders do; false: absolute model angles")


@dataclass(frozen=True)
class TachoParams:
    """Tachometers on both rotors (reported in rad/s)."""

    main_gain: float = spec(1.0, "main tachometer gain (1 = ideal) [-]", positive=True)
    tail_gain: float = spec(1.0, "tail tachometer gain (1 = ideal) [-]", positive=True)
    noise_std: float = spec(0.5, "white noise on each tachometer reading, std [rad/s]", low=0.0)


@dataclass(frozen=True)
class DisturbanceParams:
    """Torques a user applies to the beam (the paper's Figs. 2 and 3 knock it by hand)."""

    # Largest pulse [N m]: the rotors' own torque about hover is about 0.1 N m; a
    # bigger number is a typo (units), and 1e300 only killed the simulation.
    MAX_PULSE: ClassVar[float] = 2.0

    pitch: tuple[float, ...] = spec((), "torque pulses on pitch: flat triplets "
                                    "[start s, duration s, torque N m, ...]")
    yaw: tuple[float, ...] = spec((), "torque pulses on yaw: flat triplets "
                                  "[start s, duration s, torque N m, ...]")
    cable_stiffness: float = spec(0.0, "flat-cable torque on yaw, -k (yaw - yaw_0) [N m/rad] "
                                  "(Section 5 mentions it; 0 = off)", low=0.0)

    def __post_init__(self) -> None:
        for name in ("pitch", "yaw"):
            check_pulses(f"disturbance.{name}", getattr(self, name), self.MAX_PULSE)


@dataclass(frozen=True)
class InitialParams:
    """Pose at start-up."""

    at_rest: bool = spec(True, "start at rest on gravity's pitch, rotors stopped "
                         "(as a rig is switched on); false: use the values below")
    pitch: float = spec(0.0, "initial pitch [rad] (when at_rest is false)",
                        low=-math.pi / 2, high=math.pi / 2)
    yaw: float = spec(0.0, "initial yaw [rad] (when at_rest is false)",
                      low=-math.pi, high=math.pi)
    rotors_at_hover: bool = spec(False, "start the rotors at the hover speeds "
                                 "(when at_rest is false)")


@dataclass(frozen=True)
class TrmsRigParams:
    """Everything the emulated rig needs, as one frozen tree (config/trms.yaml)."""

    model: TrmsModelParams = field(default_factory=TrmsModelParams)
    motor_main: MotorParams = field(default_factory=MotorParams)
    motor_tail: MotorParams = field(default_factory=lambda: MotorParams(amplifier_gain=6.5))
    limits: LimitParams = field(default_factory=LimitParams)
    encoders: EncoderParams = field(default_factory=EncoderParams)
    tachometers: TachoParams = field(default_factory=TachoParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    initial: InitialParams = field(default_factory=InitialParams)
    faults: FaultParams = field(default_factory=FaultParams)


@dataclass(frozen=True)
class TrmsReading:
    """One sensor sample as the rig reports it."""

    ANGLES: ClassVar[tuple[str, ...]] = ("pitch", "yaw")
    SPEEDS: ClassVar[tuple[str, ...]] = ("main_speed", "tail_speed")

    t: float
    pitch: float
    yaw: float
    main_speed: float
    tail_speed: float


class TrmsRig:
    """The rig's state and its evolution under control voltages.

    Parameters
    ----------
    params : TrmsRigParams
    rng : numpy.random.Generator
        Source of the sensor noise (seeded by the caller).
    """

    def __init__(self, params: TrmsRigParams, rng: np.random.Generator) -> None:
        self.params = params
        self.model = TrmsModel(params.model)
        self.rng = rng
        self.t = 0.0
        self.x = self.initial_state()
        self.voltage = (0.0, 0.0)
        self._zero = (0.0, 0.0)
        if params.encoders.zero_at_startup:
            self._zero = (float(self.x[0]), float(self.x[1]))
        self._q = (2 * math.pi / params.encoders.pitch_counts_per_rev,
                   2 * math.pi / params.encoders.yaw_counts_per_rev)
        self._yaw0 = float(self.x[1])
        d, lim = params.disturbance, params.limits
        # The arrays the compiled kernels take (rotor_plant.trms.kernels), made once.
        self.kernel_args = (self.model.k,
                            np.array([*pack_motor(params.motor_main),
                                      *pack_motor(params.motor_tail)]),
                            np.array(d.pitch, dtype=float), np.array(d.yaw, dtype=float),
                            d.cable_stiffness, self._yaw0)
        self.limits = np.array([lim.pitch_min, lim.pitch_max, lim.yaw_min, lim.yaw_max])
        # Compile (or load from numba's cache) the kernels now, not at the first
        # sample of a real-time run, where it would stall the rig's clock.
        advance_k(*self.kernel_args, self.limits, 0.0, self.x.copy(), 0.0, 0.0, 1e-3, 1e-3)
        quantise(0.0, 1.0)

    def initial_state(self) -> Vector:
        """Start-up state, shape (6,), from the ``initial`` parameters."""
        ini = self.params.initial
        if ini.at_rest:
            return np.array([rest_pitch(self.model), 0.0, 0.0, 0.0, 0.0, 0.0])
        speeds = (0.0, 0.0)
        if ini.rotors_at_hover:
            hp = hover_point(self.model)
            speeds = (hp.omega_m, hp.omega_r)
        return np.array([ini.pitch, ini.yaw, 0.0, 0.0, *speeds])

    def saturate(self, main: float, tail: float) -> tuple[tuple[float, float], bool]:
        """Clamp voltages to the motors' ranges; also say whether any was clamped."""
        lm = self.params.motor_main.voltage_limit
        lt = self.params.motor_tail.voltage_limit
        out = (min(max(main, -lm), lm), min(max(tail, -lt), lt))
        return out, out != (main, tail)

    def external_torques(self, t: float, x: Vector) -> tuple[float, float]:
        """Disturbance and cable torques on (pitch, yaw) [N m] at time ``t``."""
        _, _, pp, py, cable, yaw0 = self.kernel_args
        return pulse_torque(pp, t), pulse_torque(py, t) - cable * (float(x[1]) - yaw0)

    def derivative(self, t: float, x: Vector, voltage: tuple[float, float]) -> Vector:
        """Full vector field with voltage inputs (motor model inside), shape (6,)."""
        out = np.empty(6)
        derivative_k(*self.kernel_args, t, np.asarray(x, dtype=float), voltage[0], voltage[1],
                     out)
        return out

    @property
    def voltage_limits(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(lowest, highest) voltage [V] of the main and the tail motor."""
        lm = self.params.motor_main.voltage_limit
        lt = self.params.motor_tail.voltage_limit
        return (-lm, lm), (-lt, lt)

    def set_voltage(self, *values: float) -> bool:
        """Hold new control voltages (zero-order hold); return True if clamped.

        The caller guarantees finite numbers (the node rejects the others).
        """
        check_arity(values, ("main", "tail"))
        main, tail = values
        self.voltage, clamped = self.saturate(main, tail)
        return clamped

    def advance(self, dt: float, max_step: float) -> None:
        """Integrate ``dt`` seconds with RK4 steps of at most ``max_step``.

        Stops are inelastic: an angle that would pass a stop is put on it and
        its rate into the stop is zeroed (restitution 0), as the rig's rubber
        stops do to first order.
        """
        self.t = advance_k(*self.kernel_args, self.limits, self.t, self.x, self.voltage[0],
                           self.voltage[1], dt, max_step)

    def read(self) -> TrmsReading:
        """Sample the sensors now (draws tachometer noise from the generator)."""
        qp, qy = self._q
        pitch = quantise(float(self.x[0]) - self._zero[0], qp)
        yaw = quantise(float(self.x[1]) - self._zero[1], qy)
        tp = self.params.tachometers
        noise = self.rng.normal(0.0, tp.noise_std, 2) if tp.noise_std > 0 else (0.0, 0.0)
        return TrmsReading(self.t, pitch, yaw, tp.main_gain * float(self.x[4]) + float(noise[0]),
                           tp.tail_gain * float(self.x[5]) + float(noise[1]))

    @property
    def encoder_zero(self) -> tuple[float, float]:
        """Model (pitch, yaw) [rad] at which the encoders read zero."""
        return self._zero


#: The emulated TRMS, for its plant node and the offline loops (the registry's
#: ``plant``).
PLANT = PlantKind("trms_node", contract.TRMS, TrmsRigParams, TrmsRig, TrmsReading)
