"""Calibration of the emulator from bags (issue 17): the identification experiment, the
fit, the calibrated file, and its prediction of a plant the fitter has never seen."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_lockstep_equals_sim, run_module

from rotor_base.errors import ConfigError
from rotor_base.excitation import Excitation, ExcitationParams
from rotor_base.paramspec import build, load_ros_params
from rotor_base.resources import default_config
from rotor_base.scenarios import load_scenarios, pick
from rotor_compose.calibration import check as calib_check
from rotor_compose.calibration.data import CalibrationDataError, resolve_bag
from rotor_compose.calibration.param_file import calibrated_text
from rotor_compose.calibration.trms import TrmsCalibration
from rotor_compose.simulation import trms_loop
from rotor_control.tsmc.controller import TsmcController, TsmcParams

TRMS_FACTORS = {"model.k_fv": 1.2, "model.k_fh": 0.85, "model.m_cb": 1.3, "model.f_rv": 3.0,
                "model.f_rh": 2.0, "model.B_mr": 1.5, "model.B_tr": 0.7}


@pytest.mark.parametrize("kind", ["prbs", "multisine"])
def test_excitation_is_bounded_seeded_and_confined_to_its_window(kind: str) -> None:
    p = ExcitationParams(kind=kind, amplitude=(0.4, 0.1), start=2.0, end=12.0, ramp=1.0,
                         seed=5)
    ex = Excitation(p, 2)
    t = np.arange(0.0, 14.0, 0.002)
    v = np.array([ex.value(x) for x in t])
    assert np.all(np.abs(v) <= np.array([0.4, 0.1]) + 1e-12)
    inside = (t >= 3.0) & (t < 11.0)
    assert np.all(v[(t < 2.0) | (t >= 12.0)] == 0.0)
    assert np.std(v[inside, 0]) > 0.1          # it does excite, at a good fraction of the peak
    twin = Excitation(p, 2)
    again = np.array([twin.value(x) for x in t])
    np.testing.assert_array_equal(v, again)
    other = Excitation(ExcitationParams(**{**p.__dict__, "seed": 6}), 2)
    assert not np.array_equal(v, np.array([other.value(x) for x in t]))


def test_excitation_off_by_default_and_validated() -> None:
    assert not Excitation(ExcitationParams(), 2).active
    with pytest.raises(ConfigError, match="expected end > start"):
        ExcitationParams(kind="prbs", amplitude=(0.1, 0.1), start=5.0, end=5.0)
    with pytest.raises(ConfigError, match="expected 2 \\(one per motor\\)"):
        Excitation(ExcitationParams(kind="prbs", amplitude=(0.1,), end=1.0), 2)
    with pytest.raises(ConfigError, match=r"excitation\.kind"):
        build(TsmcParams, {"excitation.kind": "sawtooth"})


def test_tsmc_adds_the_excitation_to_its_command_before_the_clamp() -> None:
    base = load_ros_params(default_config("tsmc.yaml"), "tsmc_node")
    ex = {"excitation.kind": "prbs", "excitation.amplitude": [0.3, 0.2],
          "excitation.start": 0.0, "excitation.end": 5.0, "excitation.ramp": 0.0}
    plain, shaken = TsmcController(build(TsmcParams, base)), TsmcController(
        build(TsmcParams, {**base, **ex}))
    signal = Excitation(build(TsmcParams, {**base, **ex}).excitation, 2)
    for k in range(20):
        t = 100.0 + 0.002 * k                 # stamps need not start at 0: time since the first
        a = plain.step(t, 0.0, 0.0, 190.0, 150.0)
        b = shaken.step(t, 0.0, 0.0, 190.0, 150.0)
        np.testing.assert_allclose(np.subtract(b.voltage, a.voltage), signal.value(t - 100.0),
                                   atol=1e-12)


@pytest.mark.slow
def test_calibrated_trms_predicts_a_perturbed_plant_it_never_saw() -> None:
    """Issue 17's figure on one seeded case: the calibrated emulator's closed-loop error on
    a scenario it was not fitted on is at most a quarter of the nominal emulator's."""
    nominal = load_ros_params(default_config("trms.yaml"), "trms_node")
    tsmc = load_ros_params(default_config("tsmc.yaml"), "tsmc_node")
    truth = calib_check.perturbed(nominal, TRMS_FACTORS)
    scenarios = load_scenarios(default_config("trms_scenarios.yaml"))
    rows = trms_loop.run_closed_loop(trms_loop.setup_run(
        truth, tsmc, pick(scenarios, "identification", 16.0), 4))
    # The fitter gets the readings and commands only, and the nominal file.
    cal = TrmsCalibration([calib_check.trms_record(rows)], nominal)
    res = cal.fit()
    fitted = dict(nominal)
    fitted.update(zip(res.names, map(float, res.value), strict=True))
    for sc in ("pitch_disturbance", "from_rest"):
        ref = calib_check.trms_response(truth, tsmc, scenarios[sc], 4)
        e_nom = calib_check.prediction_error(ref, calib_check.trms_response(
            nominal, tsmc, scenarios[sc], 4))
        e_cal = calib_check.prediction_error(ref, calib_check.trms_response(
            fitted, tsmc, scenarios[sc], 4))
        assert e_cal <= 0.25 * e_nom, (sc, e_cal, e_nom)
    # The perturbed thrust and counterweight are found within their 95 % intervals' reach.
    for name in ("model.k_fv", "model.k_fh", "model.m_cb"):
        i = res.names.index(name)
        np.testing.assert_allclose(res.value[i], truth[name], rtol=0.02)


