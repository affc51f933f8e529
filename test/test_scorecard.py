"""``rig trms --scorecard``: every controller through the same door, its figures those an
independent offline run of the same law computes, and the files it promises."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIG, RIG_RUN_GUARD, ROOT, leftover_nodes, run_cli

from rotor_base.paramspec import load_ros_params
from rotor_compose.bringup import cli as rig
from rotor_compose.simulation import trms_loop
from rotor_compose.simulation.any_controller import simulate
from rotor_compose.simulation.cli import scenario_for

LQR = "examples.trms_lqr:TrmsLqr"


def _offline_figures(controller, scenario: str, duration: float) -> dict:
    """What the scorecard must say of ``controller``, from simulate()'s rows, with
    "saturated" as the scorecard counts it (a command at a limit)."""
    rows = simulate(controller, "trms", scenario, seed=0, duration=duration).rows
    at_limit = np.any(np.abs(rows[:, 5:7]) >= 2.5, axis=1).astype(float)
    sc = scenario_for("trms", scenario, duration)
    plant = trms_loop.setup_plant(load_ros_params(CONFIG / "trms.yaml", "trms_node"), sc, 0)
    return trms_loop.regulation_figures(plant.encoder_zero, sc.event_time, rows[:, 0],
                                        rows[:, 1:3], rows[:, 5:7], at_limit)


@pytest.mark.slow
@pytest.mark.process
def test_the_scorecard_rows_are_the_offline_runs_of_the_same_laws(ros_env, tmp_path) -> None:
    from test_any_controller import Tsmc

    from examples.trms_lqr import TrmsLqr

    out = tmp_path / "card"
    env = {**ros_env, "PYTHONPATH": os.pathsep.join([str(ROOT / "test"), str(ROOT)])}
    run = subprocess.run([sys.executable, "-m", "rotor_compose.bringup.cli", "trms", "--scorecard",
                          "--controller", LQR, "--scenarios", "start_offset", "--duration",
                          "1", "--out", str(out), "--json"],
                         env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=RIG_RUN_GUARD, check=False)
    assert run.returncode == 0, run.stderr
    assert leftover_nodes(ros_env["ROS_DOMAIN_ID"]) == []
    card = json.loads(run.stdout)
    assert [r["controller"] for r in card["rows"]] == ["tsmc", "tsmc_paper", LQR]
    fair = card["fair"]
    assert fair["plant_sha256"] == hashlib.sha256((CONFIG / "trms.yaml").read_bytes()
                                                  ).hexdigest()
    assert (fair["seeds"], fair["scenarios"], fair["duration"]) == ([0], ["start_offset"], 1.0)
    # Each row is what the same law gives offline: lock-step over DDS is deterministic.
    for row, law in ((card["rows"][0], Tsmc), (card["rows"][2], TrmsLqr)):
        want = _offline_figures(law, "start_offset", 1.0)
        assert row["rms_pitch"] == want["rms_error"]["pitch"]
        assert row["peak_yaw"] == want["peak_error"]["yaw"]
        assert row["effort_main"] == want["control_effort_rms"][0]
        assert row["saturated"] == pytest.approx(100.0 * want["saturation_fraction"])
        # Issue 27: the whole run's chatter, transients included, per motor.
        run = want["chatter"]["whole_run"]
        for motor in ("main", "tail"):
            assert row[f"dv_mean_{motor}"] == run["mean_abs_dv"][motor]
            assert row[f"dv_p99_{motor}"] == run["p99_abs_dv"][motor]
            assert row[f"dv_max_{motor}"] == run["max_abs_dv"][motor]
            assert row[f"big_steps_{motor}"] == pytest.approx(
                100.0 * run["large_step_fraction"][motor], abs=1e-12)
        assert (row["clamped"], row["rejected"], row["watchdog_trips"], row["unanswered"],
                row["faults"]) == (0, 0, 0, 0, [])
    for name in ("scorecard.txt", "scorecard.csv", "scorecard.json", "overlay.png"):
        assert (out / name).stat().st_size > 0, name
    assert sorted(p.name for p in (out / "bags").iterdir()) == sorted(
        f"{n}_start_offset_0.mcap" for n in ("tsmc", "tsmc_paper", "examples.trms_lqr_TrmsLqr"))
    assert json.loads((out / "scorecard.json").read_text()) == card


@pytest.mark.parametrize(("args", "why"), [
    (["trms", "--scorecard", "--seeds", "one"], "--seeds 'one': expected comma-separated"),
    (["trms", "--scorecard", "--scenarios", "no_such"], "no_such"),
    (["trms", "--scorecard", "--mode", "realtime"], "runs in lock-step"),
    (["heli3dof", "--scorecard", "--scenarios", "pitch_disturbance"], "pitch_disturbance"),
    (["trms", "--controller", "a:B", "--controller", "c:D"], "several go with --scorecard"),
])
def test_a_bad_scorecard_is_refused_in_one_line_before_any_run(args, why, tmp_path) -> None:
    r = run_cli(rig.main, *args, "--out", str(tmp_path / "card"))
    assert r.returncode == 2
    assert why in r.stderr
    assert not (tmp_path / "card").exists()


@pytest.mark.slow
@pytest.mark.process
def test_the_helicopter_scorecard_rows_are_the_offline_runs_of_the_same_laws(ros_env,
                                                                           tmp_path) -> None:
    """The helicopter's card: our model-following law (mfc_node through the user's door,
    told the reference as any controller is), the paper's, and the example LQR; each row
    is what the same law gives offline against the same reference."""
    from test_any_controller_heli import Mfc

    from examples.heli_lqr import HeliLqr

    out = tmp_path / "card"
    env = {**ros_env, "PYTHONPATH": os.pathsep.join([str(ROOT / "test"), str(ROOT)])}
    run = subprocess.run([sys.executable, "-m", "rotor_compose.bringup.cli", "heli3dof",
                          "--scorecard", "--controller", "examples.heli_lqr:HeliLqr",
                          "--scenarios", "nominal", "--duration", "1", "--out", str(out),
                          "--json"], env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=RIG_RUN_GUARD, check=False)
    assert run.returncode == 0, run.stderr
    assert leftover_nodes(ros_env["ROS_DOMAIN_ID"]) == []
    card = json.loads(run.stdout)
    assert [r["controller"] for r in card["rows"]] == ["mfc", "mfc_paper",
                                                       "examples.heli_lqr:HeliLqr"]
    assert card["fair"]["rig"] == "heli3dof"
    assert card["fair"]["plant_sha256"] == hashlib.sha256(
        (CONFIG / "heli3dof.yaml").read_bytes()).hexdigest()
    for row, law in ((card["rows"][0], Mfc), (card["rows"][2], HeliLqr)):
        want = simulate(law, "heli3dof", "nominal", seed=0, duration=1.0).summary
        for k in ("elevation", "travel"):
            assert row[f"rms_{k}"] == want["rms_error"][k]
            assert row[f"peak_{k}"] == want["peak_error"][k]
        assert row["effort_front"] == want["control_effort_rms"][0]
        assert row["dv_p99_back"] == want["chatter"]["whole_run"]["p99_abs_dv"]["back"]
        assert (row["clamped"], row["rejected"], row["watchdog_trips"], row["unanswered"],
                row["faults"]) == (0, 0, 0, 0, [])
    for name in ("scorecard.txt", "scorecard.csv", "scorecard.json", "overlay.png"):
        assert (out / name).stat().st_size > 0, name
