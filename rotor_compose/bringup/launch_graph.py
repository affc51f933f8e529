"""The graph ``rig`` starts, as the launch files start it (issue 21, point 5).

``launch/trms.launch.py`` and ``launch/heli3dof.launch.py`` build their nodes from
:func:`launch_nodes`, which builds the graph with ``rig``'s own builder for the rig's
default controller and gives it the time mode's settings with ``rig``'s own function
(:func:`rotor_compose.bringup.graph_run.set_mode`). So a launch file starts the
processes, parameter files and parameters ``rig RIG --mode MODE --scenario S --seed N``
starts, except what only ``rig``'s run has: its end (``stop_after``: a launched graph
runs until you stop it), and the plant's waits for ``rig``'s monitor and recorder
(``await_subscribers``, ``await_clock``, ``lockstep_acked``). This module imports no
launch package: the launch runtime is not on PyPI, and the suite compares the two
descriptions (``test/test_launch_graph.py``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

from rotor_base import registry
from rotor_compose.bringup.cli import graph_builder
from rotor_compose.bringup.graph_run import NodeProc, set_mode
from rotor_compose.entry import EXECUTABLES


@dataclass(frozen=True)
class LaunchNode:
    """One process of a launched graph, as ``launch_ros.actions.Node`` takes it.

    Attributes
    ----------
    executable : str
        The package's executable (``ros2 run rotor_plant EXECUTABLE``).
    namespace : str
        Without the leading slash, as a launch file writes it.
    params_file : str or None
        Its parameter file.
    parameters : dict
        The parameters given beside the file (rig's ``-p name:=value``).
    """

    executable: str
    namespace: str
    params_file: str | None
    parameters: dict[str, Any]


def executable_of(module: str) -> str:
    """The executable whose entry point is ``module``'s ``main``.

    Raises
    ------
    rotor_base.registry.RegistryError
        No executable runs it.
    """
    for name, (target, _) in EXECUTABLES.items():
        if target == f"{module}:main":
            return name
    raise registry.RegistryError(f"no executable runs '{module}' (rotor_compose/entry.py)")


def _plain(value: Any) -> Any:
    """A parameter value as launch_ros takes it (tuples as lists)."""
    return list(value) if isinstance(value, tuple) else value


def launch_nodes(rig: str, mode: str = "realtime", scenario: str | None = None,
                 seed: int = 0, adaptation: str = "none") -> list[LaunchNode]:
    """The nodes ``rig RIG`` starts for its default controller, plant first.

    Raises
    ------
    ConfigError
        An unknown rig, mode, scenario or adaptation.
    """
    if mode not in ("realtime", "lockstep"):
        raise registry.RegistryError(f"mode '{mode}': expected realtime or lockstep")
    entry = registry.rig_entry(rig)
    law = entry.default_law()
    args = argparse.Namespace(rig=rig, scenario=scenario, duration=None, seed=seed,
                              params_file=None, controller_params=None,
                              identifier_params=None, adaptation=adaptation, mode=mode,
                              controller=None)
    if law.graph is None:
        args.controller = law.controller
    graph, _, _ = graph_builder(entry, law, args.controller)(args)
    set_mode(graph, mode)

    def node(n: NodeProc) -> LaunchNode:
        return LaunchNode(executable_of(n.module), graph.namespace.lstrip("/"),
                          None if n.params_file is None else str(n.params_file),
                          {k: _plain(v) for k, v in n.overrides.items()})

    return [node(n) for n in (graph.plant, *graph.others)]
