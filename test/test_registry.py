"""The registry of rigs and laws (rotor_base/registry.py, issue 21 point 1): every tool asks
it, and a third rig joins through it alone.

The toy rig of ``test/toy_rig`` (one motor, one encoder: model, plant node, a PD law and
its law node) is registered the way another package registers one, by entry points of
``rotor_rig.rigs`` and ``rotor_rig.laws`` in a distribution's metadata on the path. No
module outside ``test/toy_rig`` names it; the tools run it from the registry.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import RIG_RUN_GUARD, ROOT, leftover_nodes, run_cli

from rotor_base import registry
from rotor_base.registry import RegistryError
from rotor_compose.simulation.any_controller import simulate

TEST = Path(__file__).resolve().parent


def _plugin(folder: Path, rigs: str = "toy = toy_rig.entry:RIG",
            laws: str = "toy_pd = toy_rig.entry:LAW") -> Path:
    """A distribution's metadata declaring the toy's entry points, in ``folder``."""
    info = folder / "toy_rig_plugin-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-rig-plugin\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(f"[rotor_rig.rigs]\n{rigs}\n\n"
                                           f"[rotor_rig.laws]\n{laws}\n")
    return folder


@pytest.fixture
def toy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """The toy registered in this process (and its folder for subprocesses' PYTHONPATH)."""
    folder = _plugin(tmp_path / "plugins")
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.syspath_prepend(str(TEST))
    registry.rigs.cache_clear()
    registry.laws.cache_clear()
    yield folder
    registry.rigs.cache_clear()
    registry.laws.cache_clear()


def test_the_built_in_rigs_and_laws_are_registered() -> None:
    assert registry.rig_names() == ["heli3dof", "trms"]
    assert sorted(registry.laws()) == ["mfc", "tsmc"]
    for entry in registry.rigs().values():
        assert entry.default_law().rig == entry.name
        assert len(entry.counts_per_rev) == len(entry.contract.encoder_joints)
        assert len(entry.check_volts) == len(entry.contract.command_names)


def test_every_name_an_entry_gives_resolves() -> None:
    """A renamed function would otherwise fail only when a user reaches that tool."""
    from rotor_bag.plot import RigPlot
    from rotor_compose.bringup.scorecard import CardSpec
    from rotor_compose.calibration.cli import Calibrator
    from rotor_plant.emulated import PlantKind

    for entry in registry.rigs().values():
        assert isinstance(registry.resolve(entry.plant), PlantKind)
        assert isinstance(registry.resolve(entry.calibration), Calibrator)
        assert isinstance(registry.resolve(entry.plot), RigPlot)
        assert isinstance(registry.resolve(entry.scorecard), CardSpec)
        for f in ("figures", "simulate", "analysis", "predict", "user_graph"):
            assert callable(registry.resolve(getattr(entry, f))), (entry.name, f)
    for law in registry.laws().values():
        for f in ("controller", "offline", "graph"):
            assert callable(registry.resolve(getattr(law, f))), (law.name, f)
    for entry in registry.rigs().values():
        for module in filter(None, (entry.node, entry.law_node)):
            assert importlib.util.find_spec(module) is not None, module


@pytest.mark.parametrize(("call", "match"), [
    (lambda: registry.rig_entry("quadrotor"), r"rig 'quadrotor': expected one of heli3dof, trms"),
    (lambda: registry.law_entry("pid"), r"law 'pid': expected one of mfc, tsmc"),
    (lambda: registry.resolve("rotor_base.contract"), r"expected module:attribute"),
    (lambda: registry.resolve("rotor_nowhere:x"), r"module 'rotor_nowhere' does not import"),
    (lambda: registry.resolve("rotor_base.contract:NOPE"), r"has no 'NOPE'"),
])
def test_bad_names_are_refused_naming_what_was_expected(call, match) -> None:
    with pytest.raises(RegistryError, match=match):
        call()


def test_a_plugin_that_is_no_entry_or_reuses_a_name_is_refused(tmp_path: Path,
                                                                monkeypatch) -> None:
    for rigs, match in [("toy = toy_rig.entry:LAW", r"is a LawEntry, expected a RigEntry"),
                        ("toy = toy_rig.nowhere:RIG", r"does not load: ModuleNotFoundError"),
                        ("trms = toy_rig.entry:TWIN", r"rig 'trms' is registered twice")]:
        folder = _plugin(tmp_path / rigs.split(":")[1].replace(".", "_"), rigs)
        with monkeypatch.context() as m:
            m.syspath_prepend(str(folder))
            m.syspath_prepend(str(TEST))
            registry.rigs.cache_clear()
            with pytest.raises(RegistryError, match=match):
                registry.rigs()
    registry.rigs.cache_clear()


def test_a_broken_plugin_is_one_line_from_every_tool(tmp_path: Path, monkeypatch) -> None:
    from rotor_bag import review
    from rotor_compose.analysis import cli as analysis
    from rotor_compose.calibration import cli as calibrate
    from rotor_compose.simulation import cli as sim
    from rotor_driver import contract_check_node

    folder = _plugin(tmp_path / "broken", "toy = toy_rig.nowhere:RIG")
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.syspath_prepend(str(TEST))
    registry.rigs.cache_clear()
    from test_lying_bags import write_run

    bag = write_run(tmp_path / "run.mcap")
    try:
        for main, argv in [(sim.main, ["trms"]), (analysis.main, ["trms"]),
                           (calibrate.main, ["trms", str(bag), "--out", "x.yaml"]),
                           (contract_check_node.main, ["trms"]), (review.main, [str(bag)])]:
            res = run_cli(main, *argv)
            assert res.returncode == 2, (main.__module__, res.stderr)
            lines = res.stderr.strip().splitlines()
            assert "toy_rig.nowhere" in lines[-1], (main.__module__, res.stderr)
            assert "Traceback" not in res.stderr
    finally:
        registry.rigs.cache_clear()


def test_a_tool_says_in_one_line_what_a_rig_does_not_serve(toy) -> None:
    from rotor_compose.analysis import cli as analysis
    from rotor_compose.calibration import cli as calibrate

    assert "toy" in registry.rig_names()
    with pytest.raises(RegistryError, match=r"rotor_calibrate: rig 'toy' has no calibration "
                       r"\(rigs with one: heli3dof, trms\)"):
        registry.served("toy", "calibration", "rotor_calibrate")
    res = run_cli(analysis.main, "toy")
    assert res.returncode == 2
    assert "invalid choice: 'toy'" in res.stderr
    res = run_cli(calibrate.main, "toy", "bag.mcap", "--out", "x.yaml")
    assert res.returncode == 2
    assert "invalid choice: 'toy'" in res.stderr
    from rotor_compose.bringup import cli as rig

    res = run_cli(rig.main, "toy", "--scorecard")
    assert res.returncode == 2
    assert "rig 'toy' has none of (scorecards: heli3dof, trms)" in res.stderr


def test_the_toy_runs_offline_from_the_registry_alone(toy) -> None:
    """rotor_sim toy runs the toy's default law (toy_pd) through simulate(), with the
    contract's figures; simulate() of the same law gives the same run."""
    from toy_rig.law import ToyPd

    from rotor_compose.simulation import cli

    res = run_cli(cli.main, "toy", "--json", "--duration", "2")
    assert res.returncode == 0, res.stderr
    s = json.loads(res.stdout)
    run = simulate(ToyPd, "toy", duration=2.0)
    assert run.columns == ("t", "angle", "voltage_motor", "saturated", "clamped", "rejected")
    assert run.rows.shape == (1000, 6)
    assert s["rms_error"] == run.summary["rms_error"]
    # It regulates: released 0.3 rad from the rig's zero, within 0.06 rad after 2 s.
    assert s["peak_error"]["angle"] == pytest.approx(0.3, abs=1e-3)
    assert abs(run.rows[-1, 1] + 0.3) < 0.06


@pytest.mark.slow
def test_the_toy_over_dds_through_rig_the_contract_check_and_bag_review(ros_env, toy,
                                                                        tmp_path) -> None:
    """The toy's plant node passes contract_check; rig toy runs its law in lock-step as
    rotor_sim does (the same figures to the bit) and records it; bag_review gives rig's
    figures and a plot."""
    env = {**ros_env, "PYTHONPATH": os.pathsep.join([str(toy), str(TEST), str(ROOT)])}

    def tool(module: str, *args: str) -> subprocess.CompletedProcess[str]:
        out = subprocess.run([sys.executable, "-m", module, *args], env=env, cwd=ROOT,
                             capture_output=True, text=True, timeout=RIG_RUN_GUARD,
                             check=False)
        assert leftover_nodes(ros_env["ROS_DOMAIN_ID"]) == []
        return out

    node = (f"{sys.executable} -m toy_rig.node --ros-args -r __ns:=/toy --params-file "
            f"{TEST / 'toy_rig' / 'toy.yaml'}")
    check = tool("rotor_driver.contract_check_node", "toy", "--launch", node, "--json")
    assert check.returncode == 0, check.stdout + check.stderr
    assert {r["name"] for r in json.loads(check.stdout) if r["ok"] and not r["warning"]} >= {
        "quantisation", "clamping", "watchdog", "command_applied"}

    bag = tmp_path / "toy.mcap"
    rig = tool("rotor_compose.bringup.cli", "toy", "--mode", "lockstep", "--duration", "2",
               "--bag", str(bag), "--json", "--csv", str(tmp_path / "rig.csv"))
    assert rig.returncode == 0, rig.stderr
    s = json.loads(rig.stdout)
    offline = simulate(registry.resolve(registry.law_entry("toy_pd").controller), "toy",
                       duration=2.0)
    rows = np.loadtxt(tmp_path / "rig.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(rows, offline.rows)
    figures = ("rms_error", "peak_error", "final_error", "control_effort_rms",
               "saturation_fraction", "chatter")
    for key in figures:
        assert s[key] == offline.summary[key], key

    review = tool("rotor_compose.review.cli", str(bag), "--json", "--plot",
                  str(tmp_path / "toy.png"))
    assert review.returncode == 0, review.stderr
    fig = json.loads(review.stdout)["rigs"]["toy"]
    for key in figures:
        assert fig[key] == s[key], key
    assert (tmp_path / "toy.png").stat().st_size > 0
