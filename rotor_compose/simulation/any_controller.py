"""Any controller on the emulated rig, in one process, with no ROS: :func:`simulate`.

    from rotor_compose.simulation.any_controller import simulate
    result = simulate(MyController, "trms", "pitch_disturbance", seed=0)
    result.summary["settling_time"], result.rows[:, result.column("voltage_main")]

The plant is the nodes' plant core around the emulated rig, run in the lock-step order
(sample k, the controller's answer to it, integration to sample k+1), as ``rotor_sim``
runs our controllers: the same scenario and seed give the trajectory ``rig --mode
lockstep`` gives over DDS. The controller is the ROS-free law interface of
:mod:`rotor_base.protocols` (``command_for(sample)``); it sees only what the contract
carries (encoder angles, tachometer speeds, the sample time) and hands back volts. The
plant treats its answers as the plant node treats ``motor_voltage``: a command of the
wrong length or with a non-finite entry is rejected and counted (the previous voltage
stays), one beyond the limits is clamped and counted.

The helicopter's runs track the scenario's reference signals (the square waves (23)
through the reference model, ``rotor_base.reference_model.TrackingReference``, the
paper's reference in ``config/mfc.yaml`` unless another is given): the controller gets
their parameters in its context and builds them itself, sample by sample, and the
figures measure tracking against the same signals, from the encoder readings. Over DDS
``rig heli3dof --controller`` hands the same parameters to the controller node
(``reference.*``) and stores them in the bag for ``bag_review``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_base import contract, registry
from rotor_base.errors import ConfigError
from rotor_base.metrics import chatter_summary, contract_summary, tracking_summary
from rotor_base.motors_held import MotorsHeld
from rotor_base.paramspec import build, load_ros_params
from rotor_base.protocols import (
    Controller,
    ControllerContext,
    ControllerFactory,
    ControllerOutputError,
    as_sample,
    build_controller,
    command_of,
    load_controller,
)
from rotor_base.reference_model import ReferenceParams, TrackingReference
from rotor_base.resources import default_config
from rotor_base.scenarios import Scenario
from rotor_compose.simulation import heli_loop, trms_loop
from rotor_compose.simulation.engine import emulated_plant, plant_setup, run_lockstep
from rotor_plant.heli3dof.rig import HeliReading, HeliRig

#: Columns of :attr:`SimResult.rows` for the TRMS, one row per sample: what the contract
#: carries (encoders, tachometers, the command) and how the plant took the command.
TRMS_COLUMNS = ("t", "pitch", "yaw", "main_speed", "tail_speed", "voltage_main",
                "voltage_tail", "saturated", "clamped", "rejected")
#: The helicopter's: the encoders, the reference (the model's outputs and the square
#: waves), the command and how the plant took it.
HELI_COLUMNS = ("t", "elevation", "pitch", "travel", "elevation_ref", "travel_ref", "u_m1",
                "u_m2", "voltage_front", "voltage_back", "saturated", "clamped", "rejected")


__all__ = ["HELI_COLUMNS", "TRMS_COLUMNS", "ControllerContext", "ControllerOutputError",
           "SimResult", "load_controller", "paper_reference", "simulate"]


@dataclass(frozen=True)
class SimResult:
    """One run: its rows (:data:`TRMS_COLUMNS`), the figures and the plant's counters."""

    columns: tuple[str, ...]
    rows: NDArray[np.float64]
    summary: dict[str, Any]

    def column(self, name: str) -> int:
        """The index of column ``name`` in :attr:`rows`."""
        return self.columns.index(name)


