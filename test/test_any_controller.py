"""A user's controller on the emulated TRMS without ROS
(``rotor_compose.simulation.any_controller``, ``rotor_sim trms --controller``): our TSMC
through the user's door gives rotor_sim's run to the bit, and a controller that answers
badly is counted as the plant node counts it."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from typing import ClassVar

import numpy as np
import pytest
from conftest import CONFIG, run_module
from numpy.testing import assert_allclose, assert_array_equal

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, load_ros_params
from rotor_base.protocols import Sample
from rotor_compose.simulation import montecarlo as mc
from rotor_compose.simulation import trms_loop
from rotor_compose.simulation.any_controller import (
    TRMS_COLUMNS,
    ControllerContext,
    ControllerOutputError,
    load_controller,
    simulate,
)
from rotor_compose.simulation.cli import scenario_for
from rotor_control.tsmc.controller import TsmcController, TsmcParams


class Tsmc:
    """Our TSMC as a user would wrap it: built from the context's offsets."""

    def __init__(self, ctx: ControllerContext) -> None:
        flat = load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node")
        flat = {k: v for k, v in flat.items() if k != "realtime_priority"}
        self.law = TsmcController(build(TsmcParams, {
            **flat, "pitch_offset": ctx.encoder_offsets[0],
            "yaw_offset": ctx.encoder_offsets[1]}))

    def command_for(self, sample: Sample):
        return self.law.command_for(sample)


class Constant:
    """Volts, as a plain list: what a student's first controller returns."""

    volts: ClassVar[list[float]] = [1.0, 0.0]

    def __init__(self, ctx: ControllerContext) -> None:
        self.ctx = ctx

    def command_for(self, sample: Sample) -> list[float]:
        return list(self.volts)


class RaisesLate:
    """A law with a bug that shows at t = 0.5 s: what the kit does with a user's exception."""

    def __init__(self, ctx: ControllerContext) -> None:
        self.ctx = ctx

    def command_for(self, sample: Sample) -> list[float]:
        if sample.t >= 0.5:
            raise ZeroDivisionError("a bug in the law")
        return [1.0, 0.0]


