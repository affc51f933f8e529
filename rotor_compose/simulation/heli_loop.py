"""The helicopter + model-following + identifier loop in one process (``rotor_sim heli3dof``).

The same cores as the three nodes: :class:`PlantCore` around :class:`HeliRig`,
:class:`MfcController` and :class:`HeliIdentifier`, in the order of the
lock-step handshake over DDS: sample k goes to the identifier (with the inputs
held since sample k-1) and to the controller; the controller's command answers
sample k; the plant integrates to sample k+1. An estimate made at sample k is
used by the controller from sample k+1 on (over DDS it arrives on its own
topic, after the controller has answered sample k).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_base.heli_inputs import collective_differential
from rotor_base.metrics import chatter_summary, tracking_summary
from rotor_base.motors_held import MotorsHeld
from rotor_base.paramspec import build, split_params
from rotor_base.protocols import as_sample
from rotor_base.rt_sched import without_sched
from rotor_base.scenarios import Scenario
from rotor_compose.simulation.engine import emulated_plant, run_compiled, run_lockstep
from rotor_control.mfc.controller import MfcController, MfcParams
from rotor_ident.identifier import HeliIdentifier, IdentParams
from rotor_plant.heli3dof.rig import HeliReading, HeliRig, HeliRigParams, true_p
from rotor_plant.plant_params import PlantNodeParams

ADAPTATIONS = ("none", "differential", "integral", "integral_disturbance")
P_COLUMNS = tuple(f"p{i}" for i in range(1, 14))
# Columns of a recorded run, one row per sample.
COLUMNS = ("t", "elevation", "pitch", "travel", "elevation_ref", "travel_ref", "u_m1", "u_m2",
           "voltage_front", "voltage_back", "e1", "e2", "saturated", "guarded",
           *P_COLUMNS)


@dataclass(frozen=True)
class HeliRunSetup:
    """Validated parameters of one closed-loop run."""

    node: PlantNodeParams
    rig: HeliRigParams
    mfc: MfcParams
    ident: IdentParams
    adaptation: str
    scenario: Scenario
    plant_flat: Mapping[str, Any]

    @property
    def law(self) -> Any:
        """The controller's parameters (what the engine asks of any run's law)."""
        return self.mfc


@dataclass(frozen=True)
class HeliPlantSetup:
    """Validated parameters of the emulated helicopter through one scenario (any
    controller: :func:`rotor_compose.simulation.any_controller.simulate`)."""

    node: PlantNodeParams
    rig: HeliRigParams
    scenario: Scenario
    plant_flat: Mapping[str, Any]


def setup_plant(plant_flat: Mapping[str, Any], scenario: Scenario, seed: int
                ) -> HeliPlantSetup:
    """The plant file, the scenario's plant overrides and the seed, validated."""
    flat = {**without_sched(plant_flat), **scenario.plant, "seed": seed,
            "stop_after": scenario.duration}
    rig_flat, node_flat = split_params(HeliRigParams, flat)
    return HeliPlantSetup(build(PlantNodeParams, node_flat), build(HeliRigParams, rig_flat),
                          scenario, flat)


def setup_run(plant_flat: Mapping[str, Any], mfc_flat: Mapping[str, Any],
              rls_flat: Mapping[str, Any], scenario: Scenario, seed: int,
              adaptation: str) -> HeliRunSetup:
    """Combine the config files, the scenario, the seed and the adaptation scheme.

    ``adaptation`` is ``none`` or one of the identifier's regressor forms.
    """
    plant = setup_plant(plant_flat, scenario, seed)
    form = adaptation if adaptation != "none" else rls_flat.get("form", "integral")
    ident = build(IdentParams, {**rls_flat, "form": form})
    mfc = build(MfcParams, {**without_sched(mfc_flat), **scenario.controller})
    return HeliRunSetup(plant.node, plant.rig, mfc, ident, adaptation, scenario,
                        plant.plant_flat)


def run_closed_loop(setup: HeliRunSetup, engine: str = "auto") -> NDArray[np.float64]:
    """Run the scenario; return one row per sample with the columns :data:`COLUMNS`.

    ``engine``: ``reference`` steps the plant core, rig, controller and
    identifier objects (the nodes' code path); ``compiled`` runs the same
    kernels in one compiled loop (:mod:`rotor_compose.simulation.heli_compiled`, bit-identical);
    ``auto`` takes ``compiled`` when it covers the run (numba, no faults).
    """
    fast = run_compiled(engine, "rotor_compose.simulation.heli_compiled", setup)
    if fast is not None:
        return fast
    rig, core = emulated_plant(setup, HeliRig, HeliReading)
    ctrl = MfcController(setup.mfc)
    ident = HeliIdentifier(setup.ident) if setup.adaptation != "none" else None
    rows: list[tuple[float, ...]] = []
    held = {"u": (0.0, 0.0), "errors": (0.0, 0.0)}
    motors = MotorsHeld(setup.node.command_timeout)   # as the controller kit's shell does

    def answer(t: float, r: HeliReading) -> tuple[float, ...]:
        sample = as_sample(t, r)
        angles = (r.elevation, r.pitch, r.travel)
        updated = ident is not None and ident.observe(t, angles, held["u"], held["errors"])
        motors.plant_said(core.held)
        motors.before_answer(ctrl, t)
        out = ctrl.command_for(sample)
        motors.answered(t)
        law = out.law
        if law is not None:
            held["errors"] = (law.e[0], law.e[2])
        rows.append((t, *angles, *out.reference, *out.voltage, *held["errors"],
                     float(out.saturated),
                     float(law is not None and (law.cos_guard or law.thrust_guard)), *ctrl.p))
        if updated and ident is not None:
            ctrl.set_model(ident.estimates())
        held["u"] = collective_differential(*out.voltage)
        return out.voltage

    run_lockstep(core, rig.read, answer)
    return np.array(rows)


def summarize(setup: HeliRunSetup, run: NDArray[np.float64]) -> dict[str, Any]:
    """Tracking figures of a run, and the final estimates beside the true values.

    Errors are reference minus encoder reading; the figures are
    :func:`rotor_base.metrics.tracking_summary`'s, over the whole run (the
    paper's figures show whole runs), and so is the command chatter.
    """
    col = {c: i for i, c in enumerate(COLUMNS)}
    e = run[:, [col["e1"], col["e2"]]]
    v = run[:, [col["voltage_front"], col["voltage_back"]]]
    truth = true_p(setup.rig)
    final = run[-1, col["p1"]:col["p13"] + 1]
    return {
        "adaptation": setup.adaptation,
        **tracking_summary(run[:, 0], e, v, run[:, col["saturated"]]),
        "guarded_fraction": float(np.mean(run[:, col["guarded"]])),
        # The helicopter tracks all the time: the whole run (docs/chatter.md).
        "chatter": chatter_summary(run[:, 0], v, ("front", "back")),
        "final_p": {f"p{i + 1}": float(final[i]) for i in range(13)},
        "true_p": {f"p{i + 1}": float(truth[i]) for i in range(13)},
    }
