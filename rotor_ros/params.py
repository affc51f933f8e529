"""Bridge between :mod:`rotor_base.paramspec` dataclasses and ROS 2 parameters.

Every field becomes a declared, read-only ROS parameter with its type,
description and range. Values given at start-up (``--params-file``,
``-p name:=value``) are validated by the dataclasses' own checks; a name that
no node parameter has is an error, not silently ignored: a typo in a lab's
config file must not leave a default in place unnoticed.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rotor_base.bounded import load_yaml
from rotor_base.errors import ConfigError
from rotor_base.paramspec import ParamInfo, build, check_sections, check_value, describe

# Parameters rclpy declares on every node by itself.
_RCLPY_OWN = {"use_sim_time", "start_type_description_service"}

_TYPES = {float: Parameter.Type.DOUBLE, int: Parameter.Type.INTEGER,
          bool: Parameter.Type.BOOL, str: Parameter.Type.STRING,
          tuple: Parameter.Type.DOUBLE_ARRAY}


def _descriptor(info: ParamInfo) -> ParameterDescriptor:
    d = ParameterDescriptor(name=info.name, type=_TYPES[info.kind].value,
                            description=info.description, read_only=True,
                            additional_constraints=f"expected {info.expected()}")
    if info.low is not None and info.high is not None:
        if info.kind is float:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(info.low), to_value=float(info.high), step=0.0)]
        elif info.kind is int:
            d.integer_range = [IntegerRange(from_value=int(info.low), to_value=int(info.high),
                                            step=1)]
    return d


def ros_arguments(argv: Sequence[str]) -> tuple[list[str], list[tuple[str, str]]]:
    """The ``--params-file`` paths and ``-p name:=value`` overrides of a command line.

    Only what lies inside ``--ros-args ... [--]`` spans counts, as for rcl.
    """
    files: list[str] = []
    overrides: list[tuple[str, str]] = []
    inside = False
    it = iter(argv)
    for arg in it:
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside and arg == "--params-file":
            files.append(next(it, ""))
        elif inside and arg in ("-p", "--param"):
            name, sep, value = next(it, "").partition(":=")
            if sep:
                overrides.append((name, value))
    return files, overrides


def _rcl_value(text: str) -> Any:
    """A ``-p`` value as rcl types it: integer, double, bool, list of those, else string."""
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        # A quoted YAML scalar is a string (``-p mode:="lockstep"``, what rig writes).
        try:
            value = load_yaml(text)
        except yaml.YAMLError:
            value = None
        if isinstance(value, str):
            return value
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    if text.lower() in ("true", "false", "yes", "no", "on", "off"):
        return text.lower() in ("true", "yes", "on")
    if text.startswith("[") and text.endswith("]"):
        inner = text[1:-1].strip()
        return [_rcl_value(item) for item in inner.split(",")] if inner else []
    return text


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return (type(a) is type(b) and a == b) or (
        isinstance(a, (int, float)) and isinstance(b, (int, float))
        and not isinstance(a, bool) and not isinstance(b, bool) and a == b)


def _given_values(node: Node, argv: Sequence[str]) -> dict[str, Any]:
    """Every value given to the node at start-up, by name.

    rcl merges a ``-p`` override into the parameter file's value of the same
    name; of a pair of different types it keeps the file's
    (``-p model.m_mr:=heavy`` started the node with the file's 0.405). The
    command line is read again so that what the user typed is what is checked.
    """
    given: dict[str, Any] = {}
    for name, param in list(node._parameters.items()):  # noqa: SLF001 (no public listing)
        if name in _RCLPY_OWN:
            continue
        given[name] = param.value
        node.undeclare_parameter(name)
    files, overrides = ros_arguments(argv)
    for name, text in overrides:
        if name in _RCLPY_OWN or ":" in name:
            continue
        typed = _rcl_value(text)
        if name in given and not _same(given[name], typed):
            given[name] = typed
    for path in files:
        try:
            tree = load_yaml(Path(path).read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError):
            continue                                  # rcl has refused it already
        if isinstance(tree, dict):
            check_sections(path, tree, node.get_name(), node.get_namespace())
    return given


def declare_and_load(node: Node, groups: Sequence[tuple[type, str]],
                     argv: Sequence[str] | None = None) -> list[Any]:
    """Declare the parameters of each ``(dataclass, prefix)`` and build them.

    The node must be created with
    ``automatically_declare_parameters_from_overrides=True`` so that every
    given value is visible here, known or not. An integer given for a float
    parameter (``stop_after: 5``, ``-p model.m_mr:=1``) is taken as that
    number: people write integers.

    Parameters
    ----------
    argv : sequence of str, optional
        The node's command line (default ``sys.argv``), read for its
        parameter files (a section under a misspelled node name is an error)
        and its ``-p`` overrides.

    Returns
    -------
    list
        One validated dataclass instance per group, in order.

    Raises
    ------
    ConfigError
        Unknown parameter name, wrong type, value out of range, a parameter
        file without a section for this node.
    """
    given = _given_values(node, sys.argv if argv is None else argv)
    infos: dict[str, ParamInfo] = {}
    for cls, prefix in groups:
        infos.update({i.name: i for i in describe(cls, prefix)})
    unknown = sorted(set(given) - set(infos))
    if unknown:
        raise ConfigError(f"unknown parameter '{unknown[0]}' for node '{node.get_name()}' "
                          f"(see its config/*.yaml for the known names)")
    values = {name: check_value(infos[name], value) for name, value in given.items()}
    out: list[Any] = [build(cls, values, prefix, strict=False) for cls, prefix in groups]
    for name, info in infos.items():
        value = values.get(name, info.default)
        if info.kind is tuple:
            value = [float(v) for v in value]
            if not value:
                # An empty list has no ROS type of its own: declare it typed, unset.
                node.declare_parameter(name, Parameter.Type.DOUBLE_ARRAY, _descriptor(info),
                                       ignore_override=True)
                continue
        elif info.kind is float:
            value = float(value)
        # The validated value, not the raw override: rclpy would refuse an
        # INTEGER override of a DOUBLE parameter (InvalidParameterTypeException).
        node.declare_parameter(name, value, _descriptor(info), ignore_override=True)
    return out