@pytest.mark.parametrize("scenario", ["pitch_disturbance", "start_offset"])
def test_tsmc_through_the_users_door_is_rotor_sims_run(scenario) -> None:
    sc = scenario_for("trms", scenario, 4.0)
    res = simulate(Tsmc, "trms", sc, seed=3)
    setup = trms_loop.setup_run(load_ros_params(CONFIG / "trms.yaml", "trms_node"),
                                load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node"), sc, 3)
    ref = trms_loop.run_closed_loop(setup, engine="reference")
    assert res.rows.shape == (2000, len(TRMS_COLUMNS))
    # Samples and commands to the bit: the same plant core, order and offsets.
    assert_array_equal(res.rows[:, :7], ref[:, :7])
    # "saturated" is the contract's rule here (the command held at a limit, as rig and
    # bag_review see any controller), TSMC's own flag in rotor_sim trms (its law asked
    # beyond the limits, before its command shaping): docs/figures.md.
    held = res.rows[:, res.column("voltage_main"):res.column("voltage_tail") + 1]
    assert_array_equal(res.rows[:, res.column("saturated")],
                       np.any(np.abs(held) >= 2.5, axis=1))
    ours = trms_loop.summarize(setup, ref)
    for key in ("settling_time", "peak_error", "rms_error", "final_error",
                "control_effort_rms", "chatter"):
        assert res.summary[key] == ours[key], key
    assert (res.summary["rejected_length"], res.summary["rejected_nonfinite"],
            res.summary["unanswered_samples"], res.summary["watchdog_trips"]) == (0, 0, 0, 0)


def test_the_context_holds_the_contract_and_the_scenarios_offsets() -> None:
    seen: list[ControllerContext] = []

    def factory(ctx: ControllerContext) -> Constant:
        seen.append(ctx)
        return Constant(ctx)

    simulate(factory, "trms", "from_rest", seed=0, duration=0.1)
    ctx = seen[0]
    assert ctx.contract.encoder_joints == ("pitch", "yaw")
    assert ctx.contract.command_names == ("main", "tail")
    assert_allclose(ctx.sample_period, 0.002, rtol=1e-12)
    assert ctx.voltage_limits == ((-2.5, 2.5), (-2.5, 2.5))
    # At rest the beam hangs on gravity's rest angle, about -0.54 rad (the scenario file):
    # the encoder reads 0 there, so the offset is that angle.
    assert ctx.encoder_offsets[0] == pytest.approx(-0.54, abs=0.02)
    assert ctx.scenario.name == "from_rest"


@pytest.mark.parametrize(("volts", "counter"), [
    ([1.0], "rejected_length"),
    ([1.0, 0.0, 0.0], "rejected_length"),
    ([math.nan, 0.0], "rejected_nonfinite"),
    ([0.0, math.inf], "rejected_nonfinite"),
])
def test_bad_commands_are_rejected_and_counted_as_the_plant_node_does(volts, counter,
                                                                     monkeypatch) -> None:
    monkeypatch.setattr(Constant, "volts", volts)
    res = simulate(Constant, "trms", "pitch_disturbance", duration=0.5)
    n = len(res.rows)
    assert res.summary[counter] == n
    assert res.rows[:, res.column("rejected")].sum() == n
    # Nothing was applied: the motors stayed off (as they start, until a valid command).
    assert np.all(res.rows[:, 5:7] == 0.0)


def test_commands_beyond_the_limits_are_clamped_and_counted(monkeypatch) -> None:
    monkeypatch.setattr(Constant, "volts", [9.0, -9.0])
    res = simulate(Constant, "trms", "pitch_disturbance", duration=0.5)
    assert res.summary["clamped_commands"] == len(res.rows)
    assert_array_equal(res.rows[:, 5:7], np.tile([2.5, -2.5], (len(res.rows), 1)))
    assert res.summary["saturation_fraction"] == 1.0


def test_a_controller_that_goes_silent_is_counted_and_the_watchdog_stops_the_motors(
        ) -> None:
    class FallsSilent:
        def command_for(self, sample: Sample) -> list[float] | None:
            return [1.0, 0.5] if sample.t < 0.1 else None

    res = simulate(FallsSilent(), "trms", "pitch_disturbance", duration=0.5)
    t = res.rows[:, 0]
    assert res.summary["unanswered_samples"] == np.sum(t >= 0.1) == 200
    assert res.summary["watchdog_trips"] == 1
    # The last command is held for command_timeout (0.1 s), then the motors are off.
    assert_array_equal(res.rows[t < 0.1, 5:7], np.tile([1.0, 0.5], (50, 1)))
    assert np.all(res.rows[t > 0.21, 5:7] == 0.0)


@pytest.mark.parametrize("answer", ["up please", "12", 1.5, [[1.0, 2.0]], {"main": 1.0}])
def test_an_answer_that_is_no_command_is_refused_naming_the_sample(answer) -> None:
    class Words:
        def command_for(self, sample: Sample) -> object:
            return answer

    with pytest.raises(ControllerOutputError, match=rf"t = 0\.000 s is {re.escape(repr(answer))}"
                       ": expected a sequence of volts"):
        simulate(Words(), "trms", "pitch_disturbance", duration=0.1)


@pytest.mark.parametrize(("spec", "why"), [
    ("no_colon", "expected module:Class"),
    ("not_a_module_here:X", "module 'not_a_module_here' does not import"),
    ("test_any_controller:Nothing", "has no class or function 'Nothing'"),
])
def test_a_controller_named_wrongly_is_refused_in_one_line(spec, why) -> None:
    with pytest.raises(ConfigError, match=why):
        load_controller(spec)
    res = run_module("rotor_compose.simulation.cli", "trms", "--controller", spec)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1, res.stderr
    assert why in res.stderr


def test_rotor_sim_runs_a_users_controller_and_prints_the_figures(tmp_path) -> None:
    csv = tmp_path / "run.csv"
    res = run_module("rotor_compose.simulation.cli", "trms", "--controller",
                     "test_any_controller:Tsmc",
                     "--duration", "8", "--json", "--csv", str(csv))
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["controller"] == "test_any_controller:Tsmc"
    assert summary["settling_time"] is not None
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape == (4000, len(TRMS_COLUMNS))
    assert csv.read_text().splitlines()[0] == ",".join(TRMS_COLUMNS)
    text = run_module("rotor_compose.simulation.cli", "trms", "--controller",
                      "test_any_controller:Tsmc", "--duration", "3").stdout
    assert "plant: clamped_commands 0, rejected_length 0" in text
    assert "settling time" in text


def test_a_scenario_object_and_a_duration_override_it(monkeypatch) -> None:
    sc = replace(scenario_for("trms", "pitch_disturbance", None), name="mine")
    res = simulate(Constant, "trms", sc, duration=0.2)
    assert res.summary["scenario"] == "mine"
    assert len(res.rows) == 100


def test_the_example_of_docs_controllers_runs_as_printed(capsys) -> None:
    from conftest import ROOT

    text = (ROOT / "docs" / "controllers.md").read_text(encoding="utf-8")
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile(code, "docs/controllers.md", "exec"), scope)
    result = scope["result"]
    assert result.rows.shape == (6000, len(TRMS_COLUMNS))
    # Hover voltages without feedback: the knock is never rejected.
    assert result.summary["settling_time"] is None
    assert_allclose(result.rows[:, 5:7], np.tile([1.359, 0.620], (6000, 1)))
    assert capsys.readouterr().out.startswith("None {")


