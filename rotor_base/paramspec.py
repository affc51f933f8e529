"""Typed, documented, validated parameters shared by cores, nodes and tools.

A parameter set is a frozen dataclass whose fields are made with :func:`spec`:
each field carries its description, unit and admissible range. From that one
definition come

* :func:`build`: a validated instance from a flat ``{"a.b": value}`` mapping
  (what a ROS parameter file or ``Node.get_parameters_by_prefix`` gives),
* :func:`describe`: the list of parameters with their metadata, which the
  nodes turn into ROS parameter declarations (type, description, range),
* :func:`load_ros_params`: the flat mapping read from a ROS 2 parameter YAML.

Nested dataclass fields become dotted prefixes (``motor.main.resistance``).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import math
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from rotor_base.bounded import load_yaml
from rotor_base.errors import ConfigError

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class ParamInfo:
    """Metadata of one scalar or array parameter.

    Attributes
    ----------
    name : str
        Dotted name, for example ``"model.m_mr"``.
    kind : type
        ``float``, ``int``, ``bool``, ``str`` or ``tuple`` (array of float).
    default : Any
        Default value.
    description : str
        One line, with the unit.
    low, high : float or None
        Admissible range (``None``: unbounded).
    low_open : bool
        ``True`` when ``low`` itself is excluded (strictly positive values).
    choices : tuple of str
        Admissible values of a string parameter (empty: any).
    """

    name: str
    kind: type
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] = ()

    def expected(self) -> str:
        """Describe the admissible values in words, for error messages."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        kind = {float: "a finite number", int: "an integer", bool: "true or false",
                str: "a string", tuple: "a list of finite numbers"}[self.kind]
        if self.low is not None and self.high is not None:
            left = "(" if self.low_open else "["
            return f"{kind} in {left}{self.low:g}, {self.high:g}]"
        if self.low is not None:
            return f"{kind} {'>' if self.low_open else '>='} {self.low:g}"
        if self.high is not None:
            return f"{kind} <= {self.high:g}"
        return kind


def spec(default: Any, description: str, *, low: float | None = None,
         high: float | None = None, positive: bool = False,
         choices: tuple[str, ...] = ()) -> Any:
    """Declare a parameter field of a frozen dataclass.

    Parameters
    ----------
    default : Any
        Default value (a tuple for an array parameter).
    description : str
        What it is, with its unit in brackets, and its source where relevant.
    low, high : float, optional
        Closed admissible range.
    positive : bool
        Strictly positive (sets ``low=0`` excluded).
    choices : tuple of str
        Admissible values of a string parameter.
    """
    meta = {"description": description, "low": 0.0 if positive else low, "high": high,
            "low_open": positive, "choices": choices}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _field_kind(hint: Any) -> type:
    origin = typing.get_origin(hint)
    if origin is tuple:
        return tuple
    if hint in (float, int, bool, str):
        return typing.cast(type, hint)
    raise TypeError(f"unsupported parameter type {hint!r}")


def describe(cls: type, prefix: str = "", defaults: Any = None) -> list[ParamInfo]:
    """List the parameters of a parameter dataclass, nested ones flattened.

    Parameters
    ----------
    cls : type
        A dataclass made of :func:`spec` fields and nested parameter dataclasses.
    prefix : str
        Prepended (with a dot) to every name.
    defaults : instance of ``cls``, optional
        Where the defaults come from (``cls()`` when omitted), so that a nested
        field's own default (say, the tail motor's gain) is the one listed.
    """
    hints = typing.get_type_hints(cls)
    base = cls() if defaults is None else defaults
    out: list[ParamInfo] = []
    for f in dataclasses.fields(cls):
        name = f"{prefix}.{f.name}" if prefix else f.name
        hint = hints[f.name]
        default = getattr(base, f.name)
        if dataclasses.is_dataclass(hint):
            out.extend(describe(typing.cast(type, hint), name, default))
            continue
        m = f.metadata
        out.append(ParamInfo(name, _field_kind(hint), default, m.get("description", ""),
                             m.get("low"), m.get("high"), bool(m.get("low_open")),
                             tuple(m.get("choices", ()))))
    return out


