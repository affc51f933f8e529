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

A command lost on its way while the samples flow (``faults.command_loss``) is not seen
here: only the plant knows it (its ``watchdog_trips``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rotor_base.paramspec import spec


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

    def before_answer(self, law: Any, t: float) -> bool:
        """Call before ``law`` answers the sample at ``t`` [s]: if the motors were held
        since the last answer, tell the law (its ``motors_held``, when it has one).

        Returns
        -------
        bool
            Whether the motors were held (counted in :attr:`count`).
        """
        if self.t_last is None or not t - self.t_last > self.after:
            return False
        self.count += 1
        hook = getattr(law, "motors_held", None)
        if callable(hook):
            hook(self.t_last + self.after, t)
        return True

    def answered(self, t: float) -> None:
        """The law's command for the sample at ``t`` [s] went to the plant."""
        self.t_last = t
