"""The TRMS + TSMC closed loop in one process, with no ROS (``rotor_sim trms``).

It runs the same plant core (:class:`PlantCore` around :class:`TrmsRig`) and
the same controller core (:class:`TsmcController`) as the nodes, in the same
order as the lock-step handshake over DDS: sample k, command answering k,
integrate to sample k+1. Same scenario and seed, same trajectory.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_base.metrics import chatter_summary, holding_windows, regulation_summary
from rotor_base.motors_held import MotorsHeld
from rotor_base.paramspec import build, split_params
from rotor_base.protocols import as_sample
from rotor_base.rt_sched import without_sched
from rotor_base.scenarios import Scenario
from rotor_compose.simulation.engine import emulated_plant, run_compiled, run_lockstep
from rotor_control.tsmc.controller import TsmcController, TsmcParams
from rotor_plant.plant_params import PlantNodeParams
from rotor_plant.trms.rig import TrmsReading, TrmsRig, TrmsRigParams

# Columns of a recorded run, one row per sample.
COLUMNS = ("t", "pitch", "yaw", "main_speed", "tail_speed", "voltage_main", "voltage_tail",
           "s1", "s2", "saturated")


@dataclass(frozen=True)
class TrmsRunSetup:
    """Validated parameters of one closed-loop run."""

    node: PlantNodeParams
    rig: TrmsRigParams
    tsmc: TsmcParams
    scenario: Scenario
    plant_flat: Mapping[str, Any]

    @property
    def law(self) -> Any:
        """The controller's parameters (what the engine asks of any run's law)."""
        return self.tsmc


@dataclass(frozen=True)
class TrmsPlantSetup:
    """The emulated plant of one run: what a plant node builds, whatever the controller."""

    node: PlantNodeParams
    rig: TrmsRigParams
    scenario: Scenario
    plant_flat: Mapping[str, Any]
    encoder_zero: tuple[float, float]   # the start pose's angles [rad]: reading + zero = angle


def setup_plant(plant_flat: Mapping[str, Any], scenario: Scenario, seed: int
                ) -> TrmsPlantSetup:
    """The plant file, the scenario's plant overrides and the seed, validated."""
    flat = {**without_sched(plant_flat), **scenario.plant, "seed": seed,
            "stop_after": scenario.duration}
    rig_flat, node_flat = split_params(TrmsRigParams, flat)
    rig = build(TrmsRigParams, rig_flat)
    zero = TrmsRig(rig, np.random.default_rng(0)).encoder_zero
    return TrmsPlantSetup(build(PlantNodeParams, node_flat), rig, scenario, flat,
                          (float(zero[0]), float(zero[1])))


def setup_run(plant_flat: Mapping[str, Any], tsmc_flat: Mapping[str, Any], scenario: Scenario,
              seed: int) -> TrmsRunSetup:
    """Combine the config files, the scenario and the seed into one run's parameters.

    The controller's encoder offsets are set to the start-up pose of the rig,
    where its incremental encoders read zero (a lab does this calibration by
    switching the rig on in a known pose).
    """
    plant = setup_plant(plant_flat, scenario, seed)
    tsmc = build(TsmcParams, {**without_sched(tsmc_flat), **scenario.controller,
                              "pitch_offset": plant.encoder_zero[0],
                              "yaw_offset": plant.encoder_zero[1]})
    return TrmsRunSetup(plant.node, plant.rig, tsmc, scenario, plant.plant_flat)


def run_closed_loop(setup: TrmsRunSetup, engine: str = "auto") -> NDArray[np.float64]:
    """Run the scenario; return one row per sample with the columns :data:`COLUMNS`.

    ``engine``: ``reference`` steps the plant core, the rig and the controller
    objects (the nodes' code path); ``compiled`` runs the same kernels in one
    compiled loop (:mod:`rotor_compose.simulation.trms_compiled`, bit-identical, about 30x
    faster); ``auto`` takes ``compiled`` when it covers the run (numba
    installed, no faults injected).
    """
    fast = run_compiled(engine, "rotor_compose.simulation.trms_compiled", setup)
    if fast is not None:
        return fast
    rig, core = emulated_plant(setup, TrmsRig, TrmsReading)
    ctrl = TsmcController(setup.tsmc)
    held = MotorsHeld(setup.node.command_timeout)   # as the controller kit's shell does
    rows: list[tuple[float, ...]] = []

    def answer(t: float, r: TrmsReading) -> tuple[float, ...]:
        held.plant_said(core.held)
        held.before_answer(ctrl, t)
        out = ctrl.command_for(as_sample(t, r))
        held.answered(t)
        rows.append((t, r.pitch, r.yaw, r.main_speed, r.tail_speed, *out.voltage,
                     float(out.xi[0]), float(out.xi[3]), float(out.saturated)))
        return out.voltage

    run_lockstep(core, rig.read, answer)
    return np.array(rows)


def summarize(setup: TrmsRunSetup, run: NDArray[np.float64]) -> dict[str, Any]:
    """Regulation figures of a run (angles relative to hover from the encoder readings),
    and the command chatter over its holding phases (docs/chatter.md)."""
    return regulation_figures((setup.tsmc.pitch_offset, setup.tsmc.yaw_offset),
                              setup.scenario.event_time, run[:, 0], run[:, 1:3], run[:, 5:7],
                              run[:, 9])


def regulation_figures(offsets: Sequence[float], event_time: float, t: NDArray[np.float64],
                       angles: NDArray[np.float64], volts: NDArray[np.float64],
                       saturated: NDArray[np.float64]) -> dict[str, Any]:
    """The TRMS figures of any controller's run, from the contract's signals alone.

    ``t`` [s] shape (n,), encoder ``angles`` [rad] shape (n, 2) (reading + ``offsets`` is
    the angle from hover), ``volts`` [V] shape (n, 2), ``saturated`` shape (n,): the
    regulation figures after ``event_time`` and the command chatter over the holding phases
    (docs/chatter.md).
    """
    errors = angles + np.asarray(offsets, dtype=float)
    s = regulation_summary(t, errors, volts, saturated, event_time)
    windows = holding_windows(t, [(event_time, s["settling_time"])])
    return {**s, "chatter": chatter_summary(t, volts, ("main", "tail"), windows)}

