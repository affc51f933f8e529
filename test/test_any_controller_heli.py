"""A user's controller on the emulated helicopter without ROS (issue 22): the scenario's
reference signals in the controller's context, our model-following law through the
user's door gives rotor_sim's run to the bit, and the figures measure tracking against
the same reference from the encoder readings."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import CONFIG, run_module
from numpy.testing import assert_array_equal

from rotor_base.paramspec import build, load_ros_params
from rotor_base.protocols import ControllerContext, Sample
from rotor_base.reference_model import ReferenceParams, SquareWave, TrackingReference
from rotor_compose.simulation import heli_loop
from rotor_compose.simulation.any_controller import HELI_COLUMNS, simulate
from rotor_compose.simulation.cli import scenario_for
from rotor_control.mfc.controller import MfcController, MfcParams


def _mfc_flat() -> dict:
    flat = load_ros_params(CONFIG / "mfc.yaml", "mfc_node")
    return {k: v for k, v in flat.items() if k != "realtime_priority"}


class Mfc:
    """Our model-following law as a user would wrap it, told the reference by the context."""

    def __init__(self, ctx: ControllerContext) -> None:
        params = build(MfcParams, _mfc_flat())
        assert ctx.reference == params.reference      # the paper's (23), as mfc_node's
        self.law = MfcController(params)

    def command_for(self, sample: Sample):
        return self.law.command_for(sample)


class Hover:
    """A student's first helicopter law: both motors at the hover voltage, then PD on
    the elevation error to the reference the context describes."""

    def __init__(self, ctx: ControllerContext) -> None:
        self.ref = TrackingReference(ctx.reference)
        self.low, self.high = ctx.voltage_limits[0]

    def command_for(self, sample: Sample) -> list[float]:
        eps, _, phi = sample.angles
        r = self.ref.step(sample.t, eps, phi)
        v = 2.0 + 8.0 * (r.outputs[0] - eps)
        return [v, v]


@pytest.mark.parametrize("scenario", ["nominal", "paper_comparison"])
def test_mfc_through_the_users_door_is_rotor_sims_run(scenario) -> None:
    sc = scenario_for("heli3dof", scenario, 6.0)
    res = simulate(Mfc, "heli3dof", sc, seed=2)
    setup = heli_loop.setup_run(load_ros_params(CONFIG / "heli3dof.yaml", "heli3dof_node"),
                                _mfc_flat(), load_ros_params(CONFIG / "rls.yaml", "rls_node"),
                                sc, 2, "none")
    ref = heli_loop.run_closed_loop(setup, engine="reference")
    col = {c: i for i, c in enumerate(heli_loop.COLUMNS)}
    assert res.rows.shape == (3000, len(HELI_COLUMNS))
    # Samples, the reference and the commands to the bit: the reference the context
    # describes is the one the law follows.
    for name in ("t", "elevation", "pitch", "travel", "elevation_ref", "travel_ref",
                 "u_m1", "u_m2", "voltage_front", "voltage_back"):
        assert_array_equal(res.rows[:, res.column(name)], ref[:, col[name]], name)
    # The figures (reference minus the encoder reading, whole run) are rotor_sim's.
    ours = heli_loop.summarize(setup, ref)
    for key in ("rms_error", "peak_error", "final_error", "control_effort_rms", "chatter"):
        assert res.summary[key] == ours[key], key
    e = res.rows[:, [4, 5]] - res.rows[:, [1, 3]]
    assert res.summary["rms_error"]["elevation"] == pytest.approx(
        float(np.sqrt(np.mean(e[:, 0] ** 2))), rel=1e-12)
    assert (res.summary["rejected_length"], res.summary["unanswered_samples"],
            res.summary["watchdog_trips"]) == (0, 0, 0)


def test_another_reference_is_the_one_tracked_and_measured() -> None:
    """A reference given to simulate reaches the controller and the figures alike."""
    step = ReferenceParams(elevation=SquareWave(initial=0.0, start=1.0, half_period=10.0,
                                                first=0.2, second=0.0),
                           travel=SquareWave())
    res = simulate(Hover, "heli3dof", "nominal", seed=0, duration=4.0, reference=step)
    u = res.rows[:, res.column("u_m1")]
    t = res.rows[:, 0] - res.rows[0, 0]
    assert_array_equal(u, np.where(t >= 1.0, 0.2, 0.0))
    # From rest on the stop (-0.336 rad) towards 0, then 0.2 rad: rising all the way.
    ref = res.rows[:, res.column("elevation_ref")]
    assert ref[0] == res.rows[0, res.column("elevation")]
    assert np.all(np.diff(ref) >= 0.0)
    assert ref[-1] > ref[0] + 0.2


def test_rotor_sim_runs_a_users_helicopter_controller(tmp_path) -> None:
    res = run_module("rotor_compose.simulation.cli", "heli3dof", "--controller",
                     "test_any_controller_heli:Hover", "--duration", "2", "--json",
                     "--csv", str(tmp_path / "run.csv"))
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["controller"] == "test_any_controller_heli:Hover"
    assert set(summary["rms_error"]) == {"elevation", "travel"}
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header == list(HELI_COLUMNS)
