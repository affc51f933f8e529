"""A PD law for the toy: hold the angle at the rig's zero."""

from __future__ import annotations

from typing import Any

from rotor_base.protocols import ControllerContext


class ToyPd:
    """u = -kp (angle) - kd (rate), the rate from two readings."""

    def __init__(self, ctx: ControllerContext) -> None:
        self.offset = ctx.encoder_offsets[0]
        self.lo, self.hi = ctx.voltage_limits[0]
        self.last: tuple[float, float] | None = None

    def command_for(self, sample: Any) -> tuple[float, ...]:
        """The command for one sample [V]."""
        angle = sample.angles[0] + self.offset
        rate = 0.0 if self.last is None else (angle - self.last[1]) / max(
            sample.t - self.last[0], 1e-6)
        self.last = (sample.t, angle)
        return (min(max(-4.0 * angle - 0.2 * rate, self.lo), self.hi),)
