"""How the offline closed loops run: the lock-step order in one process, and the choice
between the objects' path and the compiled loop."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from rotor_base.errors import ConfigError
from rotor_base.jit import JIT
from rotor_base.paramspec import build, split_params
from rotor_base.rt_sched import without_sched
from rotor_base.scenarios import Scenario
from rotor_base.stamps import stamp_ns, stamp_seconds
from rotor_plant.plant_core import PlantCore, core_for
from rotor_plant.plant_params import PlantNodeParams

R = TypeVar("R")


def run_lockstep(core: PlantCore, read: Callable[[], R],
                 answer: Callable[[float, R], Sequence[float] | None]) -> None:
    """Run ``core`` to its end in the lock-step order, in one process.

    Sample k (read through the injected faults, stamped as a node stamps it)
    goes to ``answer(t, reading)``, whose command answers it; the plant then
    integrates to sample k+1. A dropped sample gets no answer, nor does one whose
    ``answer`` returns ``None`` (it may have commanded ``core`` itself). This is the
    order of the lock-step handshake over DDS, which is why ``rotor_sim`` and
    ``rig --mode lockstep`` give the same trajectories.
    """
    pending: list[tuple[float, R | None]] = []

    def on_sample(t: float) -> None:
        pending.append((stamp_seconds(stamp_ns(t)), core.sense(read())))

    core.take_sample(on_sample)
    while not core.finished:
        t, r = pending.pop()
        if r is not None:
            cmd = answer(t, r)
            if cmd is not None:
                core.command(list(cmd))
        core.step_sample(on_sample)


def compiled_gaps(setup: Any) -> list[str]:
    """What keeps the compiled loops from reproducing the run ``setup`` (a ``*RunSetup``,
    whose ``law`` holds its controller's parameters),
    in words; empty when they cover it. They need numba, no injected fault, no
    identification excitation (they do not chain it: docs/calibration.md) and a watchdog
    that cannot trip between two samples."""
    n = setup.node
    ctrl = setup.law            # the controller's parameters (TsmcParams, MfcParams)
    gaps = []
    if not JIT:
        gaps.append("numba is not installed")
    if setup.rig.faults.windows():
        gaps.append("faults are injected")
    if ctrl is not None and ctrl.excitation.kind != "none":
        gaps.append(f"the identification excitation is on (excitation.kind "
                    f"{ctrl.excitation.kind}; the compiled loops do not add it)")
    if n.command_timeout < 1.0 / n.sensor_rate:
        gaps.append(f"the watchdog can trip between two samples (command_timeout "
                    f"{n.command_timeout:g} s < the sample period {1.0 / n.sensor_rate:g} s)")
    return gaps


def compiled_covers(setup: Any) -> bool:
    """Whether a compiled loop reproduces the run ``setup`` (see :func:`compiled_gaps`)."""
    return not compiled_gaps(setup)


@dataclass(frozen=True)
class PlantSetup:
    """The emulated plant of one run, as a plant node builds it, whatever the controller.

    Attributes
    ----------
    node : PlantNodeParams
    rig : object
        The rig's parameters (a ``PlantKind.params`` instance).
    scenario : Scenario
    plant_flat : mapping
        The flat parameters the run's plant node would be given.
    """

    node: PlantNodeParams
    rig: Any
    scenario: Scenario
    plant_flat: Mapping[str, Any]


def plant_setup(kind: Any, plant_flat: Mapping[str, Any], scenario: Scenario, seed: int
                ) -> PlantSetup:
    """The plant file of a rig (``kind``, a ``rotor_plant.emulated.PlantKind``), the
    scenario's plant overrides and the seed, validated."""
    flat = {**without_sched(plant_flat), **scenario.plant, "seed": seed,
            "stop_after": scenario.duration}
    rig_flat, node_flat = split_params(kind.params, flat)
    return PlantSetup(build(PlantNodeParams, node_flat), build(kind.params, rig_flat),
                      scenario, flat)


def emulated_plant(setup: Any, rig_cls: Any, reading_cls: Any) -> tuple[Any, PlantCore]:
    """The rig of ``setup`` (seeded from its node parameters) and the plant core around it,
    with its faults, as a plant node builds them."""
    n = setup.node
    rig = rig_cls(setup.rig, np.random.default_rng(n.seed))
    core = core_for(rig, len(rig.voltage), n.sensor_rate, n.plant_rate, n.command_timeout,
                    setup.scenario.duration, setup.rig.faults, n.seed, reading_cls)
    return rig, core


def run_compiled(engine: str, fast_module: str, setup: Any) -> Any | None:
    """The engine choice of the offline closed loops.

    ``engine``: ``reference`` (returns ``None``: the caller steps its objects),
    ``compiled`` (the rig's compiled loop in ``fast_module``, an error when it
    does not cover the run) or ``auto`` (compiled when it covers the run, else
    ``None``). The module is imported only when asked for: it pulls in numba.

    Returns
    -------
    numpy.ndarray or None
        The compiled loop's rows, or ``None`` for the reference path.

    Raises
    ------
    ConfigError
        Unknown ``engine``; ``compiled`` for a run it does not cover.
    """
    if engine not in ("auto", "reference", "compiled"):
        raise ConfigError(f"engine '{engine}': expected auto, reference or compiled")
    if engine == "reference":
        return None
    gaps = compiled_gaps(setup)
    if not gaps:
        fast = importlib.import_module(fast_module)
        if fast.estimator_covered(setup):
            return fast.run_closed_loop_fast(setup)
        gaps.append("the controller's estimator has no compiled kernels")
    if engine == "compiled":
        raise ConfigError(f"engine 'compiled' does not cover this run: {'; '.join(gaps)} "
                          "(engine 'auto' runs it on the reference loop)")
    return None