def test_calibrated_text_keeps_the_layout_and_refuses_unknown_names() -> None:
    text = default_config("trms.yaml").read_text(encoding="utf-8")
    out = calibrated_text(text, {"model.k_fv": 1.5e-5}, {"model.k_fv": "fitted from x.mcap"},
                          ["CALIBRATED"])
    assert out.startswith("# CALIBRATED\n")
    assert "      k_fv: 1.500000e-05   # fitted from x.mcap" in out
    changed = [(a, b) for a, b in zip(text.splitlines(), out.splitlines()[1:], strict=True)
               if a != b]
    assert len(changed) == 1
    tree = yaml.safe_load(out)["/**"]["ros__parameters"]
    assert tree["model"]["k_fv"] == pytest.approx(1.5e-5)
    assert tree["motor_main"]["k_t"] == 0.0202
    # A list of floats stays a list of floats (rcl refuses [1, 0.5]: mixed types).
    heli = calibrated_text(default_config("heli3dof.yaml").read_text(encoding="utf-8"),
                           {"true_plant.p_scale": [1.0, 0.5] + [1.0] * 8}, {}, [])
    assert "p_scale: [1.0, 0.5, 1.0, 1.0" in heli
    with pytest.raises(ConfigError, match=r"\['model.k_xx'\] are not one-line values"):
        calibrated_text(text, {"model.k_xx": 1.0}, {}, [])


