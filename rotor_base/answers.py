"""Commands paired with the samples they answer, from the order they arrive in.

``motor_voltage`` carries no stamp (docs/contract.md): a witness of the loop (``rig``'s
monitor live, ``bag_review`` from a bag) pairs each command with a sample by the order
the two topics arrive in.

In real time a command answers the newest sample seen when it comes.

In lock-step that is not enough. The plant sends sample k+1 as soon as the answer to k
reaches it, and a witness receives the two topics by two paths: the answer to k+1 can
reach it before k+1 itself, and the answer to sample 0 before sample 0. Measured:
a fast helicopter law over DDS had 142 of 1000 rows hold the next sample's command;
after a rule that held an answer only while the newest sample had one already, a CI
run still paired every row with the next sample's command, the first answer having
come before the first sample. Lock-step gives each sample one answer, in order, so
there the i-th command answers the i-th sample, whatever the interleaving of the two
topics. Exact while the plant counts no ``lockstep_timeouts`` whose answer never came
and no ``extra_answers`` (both in rig's summary): each of those shifts the pairs after
it by one.
"""

from __future__ import annotations

from collections import deque
from typing import Any


class AnswerPairing:
    """Feed it the samples' stamps and the commands in the order they came.

    Parameters
    ----------
    lockstep : bool
        The run was in lock-step (one answer per sample, sample k+1 only after k's).

    Attributes
    ----------
    answers : dict of int to object
        Each command by the stamp [ns] of the sample it answers.
    """

    def __init__(self, lockstep: bool) -> None:
        self.lockstep = lockstep
        self.answers: dict[int, Any] = {}
        self._newest: int | None = None
        # Lock-step: the samples still without an answer and the commands still without
        # a sample, each in the order they came.
        self._unanswered: deque[int] = deque()
        self._unpaired: deque[Any] = deque()

    def sample(self, ns: int) -> None:
        """A sample stamped ``ns`` [ns] came."""
        self._newest = ns
        if self.lockstep:
            self._unanswered.append(ns)
            self._pair()

    def answer(self, command: Any) -> None:
        """A command came. In real time, one before any sample answers none."""
        if self.lockstep:
            self._unpaired.append(command)
            self._pair()
        elif self._newest is not None:
            self.answers[self._newest] = command

    def _pair(self) -> None:
        while self._unanswered and self._unpaired:
            self.answers[self._unanswered.popleft()] = self._unpaired.popleft()
