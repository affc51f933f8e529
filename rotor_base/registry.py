"""The rigs and the control laws the tools know: one entry each, by name.

An entry is data: the rig's contract (:class:`rotor_base.contract.RigContract`) and the
modules that serve it, named as ``module:attribute`` strings and imported only where a
tool uses one (:func:`resolve`). So this foundation module names modules of every layer
without importing any of them, and the layers' rule holds (``test/test_layers.py``).
Every tool asks the registry (``choices=rig_choices(ap.error)``, :func:`rig_entry`) instead
of branching on a rig's name; a tool that a rig does not serve (``analysis`` is
``None``) says so in one line.

A third rig is a folder of its own (model, rig, node: docs/architecture.md) and one
entry: in :data:`BUILT_IN_RIGS`, or, from the rig's own package, an entry point of the
group ``rotor_rig.rigs`` whose object is a :class:`RigEntry` (laws: ``rotor_rig.laws``,
a :class:`LawEntry`), found by :mod:`importlib.metadata` as Gymnasium's environments
and pytest's plugins are found.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from importlib.metadata import entry_points
from typing import Any

from rotor_base import contract
from rotor_base.contract import RigContract
from rotor_base.errors import ConfigError

#: Entry-point groups of rigs and laws that other packages add.
RIG_GROUP = "rotor_rig.rigs"
LAW_GROUP = "rotor_rig.laws"
#: The figures of any rig's bag from the contract's topics alone.
CONTRACT_FIGURES = "rotor_bag.figures:contract_figures"


class RegistryError(ConfigError):
    """An unknown rig or law, or an entry whose module or attribute does not load."""


@dataclass(frozen=True)
class RigEntry:
    """One rig: what every tool needs to know of it.

    Attributes
    ----------
    name : str
        The rig's name on every command line (``rotor_sim NAME``, ``rig NAME``).
    contract : RigContract
        Topics' joints and commands, sample period, voltage limits, watchdog.
    plant : str
        ``module:attribute`` of the rig's :class:`rotor_plant.emulated.PlantKind`: its
        node name, parameter, rig and reading classes (a reading's ``ANGLES`` and
        ``SPEEDS`` make the sample).
    node : str
        Module of the rig's plant node (run with ``python -m``).
    params : str
        The plant node's parameter file, in ``config/`` (a ROS parameter file whose
        node name is ``<name>_node``) or a path.
    counts_per_rev : tuple of int
        Encoder counts per revolution, per encoder joint (the contract check's
        quantisation).
    check_volts : tuple of float
        The small command the contract check sends [V].
    scenarios : str
        The scenarios file (``config/`` name or a path).
    default_scenario : str
        The scenario a tool runs when none is named.
    laws : tuple of str
        The control laws of :data:`BUILT_IN_LAWS` (or entry points) for this rig; the
        first is the rig's default controller.
    figures : str
        ``module:function`` of the figures of a bag of the rig, ``f(bag) -> dict``
        (default: :func:`rotor_bag.figures.contract_figures`).
    law_node : str or None
        Module of the node that runs a ``module:Class`` law on this rig
        (``rig NAME --controller module:Class``; ``None``: only command lines).
    user_graph : str or None
        ``module:function`` of ``rig``'s graph with a user's controller,
        ``f(args) -> (Graph, summary, text)``; ``None``: the contract's generic graph
        (:func:`rotor_compose.bringup.rig_user.user_contract_graph`).
    simulate : str or None
        ``module:function`` running a user's controller offline,
        ``f(controller, scenario, seed, flat, reference) -> SimResult``; ``None``: the
        contract's generic loop (:func:`rotor_compose.simulation.any_controller.
        simulate_contract`).
    scorecard : str or None
        ``module:attribute`` of its ``rig --scorecard`` (a
        ``rotor_compose.bringup.scorecard.CardSpec``: standard scenarios, reference rows).
    analysis, calibration, plot, predict : str or None
        ``module:attribute`` of ``rotor_analysis``, ``rotor_calibrate``, the run plot (a
        ``rotor_bag.plot.RigPlot``; ``None``: the contract's) and a plant file's
        prediction of a bag (``bag_review --model``) for this rig; ``None`` where the
        rig has none.
    """

    name: str
    contract: RigContract
    plant: str
    node: str
    params: str
    counts_per_rev: tuple[int, ...]
    check_volts: tuple[float, ...]
    scenarios: str
    default_scenario: str
    laws: tuple[str, ...] = ()
    figures: str = CONTRACT_FIGURES
    law_node: str | None = None
    user_graph: str | None = None
    simulate: str | None = None
    analysis: str | None = None
    calibration: str | None = None
    plot: str | None = None
    predict: str | None = None
    scorecard: str | None = None

    @property
    def node_name(self) -> str:
        """The plant node's name (its section in the parameter file)."""
        return f"{self.name}_node"

    def default_law(self) -> LawEntry:
        """The rig's default controller's law (the first of ``laws``).

        Raises
        ------
        RegistryError
            The rig has no law.
        """
        if not self.laws:
            raise RegistryError(f"rig '{self.name}' has no control law of its own: run "
                                "yours with --controller")
        return law_entry(self.laws[0])


@dataclass(frozen=True)
class LawEntry:
    """One control law.

    Attributes
    ----------
    name : str
    rig : str
        The rig it controls.
    controller : str
        ``module:Class`` of its ROS-free controller (:class:`rotor_base.protocols.
        Controller`), built from a ``ControllerContext``.
    node : str or None
        Module of its own node (``None``: run by ``law_node``).
    config : str or None
        Its parameter file in ``config/``.
    offline : str or None
        ``module:function`` of ``rotor_sim``'s run of this law, ``f(args, scenario)``
        (our laws' own loops, compiled); ``None``: the controller through ``simulate``.
    graph : str or None
        ``module:function`` of ``rig``'s graph of this law, ``f(args) -> (Graph, summary,
        text)``; ``None``: the controller through ``law_node`` (the rig's user graph).
    answers : (str, tuple of str) or None
        Its node's state topic, stamped with the sample each message answers, and the
        names of the command sent among its values (``("tsmc_state", ("voltage_main",
        "voltage_tail"))``): what pairs a bag's commands with its samples exactly
        (``rotor_calibrate``); ``None``: the law publishes none.
    """

    name: str
    rig: str
    controller: str
    node: str | None = None
    config: str | None = None
    offline: str | None = None
    graph: str | None = None
    answers: tuple[str, tuple[str, ...]] | None = None


BUILT_IN_RIGS: tuple[RigEntry, ...] = (
    RigEntry("trms", contract.TRMS, "rotor_plant.trms.node:PLANT", "rotor_plant.trms.node",
             "trms.yaml", (4096, 4096), (0.3, 0.1), "trms_scenarios.yaml",
             "pitch_disturbance", ("tsmc",), figures="rotor_bag.figures:trms_figures",
             law_node="rotor_control.law_node",
             user_graph="rotor_compose.bringup.rig_user:user_trms_graph",
             simulate="rotor_compose.simulation.any_controller:simulate_trms",
             analysis="rotor_compose.analysis.trms:run_trms",
             calibration="rotor_compose.calibration.cli:TRMS",
             plot="rotor_bag.plot:TRMS_PLOT",
             predict="rotor_compose.review.cli:predict_trms",
             scorecard="rotor_compose.bringup.scorecard:TRMS_CARD"),
    RigEntry("heli3dof", contract.HELI3DOF, "rotor_plant.heli3dof.node:PLANT",
             "rotor_plant.heli3dof.node", "heli3dof.yaml", (4096, 4096, 8192), (0.5, 0.5),
             "heli3dof_scenarios.yaml", "nominal", ("mfc",),
             figures="rotor_bag.figures:heli_figures",
             law_node="rotor_control.heli_law_node",
             user_graph="rotor_compose.bringup.rig_user:user_heli_graph",
             simulate="rotor_compose.simulation.any_controller:simulate_heli",
             analysis="rotor_compose.analysis.heli:run_heli",
             calibration="rotor_compose.calibration.cli:HELI3DOF",
             plot="rotor_bag.plot:HELI_PLOT",
             predict="rotor_compose.review.cli:predict_heli",
             scorecard="rotor_compose.bringup.scorecard:HELI_CARD"),
)

BUILT_IN_LAWS: tuple[LawEntry, ...] = (
    LawEntry("tsmc", "trms", "rotor_control.tsmc.controller:TsmcController",
             "rotor_control.tsmc.node", "tsmc.yaml", "rotor_compose.simulation.cli:run_trms",
             "rotor_compose.bringup.cli:trms_graph",
             (contract.TOPIC_TSMC_STATE, ("voltage_main", "voltage_tail"))),
    LawEntry("mfc", "heli3dof", "rotor_control.mfc.controller:MfcController",
             "rotor_control.mfc.node", "mfc.yaml", "rotor_compose.simulation.cli:run_heli",
             "rotor_compose.bringup.cli:heli_graph",
             (contract.TOPIC_MFC_STATE, ("voltage_front", "voltage_back"))),
)


def _plugins(group: str, kind: type) -> list[Any]:
    out = []
    for ep in entry_points(group=group):
        try:
            obj = ep.load()
        except Exception as err:
            raise RegistryError(f"entry point '{ep.name}' of {group} ({ep.value}) does not "
                                f"load: {type(err).__name__}: {err}") from err
        if not isinstance(obj, kind):
            raise RegistryError(f"entry point '{ep.name}' of {group} ({ep.value}) is a "
                                f"{type(obj).__name__}, expected a {kind.__name__}")
        out.append(obj)
    return out


@lru_cache(maxsize=1)
def rigs() -> dict[str, RigEntry]:
    """Every rig by name: the built-in ones, then those of the ``rotor_rig.rigs`` entry
    points.

    Raises
    ------
    RegistryError
        An entry point that does not load, is no :class:`RigEntry`, or reuses a name.
    """
    out: dict[str, RigEntry] = {}
    for entry in (*BUILT_IN_RIGS, *_plugins(RIG_GROUP, RigEntry)):
        if entry.name in out:
            raise RegistryError(f"rig '{entry.name}' is registered twice")
        out[entry.name] = entry
    return out


@lru_cache(maxsize=1)
def laws() -> dict[str, LawEntry]:
    """Every law by name (built-in, then the ``rotor_rig.laws`` entry points)."""
    out: dict[str, LawEntry] = {}
    for entry in (*BUILT_IN_LAWS, *_plugins(LAW_GROUP, LawEntry)):
        if entry.name in out:
            raise RegistryError(f"law '{entry.name}' is registered twice")
        out[entry.name] = entry
    return out


def rig_names() -> list[str]:
    """The registered rigs' names, sorted (a command line's ``choices``)."""
    return sorted(rigs())


def rig_choices(error: Callable[[str], Any], serving: str | None = None) -> list[str]:
    """The rig names a command line offers (those whose entry has ``serving``, when
    given); a broken plugin goes to ``error`` (an ``ArgumentParser.error``: one line,
    exit 2) instead of a traceback."""
    try:
        entries = rigs()
    except RegistryError as err:
        error(str(err))
        return []
    return sorted(n for n, e in entries.items()
                  if serving is None or getattr(e, serving) is not None)


def rig_entry(name: str) -> RigEntry:
    """The entry of rig ``name``.

    Raises
    ------
    RegistryError
        No rig of that name.
    """
    try:
        return rigs()[name]
    except KeyError:
        raise RegistryError(f"rig '{name}': expected one of "
                            f"{', '.join(rig_names())}") from None


def rig_of_namespace(namespace: str) -> RigEntry | None:
    """The rig whose contract's namespace is ``namespace`` (``/trms``), if any."""
    for entry in rigs().values():
        if entry.contract.namespace == namespace:
            return entry
    return None


def law_entry(name: str) -> LawEntry:
    """The entry of law ``name``.

    Raises
    ------
    RegistryError
        No law of that name.
    """
    try:
        return laws()[name]
    except KeyError:
        raise RegistryError(f"law '{name}': expected one of "
                            f"{', '.join(sorted(laws()))}") from None


def resolve(target: str) -> Any:
    """The object ``module:attribute`` names, imported now.

    Raises
    ------
    RegistryError
        ``target`` is not of that form, its module does not import or lacks the attribute.
    """
    module, sep, attr = target.partition(":")
    if not sep or not module or not attr:
        raise RegistryError(f"'{target}': expected module:attribute")
    try:
        obj: Any = importlib.import_module(module)
    except ImportError as err:
        raise RegistryError(f"'{target}': module '{module}' does not import ({err})") from err
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise RegistryError(f"'{target}': module '{module}' has no '{attr}'") from None
    return obj


def served(name: str, what: str, tool: str) -> Any:
    """The ``what`` (``analysis``, ``calibration``, ``plot``...) of rig ``name``, resolved.

    Raises
    ------
    RegistryError
        Rig ``name`` is unknown or has no ``what``; the message names ``tool``.
    """
    entry = rig_entry(name)
    target = getattr(entry, what)
    if target is None:
        have = [n for n, e in rigs().items() if getattr(e, what) is not None]
        raise RegistryError(f"{tool}: rig '{name}' has no {what} (rigs with one: "
                            f"{', '.join(sorted(have)) or 'none'})")
    return resolve(target)
