"""An LQR with integral action for the 3-DOF helicopter, in volts: the helicopter's
example of docs/controllers.md.

    PYTHONPATH=. rotor_sim heli3dof --controller examples.heli_lqr:HeliLqr
    PYTHONPATH=. rig heli3dof --controller examples.heli_lqr:HeliLqr --mode lockstep

Written as a student would write one: it imports no plant model. Its gains come from
``examples/heli_lqr.yaml``, designed by ``rotor_analysis heli3dof --lqr-config`` from the
rig's linearisation about hover in volts (rotor_compose.analysis.lqr_design); it knows the rig
only through the :class:`~rotor_base.protocols.ControllerContext`: the sample period, the
limits and the scenario's reference, which it follows through
:class:`~rotor_base.reference_model.TrackingReference` (the reference model's outputs and
their rates are its set-points; pitch is steered to 0 about them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from rotor_base.protocols import ControllerContext, Sample
from rotor_base.reference_model import TrackingReference

GAINS = Path(__file__).with_name("heli_lqr.yaml")


@dataclass(frozen=True)
class LqrOutput:
    """The command and whether the law asked for more than the limits."""

    voltage: tuple[float, ...]
    saturated: bool
    status: str = "ok"


class HeliLqr:
    """``u = u0 - K [x - x_ref; integrals of the elevation and travel errors]``, clipped.

    The state is (elevation, its rate, pitch, its rate, travel, its rate): the angles from
    the encoders, the rates from their differences through a first-order low-pass. The
    reference ``x_ref`` is the reference model's elevation and travel with their rates,
    pitch and its rate 0. The integrals stop while the command is clipped (anti-windup).

    Parameters
    ----------
    ctx : ControllerContext
        What the rig says of itself before the run (``ctx.reference``: the scenario's).
    gains : path, optional
        The design (default ``examples/heli_lqr.yaml``).
    """

    def __init__(self, ctx: ControllerContext, gains: str | Path = GAINS) -> None:
        with open(gains, encoding="utf-8") as f:
            g = yaml.safe_load(f)
        self.K = np.array([g["K_front"], g["K_back"]], dtype=float)      # (2, 8)
        self.u0 = np.array(g["u0"], dtype=float)                         # (2,) [V]
        self.ts = ctx.sample_period
        self.low, self.high = np.array(ctx.voltage_limits, dtype=float).T
        self.smooth = math.exp(-float(g["rate_cutoff"]) * self.ts)
        # Without a reference in the context the reference comes with each sample
        # (command_with: the graph's reference topic, examples/heli_lqr_node.py).
        self.ref = TrackingReference(ctx.reference) if ctx.reference is not None else None
        self.previous: np.ndarray | None = None
        self.rates = np.zeros(3)
        self.integral = np.zeros(2)

    def command_for(self, sample: Sample) -> LqrOutput:
        """The command answering ``sample`` (elevation, pitch, travel [rad])."""
        if self.ref is None:
            raise ValueError("HeliLqr.command_for needs the scenario's reference in its "
                             "context (ctx.reference); without it, call command_with")
        r = self.ref.step(sample.t, float(sample.angles[0]), float(sample.angles[2]))
        return self.command_with(sample, r.outputs, r.rates)

    def command_with(self, sample: Sample, outputs: Sequence[float],
                     rates: Sequence[float]) -> LqrOutput:
        """The command answering ``sample`` with the reference given: ``outputs`` the
        reference model's elevation and travel [rad], ``rates`` theirs [rad/s] (what
        ``/heli3dof/reference`` carries; ``examples/heli_lqr_node.py``)."""
        angles = np.array(sample.angles, dtype=float)
        if self.previous is not None:
            raw = (angles - self.previous) / self.ts
            self.rates = self.smooth * self.rates + (1.0 - self.smooth) * raw
        self.previous = angles
        e = np.array([angles[0] - outputs[0], self.rates[0] - rates[0], angles[1],
                      self.rates[1], angles[2] - outputs[1], self.rates[2] - rates[1]])
        u = self.u0 - self.K @ np.concatenate([e, self.integral])
        v = np.clip(u, self.low, self.high)
        saturated = bool(np.any(v != u))
        if not saturated:
            self.integral += e[[0, 4]] * self.ts
        return LqrOutput(tuple(float(a) for a in v), saturated)