def check_value(info: ParamInfo, value: Any) -> Any:
    """Validate one value against its metadata and return it in canonical form.

    Raises
    ------
    ConfigError
        Naming the parameter, the bad value and what was expected.
    """
    bad = ConfigError(f"parameter '{info.name}' = {value!r}: expected {info.expected()}")
    if info.kind is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if info.kind is str:
        if not isinstance(value, str) or (info.choices and value not in info.choices):
            raise bad
        return value
    if info.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        numbers = [float(value)]
    elif info.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        value = float(value)
        numbers = [value]
    else:
        if not isinstance(value, (list, tuple)) or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
            raise bad
        value = tuple(float(v) for v in value)
        numbers = list(value)
    if not all(_in_range(info, v) for v in numbers):
        raise bad
    return value


def _in_range(info: ParamInfo, v: float) -> bool:
    """Finite and within the parameter's range."""
    return (math.isfinite(v)
            and (info.low is None or (v > info.low if info.low_open else v >= info.low))
            and (info.high is None or v <= info.high))


def build(cls: type[T], flat: Mapping[str, Any], prefix: str = "", *,
          strict: bool = True) -> T:
    """Build a validated parameter dataclass from a flat mapping.

    Parameters
    ----------
    cls : type
        The parameter dataclass.
    flat : mapping of str to Any
        Dotted names (relative to ``prefix``) to values; missing names take
        their defaults.
    prefix : str
        Only keys under this prefix are read.
    strict : bool
        Reject keys under ``prefix`` that name no parameter.

    Raises
    ------
    ConfigError
        For an unknown name, a wrong type, a value out of range, or a
        cross-field check of ``cls.__post_init__`` that fails.
    """
    infos = {i.name: i for i in describe(cls, prefix)}
    head = f"{prefix}." if prefix else ""
    if strict:
        unknown = sorted(k for k in flat if k.startswith(head) and k not in infos)
        if unknown:
            raise ConfigError(f"unknown parameter '{unknown[0]}' (known under "
                              f"'{prefix or '<root>'}': {', '.join(sorted(infos))})")
    values = {name: check_value(info, flat[name]) for name, info in infos.items() if name in flat}
    return _assemble(cls, prefix, values)


def _assemble(cls: type[T], prefix: str, values: Mapping[str, Any], base: Any = None) -> T:
    hints = typing.get_type_hints(cls)
    base = cls() if base is None else base
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        name = f"{prefix}.{f.name}" if prefix else f.name
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            kwargs[f.name] = _assemble(typing.cast(type, hint), name, values,
                                       getattr(base, f.name))
        elif name in values:
            kwargs[f.name] = values[name]
    try:
        return typing.cast(T, dataclasses.replace(base, **kwargs))
    except ConfigError:
        raise
    except (TypeError, ValueError) as err:
        raise ConfigError(f"parameters under '{prefix or '<root>'}': {err}") from err


