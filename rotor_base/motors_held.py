"""Telling a control law that the plant's watchdog held its motors.

A plant turns its motors off when no valid command has come for its watchdog time
(``command_timeout``, 0.1 s on the emulator: :attr:`rotor_base.contract.RigContract.
watchdog_timeout`). A controller that has answered nothing for longer than that (the
samples stopped: a stalled driver, a dropout, a frozen controller) meets, at the next
sample, a rig that has been coasting with its motors off while the law's own state
(estimators fed with the commands it sent, a reference model that ran on, rate limiters
at the old voltage) says otherwise. Left alone, our model-following law went bang-bang
after a stall of 0.5 s and had not recovered 20 s after one of 1 s (issue 22).

:class:`MotorsHeld` watches the stamps of the samples a law answers and, before the
first answer after such a gap, calls the law's optional hook::

    def motors_held(self, t_from: float, t_to: float) -> None: ...

(``t_from``: when the plant's watchdog turned the motors off, ``t_to``: the sample about
to be answered, both rig time [s]). The controller kit's shell and every offline loop
call it in the same place and from the stamps alone, so a lock-step run over DDS and
``rotor_sim`` stay the same run sample for sample.

A command lost on its way while the samples flow (``faults.command_loss``, a link that
drops commands) leaves no gap in the stamps: only the plant knows. Its diagnostics say so
(``held_from``, ``held_to``: the span its watchdog last held the motors, published at
once when they come on again; docs/contract.md), and :meth:`MotorsHeld.plant_held` takes
that span: the law is told before its next answer, unless a gap told it already. Over
DDS the span comes on the diagnostics topic, not with the samples; in lock-step the
plant publishes it before the next sample, so a lock-step run and ``rotor_sim`` are the
same run unless it arrives after that sample (tested: it did not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rotor_base.paramspec import spec
from rotor_base.stamps import stamp_seconds


@dataclass(frozen=True)
class MotorsHeldParams:
    """When a controller node tells its law that the motors were held."""

    motors_held_after: float = spec(0.1, "the plant's watchdog time, its command_timeout "
                                    "[s]: after answering no sample for longer, the law "
                                    "is told the motors were off (its motors_held hook)",
                                    low=0.001, high=60.0)


class MotorsHeld:
    """Watch the answered samples' stamps for gaps longer than the plant's watchdog time.

    Parameters
    ----------
    after : float
        The plant's watchdog time [s]: a gap longer than this between two answered
        samples means the motors were off.
    """

    def __init__(self, after: float) -> None:
        self.after = after
        self.t_last: float | None = None
        self.count = 0
        self.told_to = -math.inf                       # the end of the last span told
        self.pending: tuple[float, float] | None = None   # the plant's, not yet told

    def plant_held(self, t_from: float, t_to: float) -> None:
        """The plant says its watchdog held the motors from ``t_from`` to ``t_to`` [s,
        the samples' stamps]: tell the law before its next answer, unless a gap in the
        stamps told it of that span already (``t_to`` not after the last span told)."""
        if t_to > self.told_to and (self.pending is None or t_to > self.pending[1]):
            self.pending = (t_from, t_to)

    def plant_said(self, held_ns: tuple[int, int] | None) -> None:
        """:meth:`plant_held` of a plant core's ``held`` (stamps [ns], None: none yet):
        what an offline loop calls before each answer, as the shell hears the plant."""
        if held_ns is not None:
            self.plant_held(stamp_seconds(held_ns[0]), stamp_seconds(held_ns[1]))

    def before_answer(self, law: Any, t: float) -> bool:
        """Call before ``law`` answers the sample at ``t`` [s]: if the motors were held
        since the last answer, tell the law (its ``motors_held``, when it has one).

        Returns
        -------
        bool
            Whether the motors were held (counted in :attr:`count`).
        """
        span = None
        if self.t_last is not None and t - self.t_last > self.after:
            span = (self.t_last + self.after, t)
        elif self.pending is not None and self.pending[1] > self.told_to:
            span = self.pending
        self.pending = None
        if span is None:
            return False
        self.count += 1
        self.told_to = max(self.told_to, span[1])
        hook = getattr(law, "motors_held", None)
        if callable(hook):
            hook(*span)
        return True

    def answered(self, t: float) -> None:
        """The law's command for the sample at ``t`` [s] went to the plant."""
        self.t_last = t
