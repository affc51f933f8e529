"""The console scripts: every executable's target, and a one-line refusal where the
executable needs ROS 2 and this Python has none.

The offline tools (review, repair, analysis, simulation, calibration) run on any Python
with the package's extras (README, "Without ROS"); the nodes and the tools that start
them need rclpy, whose PyPI wheels exist only for Linux x86_64. Without it, such an
executable says so in one line and exits 2, instead of a traceback from its first import.

This module imports only the standard library at its top: ``setup.py`` reads
:data:`EXECUTABLES` from it before anything is installed.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from typing import Any

#: Executable -> (``module:function``, needs ROS 2).
EXECUTABLES: dict[str, tuple[str, bool]] = {
    # nodes
    "trms_node": ("rotor_plant.trms.node:main", True),
    "tsmc_node": ("rotor_control.tsmc.node:main", True),
    "law_node": ("rotor_control.law_node:main", True),
    "heli_law_node": ("rotor_control.heli_law_node:main", True),
    "heli3dof_node": ("rotor_plant.heli3dof.node:main", True),
    "mfc_node": ("rotor_control.mfc.node:main", True),
    "rls_node": ("rotor_ident.rls_node:main", True),
    "reference_node": ("rotor_control.reference_node:main", True),
    "mcap_recorder": ("rotor_bag.recorder_node:main", True),
    "bag_replay": ("rotor_bag.replay_node:main", True),
    "foxglove_bridge": ("rotor_bag.foxglove_node:main", True),
    "trms_udp_driver": ("rotor_plant.trms.udp.driver_node:main", True),
    # tools that start or probe a graph
    "rig": ("rotor_compose.bringup.cli:main", True),
    "contract_check": ("rotor_driver.contract_check_node:main", True),
    "trms_udp_pair": ("rotor_compose.bringup.udp_pair:main", True),
    # offline tools
    "rotor_analysis": ("rotor_compose.analysis.cli:main", False),
    "rotor_sim": ("rotor_compose.simulation.cli:main", False),
    "bag_review": ("rotor_compose.review.cli:main", False),
    "rotor_calibrate": ("rotor_compose.calibration.cli:main", False),
    "bag_repair": ("rotor_bag.repair:main", False),
    "trms_udp_firmware": ("rotor_plant.trms.udp.firmware:main", False),
}

#: Exit status of an executable that needs ROS 2 where there is none.
EXIT_NO_ROS = 2


def needs_ros_line(name: str) -> str:
    """The one line an executable that needs ROS 2 writes where there is none."""
    return (f"{name}: needs ROS 2 (rclpy), which this Python lacks; install the full set "
            "(`make venv`: the ROS 2 wheels from PyPI, Linux x86_64, CPython 3.10-3.13), "
            "source a ROS 2 distro, or use the container (README, 'Without ROS')\n")


def launcher(name: str) -> Callable[[], Any]:
    """The function the console script ``name`` calls.

    Raises
    ------
    AttributeError
        ``name`` is no executable of the package.
    """
    if name not in EXECUTABLES:
        raise AttributeError(f"module {__name__!r} has no executable {name!r}")
    target, ros = EXECUTABLES[name]

    def run() -> Any:
        if ros and importlib.util.find_spec("rclpy") is None:
            sys.stderr.write(needs_ros_line(name))
            return EXIT_NO_ROS
        module, _, function = target.partition(":")
        return getattr(importlib.import_module(module), function)()
    run.__name__ = run.__qualname__ = name
    run.__doc__ = f"Entry point of ``{name}`` ({target})."
    return run


def __getattr__(name: str) -> Callable[[], Any]:
    """``from rotor_compose.entry import rig``: the console scripts' import."""
    return launcher(name)


def console_scripts() -> list[str]:
    """``setup.py``'s entry points: ``name = rotor_compose.entry:name`` for each."""
    # Not __name__: setup.py runs this file by path, under another name.
    return [f"{name} = rotor_compose.entry:{name}" for name in EXECUTABLES]
