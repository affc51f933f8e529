"""Whether a calibration can serve: the checks that refuse a useless fit (issue 24).

A fit is written only when it can be used: a parameter file whose intervals span
decades, whose model holds the rig at hover only beyond the amplifier, that was fitted
from a bag without excitation, or that predicts data it was not fitted to worse than the
nominal file does, would be taken for a calibrated rig by whoever builds a controller
from it. Such a fit is refused (``rotor_calibrate`` exits 3, the
report still written, the parameter file not). A fit whose residuals say the model's
structure does not match the rig is written with a warning. The thresholds are stated
here and in docs/calibration.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rotor_compose.calibration.data import RigRecord
from rotor_compose.calibration.fit import FitResult

#: A fitted parameter whose 95 % interval spans more than this factor (log-parameter
#: fits; two decades) is not determined by the data.
SPAN_FACTOR = 100.0
#: A linear fit's parameter (the helicopter's p): refused when its 95 % interval is wider
#: than this many times the largest of |fitted|, |nominal| and ``SCALE_FLOOR`` (the
#: floor of the fit's prior: p5, p11..p13 are 0 in the nominal file).
SPAN_LINEAR = 10.0
SCALE_FLOOR = 1e-3
#: No excitation: every command entry's standard deviation over the usable samples
#: below this [V] (the identification scenarios add +-0.4 V; a controller holding hover
#: moves its command by hundredths of a volt).
EXCITATION_STD = 0.05
#: The residuals' AR(1) covariance inflation above this (the emulator's own bags: about
#: 1.3; a rig unlike the model: 40) says the model's structure does not match the rig.
INFLATION_WARN = 10.0
#: Held out: refused when the fit's prediction cost on the held-out quarter exceeds the
#: nominal model's by more than this fraction (a nominal file that is already the rig,
#: as for an emulator bag of the nominal plant, is matched, not beaten, by a fit).
HELD_OUT_MARGIN = 0.05


@dataclass(frozen=True)
class Verdict:
    """Why a fit cannot serve (``refused``: empty when it can) and what to know about it
    (``warnings``)."""

    refused: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, list[str]]:
        """Plain data for JSON."""
        return {"refused": list(self.refused), "warnings": list(self.warnings)}


def judge(result: FitResult, records: Sequence[RigRecord],
          hover: dict[str, float] | str, limits: Sequence[tuple[float, float]],
          command_names: Sequence[str],
          held_out: tuple[float, float] | str | None = None) -> Verdict:
    """The verdict on a fit.

    Parameters
    ----------
    result : FitResult
        The fit.
    records : sequence of RigRecord
        The bags it was fitted from.
    hover : dict of str to float, or str
        The fitted model's hover voltage per command entry [V], or why it has none.
    limits : sequence of (float, float)
        The contract's voltage limits per command entry [V].
    command_names : sequence of str
        The command entries' names, for the messages.
    held_out : (float, float) or str, optional
        The prediction cost on the held-out part of the bags of the nominal model and of
        a fit to the rest, or why it could not be judged (a warning).
    """
    refused = [*_intervals(result), *_hover(hover, limits, command_names),
               *_excitation(records, command_names)]
    warnings = []
    if isinstance(held_out, tuple):
        nominal, fitted = held_out
        if not fitted <= nominal * (1.0 + HELD_OUT_MARGIN):
            refused.append(f"on data it was not fitted to (the last quarter of each bag) the "
                           f"fit predicts worse than the nominal model: cost {fitted:.4g} "
                           f"against {nominal:.4g} (at most {100 * HELD_OUT_MARGIN:g} % "
                           "more)")
    elif isinstance(held_out, str):
        warnings.append(f"the prediction on held-out data was not judged: {held_out}")
    if result.inflation > INFLATION_WARN:
        rho = (result.inflation - 1.0) / (result.inflation + 1.0)
        warnings.append(
            f"the residuals are correlated in time (AR(1) coefficient {rho:.3f}, covariance "
            f"inflation {result.inflation:.3g}, above {INFLATION_WARN:g}): the model's "
            "structure does not match the rig (motor lag, nonlinear thrust, friction it "
            "lacks); the intervals are widened for it, but a controller file generated "
            "from this one inherits the mismatch: check it on the rig before trusting it")
    return Verdict(refused, warnings)


def _intervals(result: FitResult) -> list[str]:
    out = []
    for n, v, a, lo, hi in zip(result.names, result.value, result.nominal, result.low,
                               result.high, strict=True):
        short = n.rsplit(".", 1)[-1]
        if not (math.isfinite(lo) and math.isfinite(hi)):
            out.append(f"{short}'s 95 % interval is [{lo:.3g}, {hi:.3g}]: not finite")
        elif result.linear:
            scale = max(abs(v), abs(a), SCALE_FLOOR)
            if hi - lo > SPAN_LINEAR * scale:
                out.append(f"{short}'s 95 % interval [{lo:.4g}, {hi:.4g}] is "
                           f"{(hi - lo) / scale:.3g} times its size (at most "
                           f"{SPAN_LINEAR:g}): the data do not determine it")
        elif lo > 0 and hi / lo > SPAN_FACTOR:
            out.append(f"{short}'s 95 % interval [{lo:.3g}, {hi:.3g}] spans "
                       f"{math.log10(hi / lo):.1f} decades (at most "
                       f"{math.log10(SPAN_FACTOR):g}): the data do not determine it")
    return out


def _hover(hover: dict[str, float] | str, limits: Sequence[tuple[float, float]],
           names: Sequence[str]) -> list[str]:
    if isinstance(hover, str):
        return [f"the fitted model has no hover point: {hover}"]
    out = []
    for name, (lo, hi) in zip(names, limits, strict=True):
        v = hover.get(name)
        if v is not None and not lo <= v <= hi:
            out.append(f"the fitted model hovers at {name} {v:.3f} V, beyond the "
                       f"amplifier's [{lo:g}, {hi:g}] V")
    return out


def _excitation(records: Sequence[RigRecord], names: Sequence[str]) -> list[str]:
    usable = [r.u[r.valid] for r in records if r.valid.any()]
    if not usable:
        return []
    spread = np.std(np.concatenate(usable), axis=0)
    if not np.all(spread < EXCITATION_STD):
        return []
    return ["no excitation in the bags: the commands' standard deviation is "
            + ", ".join(f"{n} {s:.3f} V" for n, s in zip(names, spread, strict=False))
            + f" (at least {EXCITATION_STD:g} V on one needed; record the identification "
            "scenario)"]
