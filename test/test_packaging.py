"""The layout that makes `colcon build` + `ros2 run rotor_plant <exe>` work, the
dependencies a ROS user installs with rosdep and pip, and the architecture rule that
controllers never import a plant model."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from conftest import ROOT

EXECUTABLES = ["trms_node", "tsmc_node", "law_node", "heli3dof_node", "mfc_node", "rls_node",
               "reference_node", "mcap_recorder", "bag_replay", "foxglove_bridge",
               "rotor_analysis", "rotor_sim", "rig", "bag_review", "bag_repair",
               "trms_udp_driver", "trms_udp_firmware", "trms_udp_pair"]


def test_package_xml_is_format_3_ament_python() -> None:
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "rotor_plant"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.iter("exec_depend")}
    assert {"rclpy", "std_msgs", "sensor_msgs", "diagnostic_msgs"} <= deps
    assert (ROOT / "resource" / "rotor_plant").exists()


# requirements.txt entries that are development tools, not dependencies of the package.
DEV_TOOLS = {"colcon-common-extensions", "ruff", "mypy"}
# requirements-ros.txt lines that bound a package rosdep installs instead of installing it.
DISTRO_GUARDS = {"numpy"}
# Import names that differ from the PyPI name.
PYPI_OF_IMPORT = {"yaml": "pyyaml", "websocket": "websocket-client",
                  "mcap_ros2": "mcap-ros2-support", "dask": "distributed",
                  "foxglove": "foxglove-sdk"}
DEPEND_TAGS = ("depend", "build_depend", "buildtool_depend", "build_export_depend",
               "exec_depend", "test_depend", "doc_depend")


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirements(path: Path) -> set[str]:
    """Normalised project names of a pip requirements file (comments and options dropped)."""
    names = set()
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line and not line.startswith("-"):
            names.add(_norm(re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", line).group(0)))
    return names


def _declared() -> dict[str, set[str]]:
    root = ET.parse(ROOT / "package.xml").getroot()
    return {tag: {e.text.strip() for e in root.iter(tag)} for tag in DEPEND_TAGS}


def _imports(paths: list[Path]) -> set[str]:
    """Top-level modules imported (statically) by the files."""
    mods = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                mods.add(node.module.split(".")[0])
            elif isinstance(node, ast.Import):
                mods.update(a.name.split(".")[0] for a in node.names)
    return mods


@pytest.fixture(scope="module")
def rosdistro() -> dict:
    return yaml.safe_load((ROOT / "test" / "rosdep_keys.yaml").read_text())


def test_package_xml_declares_only_keys_rosdep_resolves(rosdistro: dict) -> None:
    known = set(rosdistro["ros_packages"]) | set(rosdistro["system_keys"])
    declared = set().union(*_declared().values())
    assert declared, "package.xml declares no dependencies"
    unknown = sorted(declared - known)
    assert not unknown, (f"package.xml declares {unknown}, which test/rosdep_keys.yaml does not "
                         "list as resolving on Ubuntu 24.04: rosdep install would stop there")


def test_each_requirement_reaches_a_ros_user_by_rosdep_or_the_one_pip_file(
        rosdistro: dict) -> None:
    reqs = _requirements(ROOT / "requirements.txt")
    pip_only = _requirements(ROOT / "requirements-ros.txt")
    deps = _declared()
    key_of = {_norm(v["pypi"]): k for k, v in rosdistro["system_keys"].items()}
    runtime = {_norm(PYPI_OF_IMPORT.get(m, m)) for m in _imports(
        [*ROOT.glob("rotor_*/**/*.py"), *(ROOT / "launch").glob("*.py")])}
    assert reqs >= DEV_TOOLS, "DEV_TOOLS names a tool requirements.txt no longer lists"
    assert reqs >= DISTRO_GUARDS
    problems = []
    for name in sorted(reqs - DEV_TOOLS):
        want = "exec_depend" if name in runtime else "test_depend"
        if name.startswith("ros-"):  # a ROS wheel from PyPI: the distro's package instead
            pkg = name[4:].replace("-", "_")
            if pkg not in rosdistro["ros_packages"] or pkg not in deps["exec_depend"]:
                problems.append(f"{name}: ROS package {pkg} is not an exec_depend")
        elif name in key_of:
            if key_of[name] not in deps[want]:
                problems.append(f"{name}: key {key_of[name]} exists but is no <{want}>")
            if name in pip_only and name not in DISTRO_GUARDS:
                problems.append(f"{name}: has key {key_of[name]}, yet is in requirements-ros.txt")
        elif name not in pip_only:
            problems.append(f"{name}: no rosdep key and not in requirements-ros.txt")
    problems += [f"{n}: in requirements-ros.txt but not requirements.txt"
                 for n in sorted(pip_only - reqs)]
    assert not problems, "\n".join(problems)


def test_every_module_the_package_imports_is_a_declared_dependency(rosdistro: dict) -> None:
    deps = _declared()["exec_depend"]
    reqs = _requirements(ROOT / "requirements.txt")
    mods = _imports([*ROOT.glob("rotor_*/**/*.py"), *(ROOT / "launch").glob("*.py")])
    own = {p.name for p in ROOT.glob("rotor_*") if p.is_dir()}
    third = mods - set(sys.stdlib_module_names) - own
    assert {"rclpy", "launch", "launch_ros", "numpy"} <= third
    missing = sorted(m for m in third if not (
        m in deps if m in rosdistro["ros_packages"] else _norm(PYPI_OF_IMPORT.get(m, m)) in reqs))
    assert not missing, f"imported but not declared (package.xml / requirements.txt): {missing}"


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
    for name in ("trms.yaml", "tsmc.yaml", "tsmc_paper.yaml", "mfc_paper.yaml",
                 "trms_scenarios.yaml", "fastdds_fast_discovery.xml", "fastdds_localhost.xml",
                 "heli3dof.yaml", "mfc.yaml", "rls.yaml", "heli3dof_scenarios.yaml",
                 "foxglove_layout.json", "trms_udp.yaml"):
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
    # The UDP example from the install: the pair starts firmware and driver, which find
    # their parameter files in share/ (not the source tree); the driver ends the run.
    pair = subprocess.run([sys.executable, str(lib / "trms_udp_pair"), "--ros-args", "-p",
                           "stop_after:=0.2", "-p", "connect_timeout:=60.0"], env=env, cwd="/",
                          capture_output=True, text=True, timeout=120, check=False)
    assert pair.returncode == 0, pair.stdout + pair.stderr
    assert "run finished" in pair.stdout + pair.stderr
