"""Commands paired with the samples they answer, from the order they arrive in.

``motor_voltage`` carries no stamp (docs/contract.md): a witness of the loop (``rig``'s
monitor live, ``bag_review`` from the recorder's receive times) pairs each command with
the newest sample it has seen when the command comes. In lock-step that is not enough:
the plant sends sample k+1 as soon as the answer to k reaches it, and the answer to k+1
can reach the witness before k+1 itself does (two topics, two paths). Measured: a fast
helicopter law over DDS had 142 of 1000 rows hold the next sample's command. So in
lock-step, where each sample gets one answer, a command that comes while the newest
sample has its answer already is held for the next sample. A controller that answers a
sample twice (a fault the plant counts, ``extra_answers``) shifts the pairs after it.
"""

from __future__ import annotations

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
        self.newest: int | None = None
        self._early: list[Any] = []

    def sample(self, ns: int) -> None:
        """A sample stamped ``ns`` [ns] came."""
        self.newest = ns
        if self._early and ns not in self.answers:
            self.answers[ns] = self._early.pop(0)

    def answer(self, command: Any) -> None:
        """A command came (before any sample: it answers none)."""
        if self.newest is None:
            return
        if self.lockstep and self.newest in self.answers:
            self._early.append(command)
        else:
            self.answers[self.newest] = command