@pytest.mark.parametrize(("spec", "why"), [
    ("os:getcwd", "cannot be built from a ControllerContext"),
    ("os:getpid", "cannot be built from a ControllerContext"),
    ("builtins:object", "cannot be built from a ControllerContext"),
    ("test_any_controller:_no_law", "which has no command_for"),
])
def test_a_class_that_builds_no_controller_is_refused_in_one_line(spec, why) -> None:
    res = run_module("rotor_compose.simulation.cli", "trms", "--controller", spec,
                     "--duration", "0.1")
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1, res.stderr
    assert why in res.stderr


def _no_law(ctx: ControllerContext) -> str:
    return "a law"


def _monte_carlo(tmp_path, name: str, *args: str) -> list[dict[str, str]]:
    import csv

    out = tmp_path / f"{name}.csv"
    res = run_module("rotor_compose.simulation.cli", "trms", "--runs", "3", "--jobs", "1",
                     "--seed", "4",
                     "--duration", "4", "--csv", str(out), "--json", *args)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["controller"] == (args[1] if args else "tsmc_node")
    with out.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


FIGURE_COLUMNS = ("settling_time", "peak_pitch", "peak_yaw", "rms_pitch", "rms_yaw",
                  "saturation_fraction")


def test_monte_carlo_of_a_users_controller_runs_on_the_same_drawn_plants(tmp_path) -> None:
    """``--runs N --controller``: the same draws as TSMC's Monte Carlo (our TSMC through the
    user's door gives TSMC's figures run by run, to the digit), and run i is the single run
    of seed SEED + i on run i's drawn plant."""
    ours = _monte_carlo(tmp_path, "tsmc")
    theirs = _monte_carlo(tmp_path, "door", "--controller", "test_any_controller:Tsmc")
    # (saturation aside: TSMC's own flag in its Monte Carlo, the contract's rule for any
    # controller; docs/figures.md)
    for a, b in zip(ours, theirs, strict=True):
        assert {k: a[k] for k in a if k not in ("wall_time", "saturation_fraction")} == \
            {k: b[k] for k in a if k not in ("wall_time", "saturation_fraction")}
        assert {b[k] for k in mc.LAW_COUNTERS} == {"0"}
    # The draws reach the user's plant: the runs differ.
    assert len({r["peak_pitch"] for r in theirs}) == 3
    # No draw (a zero spread): run i is rotor_sim --controller --seed 4+i.
    zero = tmp_path / "zero.yaml"
    zero.write_text("model.k_fv: {uniform_rel: 0.0}\n", encoding="utf-8")
    runs = _monte_carlo(tmp_path, "zero", "--controller", "examples.trms_lqr:TrmsLqr",
                        "--distributions", str(zero))
    sc = scenario_for("trms", None, 4.0)
    for i, row in enumerate(runs):
        s = simulate(load_controller("examples.trms_lqr:TrmsLqr"), "trms", sc, 4 + i).summary
        assert float(row["peak_pitch"]) == s["peak_error"]["pitch"]
        assert float(row["rms_yaw"]) == s["rms_error"]["yaw"]
        assert float(row["saturation_fraction"]) == s["saturation_fraction"]


@pytest.mark.parametrize(("args", "why"), [
    (("--controller", "not_a_module_here:X"), "module 'not_a_module_here' does not import"),
    (("--controller", "test_any_controller:Tsmc", "--controller-params",
      str(CONFIG / "tsmc.yaml")), "not --controller-params"),
])
def test_monte_carlo_refuses_a_bad_controller_in_one_line(args, why) -> None:
    res = run_module("rotor_compose.simulation.cli", "trms", "--runs", "2", "--jobs", "1", *args)
    assert res.returncode == 2
    assert why in res.stderr


class ThreeVolts(Constant):
    """Three volts for a rig of two motors: every command rejected."""

    volts: ClassVar[list[float]] = [1.0, 0.0, 0.0]


def test_rotor_sim_names_what_a_controller_did_wrong_as_rig_does() -> None:
    res = run_module("rotor_compose.simulation.cli", "trms", "--controller",
                     "test_any_controller:ThreeVolts", "--duration", "1", "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    # rig_user.misbehaviour's words, from the plant core's counts.
    assert summary["controller_faults"] == [
        "500 commands of the wrong length and 0 not finite, rejected by the plant"]
    ok = json.loads(run_module("rotor_compose.simulation.cli", "trms", "--controller",
                               "test_any_controller:Tsmc", "--duration", "1",
                               "--json").stdout)
    assert ok["controller_faults"] == []
