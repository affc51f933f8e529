"""The layers of the tree hold: imports run downward only, and ROS stays in the nodes.

Rule (docs/architecture.md):

- rank 0 ``rotor_base`` (foundation), 1 ``rotor_ros`` (ROS helpers), 2 ``rotor_driver``
  (the driver kit), 3 ``rotor_plant``, ``rotor_control``, ``rotor_ident``, ``rotor_bag``
  (peers: none imports another), 4 ``rotor_compose`` (composition). A module imports only
  packages of a lower rank, and its own package.
- Inside ``rotor_plant`` the rig homes (``trms``, ``heli3dof``) do not import each other;
  inside ``rotor_control`` the law homes (``tsmc``, ``mfc``) do not either.
- rclpy and ROS message packages are imported only in ``rotor_ros`` and in modules with
  ``node`` in their name; every other module imports with them blocked.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
RANK = {"rotor_base": 0, "rotor_ros": 1, "rotor_driver": 2, "rotor_plant": 3,
        "rotor_control": 3, "rotor_ident": 3, "rotor_bag": 3, "rotor_compose": 4}
HOMES = {"rotor_plant": {"trms", "heli3dof"}, "rotor_control": {"tsmc", "mfc"}}
ROS = ("rclpy", "rosidl_runtime_py", "rosidl_parser", "rmw", "rcl_interfaces", "std_msgs",
       "sensor_msgs", "diagnostic_msgs", "builtin_interfaces", "rosgraph_msgs", "std_srvs",
       "geometry_msgs", "launch", "launch_ros")


def modules() -> list[tuple[str, Path]]:
    out = []
    for pkg in RANK:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.append((".".join(parts), path))
    return out


def imported(path: Path, module: str) -> set[str]:
    """Every module named by an import statement in ``path`` (nested ones too)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.rsplit(".", node.level)[0]
                names.add(f"{base}.{node.module}" if node.module else base)
            elif node.module:
                names.add(node.module)
                names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def ros_allowed(module: str) -> bool:
    return module.startswith("rotor_ros") or "node" in module.rsplit(".", 1)[-1]


MODULES = modules()


def test_mypy_and_the_layers_cover_every_package() -> None:
    """The type check runs over every top-level package (a rule, not a hand-kept file list),
    and every package has a rank."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    tops = {p.name for p in ROOT.iterdir() if p.is_dir() and p.name.startswith("rotor_")
            and (p / "__init__.py").exists()}
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert set(config["tool"]["mypy"]["files"]) == tops
    assert set(RANK) == tops


def test_the_tree_has_every_layer() -> None:
    names = {m for m, _ in MODULES}
    assert {"rotor_base.contract", "rotor_ros.runner", "rotor_plant.trms.rig",
            "rotor_plant.heli3dof.rig", "rotor_control.tsmc.controller",
            "rotor_control.mfc.controller", "rotor_ident.identifier",
            "rotor_bag.recorder_node", "rotor_compose.bringup.cli"} <= names


def upward_imports(module: str, path: Path) -> list[str]:
    """The imports of ``module`` that break the layer rule (upward, or into another home)."""
    pkg = module.split(".", maxsplit=1)[0]
    bad = []
    for name in imported(path, module):
        top = name.split(".")[0]
        if top not in RANK or top == pkg:
            if top == pkg and pkg in HOMES:
                mine = module.split(".")[1] if module.count(".") >= 1 else ""
                theirs = name.split(".")[1] if name.count(".") >= 1 else ""
                if mine in HOMES[pkg] and theirs in HOMES[pkg] and mine != theirs:
                    bad.append(f"{name} (another home in {pkg})")
            continue
        if RANK[top] >= RANK[pkg]:
            bad.append(f"{name} (rank {RANK[top]} from rank {RANK[pkg]})")
    return sorted(bad)


def test_imports_run_downward_only() -> None:
    """Every module of the tree, one line per module that imports upward or sideways."""
    bad = {m: b for m, path in MODULES if (b := upward_imports(m, path))}
    assert not bad, "imports upward or sideways:\n" + "\n".join(
        f"  {m}: {b}" for m, b in bad.items())


def test_the_layer_check_sees_an_upward_import(tmp_path: Path) -> None:
    """The rule above is not vacuous: a foundation module importing the composition layer,
    and one rig home importing the other, are both named."""
    f = tmp_path / "m.py"
    f.write_text("from rotor_compose import rig\nimport rotor_plant.heli3dof.model\n")
    assert upward_imports("rotor_base.m", f) == [
        "rotor_compose (rank 4 from rank 0)", "rotor_compose.rig (rank 4 from rank 0)",
        "rotor_plant.heli3dof.model (rank 3 from rank 0)"]
    assert upward_imports("rotor_plant.trms.m", f) == [
        "rotor_compose (rank 4 from rank 3)", "rotor_compose.rig (rank 4 from rank 3)",
        "rotor_plant.heli3dof.model (another home in rotor_plant)"]


def test_ros_is_imported_only_by_nodes_and_rotor_ros() -> None:
    """One line per module that is neither a node nor in rotor_ros and imports ROS."""
    bad = {m: b for m, path in MODULES if not ros_allowed(m)
           and (b := sorted(n for n in imported(path, m) if n.split(".")[0] in ROS))}
    assert not bad, "not a node nor in rotor_ros, imports ROS:\n" + "\n".join(
        f"  {m}: {b}" for m, b in bad.items())


@pytest.mark.process
@pytest.mark.smoke
def test_every_other_module_imports_with_ros_blocked() -> None:
    """Import each ROS-free module in a fresh interpreter in which rclpy and the message
    packages cannot be imported at all."""
    free = [m for m, _ in MODULES if not ros_allowed(m)]
    code = f"""
import importlib, importlib.abc, sys
BLOCK = {ROS!r}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCK:
            raise ImportError(f"blocked: {{name}}")
        return None
sys.meta_path.insert(0, Block())
failed = []
for m in {free!r}:
    try:
        importlib.import_module(m)
    except ImportError as err:
        failed.append(f"{{m}}: {{err}}")
loaded = sorted(n for n in sys.modules if n.split(".")[0] in BLOCK)
print("\\n".join(failed + [f"loaded {{n}}" for n in loaded]))
"""
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=300, check=False, env={"ROTOR_RIG_NO_JIT": "1",
                                                                  "PATH": "/usr/bin:/bin"})
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "", res.stdout
    assert len(free) > 40


def test_the_version_is_written_once() -> None:
    """package.xml holds the version; the installed metadata (what bags record) agrees."""
    import importlib.metadata
    import re

    import rotor_plant

    xml = re.search(r"<version>([^<]+)</version>", (ROOT / "package.xml").read_text())
    assert xml is not None
    assert importlib.metadata.version("rotor_plant") == xml.group(1) == rotor_plant.__version__
    hits = [p for p in ("setup.py", "rotor_plant/__init__.py", "pyproject.toml")
            if xml.group(1) in (ROOT / p).read_text()]
    assert hits == []
