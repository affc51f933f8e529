"""The TRMS terminal sliding mode controller as it runs against a rig.

It knows the plant only through the topic contract: quantised encoder angles
(zeroed at start-up) and tachometer speeds. Its model of the rig is its own
configuration (config/tsmc.yaml): the linearisation about hover, the hover
point, the encoder offsets and the motor constants for the torque-to-voltage
inversion. Nothing here imports a plant model.

A departure from the paper (docs/chatter.md, issue 27): the law's voltages can
be shaped before they are sent, a first-order low-pass and a rate limit
(``command.*``, off by default and in config/tsmc_paper.yaml). Each encoder
count through the rate filter is a rate step that law (8) turns into a
full-range voltage step while the beam moves; the shaping takes it out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rotor_base.errors import ConfigError
from rotor_base.excitation import Excitation, ExcitationParams
from rotor_base.paramspec import spec
from rotor_base.protocols import Sample
from rotor_control.tsmc.design import TsmcGains, design_tsmc, tsmc_input
from rotor_control.tsmc.estimator import TsmcEstimator, TsmcEstimatorParams
from rotor_control.tsmc.kernels import inversion_voltage_k, shape_command_k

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
        return inversion_voltage_k(self.resistance, self.k_t, self.k_e, self.amplifier_gain,
                                   tau, omega)

    def torque(self, voltage: float, omega: float) -> float:
        """Torque [N m] that ``voltage`` [V] makes at speed ``omega`` [rad/s] (the inverse)."""
        return self.k_t * (self.amplifier_gain * voltage - self.k_e * omega) / self.resistance


@dataclass(frozen=True)
class CommandShaping:
    """Shaping of the law's voltage before it is sent (docs/chatter.md); off by default."""

    lowpass_hz: float = spec(0.0, "first-order low-pass corner of the motor commands [Hz], "
                             "0 = off", low=0.0, high=250.0)
    rate_limit: float = spec(0.0, "largest rate of change of a motor command [V/s] (0.3 V "
                             "per 2 ms sample is 150 V/s), 0 = off", low=0.0, high=1e5)

    @property
    def active(self) -> bool:
        """Whether any shaping is on."""
        return self.lowpass_hz > 0 or self.rate_limit > 0

    @property
    def tau(self) -> float:
        """Time constant of the low-pass [s] (0: off)."""
        return 1.0 / (2 * math.pi * self.lowpass_hz) if self.lowpass_hz > 0 else 0.0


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
                                       "(one encoder count at 2 ms is a 0.13 rad/s spike); "
                                       "the yaw rate's too unless estimator.yaw_alpha > 0",
                                       positive=True)
    estimator: TsmcEstimatorParams = field(default_factory=TsmcEstimatorParams)
    command: CommandShaping = field(default_factory=CommandShaping)
    hold_time: float = spec(0.05, "after a bad or missing sample, hold the last command this "
                            "long before going to 0 V [s]", low=0.0, high=10.0)
    # Identification experiments only (docs/calibration.md); off by default.
    excitation: ExcitationParams = field(default_factory=ExcitationParams)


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
        Any voltage was clamped (with command shaping: the law asked for more than
        the limits).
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
        if not any(lin.A) and not any(lin.B):
            # The defaults: no model given. Say which parameters and where they
            # come from rather than let the design find [B AB] rank deficient.
            raise ConfigError("parameters 'linearization.A' and 'linearization.B' are not set "
                              "(all zero): the controller's model is in config/tsmc.yaml "
                              "(--params-file config/tsmc.yaml; made by "
                              "'rotor_analysis trms --tsmc-config')")
        self.A = np.array(lin.A).reshape(6, 6)
        self.B = np.array(lin.B).reshape(6, 2)
        self.design = design_tsmc(self.A, self.B)
        self.x_star = np.array([0.0, 0.0, 0.0, 0.0, lin.omega_m, lin.omega_r])
        self.tau_star = np.array([lin.tau_m, lin.tau_r])
        self.estimator = self._new_estimator()
        # Torque deviation the last command made (the Kalman filter's input).
        self.v_applied = np.zeros(2)
        self.w_last = (lin.omega_m, lin.omega_r)
        # Compile the law's kernel here rather than at the first sample.
        tsmc_input(self.design, params.gains, np.zeros(6))
        self.excitation = Excitation(params.excitation, 2)
        self.t0: float | None = None
        self.t_last: float | None = None
        self.t_good: float | None = None
        self.last = TsmcOutput((0.0, 0.0), (0.0, 0.0), np.zeros(6), False, "safe")
        # The shaped voltages of the last sample (command shaping on), None before the first.
        self.shaped: tuple[float, float] | None = None

    def _new_estimator(self) -> TsmcEstimator:
        """The state estimator, at its start (no sample seen)."""
        return TsmcEstimator(self.params.estimator, self.params.differentiator_alpha, self.A,
                             self.B, self.x_star)

    def command_for(self, sample: Sample) -> TsmcOutput:
        """:meth:`step` on a contract sample (angles: pitch, yaw; speeds: main, tail rotor)."""
        (pitch, yaw), (omega_m, omega_r) = sample.angles, sample.speeds
        return self.step(sample.t, pitch, yaw, omega_m, omega_r)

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
        if self.t0 is None:
            self.t0 = t
        p = self.params
        angles = np.array([pitch + p.pitch_offset, yaw + p.yaw_offset])
        z, w = self.estimator.step(dt, angles, np.array([omega_m, omega_r]), self.v_applied)
        v, xi = tsmc_input(self.design, p.gains, z)
        tau = self.tau_star + v
        wm, wr = float(w[0]), float(w[1])
        self.w_last = (wm, wr)
        raw = (p.motor_main.voltage(float(tau[0]), wm), p.motor_tail.voltage(float(tau[1]), wr))
        lm, lt = p.motor_main.voltage_limit, p.motor_tail.voltage_limit
        law_saturated = False
        if p.command.active and all(math.isfinite(r) for r in raw):
            # The law's voltage through the low-pass / rate limit, from what was sent
            # last: the rig sees the shaped command (docs/chatter.md).
            law_saturated = abs(raw[0]) > lm or abs(raw[1]) > lt
            c = p.command
            prev = self.shaped if self.shaped is not None else raw
            raw = (shape_command_k(prev[0], raw[0], dt, c.tau, c.rate_limit, lm),
                   shape_command_k(prev[1], raw[1], dt, c.tau, c.rate_limit, lt))
            self.shaped = raw
        if self.excitation.active:
            # The test signal goes on the voltage, before the clamp: the rig never
            # sees more than the limits, and the law answers it from the next sample.
            e = self.excitation.value(t - self.t0)
            raw = (raw[0] + float(e[0]), raw[1] + float(e[1]))
        if not all(math.isfinite(r) for r in raw):
            # Finite but absurd readings (a rotor speed of 1e100 rad/s) overflow the
            # law; min/max would pass the NaN on. Never command a non-finite voltage:
            # treat the sample as unusable (hold, then 0 V). The estimator took it in:
            # start it afresh, or its filters would carry the absurd value on.
            self.estimator = self._new_estimator()
            self.t_last = None
            self.shaped = None
            return self.bad_sample(t)
        volt = (min(max(raw[0], -lm), lm), min(max(raw[1], -lt), lt))
        self.v_applied = np.array([p.motor_main.torque(volt[0], wm),
                                   p.motor_tail.torque(volt[1], wr)]) - self.tau_star
        self.t_good = t
        self.last = TsmcOutput(volt, (float(tau[0]), float(tau[1])), xi,
                               law_saturated or volt != raw, "ok")
        return self.last

    def bad_sample(self, t: float) -> TsmcOutput:
        """Output for an unusable sample at time ``t`` (or ``nan`` if unknown)."""
        held = (self.t_good is not None and math.isfinite(t)
                and t - self.t_good <= self.params.hold_time)
        if held:
            return TsmcOutput(self.last.voltage, self.last.tau, self.last.xi,
                              self.last.saturated, "hold")
        self._motors_off()
        return TsmcOutput((0.0, 0.0), (0.0, 0.0), self.last.xi, False, "safe")

    def motors_held(self, t_from: float, t_to: float) -> None:
        """The plant's watchdog held the motors off from ``t_from`` to ``t_to`` [s]
        (:mod:`rotor_base.motors_held`): the law goes on from what the motors did, as after
        its own safe output (0 V into the estimator, the command shaping from 0 V), not
        from the command it last sent. If samples were answered meanwhile (commands lost
        on their way, told by the plant), the motors are on again with the command last
        sent, and the law goes on from it."""
        del t_to
        if self.t_last is None or not self.t_last > t_from:
            self._motors_off()

    def _motors_off(self) -> None:
        # 0 V from here on: what the motors do now (the estimator's input), at the
        # last speeds the inversion used.
        p = self.params
        if self.shaped is not None:
            self.shaped = (0.0, 0.0)          # the shaping goes on from what the motors get
        self.v_applied = np.array([p.motor_main.torque(0.0, self.w_last[0]),
                                   p.motor_tail.torque(0.0, self.w_last[1])]) - self.tau_star
