"""The offline tools on a Python without ROS, installed as a user would (issue 26).

A fresh virtual environment from this interpreter's base, without the ROS venv's site
packages, gets ``pip install "<checkout>[offline]"`` from the package registries: no
ROS wheel, so rclpy and the message packages cannot be imported there at all. Each
offline tool then runs on the suite's recorded bags (both rigs) and gives what it gives
in the ROS venv; the nodes and the graph tools say in one line that they need ROS 2.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

pytestmark = [pytest.mark.slow, pytest.mark.process]

INSTALL_TIMEOUT = 900.0      # pip from the registries (cached after the first time) [s]
TOOL_TIMEOUT = 300.0


@pytest.fixture(scope="module")
def offline_venv(tmp_path_factory) -> Path:
    """``bin/`` of a venv with the package and its offline extras, and no ROS."""
    work = tmp_path_factory.mktemp("offline")
    # A copy of the checkout: pip builds in the source folder, which must stay clean.
    src = work / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".venv", ".git", "build", "install", "log", "runs", "__pycache__", "*.egg-info"))
    base = Path(sys.base_prefix) / "bin" / "python3"
    venv = work / "venv"
    subprocess.run([str(base), "-m", "venv", str(venv)], check=True, timeout=120)
    env = _clean_env()
    res = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q",
                          "--disable-pip-version-check", f"{src}[offline]"], env=env,
                         capture_output=True, text=True, timeout=INSTALL_TIMEOUT, check=False)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    return venv / "bin"


def _clean_env() -> dict[str, str]:
    """The environment without the ROS venv's paths (PATH, PYTHONPATH, ament prefixes)."""
    drop = {"PYTHONPATH", "AMENT_PREFIX_PATH", "VIRTUAL_ENV", "LD_LIBRARY_PATH",
            "PYTHONHOME"}
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if not p.startswith(sys.prefix))
    return env


