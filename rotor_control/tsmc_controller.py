"""The TRMS terminal sliding mode controller as it runs against a rig.

It knows the plant only through the topic contract: quantised encoder angles
(zeroed at start-up) and tachometer speeds. Its model of the rig is its own
configuration (config/tsmc.yaml): the linearisation about hover, the hover
point, the encoder offsets and the motor constants for the torque-to-voltage
inversion. Nothing here imports a plant model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rotor_control.differentiator import FilteredDifferentiator
from rotor_control.tsmc_design import TsmcGains, design_tsmc, tsmc_input
from rotor_plant.errors import ConfigError
from rotor_plant.paramspec import spec

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Linearization:
    """The controller's model: ``z' = A z + B v`` about hover (from ``rotor_analysis``)."""

    A: tuple[float, ...] = spec((0.0,) * 36, "A of (3), row-major 6x6 [SI]")
    B: tuple[float, ...] = spec((0.0,) * 12, "B of (3), row-major 6x2 [SI]")
    omega_m: float = spec(200.0, "hover speed of the main rotor [rad/s]", positive=True)
    omega_r: float = spec(150.0, "hover speed of the tail rotor [rad/s]", positive=True)
    tau_m: float = spec(0.019, "hover torque of the main motor [N m]")
    tau_r: float = spec(0.0024, "hover torque of the tail motor [N m]")

    def __post_init__(self) -> None:
        if len(self.A) != 36 or len(self.B) != 12:
            raise ConfigError(f"parameters 'linearization.A' and '.B' have {len(self.A)} and "
                              f"{len(self.B)} numbers: expected 36 (6x6) and 12 (6x2)")


@dataclass(frozen=True)
class InversionMotor:
    """The controller's DC-motor model for torque -> voltage (its own copy)."""

    resistance: float = spec(8.0, "armature resistance [ohm]", positive=True)
    k_t: float = spec(0.0202, "torque constant [N m/A]", positive=True)
    k_e: float = spec(0.0202, "back-EMF constant [V s/rad]", low=0.0)
    amplifier_gain: float = spec(8.5, "amplifier gain [V/V]", positive=True)
    voltage_limit: float = spec(2.5, "command range +-limit [V]", positive=True)

    def voltage(self, tau: float, omega: float) -> float:
        """Control voltage [V] for torque ``tau`` [N m] at measured speed ``omega`` [rad/s]."""
        return (self.resistance * tau / self.k_t + self.k_e * omega) / self.amplifier_gain


@dataclass(frozen=True)
class TsmcParams:
    """Everything the TSMC controller is configured with."""

    gains: TsmcGains = field(default_factory=TsmcGains)
    linearization: Linearization = field(default_factory=Linearization)
    motor_main: InversionMotor = field(default_factory=InversionMotor)
    motor_tail: InversionMotor = field(default_factory=lambda: InversionMotor(
        amplifier_gain=6.5))
    pitch_offset: float = spec(0.0, "model pitch where the pitch encoder reads 0 [rad] "
                               "(the start-up pose; the rest pitch when switched on at rest)",
                               low=-math.pi / 2, high=math.pi / 2)
    yaw_offset: float = spec(0.0, "model yaw where the yaw encoder reads 0 [rad]; a nonzero "
                             "value regulates the yaw reading to -yaw_offset", low=-math.pi,
                             high=math.pi)
    differentiator_alpha: float = spec(100.0, "bandwidth of the rate differentiator [rad/s] "
                                       "(one encoder count at 2 ms is a 0.13 rad/s spike)",
                                       positive=True)
    hold_time: float = spec(0.05, "after a bad or missing sample, hold the last command this "
                            "long before going to 0 V [s]", low=0.0, high=10.0)


@dataclass(frozen=True)
class TsmcOutput:
    """One controller step.

    Attributes
    ----------
    voltage : tuple of float
        ``(main, tail)`` [V], within the limits.
    tau : tuple of float
        Requested motor torques [N m] (before saturation).
    xi : ndarray, shape (6,)
        Brunovsky coordinates; ``xi[0], xi[3]`` are the sliding variables s1, s2.
    saturated : bool
        Any voltage was clamped.
    status : str
        ``ok``, ``hold`` (bad sample, last command held) or ``safe`` (0 V).
    """

    voltage: tuple[float, float]
    tau: tuple[float, float]
    xi: Array
    saturated: bool
    status: str


class TsmcController:
    """Sample-driven TSMC: ``step(t, angles, speeds)`` -> motor voltages."""

    def __init__(self, params: TsmcParams) -> None:
        self.params = params
        lin = params.linearization
        self.A = np.array(lin.A).reshape(6, 6)
        self.B = np.array(lin.B).reshape(6, 2)
        self.design = design_tsmc(self.A, self.B)
        self.x_star = np.array([0.0, 0.0, 0.0, 0.0, lin.omega_m, lin.omega_r])
        self.tau_star = np.array([lin.tau_m, lin.tau_r])
        self.diff = FilteredDifferentiator(params.differentiator_alpha, 2)
        # Compile the law's kernel here rather than at the first sample.
        tsmc_input(self.design, params.gains, np.zeros(6))
        self.t_last: float | None = None
        self.t_good: float | None = None
        self.last = TsmcOutput((0.0, 0.0), (0.0, 0.0), np.zeros(6), False, "safe")

    def step(self, t: float, pitch: float, yaw: float, omega_m: float,
             omega_r: float) -> TsmcOutput:
        """Compute the command for the sample taken at ``t`` [s].

        Parameters
        ----------
        t : float
            Sample time stamp [s]; must increase from call to call.
        pitch, yaw : float
            Encoder readings [rad].
        omega_m, omega_r : float
            Tachometer readings [rad/s].

        A sample with a non-finite value or a time stamp not after the last
        one is not used: the last command is held for ``hold_time``, then the
        output is 0 V (status ``hold`` / ``safe``).
        """
        values = (t, pitch, yaw, omega_m, omega_r)
        if not all(math.isfinite(v) for v in values) or (
                self.t_last is not None and t <= self.t_last):
            return self.bad_sample(t)
        dt = 0.0 if self.t_last is None else t - self.t_last
        self.t_last = t
        p = self.params
        angles = np.array([pitch + p.pitch_offset, yaw + p.yaw_offset])
        rates = self.diff.step(angles, dt)
        x = np.array([angles[0], angles[1], rates[0], rates[1], omega_m, omega_r])
        v, xi = tsmc_input(self.design, p.gains, x - self.x_star)
        tau = self.tau_star + v
        raw = (p.motor_main.voltage(float(tau[0]), omega_m),
               p.motor_tail.voltage(float(tau[1]), omega_r))
        lm, lt = p.motor_main.voltage_limit, p.motor_tail.voltage_limit
        volt = (min(max(raw[0], -lm), lm), min(max(raw[1], -lt), lt))
        self.t_good = t
        self.last = TsmcOutput(volt, (float(tau[0]), float(tau[1])), xi, volt != raw, "ok")
        return self.last

    def bad_sample(self, t: float) -> TsmcOutput:
        """Output for an unusable sample at time ``t`` (or ``nan`` if unknown)."""
        held = (self.t_good is not None and math.isfinite(t)
                and t - self.t_good <= self.params.hold_time)
        if held:
            return TsmcOutput(self.last.voltage, self.last.tau, self.last.xi,
                              self.last.saturated, "hold")
        return TsmcOutput((0.0, 0.0), (0.0, 0.0), self.last.xi, False, "safe")
