"""The layout that makes `colcon build` + `ros2 run rotor_plant <exe>` work, and the
architecture rule that controllers never import a plant model."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import ROOT

EXECUTABLES = ["trms_node", "tsmc_node", "heli3dof_node", "mfc_node", "rls_node",
               "mcap_recorder", "bag_replay", "foxglove_bridge", "rotor_analysis", "rotor_sim",
               "rig", "bag_review"]


def test_package_xml_is_format_3_ament_python() -> None:
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "rotor_plant"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.iter("exec_depend")}
    assert {"rclpy", "std_msgs", "sensor_msgs", "diagnostic_msgs"} <= deps
    assert (ROOT / "resource" / "rotor_plant").exists()


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent))
    assert colcon, "colcon (colcon-common-extensions) is installed by `make test`"
    work = tmp_path_factory.mktemp("ws")
    src = work / "src" / "rotor_plant"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".venv", ".git", "build", "install", "log", "runs", "__pycache__", "*.egg-info"))
    res = subprocess.run([colcon, "build", "--base-paths", "src"], cwd=work,
                         capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stdout + res.stderr
    return work / "install"


def test_colcon_layout_is_what_ros2_run_executes(colcon_install: Path) -> None:
    lib = colcon_install / "rotor_plant" / "lib" / "rotor_plant"
    for exe in EXECUTABLES:
        assert (lib / exe).is_file(), exe
    share = colcon_install / "rotor_plant" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "rotor_plant").is_file()
    for name in ("trms.yaml", "tsmc.yaml", "trms_scenarios.yaml", "fastdds_fast_discovery.xml",
                 "heli3dof.yaml", "mfc.yaml", "rls.yaml", "heli3dof_scenarios.yaml",
                 "foxglove_layout.json"):
        assert (share / "rotor_plant" / "config" / name).is_file(), name
    assert (share / "rotor_plant" / "launch" / "trms.launch.py").is_file()


def test_built_executables_run(colcon_install: Path, ros_env: dict[str, str]) -> None:
    lib = colcon_install / "rotor_plant" / "lib" / "rotor_plant"
    site = next((colcon_install / "rotor_plant" / "lib").glob("python3*/site-packages"))
    env = dict(ros_env, PYTHONPATH=str(site),
               AMENT_PREFIX_PATH=f"{colcon_install / 'rotor_plant'}:{sys.prefix}")
    # `ros2 run rotor_plant trms_node` executes this file; run it the same way,
    # from elsewhere, so that only the installed package can be found.
    res = subprocess.run([sys.executable, str(lib / "rotor_analysis"), "trms", "--json"],
                         env=env, cwd="/", capture_output=True, text=True, timeout=60,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert '"controllability_rank": 6' in res.stdout
    node = subprocess.run([sys.executable, str(lib / "trms_node"), "--ros-args", "-p",
                           "stop_after:=0.2"], env=env, cwd="/", capture_output=True,
                          text=True, timeout=60, check=False)
    assert node.returncode == 0, node.stdout + node.stderr


def test_controllers_and_identifier_never_import_a_plant_model() -> None:
    allowed = {"rotor_plant.paramspec", "rotor_plant.errors", "rotor_plant.contract",
               "rotor_plant.ros_common", "rotor_plant.ros_params", "rotor_plant.plant_core",
               "rotor_plant.jit", "rotor_plant.rt_sched"}
    paths = [*(ROOT / "rotor_control").glob("*.py"), *(ROOT / "rotor_ident").glob("*.py")]
    assert len(paths) > 8
    for path in paths:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                if name.startswith("rotor_plant") and name != "rotor_plant":
                    assert name in allowed, f"{path.name} imports {name}"
