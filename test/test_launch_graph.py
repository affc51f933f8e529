"""The launch files start the graph rig starts (issue 21, point 5).

The launch runtime is not on PyPI, so the launch files cannot run here: they build their
nodes from ``rotor_compose.bringup.launch_graph.launch_nodes``, and this file holds that
description to what ``rig`` really started, read back from the parameters its recorder
stored for every node of the suite's recorded runs.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from conftest import CONFIG, RECORDED_RUNS, ROOT

from rotor_bag.figures import node_parameters
from rotor_bag.reader import read_bag
from rotor_base.paramspec import load_ros_params
from rotor_base.registry import RegistryError
from rotor_compose.bringup.launch_graph import executable_of, launch_nodes
from rotor_compose.entry import EXECUTABLES

#: What only rig's run gives the plant (launch_graph's docstring).
RIG_ONLY = {"stop_after", "await_subscribers", "await_clock", "lockstep_acked"}


def _arg(argv: list[str], flag: str, default: str) -> str:
    return argv[argv.index(flag) + 1] if flag in argv else default


@pytest.mark.parametrize("rig", sorted(RECORDED_RUNS))
def test_the_launch_description_is_what_rig_started(rig, recorded_runs) -> None:
    argv = RECORDED_RUNS[rig]
    nodes = launch_nodes(rig, _arg(argv, "--mode", "realtime"),
                         _arg(argv, "--scenario", "") or None, int(_arg(argv, "--seed", "0")),
                         _arg(argv, "--adaptation", "none"))
    stored = {fqn.rsplit("/", 1)[-1]: p
              for fqn, p in node_parameters(read_bag(recorded_runs(rig).bag)).items()}
    started = {n for n in stored if n not in ("rig_monitor", "mcap_recorder")}
    assert {n.executable for n in nodes} == started
    for n in nodes:
        expected = {**(load_ros_params(n.params_file, n.executable) if n.params_file else {}),
                    **n.parameters}
        got = stored[n.executable]
        differs = {k: (v, got.get(k)) for k, v in expected.items()
                   if k not in RIG_ONLY and _norm(got.get(k)) != _norm(v)}
        assert differs == {}, (n.executable, differs)
        assert n.namespace == rig
    plant = nodes[0]
    # Not vacuous: the mode's settings are compared, and rig's own bound was stored.
    assert {"mode", "wait_for_controller", "lockstep_timeout"} <= set(plant.parameters)
    assert stored[plant.executable]["mode"] == "lockstep"
    assert stored[plant.executable]["stop_after"] > 0


def _norm(v):
    return [float(x) for x in v] if isinstance(v, (list, tuple)) else (
        float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)


def test_every_launched_executable_is_one_of_the_package() -> None:
    for rig in ("trms", "heli3dof"):
        for mode in ("realtime", "lockstep"):
            for n in launch_nodes(rig, mode, adaptation="integral" if rig != "trms"
                                  else "none"):
                assert n.executable in EXECUTABLES
                # A shipped file, or none (the reference node: all its values beside it).
                assert n.params_file is None or Path(n.params_file).parent == CONFIG
            if rig == "heli3dof":      # the reference on a topic, in every helicopter graph
                assert "reference_node" in [n.executable for n in launch_nodes(rig, mode)]
    with pytest.raises(RegistryError, match=r"no executable runs 'rotor_base\.contract'"):
        executable_of("rotor_base.contract")
    with pytest.raises(RegistryError, match="mode 'fast': expected realtime or lockstep"):
        launch_nodes("trms", "fast")


@pytest.mark.parametrize("rig", ["trms", "heli3dof"])
def test_each_launch_file_builds_its_nodes_from_the_description(rig) -> None:
    """Its nodes come from launch_nodes(rig, ...) with every launch argument passed on
    (a hand-written Node list drifted: it lacked the lock-step settings rig adds)."""
    tree = ast.parse((ROOT / "launch" / f"{rig}.launch.py").read_text())
    calls = [c for c in ast.walk(tree) if isinstance(c, ast.Call)
             and getattr(c.func, "id", "") == "launch_nodes"]
    assert len(calls) == 1
    assert isinstance(calls[0].args[0], ast.Constant)
    assert calls[0].args[0].value == rig
    declared = {c.args[0].value for c in ast.walk(tree) if isinstance(c, ast.Call)
                and getattr(c.func, "id", "") == "DeclareLaunchArgument"}
    used = {s.value for s in ast.walk(calls[0]) if isinstance(s, ast.Constant)
            and isinstance(s.value, str)} - {rig}
    assert declared == used
    assert not [c for c in ast.walk(tree) if isinstance(c, ast.Call)
                and getattr(c.func, "id", "") == "Node"
                and any(k.arg == "executable" and isinstance(k.value, ast.Constant)
                        for k in c.keywords)], "a Node with a hand-written executable"
