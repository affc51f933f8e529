"""The toy rig: J theta'' = k u - b theta' - c theta, one motor, one encoder."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from rotor_base.contract import RigContract
from rotor_base.faults import FaultParams
from rotor_base.paramspec import spec
from rotor_plant.emulated import PlantKind

TOY = RigContract("/toy", ("angle",), (), ("motor",), 0.002, ((-1.0, 1.0),))


@dataclass(frozen=True)
class ToyModel:
    """The toy's physics."""

    J: float = spec(0.01, "inertia [kg m^2]", low=1e-6)
    b: float = spec(0.02, "viscous friction [N m s/rad]", low=0.0)
    c: float = spec(0.1, "spring [N m/rad]", low=0.0)
    k: float = spec(0.05, "torque per volt [N m/V]", low=0.0)
    start_angle: float = spec(0.3, "angle at start-up [rad]", low=-1.0, high=1.0)


@dataclass(frozen=True)
class ToyRigParams:
    """Everything the toy needs (toy.yaml)."""

    model: ToyModel = field(default_factory=ToyModel)
    faults: FaultParams = field(default_factory=FaultParams)


@dataclass(frozen=True)
class ToyReading:
    """One sample: the encoder angle, quantised to 4096 counts per turn."""

    ANGLES: ClassVar[tuple[str, ...]] = ("angle",)
    SPEEDS: ClassVar[tuple[str, ...]] = ()

    t: float
    angle: float


class ToyRig:
    """The toy's state (angle, rate) and its motor."""

    def __init__(self, params: ToyRigParams, rng: np.random.Generator) -> None:
        del rng                        # no noise: a toy
        self.p = params.model
        self.t = 0.0
        self.x = np.array([self.p.start_angle, 0.0])
        self.u = 0.0

    @property
    def voltage(self) -> tuple[float, ...]:
        """The voltage held [V]."""
        return (self.u,)

    @property
    def voltage_limits(self) -> tuple[tuple[float, float], ...]:
        """The contract's."""
        return TOY.voltage_limits

    @property
    def encoder_zero(self) -> tuple[float, ...]:
        """The angle where the encoder reads 0 (it reads 0 at start-up) [rad]."""
        return (self.p.start_angle,)

    def set_voltage(self, *values: float) -> bool:
        """Hold ``values`` clamped to the limits; True when clamped."""
        lo, hi = TOY.voltage_limits[0]
        self.u = min(max(float(values[0]), lo), hi)
        return self.u != values[0]

    def _f(self, x: np.ndarray) -> np.ndarray:
        p = self.p
        return np.array([x[1], (p.k * self.u - p.b * x[1] - p.c * x[0]) / p.J])

    def advance(self, dt: float, max_step: float) -> None:
        """RK4 to ``t + dt``, steps of at most ``max_step``."""
        n = max(1, math.ceil(dt / max_step - 1e-9))
        h = dt / n
        for _ in range(n):
            k1 = self._f(self.x)
            k2 = self._f(self.x + h / 2 * k1)
            k3 = self._f(self.x + h / 2 * k2)
            k4 = self._f(self.x + h * k3)
            self.x = self.x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t += dt

    def read(self) -> Any:
        """The encoder: counts from the start-up angle, as radians."""
        q = 2 * math.pi / 4096
        return ToyReading(self.t, round((self.x[0] - self.p.start_angle) / q) * q)


PLANT = PlantKind("toy_node", TOY, ToyRigParams, ToyRig, ToyReading)
