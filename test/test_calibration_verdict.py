"""A fit that cannot serve is refused (issue 24, point 3): rotor_calibrate exits 3 with one
line, writes the report and no parameter file; the thresholds of
rotor_compose.calibration.verdict."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from rotor_compose.calibration.data import RigRecord
from rotor_compose.calibration.fit import FitResult
from rotor_compose.calibration.verdict import judge

LIMITS = ((-2.5, 2.5), (-2.5, 2.5))
NAMES = ("main", "tail")


def _fit(low, high, value=(1.0, 1.0), linear=False, inflation=1.3) -> FitResult:
    n = len(low)
    nominal = np.array(value, dtype=float)          # fitted where the nominal file says
    return FitResult(tuple(f"model.p{i}" for i in range(n)), nominal, np.array(value),
                     np.array(low, dtype=float), np.array(high, dtype=float), np.zeros(n), [],
                     1.0, 0.5, inflation, 10, linear)


def _record(u_std: float) -> RigRecord:
    rng = np.random.default_rng(0)
    u = 1.0 + u_std * rng.standard_normal((1000, 2))
    return RigRecord(Path("x.mcap"), "trms", np.arange(1000) * 0.002, np.zeros((1000, 4)), u,
                     np.ones(1000, dtype=bool))


@pytest.mark.parametrize(("fit", "hover", "u_std", "refused"), [
    (_fit([0.8, 0.9], [1.2, 1.1]), {"main": 1.4, "tail": 0.7}, 0.4, []),   # a fit that serves
    (_fit([3e-30, 0.9], [9e22, 1.1]), {"main": 1.4, "tail": 0.7}, 0.4,
     ["p0's 95 % interval [3e-30, 9e+22] spans 52.5 decades (at most 2)"]),
    (_fit([0.8, 0.9], [1.2, 1.1]), {"main": 5.84, "tail": 0.7}, 0.4,
     ["the fitted model hovers at main 5.840 V, beyond the amplifier's [-2.5, 2.5] V"]),
    (_fit([0.8, 0.9], [1.2, 1.1]), "no equilibrium", 0.4,
     ["the fitted model has no hover point: no equilibrium"]),
    (_fit([0.8, 0.9], [1.2, 1.1]), {"main": 1.4, "tail": 0.7}, 0.01,
     ["no excitation in the bags: the commands' standard deviation is main 0.010 V, tail "
      "0.010 V"]),
    # A linear fit (the helicopter's): a parameter at 0 nominal is judged on the floor.
    (_fit([-0.002, 0.9], [0.002, 1.1], value=(0.0, 1.0), linear=True),
     {"main": 1.4, "tail": 0.7}, 0.4, []),
    (_fit([-0.5, 0.9], [0.5, 1.1], value=(0.0, 1.0), linear=True),
     {"main": 1.4, "tail": 0.7}, 0.4, ["p0's 95 % interval [-0.5, 0.5] is 1e+03 times its size"]),
])
def test_a_fit_that_cannot_serve_is_refused_for_its_reason(fit, hover, u_std, refused) -> None:
    verdict = judge(fit, [_record(u_std)], hover, LIMITS, NAMES)
    assert len(verdict.refused) == len(refused), verdict.refused
    for got, want in zip(verdict.refused, refused, strict=True):
        assert got.startswith(want), got


@pytest.mark.parametrize(("held_out", "refused", "warned"), [
    ((10.0, 4.0), False, False),      # predicts the data it never saw better than nominal
    ((10.0, 10.4), False, False),     # matches it: a nominal file that is the rig already
    ((10.0, 12.0), True, False),      # worse: refused
    ("bag 'x.mcap': no run of 3 s of usable samples", False, True),   # too short to judge
])
def test_the_prediction_on_held_out_data_is_judged(held_out, refused, warned) -> None:
    verdict = judge(_fit([0.8, 0.9], [1.2, 1.1]), [_record(0.4)], {"main": 1.4, "tail": 0.7},
                    LIMITS, NAMES, held_out)
    assert bool(verdict.refused) == refused, verdict
    assert bool(verdict.warnings) == warned, verdict
    if refused:
        assert verdict.refused[0].endswith("predicts worse than the nominal model: cost 12 "
                                           "against 10 (at most 5 % more)")


def test_residuals_correlated_in_time_are_a_warning_not_a_refusal() -> None:
    verdict = judge(_fit([0.8, 0.9], [1.2, 1.1], inflation=40.0), [_record(0.4)],
                    {"main": 1.4, "tail": 0.7}, LIMITS, NAMES)
    assert verdict.refused == []
    assert len(verdict.warnings) == 1
    assert "AR(1) coefficient 0.951, covariance inflation 40" in verdict.warnings[0]


@pytest.mark.slow
def test_rotor_calibrate_refuses_a_bag_without_excitation(recorded_runs, tmp_path) -> None:
    """The last 3 s of the shared TRMS run: the beam holding hover after the knock, nothing
    to identify from. Before: exit 0 and a model hovering at several volts."""
    import subprocess

    bag = recorded_runs("trms").bag
    out, report = tmp_path / "cal.yaml", tmp_path / "report"
    res = subprocess.run([sys.executable, "-m", "rotor_compose.calibration.cli", "trms",
                          str(bag), "--out", str(out), "--report", str(report), "--skip",
                          "5", "--json"], cwd=ROOT, capture_output=True, text=True,
                         timeout=600, check=False)
    assert res.returncode == 3, res.stderr
    assert res.stderr.count("\n") == 1
    assert res.stderr.startswith(f"rotor_calibrate: refused, {out} not written: ")
    assert not out.exists()
    assert not list(tmp_path.glob(".*trial*"))
    summary = json.loads(res.stdout)
    assert summary["verdict"]["refused"]
    assert summary["written"] == {}
    text = (report / "report.md").read_text()
    assert "## Refused: no parameter file written" in text
    assert json.loads((report / "report.json").read_text())["verdict"] == summary["verdict"]
