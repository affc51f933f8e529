"""The law is told when the plant's watchdog held the motors (rotor_base.motors_held), and
our laws recover from a stall with it (issue 22, point 6)."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIG, RIG_RUN_GUARD, ROOT, assert_lockstep_equals_sim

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


def test_the_plants_span_is_told_once_before_the_next_answer_unless_a_gap_told_it() -> None:
    """Commands lost while the samples flow leave no gap: the plant's word (its
    diagnostics' held_from, held_to) tells the law, once, before its next answer."""
    law, watch = Law(), MotorsHeld(0.125)
    _answer_at(watch, law, [0.0, 0.0625])
    watch.plant_held(0.0, 0.0625)
    assert _answer_at(watch, law, [0.125, 0.1875]) == [True, False]
    assert law.held == [(0.0, 0.0625)]
    watch.plant_held(0.0, 0.0625)                   # said again (the periodic status)
    assert _answer_at(watch, law, [0.25]) == [False]
    # A stall: the gap tells the law; the plant's span of it, ending at the sample the
    # gap was told at, is not told twice.
    assert _answer_at(watch, law, [1.0]) == [True]
    watch.plant_said((250_000_000, 1_000_000_000))
    assert _answer_at(watch, law, [1.0625]) == [False]
    assert law.held == [(0.0, 0.0625), (0.375, 1.0)]
    assert watch.count == 2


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


@functools.cache
def _heli(scenario: str, fault: str = "", span: tuple[float, ...] = ()) -> np.ndarray:
    sc = scenario_for("heli3dof", scenario, 40.0)
    if fault:
        sc = dataclasses.replace(sc, plant={**sc.plant, f"faults.{fault}": list(span)})
    setup = heli_loop.setup_run(load_ros_params(CONFIG / "heli3dof.yaml", "heli3dof_node"),
                                load_ros_params(CONFIG / "mfc.yaml", "mfc_node"),
                                load_ros_params(CONFIG / "rls.yaml", "rls_node"), sc, 0,
                                "none")
    return heli_loop.run_closed_loop(setup)


@pytest.mark.parametrize(("scenario", "fault", "held"), [
    ("paper_comparison", "encoder_dropout", 0.5), ("paper_comparison", "encoder_dropout", 1.5),
    ("nominal", "encoder_dropout", 0.7), ("paper_comparison", "command_loss", 0.5),
    ("nominal", "command_loss", 1.0)])
def test_the_helicopter_returns_to_its_path_after_the_motors_were_held(
        scenario: str, fault: str, held: float) -> None:
    """At t = 20 s the samples stop for ``held`` s (``encoder_dropout``: a stall; the law
    hears nothing) or every command is lost (``command_loss``: the samples flow, the plant
    tells the law); either way the watchdog turns the motors off and the arm falls.

    Measured (share of the front motor's commands at a limit over the 5 s after; RMS
    distance from the run without the fault 5-10 s after and 10-19 s after): 2-9 %,
    0.0012-0.0031 rad, 0.0007-0.0016 rad. Before (the reference model restarted at the
    arm's pose, Levant's bounds as for chatter; command loss not told): on the nominal
    plant 45 % (0.5 s stall) and 63 % (0.7 s), 0.061 and 0.094 rad 5-10 s after; command
    loss of 0.5 s on paper_comparison 47 % over the first 5 s."""
    span = (20.0, 20.0 + held) if fault == "encoder_dropout" else (20.0, 20.0 + held, 1.0)
    base, run = _heli(scenario), _heli(scenario, fault, span)
    c = {k: i for i, k in enumerate(heli_loop.COLUMNS)}
    end = 20.0 + held
    t = run[:, 0]
    soon = (t >= end) & (t < end + 5.0)
    front = run[soon, c["voltage_front"]]
    assert np.mean((front <= 0.0) | (front >= 5.0)) < 0.15
    angles = [c["elevation"], c["travel"]]
    assert _deviation(run, base, angles, end + 5.0, end + 10.0) < 0.01
    assert _deviation(run, base, angles, end + 10.0, end + 19.0) < 0.005


@pytest.mark.parametrize(("fault", "span"), [("encoder_dropout", [8.0, 9.0]),
                                             ("command_loss", [8.0, 9.0, 1.0])])
def test_the_trms_returns_to_its_path_after_the_motors_were_held(fault: str, span) -> None:
    """TSMC recovers from a stall or lost commands, told or not (measured: within 0.007
    rad of the run without the fault from 5 s after it, for 0.15-1.5 s of either)."""
    plant = load_ros_params(CONFIG / "trms.yaml", "trms_node")
    tsmc = load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node")
    runs = []
    for faulty in (False, True):
        sc = scenario_for("trms", "start_offset", 16.0)
        if faulty:
            sc = dataclasses.replace(sc, plant={**sc.plant, f"faults.{fault}": span})
        runs.append(trms_loop.run_closed_loop(trms_loop.setup_run(plant, tsmc, sc, 0)))
    c = {k: i for i, k in enumerate(trms_loop.COLUMNS)}
    assert _deviation(runs[1], runs[0], [c["pitch"], c["yaw"]], 14.0, 16.0) < 0.01


@pytest.mark.slow
def test_lost_commands_are_told_over_dds_as_rotor_sim_tells_them(ros_env, tmp_path) -> None:
    """The recovery scenario in lock-step over DDS: the plant's word that its watchdog
    held the motors while the samples flowed (its diagnostics, at once) reaches mfc_node
    before its next answer, as the offline loop tells the law; the rows are rotor_sim's
    to the bit (a law told one sample late would differ from there on)."""
    # 24 s, the 0.7 s stall's 350 samples not sent.
    info = assert_lockstep_equals_sim(ros_env, tmp_path, ["heli3dof", "--scenario",
                                                          "recovery"], (12000 - 350, 27))
    # Two trips (the lost commands, the stall), each told once: the stall by the gap,
    # the lost commands by the plant alone.
    assert (info["watchdog_trips"], info["motors_held"]) == (2, 2), info


@pytest.mark.slow
def test_lost_commands_are_told_in_real_time_too(ros_env, tmp_path) -> None:
    """Real time: the emulated rig's own watchdog (on rig time, as a firmware's) is the
    one lost commands trip; the shell reports its span at once, and mfc_node is told of
    both faults of the recovery scenario."""
    out = subprocess.run([sys.executable, "-m", "rotor_compose.bringup.cli", "heli3dof",
                          "--scenario", "recovery", "--duration", "14", "--json"],
                         env=ros_env, cwd=ROOT, capture_output=True, text=True,
                         timeout=RIG_RUN_GUARD, check=False)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    # Only the lost commands lie inside 14 s; the shell's own watchdog saw no silence.
    assert info["motors_held"] == 1, info