def simulate(controller: ControllerFactory | Controller, rig: str = "trms",
             scenario: str | Scenario | None = None, seed: int = 0,
             plant_params: str | Path | Mapping[str, Any] | None = None,
             duration: float | None = None,
             reference: ReferenceParams | None = None) -> SimResult:
    """Run ``controller`` on the emulated rig through one scenario.

    Parameters
    ----------
    controller : Controller or callable
        An object with ``command_for(sample) -> output`` (:class:`rotor_base.protocols.
        Controller`; the output a sequence of volts or an object with ``voltage`` and
        optionally ``saturated``; ``None`` answers nothing, and the plant's watchdog turns
        the motors off after ``command_timeout``), or a class or function that builds one
        from a :class:`ControllerContext`.
    rig : str
        ``trms`` or ``heli3dof``.
    scenario : str or Scenario, optional
        A scenario of ``config/<rig>_scenarios.yaml`` by name, or one built by the caller
        (default ``pitch_disturbance``, ``nominal``). Its controller overrides are for our
        controllers and are not applied.
    seed : int
        Seed of the sensor noise.
    plant_params : path or mapping, optional
        The plant's parameter file (or its flat parameters), default
        ``config/<rig>.yaml``.
    duration : float, optional
        Overrides the scenario's duration [s].
    reference : ReferenceParams, optional
        Helicopter: the reference to track (default: the paper's, ``reference`` of
        ``config/mfc.yaml``).

    Returns
    -------
    SimResult
        Rows of :data:`TRMS_COLUMNS` (one per sample, shape (n, 10)) or
        :data:`HELI_COLUMNS` (shape (n, 13)) and the figures of docs/figures.md (TRMS:
        the regulation figures; helicopter: the tracking figures against the reference
        model's outputs, from the readings; ``chatter``) with the plant's counters
        (``rejected_length``, ``rejected_nonfinite``, ``clamped_commands``,
        ``watchdog_trips``, ``unanswered_samples``).

    Raises
    ------
    ConfigError
        An unknown rig or scenario, a plant file that does not load, or a ``controller``
        that cannot be built from the context or has no ``command_for``.
    ControllerOutputError
        An answer that is not a command at all.
    """
    entry = registry.rig_entry(rig)
    from rotor_compose.simulation.cli import scenario_for

    sc = scenario if isinstance(scenario, Scenario) else scenario_for(rig, scenario, duration)
    if isinstance(scenario, Scenario) and duration is not None:
        sc = Scenario(sc.name, sc.description, duration, sc.event_time, sc.plant,
                      sc.controller)
    flat = (dict(plant_params) if isinstance(plant_params, Mapping) else
            load_ros_params(plant_params or default_config(entry.params), entry.node_name))
    run = registry.resolve(entry.simulate) if entry.simulate else simulate_contract
    result: SimResult = run(controller, sc, seed, flat, reference, entry)
    return result


def contract_columns(rig: contract.RigContract, reading: Any) -> tuple[str, ...]:
    """The columns of a run of any rig from the contract's signals: time, the reading's
    angles and speeds, the command held (``voltage_<name>``) and how the plant took it.
    The TRMS's are :data:`TRMS_COLUMNS`."""
    return ("t", *reading.ANGLES, *reading.SPEEDS,
            *(f"voltage_{n}" for n in rig.command_names), "saturated", "clamped", "rejected")


@dataclass(frozen=True)
class ContractRun:
    """A run of any controller on any emulated rig, from the contract's signals.

    Attributes
    ----------
    columns : tuple of str
        :func:`contract_columns`.
    rows : ndarray, shape (n, len(columns))
    offsets : tuple of float
        The encoder offsets the controller was told (the start pose's angles) [rad].
    counters : dict
        The plant's: ``rejected_length``, ``rejected_nonfinite``, ``watchdog_trips``,
        ``clamped_commands``, ``unanswered_samples``.
    """

    columns: tuple[str, ...]
    rows: NDArray[np.float64]
    offsets: tuple[float, ...]
    counters: dict[str, int]


def _answer(law: Controller, sample: Any, core: Any, held_motors: MotorsHeld,
            counts: dict[str, int]) -> str:
    """The law's answer to one sample, handed to the plant as ``motor_voltage`` is (the
    law told first if the plant's watchdog held the motors, as law_node's shell does);
    the plant's verdict, ``""`` when the law answered nothing."""
    held_motors.plant_said(core.held)
    held_motors.before_answer(law, sample.t)
    out = law.command_for(sample)
    if out is None:
        counts["unanswered_samples"] += 1
        return ""
    volts, _ = command_of(out, sample.t)
    held_motors.answered(sample.t)
    verdict = core.command(list(volts))
    counts["clamped_commands"] += verdict == "clamped"
    return verdict


