"""How well a calibrated emulator predicts a rig it was fitted to (benchmarks/calibration.py).

The check of issue 17: a plant with perturbed parameters stands for a user's
rig; the calibration sees only its identification bag; then the nominal and
the calibrated emulator run, closed loop with the same controller, a
*different* scenario than the one fitted on, and their responses are
compared with the perturbed plant's. The figure is the ratio of the
calibrated emulator's prediction error to the nominal one's.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotor_base.scenarios import Scenario
from rotor_compose.calibration.data import RigRecord
from rotor_compose.simulation import trms_loop

Array = NDArray[np.float64]


def perturbed(flat: Mapping[str, Any], factors: Mapping[str, float]) -> dict[str, Any]:
    """``flat`` with each named parameter multiplied by its factor."""
    out = dict(flat)
    for name, f in factors.items():
        out[name] = float(flat[name]) * float(f)
    return out


def trms_record(rows: Array, path: str = "(offline run)") -> RigRecord:
    """A :class:`RigRecord` from ``rotor_sim trms`` rows (:data:`trms_loop.COLUMNS`).

    What a lock-step bag of the same run holds (the offline loop and lock-step
    over DDS give the same samples): sensor readings and the command that
    answered each sample.
    """
    t, y, u = rows[:, 0], rows[:, 1:5], rows[:, 5:7]
    valid = np.ones(len(t), dtype=bool)
    valid[-1] = False
    return RigRecord(Path(path), "trms", t, y, u, valid, {"version": "offline"})


def trms_response(plant_flat: Mapping[str, Any], tsmc_flat: Mapping[str, Any],
                  scenario: Scenario, seed: int) -> Array:
    """Closed-loop response of a plant: ``(t, pitch, yaw)`` in model angles, shape (N, 3).

    Encoder readings plus the encoders' zero (the start-up pose of that plant),
    so plants with different rest pitches compare in the same coordinates.
    """
    setup = trms_loop.setup_run(plant_flat, tsmc_flat, scenario, seed)
    run = trms_loop.run_closed_loop(setup)
    # setup_run gives the controller the model angles where the encoders read zero.
    zero = (setup.tsmc.pitch_offset, setup.tsmc.yaw_offset)
    return np.column_stack([run[:, 0], run[:, 1] + zero[0], run[:, 2] + zero[1]])


def prediction_error(truth: Array, emulated: Array) -> float:
    """RMS over time of the angle differences (all angles together) [rad]."""
    n = min(len(truth), len(emulated))
    d = emulated[:n, 1:] - truth[:n, 1:]
    return float(np.sqrt(np.mean(d ** 2)))


def heli_record(rows: Array, path: str = "(offline run)") -> RigRecord:
    """A :class:`RigRecord` from ``rotor_sim heli3dof`` rows (:data:`heli_loop.COLUMNS`)."""
    from rotor_compose.simulation import heli_loop

    col = {c: i for i, c in enumerate(heli_loop.COLUMNS)}
    t = rows[:, 0]
    y = rows[:, [col["elevation"], col["pitch"], col["travel"]]]
    u = rows[:, [col["voltage_front"], col["voltage_back"]]]
    valid = np.ones(len(t), dtype=bool)
    valid[-1] = False
    return RigRecord(Path(path), "heli3dof", t, y, u, valid, {"version": "offline"})


def heli_response(plant_flat: Mapping[str, Any], mfc_flat: Mapping[str, Any],
                  rls_flat: Mapping[str, Any], scenario: Scenario, seed: int) -> Array:
    """Closed-loop response (no adaptation): ``(t, elevation, pitch, travel)``, shape (N, 4)."""
    from rotor_compose.simulation import heli_loop

    setup = heli_loop.setup_run(plant_flat, mfc_flat, rls_flat, scenario, seed, "none")
    run = heli_loop.run_closed_loop(setup)
    return run[:, :4]
