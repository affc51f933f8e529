"""An LQR with integral action for the TRMS, in volts: the example of docs/controllers.md.

    PYTHONPATH=. rotor_sim trms --controller examples.trms_lqr:TrmsLqr
    PYTHONPATH=. rig trms --controller examples.trms_lqr:TrmsLqr --mode lockstep

Written as a student would write one: it imports no plant model. Its gains come from
``examples/trms_lqr.yaml``, designed by ``rotor_analysis trms --lqr-config`` from the rig's
linearisation in volts (rotor_compose.analysis.lqr_design); it knows the rig only through the
:class:`~rotor_base.protocols.ControllerContext` (encoder offsets, sample period, limits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from rotor_base.protocols import ControllerContext, Sample

GAINS = Path(__file__).with_name("trms_lqr.yaml")


@dataclass(frozen=True)
class LqrOutput:
    """The command and whether the law asked for more than the limits."""

    voltage: tuple[float, ...]
    saturated: bool
    status: str = "ok"


class TrmsLqr:
    """``u = u0 - K [x - x0; integral of (pitch, yaw)]``, clipped to the limits.

    The state is estimated from the sample: angles from the encoders plus the offsets,
    their rates from the encoders' differences through a first-order low-pass (the
    encoders count 4096 per revolution: one count in 2 ms is 0.77 rad/s), the rotor
    speeds from the tachometers. The integrals stop while the command is clipped
    (anti-windup).

    Parameters
    ----------
    ctx : ControllerContext
        What the rig says of itself before the run.
    gains : path, optional
        The design (default ``examples/trms_lqr.yaml``).
    """

    def __init__(self, ctx: ControllerContext, gains: str | Path = GAINS) -> None:
        with open(gains, encoding="utf-8") as f:
            g = yaml.safe_load(f)
        self.K = np.array([g["K_main"], g["K_tail"]], dtype=float)       # (2, 8)
        self.x0 = np.array(g["x0"], dtype=float)                         # (6,)
        self.u0 = np.array(g["u0"], dtype=float)                         # (2,) [V]
        self.offsets = np.array(ctx.encoder_offsets, dtype=float)        # (2,) [rad]
        self.ts = ctx.sample_period
        self.low, self.high = np.array(ctx.voltage_limits, dtype=float).T
        self.smooth = math.exp(-float(g["rate_cutoff"]) * self.ts)
        self.previous: np.ndarray | None = None
        self.rates = np.zeros(2)
        self.integral = np.zeros(2)

    def command_for(self, sample: Sample) -> LqrOutput:
        """The command answering ``sample`` (angles [rad], speeds [rad/s])."""
        angles = np.array(sample.angles) + self.offsets
        if self.previous is not None:
            raw = (angles - self.previous) / self.ts
            self.rates = self.smooth * self.rates + (1.0 - self.smooth) * raw
        self.previous = angles
        x = np.concatenate([angles, self.rates, sample.speeds])
        u = self.u0 - self.K @ np.concatenate([x - self.x0, self.integral])
        v = np.clip(u, self.low, self.high)
        saturated = bool(np.any(v != u))
        if not saturated:
            self.integral += angles * self.ts
        return LqrOutput(tuple(float(a) for a in v), saturated)