def _how_taken(held: Sequence[float], limits: tuple[tuple[float, float], ...],
               verdict: str) -> tuple[float, float, float]:
    """A row's ``saturated``, ``clamped``, ``rejected``.

    Saturated: the command the plant holds is at a limit, whoever clipped it (the law or
    the plant): the rule of rig and bag_review, which see only the contract's topics, so
    that the figure means the same in every tool. (A law's own flag is not used: a law
    that clips to the limit itself would otherwise count 0 % here and 28 % over DDS for
    the same run, as a new user saw.)
    """
    return (float(contract.at_limit(held, limits)), float(verdict == "clamped"),
            float(verdict.startswith("rejected")))


def run_contract(controller: ControllerFactory | Controller, sc: Scenario, seed: int,
                 flat: Mapping[str, Any], entry: registry.RigEntry) -> ContractRun:
    """Run ``controller`` on the emulated rig of ``entry`` through ``sc``, in the lock-step
    order, the plant taking each answer as the plant node takes ``motor_voltage``."""
    kind = registry.resolve(entry.plant)
    plant = plant_setup(kind, flat, sc, seed)
    emulated, core = emulated_plant(plant, kind.rig, kind.reading)
    limits = tuple(emulated.voltage_limits)
    offsets = tuple(float(z) for z in getattr(emulated, "encoder_zero",
                                              np.zeros(len(kind.contract.encoder_joints))))
    context = ControllerContext(entry.name, kind.contract, 1.0 / plant.node.sensor_rate,
                                limits, offsets, sc, seed)
    law = build_controller(controller, context)
    columns = contract_columns(kind.contract, kind.reading)
    rows: list[tuple[float, ...]] = []
    counts = {"clamped_commands": 0, "unanswered_samples": 0}
    held_motors = MotorsHeld(plant.node.command_timeout)   # as law_node's shell does

    def answer(t: float, r: Any) -> Sequence[float] | None:
        sample = as_sample(t, r)
        taken = _answer(law, sample, core, held_motors, counts)
        rows.append((t, *sample.angles, *sample.speeds, *emulated.voltage,
                     *_how_taken(emulated.voltage, limits, taken)))
        return None

    run_lockstep(core, emulated.read, answer)
    c = core.counters
    return ContractRun(columns, np.array(rows, dtype=float).reshape(-1, len(columns)), offsets,
                       {"rejected_length": c.rejected_length,
                        "rejected_nonfinite": c.rejected_nonfinite,
                        "watchdog_trips": c.watchdog_trips, **counts})


def contract_figures(run: ContractRun, rig: contract.RigContract) -> dict[str, Any]:
    """:func:`rotor_base.metrics.contract_summary` of a run's rows: the angles plus the
    offsets the controller was told, from the rig's zero."""
    m, k = len(rig.encoder_joints), len(rig.command_names)
    first_volt = run.columns.index(f"voltage_{rig.command_names[0]}")
    rows = run.rows
    return contract_summary(rows[:, 0], rows[:, 1:1 + m] + np.array(run.offsets),
                            rows[:, first_volt:first_volt + k], rows[:, -3],
                            rig.encoder_joints, rig.command_names)


def simulate_contract(controller: ControllerFactory | Controller, sc: Scenario, seed: int,
                      flat: Mapping[str, Any], reference: ReferenceParams | None,
                      entry: registry.RigEntry) -> SimResult:
    """:func:`simulate` on a rig whose entry names no runner of its own: the contract's
    rows and figures (:func:`contract_figures`)."""
    if reference is not None:
        raise ConfigError(f"rig '{entry.name}': a reference is for heli3dof")
    run = run_contract(controller, sc, seed, flat, entry)
    summary = {"scenario": sc.name, "seed": seed, **contract_figures(run, entry.contract),
               **run.counters}
    return SimResult(run.columns, run.rows, summary)


