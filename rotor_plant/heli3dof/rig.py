"""The emulated Quanser 3-DOF helicopter: model (1), motors, stops, encoders.

:class:`HeliRig` is the pure core behind ``heli3dof_node`` and ``rotor_sim
heli3dof``. It holds the motor voltages (zero-order hold, clamped to the
amplifier's (0, 5) V), integrates the model with fixed-step RK4, keeps
elevation and pitch within their mechanical stops and reads the optical
encoders (12, 12 and 13 bits, Section 4.2). The "true" plant may differ from
the nominal one: scale factors on p1..p10 and constant disturbance torques
(Section 5.2's M_eps, M_theta, M_phi) make the unmodelled effects the
identifier of the paper has to cope with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.faults import FaultParams
from rotor_base.paramspec import spec
from rotor_base.protocols import check_arity
from rotor_plant.emulated import PlantKind
from rotor_plant.heli3dof.kernels import advance_k, derivative_k
from rotor_plant.heli3dof.model import HeliConstants, derive_p
from rotor_plant.plant_params import check_pulses
from rotor_plant.sensing import quantise


@dataclass(frozen=True)
class HeliTruePlant:
    """How the emulated ("true") plant departs from the nominal model."""

    p_scale: tuple[float, ...] = spec((1.0,) * 10, "factors on p1..p10 of the nominal "
                                      "constants (1 = nominal), 10 numbers [-]",
                                      low=-10.0, high=10.0)
    torque_elevation: float = spec(0.0, "constant disturbance torque on elevation [N m] "
                                   "(M_eps of Section 5.2)", low=-5.0, high=5.0)
    torque_pitch: float = spec(0.0, "constant disturbance torque on pitch [N m]",
                               low=-5.0, high=5.0)
    torque_travel: float = spec(0.0, "constant disturbance torque on travel [N m]",
                                low=-5.0, high=5.0)

    def __post_init__(self) -> None:
        if len(self.p_scale) != 10:
            raise ConfigError(f"parameter 'true_plant.p_scale' has {len(self.p_scale)} "
                              "numbers: expected 10 (one per p1..p10)")


@dataclass(frozen=True)
class HeliDisturbance:
    """Torque pulses a user applies to the arm (a knock, a gust)."""

    # Largest pulse [N m], as the constant torques of HeliTruePlant: the rotors
    # give about 2 x 0.5 N/V x 5 V x 0.62 m = 3 N m on elevation.
    MAX_PULSE: ClassVar[float] = 5.0

    elevation: tuple[float, ...] = spec((), "torque pulses on elevation: flat triplets "
                                        "[start s, duration s, torque N m, ...]")
    pitch: tuple[float, ...] = spec((), "torque pulses on pitch: triplets as above")
    travel: tuple[float, ...] = spec((), "torque pulses on travel: triplets as above")

    def __post_init__(self) -> None:
        for name in ("elevation", "pitch", "travel"):
            check_pulses(f"disturbance.{name}", getattr(self, name), self.MAX_PULSE)


@dataclass(frozen=True)
class HeliMotors:
    """Power amplifier range of both motors (Section 4.2: (0, 5) V)."""

    voltage_min: float = spec(0.0, "lowest motor voltage [V]", low=-24.0, high=24.0)
    voltage_max: float = spec(5.0, "highest motor voltage [V]", low=-24.0, high=24.0)

    def __post_init__(self) -> None:
        if not self.voltage_min < self.voltage_max:
            raise ConfigError(f"parameters 'motors.voltage_min' = {self.voltage_min:g} and "
                              f"'motors.voltage_max' = {self.voltage_max:g}: expected min < max")


@dataclass(frozen=True)
class HeliLimits:
    """Mechanical stops (Section 2: elevation and pitch within about +-1 rad)."""

    elevation_min: float = spec(-0.336, "elevation stop, lower [rad]; the arm rests on it "
                                "with the motors off (Section 4.2)", low=-1.5, high=0.0)
    elevation_max: float = spec(1.0, "elevation stop, upper [rad]", low=0.0, high=1.5)
    pitch_min: float = spec(-1.0, "pitch stop, lower [rad]", low=-1.5, high=0.0)
    pitch_max: float = spec(1.0, "pitch stop, upper [rad]", low=0.0, high=1.5)


@dataclass(frozen=True)
class HeliEncoders:
    """Optical encoders (Section 4.2: 12, 12 and 13 bits)."""

    elevation_counts_per_rev: int = spec(4096, "elevation encoder [counts/rev]",
                                         low=1, high=2**24)
    pitch_counts_per_rev: int = spec(4096, "pitch encoder [counts/rev]", low=1, high=2**24)
    travel_counts_per_rev: int = spec(8192, "travel encoder [counts/rev]", low=1, high=2**24)


@dataclass(frozen=True)
class HeliInitial:
    """Pose at start-up."""

    at_rest: bool = spec(True, "start on the lower elevation stop, level, motors off (as the "
                         "rig is switched on); false: use the values below")
    elevation: float = spec(0.0, "initial elevation [rad] (when at_rest is false)",
                            low=-1.5, high=1.5)
    pitch: float = spec(0.0, "initial pitch [rad] (when at_rest is false)", low=-1.5, high=1.5)
    travel: float = spec(0.0, "initial travel [rad] (when at_rest is false)",
                         low=-100.0, high=100.0)


@dataclass(frozen=True)
class HeliRigParams:
    """Everything the emulated helicopter needs (config/heli3dof.yaml)."""

    constants: HeliConstants = field(default_factory=HeliConstants)
    true_plant: HeliTruePlant = field(default_factory=HeliTruePlant)
    motors: HeliMotors = field(default_factory=HeliMotors)
    limits: HeliLimits = field(default_factory=HeliLimits)
    encoders: HeliEncoders = field(default_factory=HeliEncoders)
    initial: HeliInitial = field(default_factory=HeliInitial)
    disturbance: HeliDisturbance = field(default_factory=HeliDisturbance)
    faults: FaultParams = field(default_factory=FaultParams)


def true_p(params: HeliRigParams) -> tuple[float, ...]:
    """``p1..p13`` of the emulated plant: scaled nominal p, disturbance torques / J."""
    tp, c = params.true_plant, params.constants
    p = tuple(a * s for a, s in zip(derive_p(c), tp.p_scale, strict=True))
    return (*p, tp.torque_elevation / c.J_eps, tp.torque_pitch / c.J_theta,
            tp.torque_travel / c.J_phi)


@dataclass(frozen=True)
class HeliReading:
    """One encoder sample [rad]."""

    ANGLES: ClassVar[tuple[str, ...]] = ("elevation", "pitch", "travel")
    SPEEDS: ClassVar[tuple[str, ...]] = ()

    t: float
    elevation: float
    pitch: float
    travel: float


class HeliRig:
    """State and evolution of the helicopter under motor voltages.

    Parameters
    ----------
    params : HeliRigParams
    rng : numpy.random.Generator
        Unused by the model itself (the encoders are noise-free quantisers);
        taken for the same construction as every rig core.
    """

    def __init__(self, params: HeliRigParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.p = true_p(params)
        self.t = 0.0
        self.x = np.array(self.initial_state())
        self.voltage = (0.0, 0.0)
        d, c, lim = params.disturbance, params.constants, params.limits
        # The arrays the kernels take (rotor_plant.heli3dof.kernels), made once.
        self.kernel_args = (np.array(self.p), np.array(d.elevation, dtype=float),
                            np.array(d.pitch, dtype=float), np.array(d.travel, dtype=float),
                            np.array([c.J_eps, c.J_theta, c.J_phi]),
                            np.array([lim.elevation_min, lim.elevation_max, lim.pitch_min,
                                      lim.pitch_max]))
        advance_k(*self.kernel_args, 0.0, self.x.copy(), 0.0, 0.0, 1e-3, 1e-3)  # compile now
        quantise(0.0, 1.0)
        e = params.encoders
        self._q = (2 * math.pi / e.elevation_counts_per_rev,
                   2 * math.pi / e.pitch_counts_per_rev, 2 * math.pi / e.travel_counts_per_rev)

    def initial_state(self) -> tuple[float, ...]:
        """Start-up state ``(eps, eps', theta, theta', phi, phi')``."""
        ini, lim = self.params.initial, self.params.limits
        if ini.at_rest:
            return (lim.elevation_min, 0.0, 0.0, 0.0, 0.0, 0.0)
        eps = min(max(ini.elevation, lim.elevation_min), lim.elevation_max)
        th = min(max(ini.pitch, lim.pitch_min), lim.pitch_max)
        return (eps, 0.0, th, 0.0, ini.travel, 0.0)

    @property
    def voltage_limits(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(lowest, highest) voltage [V] of the front and the back motor."""
        m = self.params.motors
        return (m.voltage_min, m.voltage_max), (m.voltage_min, m.voltage_max)

    def set_voltage(self, *values: float) -> bool:
        """Hold new motor voltages (zero-order hold); return True if any was clamped."""
        check_arity(values, ("front", "back"))
        front, back = values
        m = self.params.motors
        out = (min(max(front, m.voltage_min), m.voltage_max),
               min(max(back, m.voltage_min), m.voltage_max))
        self.voltage = out
        return out != (front, back)

    def derivative(self, t: float, x: Any) -> tuple[float, ...]:
        """Vector field of (1) at the held voltages and time ``t``, length 6."""
        out = np.empty(6)
        derivative_k(*self.kernel_args[:5], t, np.asarray(x, dtype=float), *self.voltage, out)
        return tuple(float(v) for v in out)

    def advance(self, dt: float, max_step: float) -> None:
        """Integrate ``dt`` seconds with RK4 steps of at most ``max_step``.

        The stops are inelastic (restitution 0): an angle that would pass a
        stop is put on it and its rate into the stop is zeroed. A resting arm
        stays on its stop because its acceleration into the stop is cut each
        step.
        """
        self.x = np.asarray(self.x, dtype=float)
        self.t = advance_k(*self.kernel_args, self.t, self.x, self.voltage[0], self.voltage[1],
                           dt, max_step)

    def read(self) -> HeliReading:
        """Encoder readings now: each angle rounded to its encoder's count."""
        q = self._q
        x = self.x
        return HeliReading(self.t, quantise(float(x[0]), q[0]), quantise(float(x[2]), q[1]),
                           quantise(float(x[4]), q[2]))


#: The emulated helicopter, for its plant node and the offline loops (the registry's
#: ``plant``).
PLANT = PlantKind("heli3dof_node", contract.HELI3DOF, HeliRigParams, HeliRig, HeliReading)