def test_bag_folder_resolves_to_its_mcap(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    with pytest.raises(CalibrationDataError, match=r"holds 0 \.mcap files"):
        resolve_bag(folder)
    (folder / "run_0.mcap").write_bytes(b"")
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert resolve_bag(folder) == folder / "run_0.mcap"
    with pytest.raises(CalibrationDataError, match="does not exist"):
        resolve_bag(tmp_path / "nothing.mcap")


def _run(args: list[str], env: dict[str, str], timeout: float = 600
         ) -> subprocess.CompletedProcess[str]:
    """``python -m ARGS``: ``rig`` as its own process (it starts the nodes), the offline
    tools in this process (the same code; a fresh interpreter costs seconds)."""
    if args[0] != "rotor_compose.bringup.cli":
        return run_module(*args)
    return subprocess.run([sys.executable, "-m", *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, check=False)


@pytest.mark.slow
def test_rotor_calibrate_on_a_dds_bag_writes_a_file_the_tools_run(
        ros_env: dict[str, str], tmp_path: Path) -> None:
    """Record the identification run of a perturbed plant over DDS (equal to rotor_sim's),
    calibrate from the bag (given as a rosbag2 folder), then run rotor_sim and
    rotor_analysis on the result."""
    nominal_file = default_config("trms.yaml")
    nominal = load_ros_params(nominal_file, "trms_node")
    hidden = tmp_path / "hidden.yaml"
    hidden.write_text(calibrated_text(nominal_file.read_text(encoding="utf-8"),
                                      {k: nominal[k] * f for k, f in TRMS_FACTORS.items()},
                                      {}, []), encoding="utf-8")
    bag_dir = tmp_path / "ident"
    bag_dir.mkdir()
    # The excitation is a function of the controller's time: the recorded lock-step run
    # over DDS is rotor_sim's run, sample for sample.
    assert_lockstep_equals_sim(ros_env, tmp_path, [
        "trms", "--scenario", "identification", "--duration", "16", "--params-file",
        str(hidden)], (8000, len(trms_loop.COLUMNS)), ("--bag", str(bag_dir / "ident_0.mcap")))
    assert (bag_dir / "ident_0.mcap").exists()
    out, report = tmp_path / "calibrated.yaml", tmp_path / "report"
    cal = _run(["rotor_compose.calibration.cli", "trms", str(bag_dir), "--out", str(out),
                "--report", str(report), "--json"],
               ros_env)
    assert cal.returncode == 0, cal.stderr
    summary = json.loads(cal.stdout)
    for name in ("model.k_fv", "model.m_cb", "model.B_tr"):
        np.testing.assert_allclose(summary["parameters"][name]["fitted"],
                                   nominal[name] * TRMS_FACTORS[name], rtol=0.03)
    # Which bag (its content's hash), which version (package.xml's), which model.
    bag = bag_dir / "ident_0.mcap"
    digest = hashlib.sha256(bag.read_bytes()).hexdigest()
    version = (ROOT / "package.xml").read_text(encoding="utf-8").split("<version>")[1] \
        .split("</version>")[0]
    text = (report / "report.md").read_text(encoding="utf-8")
    for what in (str(bag), digest, f"Calibrated by rotor-rig {version}", "Rig: trms",
                 "rotor_plant.trms.model", str(nominal_file)):
        assert what in text, what
    assert (report / "fit.png").stat().st_size > 10_000
    assert "fitted from ident_0.mcap" in out.read_text(encoding="utf-8")
    assert f"sha256 {digest}" in out.read_text(encoding="utf-8")
    # bag_review of the identification run: the excitation and the fit of each model.
    review = _run(["rotor_compose.review.cli", str(bag_dir), "--model", str(nominal_file),
                   "--model", str(out), "--json"], ros_env)
    assert review.returncode == 0, review.stderr
    trms = json.loads(review.stdout)["rigs"]["trms"]
    assert trms["excitation"]["amplitude"] == [0.4, 0.5]
    fits = {f["model"]: f for f in trms["fit"]["predictions"]}
    rms = {m: np.array(list(f["fit_rms_residual"].values())) for m, f in fits.items()}
    # The recorded (hidden) plant and the calibrated file predict the bag; the nominal
    # file does not (angles and rotor speeds alike).
    assert np.all(rms["recorded plant"] < 0.5 * rms["trms.yaml"]), rms
    assert np.all(rms["calibrated.yaml"] < 0.5 * rms["trms.yaml"]), rms
    np.testing.assert_allclose(rms["calibrated.yaml"],
                               [b for _, b in summary["prediction_rms"].values()], rtol=0.05)
    assert fits["calibrated.yaml"]["in_sample"].startswith("fitted on this bag")
    # A file that is not a TRMS plant file is refused in one line, never predicted with
    # the model's defaults for what it does not name.
    (tmp_path / "typo.yaml").write_text("/**:\n  ros__parameters:\n    model: {k_fv: abc}\n",
                                        encoding="utf-8")
    for wrong, why in (("tsmc.yaml", "'[a-z_]+\\.[a-z_]+' is not a parameter of trms_node"),
                       ("heli3dof.yaml", "'constants.J_eps' is not a parameter of trms_node"),
                       (str(tmp_path / "typo.yaml"), "'model.k_fv' = 'abc': expected")):
        path = wrong if "/" in wrong else str(default_config(wrong))
        bad = _run(["rotor_compose.review.cli", str(bag), "--model", path], ros_env)
        assert bad.returncode == 2, bad.stderr
        assert re.fullmatch(f"bag_review: --model {re.escape(path)}: .*{why}.*\n", bad.stderr)
    # Two bags side by side: the fit figures per model, and the chatter per motor (a real
    # bag's chatter figure broke the comparison table).
    both = _run(["rotor_compose.review.cli", str(bag), str(bag), "--model", str(out)], ros_env)
    assert both.returncode == 0, both.stderr
    assert re.search(r"trms rms residual pitch \[rad\], calibrated.yaml +(\S+) +\1\n",
                     both.stdout), both.stdout
    assert "trms command chatter mean |dV| per sample main [V]" in both.stdout
    printed = _run(["rotor_compose.review.cli", str(bag)], ros_env).stdout
    assert "identification run: prbs excitation of +-[0.4, 0.5] V" in printed
    assert "excitation band 0 .. 1.47 Hz (a new sign every 0.3 s)" in printed
    assert "recorded plant (trms_node parameters stored in the bag)" in printed
    ana = _run(["rotor_compose.analysis.cli", "trms", "--params-file", str(out), "--json"],
               ros_env)
    nom = _run(["rotor_compose.analysis.cli", "trms", "--json"], ros_env)
    assert ana.returncode == nom.returncode == 0, ana.stderr
    hover, hover0 = json.loads(ana.stdout)["hover"], json.loads(nom.stdout)["hover"]
    assert hover["omega_m"] != pytest.approx(hover0["omega_m"], rel=1e-2)  # thrust x1.2
    tsmc = _run(["rotor_compose.analysis.cli", "trms", "--params-file", str(out),
                 "--tsmc-config"],
                ros_env)
    assert tsmc.returncode == 0, tsmc.stderr
    (tmp_path / "tsmc.yaml").write_text(tsmc.stdout, encoding="utf-8")
    lin = yaml.safe_load(tsmc.stdout)["/**"]["ros__parameters"]["linearization"]
    assert lin["omega_m"] == pytest.approx(hover["omega_m"])
    # The calibrated plant with the controller regenerated from it settles after the knock;
    # with the stale nominal controller it is left off hover (the reason to regenerate).
    runs = {}
    for name, extra in (("regenerated", ["--controller-params", str(tmp_path / "tsmc.yaml")]),
                        ("stale", [])):
        sim = _run(["rotor_compose.simulation.cli", "trms", "--params-file", str(out),
                    "--scenario",
                    "pitch_disturbance", "--json", *extra], ros_env)
        assert sim.returncode == 0, sim.stderr
        runs[name] = json.loads(sim.stdout)
    assert runs["regenerated"]["settling_time"] is not None
    assert runs["regenerated"]["final_error"]["pitch"] < runs["stale"]["final_error"]["pitch"]
    shutil.rmtree(bag_dir)
    # trms_node and tsmc_node over DDS (rig, lock-step) run the calibrated file and the
    # regenerated controller as rotor_sim does, sample for sample.
    assert_lockstep_equals_sim(ros_env, tmp_path, [
        "trms", "--params-file", str(out), "--controller-params", str(tmp_path / "tsmc.yaml"),
        "--duration", "4"], (2000, len(trms_loop.COLUMNS)))
