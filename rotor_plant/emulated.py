"""The emulated rig as a :class:`rotor_driver.kit.Hardware` (real time), free of ROS.

:class:`EmulatedHardware` wraps a :class:`rotor_plant.plant_core.PlantCore`: the
sample clock is the wall clock, a command is applied when it arrives (the rig
first integrated up to that moment). The core keeps its own watchdog on rig
time, like a motor driver's firmware: a second link in the safety chain behind
the shell's steady-clock watchdog. Lock-step is not a hardware mode (a real
rig cannot wait): the emulator node drives the core itself then.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotor_base.contract import RigContract
from rotor_base.errors import ModelError
from rotor_base.protocols import Rig, sample_at
from rotor_base.stamps import stamp_ns
from rotor_driver.kit import Sample
from rotor_plant.plant_core import PlantCore

# How long before a sample's instant the sample clock wakes to prepare it [s].
_LEAD = 0.0003


@dataclass(frozen=True)
class PlantKind:
    """An emulated rig as its plant node and the offline loops build it: what a rig's
    registry entry names (``rotor_base.registry.RigEntry.plant``).

    Attributes
    ----------
    node_name : str
        The plant node's name (its section of the parameter file).
    contract : RigContract
    params : type
        The rig's frozen parameter dataclass (``rotor_base.paramspec`` fields).
    rig : callable
        ``rig(params, rng) -> Rig``: the emulated rig, seeded.
    reading : type
        Its reading, whose ``ANGLES`` and ``SPEEDS`` name the encoder and tachometer
        fields in the contract's joint order.
    """

    node_name: str
    contract: RigContract
    params: type
    rig: Callable[[Any, np.random.Generator], Rig]
    reading: type


def reading_sample(reading: Any, stamp: int) -> Sample:
    """A rig's reading as the driver kit's sample stamped ``stamp`` [ns]
    (:func:`rotor_base.protocols.sample_at`)."""
    return sample_at(stamp, reading)


def wait_until_ns(due_ns: int) -> None:
    """Sleep to ``due_ns`` (``time.time_ns`` base), the last 80 us spinning:
    ``time.sleep`` overshoots by 50-100 us here, a fifth of the timing budget
    (measured: 94 % of samples within 0.5 ms with sleep alone, 98 % with the spin)."""
    wait = (due_ns - time.time_ns()) * 1e-9
    if wait > 1e-4:
        time.sleep(wait - 8e-5)
    while time.time_ns() < due_ns:
        pass


class EmulatedHardware:
    """A rig model behind the hardware interface, on the wall clock.

    Parameters
    ----------
    core : PlantCore
        The rig's core (sampling, faults, rig-time watchdog).
    to_sample : callable
        ``to_sample(reading, stamp_ns) -> Sample``: the rig's reading as a sample.
    voltage_limits : tuple of (float, float)
        The motors' ranges [V].
    """

    hardware_id = "emulator"

    def __init__(self, core: PlantCore, to_sample: Callable[[Any, int], Sample],
                 voltage_limits: tuple[tuple[float, float], ...]) -> None:
        self.core = core
        self.rig = core.rig
        self.voltage_limits = voltage_limits
        self.sample_period = core.sample_period
        self.to_sample = to_sample
        self._lock = threading.Lock()
        self._pending: deque[Sample | None] = deque()
        self.t0_ns = 0

    @property
    def finished(self) -> bool:
        """The run reached ``stop_after``."""
        return self.core.finished

    def open(self) -> None:
        """Nothing to connect; the rig's clock starts with :meth:`start_clock`."""

    def start_clock(self) -> None:
        """Rig time 0 is now: the sample clock runs from here."""
        self.t0_ns = time.time_ns()

    def _rig_now(self) -> float:
        return (time.time_ns() - self.t0_ns) * 1e-9

    def _on_sample(self, t: float) -> None:
        check_state(self.rig)
        reading = self.core.sense(self.rig.read())
        self._pending.append(None if reading is None
                             else self.to_sample(reading, stamp_ns(t, self.t0_ns)))

    def read_sample(self) -> Sample | None:
        """Integrate to the next sample instant and return the sample at that instant.

        Wakes ``_LEAD`` before it, integrates and builds the sample, then holds it
        to its instant: the work is done before the deadline, not after it. A stall
        longer than a sample skips the missed ones (``missed_samples``).
        """
        if not self._pending:
            due_ns = self.t0_ns + round(self.core.next_sample * 1e9)
            wait = (due_ns - time.time_ns()) * 1e-9 - _LEAD
            if wait > 0:
                time.sleep(wait)
            with self._lock:
                if not self.core.finished:
                    self.core.advance_to(max(self._rig_now(), self.core.next_sample),
                                         self._on_sample)
        if not self._pending:
            return None
        sample = self._pending.popleft()
        if sample is not None:
            wait_until_ns(sample.stamp())
        return sample

    def write(self, volts: tuple[float, ...]) -> None:
        """Integrate to now, then hold ``volts`` (validated and clamped by the shell)."""
        with self._lock:
            if self.core.finished:
                return
            if self.t0_ns:                  # before the clock starts the rig stands still
                self.core.advance_to(self._rig_now(), self._on_sample)
            self.core.apply(volts)        # validated by the shell's guard

    def held(self) -> tuple[int, int] | None:
        """The last span the rig's own watchdog (the firmware's, on rig time) held the
        motors, as sample stamps [ns]: commands lost on the link trip it, not the
        shell's (the shell wrote them). None: none yet."""
        with self._lock:
            h = self.core.held
        return None if h is None else (h[0] + self.t0_ns, h[1] + self.t0_ns)

    def motors_off(self) -> None:
        """Zero voltage now."""
        with self._lock:
            self.core.motors_off()

    def close(self) -> None:
        """Motors off."""
        self.motors_off()

    def applied_voltage(self) -> tuple[float, ...]:
        """The rig's voltages [V]."""
        return tuple(self.rig.voltage)

    def status(self) -> dict[str, str]:
        """Rig time, end of run, the core's counters and fault windows."""
        return emulator_status(self.core)


def check_state(rig: Any) -> None:
    """Raise :class:`ModelError` when the rig's state is not finite.

    Absurd but valid parameters (``model.J_mr:=2e-9``) make RK4 diverge; the compiled
    quantiser then turns NaN into a huge finite reading instead of raising, so the
    state itself is checked before each sample.
    """
    x = np.asarray(rig.x, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ModelError(f"rig state not finite at rig time {rig.t:.6f} s: {x.tolist()} "
                         "(parameters that make the integration diverge?)")


def emulator_status(core: PlantCore) -> dict[str, str]:
    """Diagnostics key-values of an emulated rig's core (beyond the shell's)."""
    c = core.counters
    out = {"rig_time": f"{core.rig.t:.6f}", "finished": str(core.finished).lower(),
           "lockstep_timeouts": str(c.lockstep_timeouts),
           "missed_samples": str(c.missed_samples),
           "rig_watchdog_trips": str(c.watchdog_trips)}
    faults = core.faults
    out["faults_active"] = ",".join(faults.active(core.rig.t)) if faults else ""
    if faults is not None:
        out.update({k: str(v) for k, v in faults.counts.items()})
    return out