def split_params(cls: type, flat: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split a node's flat parameters into those of ``cls``'s sections and the rest.

    Returns ``(sections, rest)``: keys whose first dotted part names a field of
    the dataclass ``cls`` (``model.``, ``motor_main.``, ...) and the others (a
    plant node's rates, mode, seed).
    """
    sections = {f.name for f in dataclasses.fields(cls)}
    inside = {k: v for k, v in flat.items() if k.split(".", 1)[0] in sections}
    return inside, {k: v for k, v in flat.items() if k not in inside}


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings into dotted keys (the ROS parameter naming)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def as_flat(params: Any, prefix: str = "") -> dict[str, Any]:
    """Inverse of :func:`build`: the flat mapping of a parameter dataclass."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(params):
        name = f"{prefix}.{f.name}" if prefix else f.name
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            out.update(as_flat(value, name))
        else:
            out[name] = list(value) if isinstance(value, tuple) else value
    return out


def section_applies(key: str, node: str, namespace: str | None = None) -> bool:
    """Whether a parameter-file section ``key`` is read by node ``node``.

    ``/**`` applies to every node; otherwise the key is a node name, bare or
    fully qualified, possibly with the ``*``/``**`` wildcards rcl accepts.
    With ``namespace`` None (a tool reading the file offline) any namespace
    matches.
    """
    key = str(key)
    if key in ("/**", "**"):
        return True
    last = key.rstrip("/").rsplit("/", 1)[-1]
    if "/" not in key or namespace is None:
        return fnmatch.fnmatchcase(node, last)
    fqn = f"{namespace.rstrip('/')}/{node}"
    pattern = key if key.startswith("/") else "/" + key
    return fnmatch.fnmatchcase(fqn, pattern.replace("**", "*"))


def _typo_distance(a: str, b: str) -> int:
    """Edits (insert, delete, substitute, swap two neighbours) from ``a`` to ``b``.

    One edit is a typo; the project's other node names are two or more away
    from each other (tsmc_node / trms_node, rls_node / trms_node).
    """
    d = [[i + j if i * j == 0 else 0 for j in range(len(b) + 1)] for i in range(len(a) + 1)]
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1,
                          d[i - 1][j - 1] + (a[i - 1] != b[j - 1]))
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                d[i][j] = min(d[i][j], d[i - 2][j - 2] + 1)
    return d[len(a)][len(b)]


def check_sections(path: str | Path, tree: Mapping[str, Any], node: str,
                   namespace: str | None = None) -> None:
    """Refuse a parameter file none of whose sections the node reads, and a
    section whose name is a near miss of the node's (``trms_nod:``): either
    would leave the node on its defaults without a word.

    Raises
    ------
    ConfigError
        Naming the file, the section and the node.
    """
    keys = [str(k) for k in tree]
    for key in keys:
        last = key.rstrip("/").rsplit("/", 1)[-1]
        if not section_applies(key, node, namespace) and "*" not in key and \
                _typo_distance(last, node) == 1:
            raise ConfigError(f"parameter file '{path}': section '{key}' is not read by node "
                              f"'{node}' (a misspelling of '{node}'?)")
    if not any(section_applies(k, node, namespace) for k in keys):
        raise ConfigError(f"parameter file '{path}': no section for node '{node}' (sections "
                          f"{', '.join(repr(k) for k in keys) or 'none'}; expected '/**' or "
                          f"'{node}')")


def load_ros_params(path: str | Path, node: str | None = None) -> dict[str, Any]:
    """Read a ROS 2 parameter YAML file into a flat mapping.

    The file has the layout ``ros2 run ... --params-file`` takes:
    ``{node_name_or_/**: {ros__parameters: {...}}}``. Sections for ``/**`` and
    for ``node`` (with or without a leading namespace) are merged, the
    node-specific one last.

    Raises
    ------
    ConfigError
        When the file is missing, is not YAML, or has no ``ros__parameters``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"parameter file '{path}': cannot be read ({err.strerror})") from err
    try:
        tree = load_yaml(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"parameter file '{path}': not valid YAML ({err})") from err
    if not isinstance(tree, Mapping):
        raise ConfigError(f"parameter file '{path}': expected a mapping of node names")
    if node is not None:
        check_sections(path, tree, node)
    merged: dict[str, Any] = {}
    found = False
    for key in sorted(tree, key=lambda k: k != "/**"):
        section = tree[key]
        name = str(key).rsplit("/", 1)[-1]
        if key != "/**" and node is not None and name != node:
            continue
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ConfigError(f"parameter file '{path}': section '{key}' has no ros__parameters")
        found = True
        merged.update(flatten(section["ros__parameters"] or {}))
    if not found:
        raise ConfigError(f"parameter file '{path}': no section for node "
                          f"'{node}' or '/**'")
    return merged
