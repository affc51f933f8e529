"""The driver kit's rig-independent parts, free of ROS: the hardware interface a
back end implements, command validation and the steady-clock watchdog.

A back end (the emulator, a real rig's driver) implements :class:`Hardware`;
:class:`rotor_driver.shell_node.PlantShell` puts it on the topic contract and
adds what keeps a rig safe whatever the back end does (docs/drivers.md).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Protocol

from rotor_base.protocols import Sample

__all__ = ["CommandCounters", "CommandGuard", "Hardware", "Sample", "Watchdog"]


class Hardware(Protocol):
    """What a back end implements; the shell calls nothing else.

    Thread model: ``read_sample`` runs in the shell's sample thread; ``write`` and
    ``motors_off`` come from other threads, serialised by the shell (never two at
    once), concurrently with ``read_sample``.
    """

    #: Shown as the diagnostics' ``hardware_id`` (for example ``emulator``, a serial port).
    hardware_id: str
    #: Per command entry, the (lowest, highest) voltage the rig takes [V].
    voltage_limits: tuple[tuple[float, float], ...]
    #: Nominal sample period [s] (the contract's Ts).
    sample_period: float

    def open(self) -> None:
        """Connect to the rig; motors stay off."""

    def read_sample(self) -> Sample | None:
        """Block until the next sample and return it; ``None``: no sample this period
        (dropped), the shell calls again. Raise on a failure the back end cannot survive."""

    def write(self, volts: tuple[float, ...]) -> None:
        """Apply validated, clamped voltages [V]."""

    def motors_off(self) -> None:
        """Zero voltage now. Must work at any time, also after a failure."""

    def close(self) -> None:
        """Motors off, disconnect. Called once, on every exit path."""

    def applied_voltage(self) -> tuple[float, ...]:
        """The voltages [V] the rig holds now (what the diagnostics report)."""

    def status(self) -> dict[str, str]:
        """Back-end key-values added to the diagnostics (the shell's keys win)."""


@dataclass
class CommandCounters:
    """What the shell counts about commands (diagnostics keys of the contract)."""

    commands_valid: int = 0
    rejected_nonfinite: int = 0
    rejected_length: int = 0
    clamped: int = 0

    def as_dict(self) -> dict[str, int]:
        """Counter name to value."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class CommandGuard:
    """Validation of ``motor_voltage`` commands: reject, clamp, count.

    Parameters
    ----------
    limits : sequence of (float, float)
        Per entry, the (lowest, highest) voltage [V]; the command's length is its length.
    counters : CommandCounters, optional
        Where to count (default: counters of its own).

    The one validator of ``motor_voltage``: the kit's shell checks with it, and so does
    the emulator's plant core for the offline loops (``rotor_plant.plant_core``).
    """

    def __init__(self, limits: Sequence[tuple[float, float]],
                 counters: CommandCounters | None = None) -> None:
        self.limits = tuple((float(lo), float(hi)) for lo, hi in limits)
        # The shell's own, or a plant core's (which counts more, in the same object).
        self.counters = counters if counters is not None else CommandCounters()

    def check(self, values: Sequence[float]) -> tuple[str, tuple[float, ...] | None]:
        """Verdict (``ok``, ``clamped``, ``rejected_length``, ``rejected_nonfinite``) and
        the voltages to apply (``None`` when rejected: the previous voltage stays)."""
        if len(values) != len(self.limits):
            self.counters.rejected_length += 1
            return "rejected_length", None
        if not all(math.isfinite(v) for v in values):
            self.counters.rejected_nonfinite += 1
            return "rejected_nonfinite", None
        self.counters.commands_valid += 1
        out = tuple(min(max(float(v), lo), hi) for v, (lo, hi) in zip(values, self.limits,
                                                                        strict=True))
        if out != tuple(values):
            self.counters.clamped += 1
            return "clamped", out
        return "ok", out


class Watchdog:
    """Motors off after ``timeout`` seconds without a valid command, on a caller's
    steady clock (``time.monotonic``): independent of ROS time and of the sample loop.

    Armed (``active``) at start: the motors are off until the first valid command.
    A trip is counted when silence follows a valid command.
    """

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self.active = True
        self.trips = 0
        self._last = -math.inf
        self._lock = threading.Lock()

    def feed(self, now: float) -> None:
        """A valid command arrived at ``now`` [s]."""
        with self._lock:
            self._last = now
            self.active = False

    def expired(self, now: float) -> bool:
        """Whether the watchdog trips at ``now`` (True once per silence)."""
        with self._lock:
            if self.active or now - self._last <= self.timeout:
                return False
            self.active = True
            self.trips += 1
            return True

    def force(self) -> None:
        """Arm without counting a trip (a failure or the end of a run turned the motors off)."""
        with self._lock:
            self.active = True
            self._last = -math.inf


class HeldSpan:
    """The last span a watchdog held the motors, as sample stamps [ns]: off when it
    tripped (the last sample then), on again when a valid command came (the plant's
    ``held_from``, ``held_to``; docs/contract.md). The shell's and the emulator core's."""

    def __init__(self) -> None:
        self.last: tuple[int, int] | None = None
        self._off: int | None = None

    def off(self, stamp_ns: int) -> None:
        """The motors went off after the sample stamped ``stamp_ns`` (kept if already off)."""
        if self._off is None:
            self._off = stamp_ns

    def on(self, stamp_ns: int) -> bool:
        """A valid command turned them on at sample ``stamp_ns``; True when that closed a
        span (:attr:`last` is new)."""
        if self._off is None:
            return False
        self.last, self._off = (self._off, stamp_ns), None
        return True

    def cancel(self) -> None:
        """The motors are off by the shell's own decision (not a watchdog): no span."""
        self._off = None
