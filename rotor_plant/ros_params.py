"""Bridge between :mod:`rotor_plant.paramspec` dataclasses and ROS 2 parameters.

Every field becomes a declared, read-only ROS parameter with its type,
description and range. Values given at start-up (``--params-file``,
``-p name:=value``) are validated by the dataclasses' own checks; a name that
no node parameter has is an error, not silently ignored: a typo in a lab's
config file must not leave a default in place unnoticed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rotor_plant.errors import ConfigError
from rotor_plant.paramspec import ParamInfo, build, check_value, describe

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


def declare_and_load(node: Node, groups: Sequence[tuple[type, str]]) -> list[Any]:
    """Declare the parameters of each ``(dataclass, prefix)`` and build them.

    The node must be created with
    ``automatically_declare_parameters_from_overrides=True`` so that every
    given value is visible here, known or not.

    Returns
    -------
    list
        One validated dataclass instance per group, in order.

    Raises
    ------
    ConfigError
        Unknown parameter name, wrong type, value out of range.
    """
    given: dict[str, Any] = {}
    for name, param in list(node._parameters.items()):  # noqa: SLF001 (no public listing)
        if name in _RCLPY_OWN:
            continue
        given[name] = param.value
        node.undeclare_parameter(name)
    infos: dict[str, ParamInfo] = {}
    for cls, prefix in groups:
        infos.update({i.name: i for i in describe(cls, prefix)})
    unknown = sorted(set(given) - set(infos))
    if unknown:
        raise ConfigError(f"unknown parameter '{unknown[0]}' for node '{node.get_name()}' "
                          f"(see its config/*.yaml for the known names)")
    values = {name: check_value(infos[name], value) for name, value in given.items()}
    out = [build(cls, values, prefix, strict=False) for cls, prefix in groups]
    for name, info in infos.items():
        value = values.get(name, info.default)
        if info.kind is tuple:
            value = [float(v) for v in value]
            if not value:
                # An empty list has no ROS type of its own: declare it typed, unset.
                node.declare_parameter(name, Parameter.Type.DOUBLE_ARRAY, _descriptor(info))
                continue
        elif info.kind is float:
            value = float(value)
        node.declare_parameter(name, value, _descriptor(info))
    return out

