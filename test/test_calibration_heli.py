"""The helicopter's calibration loop end to end (issue 17): the identification run of a plant
the fitter never sees, recorded over DDS; ``bag_review`` of the bag shows the excitation and
the fit; ``rotor_calibrate`` writes a file that heli3dof_node (under ``rig``), ``rotor_sim``
and ``rotor_analysis`` take as is, and the MFC and RLS files regenerate from it."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_lockstep_equals_sim, run_module

from rotor_base.paramspec import build, load_ros_params, split_params
from rotor_base.resources import default_config
from rotor_compose.calibration.param_file import write_calibrated
from rotor_compose.simulation import heli_loop
from rotor_plant.heli3dof.rig import HeliRigParams, true_p

# The rig the user has: p-scales and constant torques unknown to the fitter
# (benchmarks/calibration_heli.py, case 0).
HIDDEN = {"true_plant.p_scale": [1.15, 1.1, 1.5, 0.85, 1.0, 0.9, 1.3, 1.1, 1.2, 0.9],
          "true_plant.torque_elevation": -0.1, "true_plant.torque_pitch": 0.01,
          "true_plant.torque_travel": 0.03}


def _run(args: list[str], env: dict[str, str], timeout: float = 600
         ) -> subprocess.CompletedProcess[str]:
    """``python -m ARGS``: ``rig`` as its own process (it starts the nodes), the offline
    tools in this process (the same code; a fresh interpreter costs seconds)."""
    if args[0] != "rotor_compose.bringup.cli":
        return run_module(*args)
    return subprocess.run([sys.executable, "-m", *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, check=False)


def _version() -> str:
    text = (ROOT / "package.xml").read_text(encoding="utf-8")
    return text.split("<version>", 1)[1].split("</version>", 1)[0]


@pytest.mark.slow
def test_heli_calibrated_file_runs_with_every_tool_and_review_shows_the_fit(
        ros_env: dict[str, str], tmp_path: Path) -> None:
    nominal_file = default_config("heli3dof.yaml")
    hidden = tmp_path / "hidden.yaml"
    write_calibrated(nominal_file, hidden, "heli3dof_node", HIDDEN, {}, ["hidden plant"])
    bag = tmp_path / "heli_ident.mcap"
    rig = _run(["rotor_compose.bringup.cli", "heli3dof", "--scenario", "identification",
                "--duration", "20", "--mode", "lockstep", "--params-file", str(hidden),
                "--bag", str(bag)], ros_env)
    assert rig.returncode == 0, rig.stderr
    assert bag.exists(), rig.stderr

    out, report = tmp_path / "calibrated.yaml", tmp_path / "report"
    cal = _run(["rotor_compose.calibration.cli", "heli3dof", str(bag), "--out", str(out),
                "--report", str(report), "--json"], ros_env)
    assert cal.returncode == 0, cal.stderr
    # The report says which bag (content hash), which version, which model.
    digest = hashlib.sha256(bag.read_bytes()).hexdigest()
    text = (report / "report.md").read_text(encoding="utf-8")
    for what in (str(bag), digest, f"Calibrated by rotor-rig {_version()}", "Rig: heli3dof",
                 "rotor_plant.heli3dof.model", str(nominal_file)):
        assert what in text, what
    assert f"sha256 {digest}" in out.read_text(encoding="utf-8")
    summary = json.loads(cal.stdout)
    assert summary["bags"][0]["sha256"] == digest
    assert summary["calibrated_by"]["version"] == _version()

    # bag_review: the excitation the controller's stored parameters describe, and the fit
    # of three models (the recorded plant, the nominal file, the calibrated file).
    plot = tmp_path / "review.png"
    review = _run(["rotor_compose.review.cli", str(bag), "--model", str(nominal_file),
                   "--model", str(out), "--json", "--plot", str(plot)], ros_env)
    assert review.returncode == 0, review.stderr
    heli = json.loads(review.stdout)["rigs"]["heli3dof"]
    assert heli["excitation"]["kind"] == "prbs"
    assert heli["excitation"]["band_hz"] == pytest.approx([0.0, 0.44 / 0.2])
    fits = {f["model"]: f for f in heli["fit"]["predictions"]}
    assert set(fits) == {"recorded plant", "heli3dof.yaml", "calibrated.yaml"}
    rms = {m: np.array(list(f["fit_rms_residual"].values())) for m, f in fits.items()}
    # The true plant and the calibrated file predict the run; the nominal file does not.
    assert np.all(rms["recorded plant"] < 0.5 * rms["heli3dof.yaml"]), rms
    assert np.all(rms["calibrated.yaml"] < 0.5 * rms["heli3dof.yaml"]), rms
    assert "in-sample" in fits["calibrated.yaml"]["in_sample"]
    assert "in_sample" not in fits["heli3dof.yaml"]
    np.testing.assert_allclose(rms["calibrated.yaml"],
                               [b for _, b in summary["prediction_rms"].values()], rtol=0.05)
    assert plot.stat().st_size > 50_000
    text = _run(["rotor_compose.review.cli", str(bag), "--model", str(out)], ros_env).stdout
    assert "excitation band 0 .. 2.2 Hz (a new sign every 0.2 s)" in text
    assert "calibrated.yaml (" in text
    assert "rms residual:" in text

    # rotor_analysis: the file's model is the fitted one (close to the hidden plant's).
    ana = _run(["rotor_compose.analysis.cli", "heli3dof", "--params-file", str(out), "--json"],
               ros_env)
    nom = _run(["rotor_compose.analysis.cli", "heli3dof", "--json"], ros_env)
    assert ana.returncode == nom.returncode == 0, ana.stderr
    fitted, nominal = json.loads(ana.stdout), json.loads(nom.stdout)
    p_hidden = true_p(build(HeliRigParams, split_params(
        HeliRigParams, load_ros_params(hidden, "heli3dof_node"))[0]))
    well_determined = [0, 1, 3, 5, 7, 9]          # p1 p2 p4 p6 p8 p10 (not the frictions)
    np.testing.assert_allclose(np.array(list(fitted["true_p"].values()))[well_determined],
                               np.array(p_hidden)[well_determined], rtol=0.05)
    # The new hover point and linearisation: the fitted model's, not the constants'.
    hover = -(fitted["true_p"]["p1"] + fitted["true_p"]["p11"]) / fitted["true_p"]["p4"] / 2
    assert fitted["hover_voltage_each"] == pytest.approx(hover, rel=1e-12)
    assert fitted["hover_voltage_each"] != pytest.approx(nominal["hover_voltage_each"],
                                                         rel=1e-2)
    np.testing.assert_allclose(fitted["B"][1], [fitted["true_p"]["p4"]] * 2, rtol=1e-6)
    np.testing.assert_allclose(fitted["A"][3][2], fitted["true_p"]["p6"], rtol=1e-6)
    # The controller's and the identifier's files regenerate from it.
    mfc, rls = tmp_path / "mfc.yaml", tmp_path / "rls.yaml"
    for option, path in (("--mfc-config", mfc), ("--rls-config", rls)):
        gen = _run(["rotor_compose.analysis.cli", "heli3dof", "--params-file", str(out), option],
                   ros_env)
        assert gen.returncode == 0, gen.stderr
        assert f"from {out}" in gen.stdout.splitlines()[1]
        path.write_text(gen.stdout, encoding="utf-8")
    mfc_p = yaml.safe_load(mfc.read_text())["/**"]["ros__parameters"]["nominal_p"]
    np.testing.assert_allclose(mfc_p, list(fitted["true_p"].values())[:10], rtol=1e-12)
    # heli3dof_node and mfc_node over DDS (rig, lock-step) run the calibrated file and the
    # regenerated controller as rotor_sim does, sample for sample.
    assert_lockstep_equals_sim(ros_env, tmp_path, [
        "heli3dof", "--params-file", str(out), "--controller-params", str(mfc),
        "--duration", "4"], (2000, len(heli_loop.COLUMNS)))
    sim = _run(["rotor_compose.simulation.cli", "heli3dof", "--params-file", str(out),
                "--controller-params", str(mfc), "--identifier-params", str(rls),
                "--adaptation", "integral", "--duration", "20", "--json"], ros_env)
    assert sim.returncode == 0, sim.stderr
    assert json.loads(sim.stdout)["final_p"]
