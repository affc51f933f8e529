"""Which input was held over each sample interval, from the topics as they arrive.

The identifier needs, with encoder sample k, the input the plant held since
sample k-1: the command that answered sample k-1. The model-following
controller publishes it in ``mfc_state`` stamped with the sample it answered,
so pairing by stamp gives the right input however the topics interleave.
Without that controller (no ``mfc_state`` ever seen), or when it has stopped
answering, the latest ``motor_voltage`` stands in. No ROS here: the node feeds
stamps and values in and gets paired samples out.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from rotor_base.heli_inputs import collective_differential

Angles = tuple[float, float, float]
Pair = tuple[float, float]


@dataclass(frozen=True)
class PairedSample:
    """An encoder sample with the input held before it.

    Attributes
    ----------
    ns : int
        Stamp of the sample [ns].
    angles : (elevation, pitch, travel) [rad]
    u_held : (u1, u2) [V], collective and differential input held since the previous sample.
    errors : (e1, e2) [rad], the controller's tracking errors at the previous sample.
    """

    ns: int
    angles: Angles
    u_held: Pair
    errors: Pair


class InputPairing:
    """Pairs encoder samples with the held inputs.

    Parameters
    ----------
    max_pending : int
        Samples kept waiting for the controller's answer before the latest
        ``motor_voltage`` stands in (the controller has stopped or lost messages).
    """

    def __init__(self, max_pending: int = 50) -> None:
        self.max_pending = max_pending
        self.latest_u: Pair = (0.0, 0.0)
        self.errors: Pair = (0.0, 0.0)
        self.u_by_stamp: dict[int, Pair] = {}
        self.e_by_stamp: dict[int, Pair] = {}
        self.pending: deque[tuple[int, Angles]] = deque()
        self.prev_ns: int | None = None
        self.seen_state = False
        self.unpaired = 0
        collective_differential(0.0, 0.0)   # compile now, not at the first command

    def command(self, vf: float, vb: float) -> None:
        """A ``motor_voltage`` command (front, back) [V] was seen."""
        self.latest_u = collective_differential(vf, vb)

    def state(self, ns: int, e1: float, e2: float, vf: float, vb: float) -> list[PairedSample]:
        """The controller's answer to the sample stamped ``ns``; returns what it releases."""
        self.seen_state = True
        self.u_by_stamp[ns] = collective_differential(vf, vb)
        self.e_by_stamp[ns] = (e1, e2)
        return self._drain()

    def sample(self, ns: int, angles: Angles) -> list[PairedSample]:
        """An encoder sample; returns the samples now paired, in order."""
        self.pending.append((ns, angles))
        return self._drain()

    def _drain(self) -> list[PairedSample]:
        out: list[PairedSample] = []
        while self.pending:
            ns, angles = self.pending[0]
            prev = self.prev_ns
            if prev is None:
                u, e = (0.0, 0.0), (0.0, 0.0)
            elif prev in self.u_by_stamp:
                u, e = self.u_by_stamp[prev], self.e_by_stamp[prev]
            elif (not self.seen_state or len(self.pending) > self.max_pending
                  or any(k > prev for k in self.u_by_stamp)):
                # No answer to `prev`, and none will come: the controller publishes its
                # answers in order on one reliable topic, so one to a later sample means
                # that to `prev` was lost (a reader that had not yet matched the writer
                # drops what it sends). Waiting for it held every later sample 50 deep,
                # and a lock-step controller 5 s for each verdict (49 in a row).
                u, e = self.latest_u, self.errors
                self.unpaired += self.seen_state
            else:
                break                   # the controller's answer to `prev` is on its way
            self.pending.popleft()
            self.errors = e
            for old in [k for k in self.u_by_stamp if k <= (prev or 0)]:
                del self.u_by_stamp[old], self.e_by_stamp[old]
            self.prev_ns = ns
            out.append(PairedSample(ns, angles, u, e))
        return out
