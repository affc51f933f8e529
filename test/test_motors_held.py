"""The law is told when the plant's watchdog held the motors (rotor_base.motors_held), and
our laws recover from a stall with it (issue 22, point 6)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import CONFIG

from rotor_base.motors_held import MotorsHeld
from rotor_base.paramspec import load_ros_params
from rotor_compose.simulation import heli_loop, trms_loop
from rotor_compose.simulation.cli import scenario_for


class Law:
    def __init__(self) -> None:
        self.held: list[tuple[float, float]] = []

    def motors_held(self, t_from: float, t_to: float) -> None:
        self.held.append((t_from, t_to))


def _answer_at(watch: MotorsHeld, law: object, times: list[float]) -> list[bool]:
    out = []
    for t in times:
        out.append(watch.before_answer(law, t))
        watch.answered(t)
    return out


def test_a_gap_longer_than_the_watchdog_time_is_told_once_with_its_span() -> None:
    # Times exact in binary, so that "longer than" is not a question of rounding.
    law, watch = Law(), MotorsHeld(0.125)
    told = _answer_at(watch, law, [0.0, 0.0625, 0.125, 0.75, 0.8125, 0.9375])
    assert told == [False, False, False, True, False, False]
    assert law.held == [(0.25, 0.75)]          # off from the last answer + 0.125 s
    assert watch.count == 1
    # A gap of exactly the watchdog time is not one (the plant trips after it).
    assert _answer_at(watch, law, [1.0625]) == [False]


def test_a_law_without_the_hook_is_left_alone_and_a_nan_stamp_is_no_gap() -> None:
    watch = MotorsHeld(0.1)
    assert _answer_at(watch, object(), [0.0, 1.0]) == [False, True]   # counted, no call
    law = Law()
    assert not watch.before_answer(law, math.nan)
    assert law.held == []


def _deviation(run: np.ndarray, base: np.ndarray, cols: list[int], lo: float,
               hi: float) -> float:
    """RMS distance [rad] of ``run`` from ``base`` (the run without the stall) on
    [lo, hi) s, over the angle columns ``cols``."""
    t = run[:, 0]
    m = (t >= lo) & (t < hi)
    d = [run[m, c] - np.interp(t[m], base[:, 0], base[:, c]) for c in cols]
    return float(np.sqrt(np.mean(np.sum(np.square(d), axis=0))))


def _heli(stall: tuple[float, float] | None) -> np.ndarray:
    sc = scenario_for("heli3dof", "paper_comparison", 40.0)
    if stall:
        sc = dataclasses.replace(sc, plant={**sc.plant,
                                            "faults.encoder_dropout": list(stall)})
    setup = heli_loop.setup_run(load_ros_params(CONFIG / "heli3dof.yaml", "heli3dof_node"),
                                load_ros_params(CONFIG / "mfc.yaml", "mfc_node"),
                                load_ros_params(CONFIG / "rls.yaml", "rls_node"), sc, 0,
                                "none")
    return heli_loop.run_closed_loop(setup)


@pytest.mark.parametrize("stall", [0.5, 1.0, 1.5])
def test_the_helicopter_returns_to_its_path_after_a_stall(stall: float) -> None:
    """Samples stop for ``stall`` s at t = 20 s (the watchdog turns the motors off, the arm
    falls) on a plant off the controller's model. Measured with the hook: 5-10 s after the
    stall within 0.03-0.06 rad of the run without it and no command at a limit; 10-19 s
    after, within 0.001 rad. Without it (mfc_node before): after 1 s, 42 % of the front
    motor's commands at a limit and 0.51 rad away 10-19 s after (the travel wandered)."""
    base, run = _heli(None), _heli((20.0, 20.0 + stall))
    c = {k: i for i, k in enumerate(heli_loop.COLUMNS)}
    end = 20.0 + stall
    t = run[:, 0]
    late = (t >= end + 5.0) & (t < end + 10.0)
    front = run[late, c["voltage_front"]]
    assert np.mean((front <= 0.0) | (front >= 5.0)) < 0.02
    assert _deviation(run, base, [c["elevation"], c["travel"]], end + 10.0, end + 19.0) < 0.01


def test_the_trms_returns_to_its_path_after_a_stall() -> None:
    """TSMC recovers with or without being told (measured: within 0.006 rad of the run
    without the stall from 5 s after it, for stalls of 0.15-1.5 s)."""
    plant = load_ros_params(CONFIG / "trms.yaml", "trms_node")
    tsmc = load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node")
    runs = []
    for stall in (None, [8.0, 9.0]):
        sc = scenario_for("trms", "start_offset", 16.0)
        if stall:
            sc = dataclasses.replace(sc, plant={**sc.plant, "faults.encoder_dropout": stall})
        runs.append(trms_loop.run_closed_loop(trms_loop.setup_run(plant, tsmc, sc, 0)))
    c = {k: i for i, k in enumerate(trms_loop.COLUMNS)}
    assert _deviation(runs[1], runs[0], [c["pitch"], c["yaw"]], 14.0, 16.0) < 0.01
