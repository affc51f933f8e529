"""``rig trms --controller``: a user's controller in the rig's graph, in both time modes,
judged by the contract's topics alone (docs/controllers.md)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import RIG_RUN_GUARD, ROOT, leftover_nodes, run_cli
from test_reference_topic import reference_by_stamp

from rotor_compose.bringup import cli as rig
from rotor_compose.bringup.rig_user import controller_command
from rotor_compose.review import cli as review_fit
from rotor_compose.simulation.any_controller import HELI_COLUMNS, TRMS_COLUMNS, simulate

TEST = Path(__file__).resolve().parent
PLAIN = f"{sys.executable} {TEST / 'plain_controller.py'}"


def _rig(ros_env: dict[str, str], tmp_path: Path, *args: str, rig: str = "trms"
         ) -> tuple[int, dict, str]:
    """``rig RIG ARGS --json --csv`` as a user runs it; exit code, JSON, stderr."""
    env = {**ros_env, "PYTHONPATH": os.pathsep.join([str(TEST), str(ROOT)])}
    out = subprocess.run([sys.executable, "-m", "rotor_compose.bringup.cli", rig, *args, "--json",
                          "--csv", str(tmp_path / "rig.csv"), "--log",
                          str(tmp_path / "nodes.log")],
                         env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=RIG_RUN_GUARD, check=False)
    assert leftover_nodes(ros_env["ROS_DOMAIN_ID"]) == []
    err = out.stderr
    log = tmp_path / "nodes.log"
    if out.returncode != 0 and log.exists():
        # What the nodes said (a node aborted because it did not exit says where it was).
        err += "--- nodes.log, its end ---\n" + log.read_text(errors="replace")[-4000:]
    return out.returncode, json.loads(out.stdout) if out.stdout.strip() else {}, err


@pytest.mark.slow
def test_a_helicopter_law_runs_over_dds_in_lockstep_as_simulate_runs_it(ros_env,
                                                                         tmp_path) -> None:
    """heli_law_node, told the scenario's reference by rig, gives simulate()'s rows: the
    samples, the reference and every command to the bit. The law answers fast, so its
    answer to sample k+1 can reach rig's monitor before sample k+1 itself: the rows held
    the next sample's command on 142 of 1000 samples before the monitor knew lock-step."""
    from test_any_controller_heli import Hover

    bag = tmp_path / "run.mcap"
    code, s, err = _rig(ros_env, tmp_path, "--mode", "lockstep", "--duration", "2",
                        "--seed", "1", "--controller", "test_any_controller_heli:Hover",
                        "--bag", str(bag), rig="heli3dof")
    assert code == 0, err
    assert s["controller_faults"] == []
    assert s["lockstep_timeouts"] == 0
    rows = np.loadtxt(tmp_path / "rig.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "rig.csv").read_text().splitlines()[0].split(",")
    assert header == list(HELI_COLUMNS)       # (it said mfc_node's 27 columns)
    offline = simulate(Hover, "heli3dof", "nominal", seed=1, duration=2.0)
    assert rows.shape == offline.rows.shape == (1000, len(HELI_COLUMNS))
    np.testing.assert_array_equal(rows, offline.rows)
    figures = ("rms_error", "peak_error", "final_error", "control_effort_rms",
               "saturation_fraction", "chatter")
    for key in figures:
        assert s[key] == offline.summary[key], key
    # The graph published the reference the figures measure against, at every sample.
    enc, ref = reference_by_stamp(bag)
    assert [ns for ns, _ in ref] == sorted(enc)
    np.testing.assert_array_equal([list(m.position) for _, m in ref], rows[:, 4:6])
    # The bag has no mfc_state: review rebuilds the reference rig stored in the run info
    # and pairs the commands as rig's monitor does, and gives the same figures and a plot.
    review = run_cli(review_fit.main, str(bag), "--json", "--plot", str(tmp_path / "r.png"))
    assert review.returncode == 0, review.stderr
    fig = json.loads(review.stdout)["rigs"]["heli3dof"]
    assert fig["commands_from"] == "motor_voltage"
    for key in figures:
        assert fig[key] == s[key], key
    assert (tmp_path / "r.png").stat().st_size > 0


@pytest.mark.slow
def test_a_law_on_the_kit_runs_over_dds_in_lockstep_as_simulate_runs_it(ros_env,
                                                                         tmp_path) -> None:
    """The user's ROS-free class, run by law_node on the kit's shell in rig's graph, gives
    the samples and commands simulate() gives offline: same scenario, seed and law."""
    from test_any_controller import Tsmc

    bag = tmp_path / "run.mcap"
    code, s, err = _rig(ros_env, tmp_path, "--mode", "lockstep", "--duration", "2",
                        "--seed", "4", "--controller", "test_any_controller:Tsmc",
                        "--bag", str(bag))
    assert code == 0, err
    assert s["controller_faults"] == []
    assert s["lockstep_timeouts"] == 0
    rows = np.loadtxt(tmp_path / "rig.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "rig.csv").read_text().splitlines()[0].split(",")
    assert header == list(TRMS_COLUMNS)       # (it said tsmc_node's columns)
    offline = simulate(Tsmc, "trms", "pitch_disturbance", seed=4, duration=2.0)
    assert rows.shape == offline.rows.shape == (1000, len(TRMS_COLUMNS))
    # Every column, "saturated" too: offline as over DDS a command at a limit, whoever
    # clipped it (a law clipping itself counted 0 % offline and 28 % over DDS before).
    np.testing.assert_array_equal(rows, offline.rows)
    for key in ("rms_error", "peak_error", "final_error", "control_effort_rms",
                "saturation_fraction"):
        assert s[key] == offline.summary[key], key
    # The bag of a controller with no state topic of its own gets the same figures in
    # review, from the contract's topics and the offsets rig stored in the run info.
    review = run_cli(review_fit.main, str(bag), "--json")
    assert review.returncode == 0, review.stderr
    fig = json.loads(review.stdout)["rigs"]["trms"]
    assert fig["commands_from"] == "motor_voltage"
    for key in ("settling_time", "rms_error", "peak_error", "control_effort_rms",
                "saturation_fraction"):
        assert fig[key] == s[key], key


def test_a_controller_that_never_answers_is_named_and_the_run_given_up(ros_env,
                                                                        tmp_path) -> None:
    """Lock-step would wait the plant's lockstep_timeout (10 s) on every sample: hours."""
    code, info, err = _rig(ros_env, tmp_path, "--mode", "lockstep",
                           "--controller", f"{PLAIN} silent")
    assert code == 1, err
    assert info["gave_up"]
    assert info["commands_seen"] == 0


def test_commands_of_the_wrong_length_are_counted_by_the_plant_and_named(ros_env,
                                                                          tmp_path) -> None:
    code, s, err = _rig(ros_env, tmp_path, "--mode", "lockstep", "--duration", "1",
                        "--controller", f"{PLAIN} short")
    assert code == 0, err
    counters = s["plant_counters"]
    assert counters["rejected_length"] == counters["samples"] == 500
    assert counters["commands_valid"] == 0
    assert len(s["controller_faults"]) == 1


@pytest.mark.slow
def test_the_plain_rclpy_example_is_the_kit_example_sample_for_sample(ros_env,
                                                                     tmp_path) -> None:
    """examples/trms_lqr_node.py (no kit) and examples.trms_lqr:TrmsLqr offline: the same
    law, so in lock-step the same samples and commands."""
    from examples.trms_lqr import TrmsLqr

    node = f"{sys.executable} {ROOT / 'examples' / 'trms_lqr_node.py'}"
    code, s, err = _rig(ros_env, tmp_path, "--mode", "lockstep", "--duration", "2",
                        "--scenario", "start_offset", "--controller", node)
    assert code == 0, err
    assert s["controller_faults"] == []
    rows = np.loadtxt(tmp_path / "rig.csv", delimiter=",", skiprows=1)
    offline = simulate(TrmsLqr, "trms", "start_offset", seed=0, duration=2.0)
    np.testing.assert_array_equal(rows, offline.rows)


@pytest.mark.slow
def test_the_plain_rclpy_helicopter_example_is_the_kit_example_sample_for_sample(
        ros_env, tmp_path) -> None:
    """examples/heli_lqr_node.py (no kit; the reference from the graph's topic) and
    examples.heli_lqr:HeliLqr offline: the same law, so in lock-step the same rows."""
    from examples.heli_lqr import HeliLqr

    node = f"{sys.executable} {ROOT / 'examples' / 'heli_lqr_node.py'}"
    code, s, err = _rig(ros_env, tmp_path, "--mode", "lockstep", "--duration", "2",
                        "--controller", node, rig="heli3dof")
    assert code == 0, err
    assert s["controller_faults"] == []
    rows = np.loadtxt(tmp_path / "rig.csv", delimiter=",", skiprows=1)
    offline = simulate(HeliLqr, "heli3dof", "nominal", seed=0, duration=2.0)
    np.testing.assert_array_equal(rows, offline.rows)


@pytest.mark.realtime
def test_a_plain_rclpy_controller_closes_the_loop_in_real_time(ros_env, tmp_path) -> None:
    """A node that follows the contract and nothing else (no kit): rig runs it and the
    figures come from the contract's topics."""
    code, s, err = _rig(ros_env, tmp_path, "--duration", "2", "--controller",
                        f"{PLAIN} hold")
    assert code == 0, err
    rows = np.loadtxt(tmp_path / "rig.csv", delimiter=",", skiprows=1)
    assert len(rows) > 100
    answered = rows[:, TRMS_COLUMNS.index("voltage_main")] == 1.0
    assert answered.sum() > len(rows) / 2
    assert s["plant_counters"]["commands_valid"] > 0


@pytest.mark.parametrize(("spec", "why"), [
    ("no_such_program --flag", "no program 'no_such_program'"),
    ("'unbalanced", "No closing quotation"),
    ("", "expected a command line or module:Class"),
    ("my_lwa:PidLaw", "module 'my_lwa' does not import: .* on PYTHONPATH"),
    ("test_any_controller:PIDLaw", "has no class or function 'PIDLaw'"),
])
def test_a_controller_command_that_cannot_run_is_refused_before_anything_starts(
        spec, why) -> None:
    from rotor_base.errors import ConfigError

    with pytest.raises(ConfigError, match=why):
        controller_command(spec)


def test_a_law_name_runs_law_node_and_a_command_runs_as_given() -> None:
    assert controller_command("examples.trms_lqr:TrmsLqr")[1:] == (
        "-m", "rotor_control.law_node", "--ros-args", "-p", "law:=examples.trms_lqr:TrmsLqr")
    assert controller_command(f"{sys.executable} -u x.py")[1:] == ("-u", "x.py")
    # "python" is rig's own interpreter, whatever python the PATH has (the system's had no
    # rclpy when rig ran from the venv without activating it).
    assert controller_command("python examples/trms_lqr_node.py") == (
        sys.executable, "examples/trms_lqr_node.py")
    assert controller_command("python3 -u x.py")[0] == sys.executable


def test_rig_refuses_a_bad_controller_in_one_line_on_either_rig() -> None:
    bad = run_cli(rig.main, "trms", "--controller", "no_such_program")
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1
    heli = run_cli(rig.main, "heli3dof", "--controller", "x:Y")
    assert heli.returncode == 2
    assert "'x'" in heli.stderr
    # Our identifier is mfc_node's; a user's helicopter law runs without it.
    ident = run_cli(rig.main, "heli3dof", "--controller", "test_any_controller_heli:Hover",
                    "--adaptation", "integral")
    assert ident.returncode == 2
    assert "--adaptation is our identifier's" in ident.stderr


def test_a_misspelled_law_is_refused_before_any_run_of_rig_or_the_scorecard(tmp_path) -> None:
    """One line, exit 2, nothing started or written (the scorecard ran both TSMC rows,
    43 s, before it found a typo in the third, as a new user saw)."""
    for args in (("--controller", "my_lwa:PidLaw"),
                 ("--scorecard", "--controller", "my_lwa:PidLaw", "--out",
                  str(tmp_path / "card"))):
        res = run_cli(rig.main, "trms", *args)
        assert res.returncode == 2
        assert res.stderr.count("\n") == 1, res.stderr
        assert "module 'my_lwa' does not import" in res.stderr
    assert not (tmp_path / "card").exists()


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_second_command_source_beside_the_controller_is_named(ros_env, ros_node, tmp_path,
                                                                procs, mode) -> None:
    """A `ros2 topic pub` left running on motor_voltage: in real time the plant takes both
    and rig names it among the controller's faults; in lock-step the plant holds its clock
    (it cannot tell whose answer is the sample's) and rig gives up naming it, instead of
    stalling until its deadline."""
    stray = procs.run([sys.executable, str(TEST / "plain_controller.py"), "stray",
                       "--ros-args", "-r", "__ns:=/trms"])
    # On the graph before rig starts: a 2 s real-time run is shorter than a Python node's
    # start-up on a loaded machine (one idle run saw one publisher of motor_voltage).
    assert ros_node.spin_until(
        lambda: ros_node.count_publishers("/trms/motor_voltage") == 1, 60), "no stray"
    # Lock-step holds once the plant has discovered the stray (a pre-existing participant:
    # well under a second); a 2 s run here takes about one, so the lock-step run is long
    # enough to be held, whatever the machine.
    code, s, err = _rig(ros_env, tmp_path, "--mode", mode, "--duration",
                        "30" if mode == "lockstep" else "2", "--controller", f"{PLAIN} hold")
    assert stray.poll() is None, "the stray publisher died"
    assert code == 1 if mode == "lockstep" else code == 0, err
    if mode == "lockstep":
        assert "2 nodes publish motor_voltage" in s["gave_up"]
    else:
        assert s["plant_counters"]["command_publishers"] == 2
        assert any("2 nodes publish motor_voltage" in f for f in s["controller_faults"])


def test_a_law_that_raises_stops_its_node_and_is_named_with_its_traceback(ros_env,
                                                                           tmp_path) -> None:
    """The law's exception ends law_node (exit 1) with the traceback in --log; rig stops
    the run there and names it among the controller's faults."""
    code, s, err = _rig(ros_env, tmp_path, "--mode", "lockstep", "--duration", "2",
                        "--controller", "test_any_controller:RaisesLate")
    assert code == 1, err
    assert s["exit_codes"]["controller"] == 1
    assert any(f.startswith("exited with code 1") for f in s["controller_faults"])
    # The run stopped where the law did (answered up to t = 0.5 s), not at its end.
    assert s["plant_counters"]["samples"] < 1000
    log = (tmp_path / "nodes.log").read_text(errors="replace")
    assert "ZeroDivisionError: a bug in the law" in log


def test_a_controller_that_fails_at_its_start_gives_up_the_run_before_the_plant(
        ros_env, tmp_path) -> None:
    """The plant is not started for a controller that died while the graph was matched;
    without --log rig shows the nodes' last lines, so the node's own words are not lost."""
    node = f"{sys.executable} -c \"import sys; print('my node refuses'); sys.exit(3)\""
    out = subprocess.run([sys.executable, "-m", "rotor_compose.bringup.cli", "trms", "--mode",
                          "lockstep", "--controller", node, "--json"],
                         env=ros_env, cwd=ROOT, capture_output=True, text=True,
                         timeout=RIG_RUN_GUARD, check=False)
    assert leftover_nodes(ros_env["ROS_DOMAIN_ID"]) == []
    assert out.returncode == 1, out.stderr
    info = json.loads(out.stdout)
    assert info["gave_up"] == "controller exited with code 3 before the run"
    assert info["exit_codes"] == {"controller": 3}      # no plant was started
    assert "my node refuses" in out.stderr


def test_the_scorecard_says_before_it_starts_when_its_runs_are_too_short_to_settle(
        tmp_path) -> None:
    res = run_cli(rig.main, "trms", "--scorecard", "--scenarios",
                  "pitch_disturbance,start_offset", "--duration", "4", "--controller",
                  "my_lwa:PidLaw", "--out", str(tmp_path / "card"))
    assert res.returncode == 2       # the typo, after the warning, before any run
    warned = [ln for ln in res.stderr.splitlines() if "too short to settle" in ln]
    assert len(warned) == 1
    assert warned[0].startswith("scorecard: pitch_disturbance ends 4 s in, 2 s after")