def simulate_trms(controller: ControllerFactory | Controller, sc: Scenario, seed: int,
                  flat: Mapping[str, Any], reference: ReferenceParams | None,
                  entry: registry.RigEntry) -> SimResult:
    """:func:`simulate` on the TRMS: the contract's rows (:data:`TRMS_COLUMNS`) and the
    regulation figures after the scenario's event, as ``rotor_sim trms`` gives them."""
    if reference is not None:
        raise ConfigError("rig 'trms': a reference is for heli3dof")
    run = run_contract(controller, sc, seed, flat, entry)
    rows = run.rows
    summary = {"scenario": sc.name, "seed": seed, **trms_loop.regulation_figures(
                   run.offsets, sc.event_time, rows[:, 0], rows[:, 1:3], rows[:, 5:7],
                   rows[:, 7]), **run.counters}
    return SimResult(TRMS_COLUMNS, rows, summary)


def paper_reference() -> ReferenceParams:
    """The paper's reference (23) and reference model (4): ``config/mfc.yaml``'s."""
    from rotor_control.mfc.controller import MfcParams

    return build(MfcParams, load_ros_params(default_config("mfc.yaml"), "mfc_node")).reference


def simulate_heli(controller: ControllerFactory | Controller, sc: Scenario, seed: int,
                  flat: Mapping[str, Any], reference: ReferenceParams | None,
                  entry: registry.RigEntry) -> SimResult:
    """:func:`simulate` on the helicopter: the reference built beside the controller, as
    the controller is told to build it, and the tracking figures against it."""
    del entry                       # the registry's signature; the rig is known
    plant = heli_loop.setup_plant(flat, sc, seed)
    emulated, core = emulated_plant(plant, HeliRig, HeliReading)
    ref_params = reference if reference is not None else paper_reference()
    limits = tuple(emulated.voltage_limits)
    context = ControllerContext("heli3dof", contract.HELI3DOF, 1.0 / plant.node.sensor_rate,
                                limits, (0.0, 0.0, 0.0), sc, seed, ref_params)
    law = build_controller(controller, context)
    track = TrackingReference(ref_params)
    rows: list[tuple[float, ...]] = []
    counts = {"clamped_commands": 0, "unanswered_samples": 0}
    held_motors = MotorsHeld(plant.node.command_timeout)

    def answer(t: float, r: HeliReading) -> Sequence[float] | None:
        sample = as_sample(t, r)
        ref = track.step(t, r.elevation, r.travel)
        taken = _answer(law, sample, core, held_motors, counts)
        rows.append((t, *sample.angles, *ref.outputs, *ref.inputs, *emulated.voltage,
                     *_how_taken(emulated.voltage, limits, taken)))
        return None

    run_lockstep(core, emulated.read, answer)
    run = np.array(rows, dtype=float).reshape(-1, len(HELI_COLUMNS))
    c = core.counters
    summary = {"scenario": sc.name, "seed": seed, **heli_figures(run),
               "rejected_length": c.rejected_length, "rejected_nonfinite": c.rejected_nonfinite,
               "watchdog_trips": c.watchdog_trips, **counts}
    return SimResult(HELI_COLUMNS, run, summary)


def heli_figures(run: NDArray[np.float64]) -> dict[str, Any]:
    """The figures of any controller's helicopter run (rows of :data:`HELI_COLUMNS`): the
    tracking figures, reference minus reading, and the command chatter, over the whole
    run (the helicopter tracks all the time: docs/chatter.md)."""
    errors = run[:, [4, 5]] - run[:, [1, 3]]
    volts = run[:, [8, 9]]
    return {**tracking_summary(run[:, 0], errors, volts, run[:, 10]),
            "chatter": chatter_summary(run[:, 0], volts, ("front", "back"))}
