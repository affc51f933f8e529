"""Filtered differentiator of sampled angles.

The helicopter paper's (16)/(17): ``G(s) = alpha s / (s + alpha)`` discretised
with ``s = (1 - z^-1) / Ts`` (backward Euler), giving

    y(k) = (y(k-1) + alpha (u(k) - u(k-1))) / (alpha Ts + 1).

The sample interval is taken from the measurements' time stamps, so a missed
sample (interval 2 Ts) is handled as the continuous filter would.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rotor_plant.errors import ConfigError

Array = NDArray[np.float64]


class FilteredDifferentiator:
    """Backward-Euler ``alpha s / (s + alpha)`` on a vector of signals.

    Parameters
    ----------
    alpha : float
        Filter bandwidth [rad/s], > 0.
    size : int
        Number of signals.
    """

    def __init__(self, alpha: float, size: int) -> None:
        if not alpha > 0:
            raise ConfigError(f"differentiator alpha = {alpha!r}: expected a number > 0")
        self.alpha = alpha
        self.size = size
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next sample starts the filter at zero rate."""
        self._u: Array | None = None
        self.y = np.zeros(self.size)

    def step(self, u: Array, dt: float) -> Array:
        """Feed sample ``u`` (shape (size,)) taken ``dt`` s after the previous one.

        Returns the filtered derivative, shape (size,), in units of ``u`` per second.
        """
        u = np.asarray(u, dtype=float)
        if self._u is None or dt <= 0:
            self._u = u.copy()
            return self.y
        self.y = (self.y + self.alpha * (u - self._u)) / (self.alpha * dt + 1.0)
        self._u = u.copy()
        return self.y
