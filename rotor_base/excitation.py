"""Identification excitation: a bounded, seeded test signal added to a controller's command.

An identification experiment (docs/calibration.md) needs inputs richer than a
regulator's: the controller keeps the rig near its operating point and away
from its stops, and this signal, added to each motor command before the
controller's clamp, shakes it over a band of frequencies. It is a pure
function of time and of its parameters (seeded), so a lock-step run over DDS
and an offline run give the same signal, and a reviewer can recompute it from
the controller's parameters stored in the bag.

Two kinds:

* ``prbs``: each channel holds +amplitude or -amplitude for ``bit_time``
  seconds, the signs drawn from the seeded generator (a random binary signal,
  flat spectrum up to about ``0.44 / bit_time`` Hz);
* ``multisine``: ``n_sines`` sines log-spaced over ``[f_low, f_high]`` Hz with
  seeded random phases, their sum scaled so that its peak over the window is
  ``amplitude`` (and clipped there, so it never exceeds it).

The signal is zero outside ``[start, end)`` and ramps in and out over
``ramp`` seconds so it does not kick the rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rotor_base.errors import ConfigError
from rotor_base.paramspec import spec

KINDS = ("none", "prbs", "multisine")


@dataclass(frozen=True)
class ExcitationParams:
    """A test signal added to the motor commands (``kind: none`` = off)."""

    kind: str = spec("none", "test signal added to the motor commands: none, prbs or "
                     "multisine", choices=KINDS)
    amplitude: tuple[float, ...] = spec((0.0, 0.0), "peak of the signal on each motor "
                                        "command [V] (one per motor)")
    start: float = spec(0.0, "time the signal begins [s of controller time from the first "
                        "sample]", low=0.0)
    end: float = spec(0.0, "time the signal ends [s]", low=0.0)
    ramp: float = spec(1.0, "linear fade-in and fade-out [s]", low=0.0, high=60.0)
    bit_time: float = spec(0.2, "prbs: hold time of one random sign [s]", positive=True)
    f_low: float = spec(0.05, "multisine: lowest frequency [Hz]", positive=True)
    f_high: float = spec(2.0, "multisine: highest frequency [Hz]", positive=True)
    n_sines: int = spec(12, "multisine: number of sines per channel", low=1, high=1000)
    seed: int = spec(0, "seed of the random signs or phases", low=0)

    def __post_init__(self) -> None:
        if self.kind == "none":
            return
        if any(not math.isfinite(a) or a < 0 for a in self.amplitude):
            raise ConfigError(f"parameter 'excitation.amplitude' = {list(self.amplitude)}: "
                              "expected finite numbers >= 0 [V]")
        if self.end <= self.start:
            raise ConfigError(f"parameters 'excitation.start' = {self.start} and '.end' = "
                              f"{self.end}: expected end > start")
        if self.f_high < self.f_low:
            raise ConfigError(f"parameters 'excitation.f_low' = {self.f_low} and '.f_high' = "
                              f"{self.f_high}: expected f_low <= f_high")


class Excitation:
    """The signal of :class:`ExcitationParams`, evaluated at controller times.

    Parameters
    ----------
    params : ExcitationParams
    channels : int
        Number of motor commands; ``params.amplitude`` must have this many entries.

    Raises
    ------
    ConfigError
        ``amplitude`` of the wrong length (when the signal is on).
    """

    def __init__(self, params: ExcitationParams, channels: int) -> None:
        self.params = params
        self.channels = channels
        self.active = params.kind != "none" and any(a > 0 for a in params.amplitude)
        if params.kind != "none" and len(params.amplitude) != channels:
            raise ConfigError(f"parameter 'excitation.amplitude' has {len(params.amplitude)} "
                              f"numbers: expected {channels} (one per motor)")
        rng = np.random.default_rng(params.seed)
        self._amp = np.zeros(channels)
        self._signs = np.zeros((0, channels))
        self._freqs = np.zeros(0)
        self._phases = np.zeros((0, channels))
        self._peak = np.ones(channels)
        if not self.active:
            return
        self._amp = np.asarray(params.amplitude, dtype=float)
        if params.kind == "prbs":
            bits = math.ceil((params.end - params.start) / params.bit_time) + 1
            self._signs = np.where(rng.random((bits, channels)) < 0.5, -1.0, 1.0)
        else:
            self._freqs = np.geomspace(params.f_low, params.f_high, params.n_sines)
            self._phases = rng.uniform(0.0, 2 * math.pi, (params.n_sines, channels))
            # The sum's peak over the window, on a grid 50 points per fastest period
            # (at most 10^5 points): dividing by it puts the peak at the amplitude.
            span = params.end - params.start
            grid = np.linspace(0.0, span, int(min(1e5, max(100, 50 * params.f_high * span))))
            peak = np.abs(self._sum(grid)).max(axis=0)
            self._peak = np.where(peak > 0, peak, 1.0)

    def envelope(self, t: float) -> float:
        """Fade factor in [0, 1] at time ``t`` [s] (0 outside ``[start, end)``)."""
        p = self.params
        if not self.active or t < p.start or t >= p.end:
            return 0.0
        if p.ramp <= 0:
            return 1.0
        return min(1.0, (t - p.start) / p.ramp, (p.end - t) / p.ramp)

    def value(self, t: float) -> NDArray[np.float64]:
        """The signal at time ``t`` [s] since the first sample, shape (channels,) [V].

        Each entry is bounded by its ``amplitude``.
        """
        w = self.envelope(t)
        if w == 0.0:
            return np.zeros(self.channels)
        tau = t - self.params.start
        if self.params.kind == "prbs":
            k = min(int(tau / self.params.bit_time), len(self._signs) - 1)
            return w * self._amp * self._signs[k]
        return w * self._amp * np.clip(self._sum(tau) / self._peak, -1.0, 1.0)

    def _sum(self, tau: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """The sum of the sines at ``tau`` [s]: shape (channels,) for a scalar, (N, channels)
        for an array of N times (the peak search evaluates the whole grid at once)."""
        tau = np.asarray(tau, dtype=float)
        arg = 2 * math.pi * self._freqs.reshape((-1,) + (1,) * tau.ndim + (1,)) \
            * tau[..., None] + self._phases.reshape(
                (len(self._freqs),) + (1,) * tau.ndim + (self.channels,))
        return np.asarray(np.sin(arg).sum(axis=0), dtype=float)
