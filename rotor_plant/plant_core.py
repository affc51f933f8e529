"""Sampling, command safety and watchdog of a plant, free of ROS.

:class:`PlantCore` is what a plant node and the offline simulator share, so
that a lock-step run over DDS and a ``rotor_sim`` run take the very same
arithmetic path (same step sizes, same noise draws) and give the same
trajectory for the same seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import numpy as np

from rotor_base.faults import FaultInjector, FaultParams
from rotor_base.protocols import Rig
from rotor_base.stamps import stamp_ns
from rotor_driver.kit import CommandCounters, CommandGuard, HeldSpan

R = TypeVar("R")


@dataclass
class Counters(CommandCounters):
    """What a plant counts: the command counters of the driver kit's validator (which
    the core counts with offline; on a node the shell's validator counts and reports
    them) and the core's own, reported by its node (``emulator_status``)."""

    watchdog_trips: int = 0
    lockstep_timeouts: int = 0
    missed_samples: int = 0
    samples: int = 0

    def as_dict(self) -> dict[str, int]:
        """Counter name to value."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class PlantCore:
    """A rig driven by commands and sampled at a fixed period.

    Parameters
    ----------
    rig : Rig
        The rig model (owns state, time and voltage).
    n_inputs : int
        Number of entries a command must have.
    sample_period, max_step, command_timeout, stop_after : float
        Seconds of rig time; ``stop_after = 0`` means never.
    """

    def __init__(self, rig: Rig, n_inputs: int, sample_period: float, max_step: float,
                 command_timeout: float, stop_after: float = 0.0,
                 faults: FaultInjector | None = None) -> None:
        self.rig = rig
        self.faults = faults if faults is not None and faults.enabled else None
        self.n_inputs = n_inputs
        self.sample_period = sample_period
        self.max_step = max_step
        self.command_timeout = command_timeout
        self.stop_after = stop_after
        self.counters = Counters()
        self.guard = CommandGuard(rig.voltage_limits, self.counters)
        self.k = 0                         # index of the next sample
        self.last_command_t = -math.inf
        self.watchdog_active = True        # motors off until the first valid command
        self.finished = False
        self.span = HeldSpan()              # the last span the watchdog held the motors

    @property
    def next_sample(self) -> float:
        """Rig time [s] of the next sample (k Ts, not accumulated: no drift)."""
        return self.k * self.sample_period

    def command(self, values: Sequence[float]) -> str:
        """Validate a motor command with the driver kit's validator and apply it; return
        ``ok``, ``clamped``, why it was rejected, ``finished`` or ``faulted``.

        A rejected command is never integrated: the previous voltage stays. (The offline
        loops' path; a node's shell has validated already and calls :meth:`apply`.)
        """
        if self.finished:
            return "finished"
        verdict, volts = self.guard.check(values)
        if volts is None:
            return verdict
        return verdict if self.apply(volts) else "faulted"

    def apply(self, values: Sequence[float]) -> bool:
        """Apply a validated command (through the injected command faults); False when a
        fault lost or delayed it."""
        if self.finished:
            return False
        applied = list(values)
        if self.faults is not None:
            kept = self.faults.command(self.rig.t, applied)
            if kept is None:
                return False                    # lost or delayed by an injected fault
        self._apply(applied)
        return True

    @property
    def held(self) -> tuple[int, int] | None:
        """The last span the watchdog held the motors, once a valid command turned them
        on again: (from, to), the stamps [ns] of the last sample taken when it tripped
        and when they came on (the plant's ``held_from``, ``held_to``)."""
        return self.span.last

    def _last_sample_ns(self) -> int:
        return stamp_ns(max(self.k - 1, 0) * self.sample_period)

    def _apply(self, values: Sequence[float]) -> None:
        self.last_command_t = self.rig.t
        self.span.on(self._last_sample_ns())
        self.watchdog_active = False
        self.rig.set_voltage(*values)
        if self.faults is not None:
            g = self.faults.motor_gains(self.rig.t)
            if any(x != 1.0 for x in g):
                self.rig.set_voltage(*(v * x for v, x in zip(self.rig.voltage, g,
                                                              strict=True)))

    def motors_off(self) -> None:
        """Zero voltage now, as the watchdog does, without counting a trip (the node's
        shell turned the motors off: its watchdog, a failure, the end of a run)."""
        self.rig.set_voltage(*([0.0] * self.n_inputs))
        self.watchdog_active = True
        self.last_command_t = -math.inf
        self.span.cancel()

    def sense(self, reading: R) -> R | None:
        """The sensors' reading as published: the rig's, through the injected faults.

        Call once per sample. ``None``: the sample is dropped (not published).
        """
        if self.faults is None:
            return reading
        # The sample's own time k Ts (inside take_sample), not the integrator's
        # accumulated time, which may sit a rounding error before a window's edge.
        return self.faults.reading(self.next_sample, reading)

    def _watchdog(self) -> None:
        if not self.watchdog_active and self.rig.t - self.last_command_t > self.command_timeout:
            self.watchdog_active = True
            self.counters.watchdog_trips += 1
            self.span.off(self._last_sample_ns())
            self.rig.set_voltage(*([0.0] * self.n_inputs))

    def _integrate_to(self, target: float) -> None:
        if self.faults is not None:
            for values in self.faults.due_commands(self.rig.t):
                self._apply(values)
        self.rig.advance(target - self.rig.t, self.max_step)
        self._watchdog()
        if self.stop_after > 0 and self.rig.t >= self.stop_after - 1e-12:
            self.finished = True
            self.rig.set_voltage(*([0.0] * self.n_inputs))

    def take_sample(self, on_sample: Callable[[float], None]) -> None:
        """Call ``on_sample(t)`` for the sample due now and schedule the next one."""
        on_sample(self.next_sample)
        self.counters.samples += 1
        self.k += 1

    def advance_to(self, target: float, on_sample: Callable[[float], None]) -> None:
        """Integrate to rig time ``target``, sampling at every sample instant passed.

        Real-time mode: ``target`` is where the wall clock says the rig is. A
        stall does not produce a burst of stale samples: of the samples due by
        ``target`` only the newest is taken; the older ones, due a whole period or
        more before ``target``, are skipped and counted (``missed_samples``).
        """
        stale = math.floor((target - self.next_sample) / self.sample_period + 1e-9)
        while not self.finished and self.next_sample <= target + 1e-12:
            # Integrated sample by sample, skipped ones too: the physics and the fault
            # windows do not depend on how late the clock woke.
            if self.next_sample > self.rig.t:
                self._integrate_to(self.next_sample)
            if self.finished:
                break
            if stale > 0:
                stale -= 1
                self.counters.missed_samples += 1
                self.k += 1
            else:
                self.take_sample(on_sample)
        if not self.finished and target > self.rig.t:
            self._integrate_to(target)

    def step_sample(self, on_sample: Callable[[float], None]) -> None:
        """Lock-step: integrate to the next sample instant and take that sample."""
        self._integrate_to(self.next_sample)
        if not self.finished:
            self.take_sample(on_sample)


def core_for(rig: Rig, n_inputs: int, sensor_rate: float, plant_rate: float,  # noqa: PLR0913, PLR0917 (a node's parameters, each named)
             command_timeout: float, stop_after: float, faults: FaultParams, seed: int,
             reading_cls: Any) -> PlantCore:
    """The plant core of a node or an offline run, with its fault injector.

    The faults draw from their own generator, seeded from ``seed`` apart from
    the rig's sensor noise, so that switching a fault on leaves the noise of
    the rest of the run unchanged.
    """
    injector = FaultInjector(faults, np.random.default_rng([seed, 1]), reading_cls.ANGLES,
                             reading_cls.SPEEDS)
    return PlantCore(rig, n_inputs, 1.0 / sensor_rate, 1.0 / plant_rate, command_timeout,
                     stop_after, injector)