def _run(exe: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = _clean_env()
    if exe.parent != Path(sys.executable).parent:
        env["PATH"] = os.pathsep.join([str(exe.parent), env["PATH"]])
    return subprocess.run([str(exe), *args], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=TOOL_TIMEOUT, check=False)


def _both(offline: Path, tool: str, *args: str, cwd: Path) -> tuple[str, str]:
    """stdout of ``tool ARGS`` without ROS and in the ROS venv (each must exit 0)."""
    outs = []
    for bindir in (offline, Path(sys.executable).parent):
        res = _run(bindir / tool, *args, cwd=cwd)
        assert res.returncode == 0, f"{bindir}/{tool}: {res.stderr[-2000:]}"
        outs.append(res.stdout)
    return outs[0], outs[1]


def _close(ours: object, ros: object, where: object) -> None:
    """The same figures, floats to 1e-12 relative, wall times aside."""
    if isinstance(ros, dict):
        assert isinstance(ours, dict), where
        assert ours.keys() == ros.keys(), where
        for k in ros:
            if k != "wall_time":
                _close(ours[k], ros[k], (where, k))
    elif isinstance(ros, list):
        assert isinstance(ours, list), where
        assert len(ours) == len(ros), where
        for i, (a, b) in enumerate(zip(ours, ros, strict=True)):
            _close(a, b, (where, i))
    elif isinstance(ros, float):
        assert ours == pytest.approx(ros, rel=1e-12, abs=1e-300, nan_ok=True), where
    else:
        assert ours == ros, where


def test_the_offline_venv_cannot_import_ros(offline_venv, tmp_path) -> None:
    """The check that cannot see rclpy: if any offline tool imported it, it would fail."""
    res = _run(offline_venv / "python", "-c", "import rclpy", cwd=tmp_path)
    assert res.returncode != 0
    assert "No module named 'rclpy'" in res.stderr
    res = _run(offline_venv / "python", "-c",
               "import importlib.util as u; print([m for m in ('rclpy', 'sensor_msgs', "
               "'std_msgs', 'diagnostic_msgs', 'rosgraph_msgs') if u.find_spec(m)])",
               cwd=tmp_path)
    assert res.stdout.strip() == "[]"


@pytest.mark.parametrize("rig", ["trms", "heli3dof"])
def test_bag_review_without_ros_gives_the_ros_venvs_figures(rig, offline_venv, recorded_runs,
                                                            tmp_path) -> None:
    bag = str(recorded_runs(rig).bag)
    ours, ros = _both(offline_venv, "bag_review", bag, "--json", cwd=tmp_path)
    assert json.loads(ours) == json.loads(ros)
    res = _run(offline_venv / "bag_review", bag, "--plot", str(tmp_path / "run.png"),
               "--csv", str(tmp_path / "csv"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "run.png").stat().st_size > 0
    assert any((tmp_path / "csv").rglob("*.csv"))


def test_repair_analysis_simulation_and_calibration_without_ros(offline_venv, recorded_runs,
                                                                tmp_path) -> None:
    bag = recorded_runs("trms").bag
    mcap = next(bag.glob("*.mcap"))
    for name in ("a", "b"):         # the same repair in both venvs
        out = tmp_path / f"repaired_{name}.mcap"
        bindir = offline_venv if name == "a" else Path(sys.executable).parent
        res = _run(bindir / "bag_repair", str(mcap), str(out), cwd=tmp_path)
        assert res.returncode == 0, res.stderr
    a, b = _both(offline_venv, "bag_review", str(tmp_path / "repaired_a.mcap"), "--json",
                 cwd=tmp_path)
    assert json.loads(a)["rigs"] == json.loads(b)["rigs"]
    for args in (("trms", "--json"), ("heli3dof", "--json")):
        ours, ros = _both(offline_venv, "rotor_analysis", *args, cwd=tmp_path)
        assert json.loads(ours) == json.loads(ros)
    for args in (("trms", "--scenario", "pitch_disturbance", "--duration", "4", "--json"),
                 ("heli3dof", "--duration", "4", "--json"),
                 ("trms", "--runs", "3", "--duration", "2", "--json")):
        ours, ros = _both(offline_venv, "rotor_sim", *args, cwd=tmp_path)
        # Without the jit extra the kernels run as plain Python, which rounds the last
        # bit otherwise than numba's compiled code (measured: 2e-16 relative).
        _close(json.loads(ours), json.loads(ros), args)
    for rig in ("trms", "heli3dof"):
        fitted = {}
        for name, bindir in (("a", offline_venv), ("b", Path(sys.executable).parent)):
            out = tmp_path / f"cal_{rig}_{name}.yaml"
            res = _run(bindir / "rotor_calibrate", rig, str(recorded_runs(rig).bag),
                       "--out", str(out), "--json", cwd=tmp_path)
            # The shared runs are no identification experiment: the fit may be refused
            # (exit 3, issue 24); either way both installs must give the same verdict.
            assert res.returncode in (0, 3), res.stderr[-2000:]
            fitted[name] = json.loads(res.stdout)
        assert fitted["a"]["verdict"] == fitted["b"]["verdict"]
        for key in ("parameters", "combinations", "cost_nominal", "cost",
                    "covariance_inflation", "evaluations", "prediction_rms"):
            _close(fitted["a"][key], fitted["b"][key], (rig, key))


def test_the_paper_plots_from_existing_bags_without_ros(offline_venv, recorded_runs,
                                                        tmp_path) -> None:
    out = tmp_path / "paper"
    shutil.copytree(recorded_runs("trms").bag, out / "bags" / "trms_pitch")
    shutil.copytree(recorded_runs("heli3dof").bag, out / "bags" / "heli_integral_disturbance")
    res = _run(offline_venv / "python", "-m", "rotor_compose.review.paper", "--reuse", "--out",
               str(out), "--only", "trms_pitch", "--only", "heli_integral_disturbance",
               cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    numbers = json.loads((out / "figures.json").read_text())
    assert {"TRMS Fig. 2", "heli Fig. 14"} <= set(numbers)
    assert all((out / entry["png"]).stat().st_size > 0 for entry in numbers.values())


@pytest.mark.parametrize("exe", ["trms_node", "mfc_node", "rig", "contract_check"])
def test_what_needs_ros_says_so_in_one_line(exe, offline_venv, tmp_path) -> None:
    res = _run(offline_venv / exe, "trms", cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1
    assert "needs ROS 2 (rclpy)" in res.stderr
    assert "Traceback" not in res.stderr
