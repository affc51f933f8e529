"""Write a calibrated plant parameter file: the nominal file's text, fitted values replaced.

The output keeps the layout, the comments and every value that was not
fitted, so ``trms_node``/``heli3dof_node``, ``rotor_sim``, ``rig`` and
``rotor_analysis`` take it as they take ``config/trms.yaml`` or
``config/heli3dof.yaml``. Each replaced line says what was fitted from which
bag, and the file is read back and checked before it is written.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rotor_base.errors import ConfigError
from rotor_base.paramspec import load_ros_params

_KEY = re.compile(r"^(?P<indent>\s*)(?P<key>[A-Za-z_][\w]*):(?P<rest>.*)$")


def _format(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_format(v) for v in value) + "]"
    if isinstance(value, float):
        # ROS wants a list of one type: a float must read as a float (1.0, not 1).
        text = f"{value:.6g}" if "e" not in f"{value:.6g}" else f"{value:.6e}"
        return text if any(c in text for c in ".en") else text + ".0"
    return str(value)


def calibrated_text(nominal: str, values: Mapping[str, Any], notes: Mapping[str, str],
                    header: Sequence[str]) -> str:
    """The nominal parameter file's text with ``values`` (dotted names) replaced.

    Parameters
    ----------
    nominal : str
        Text of a ROS 2 parameter file (``/**: ros__parameters:`` layout).
    values : mapping of dotted name to value
        Every name must be a ``key: value`` line of the file (one line, lists inline).
    notes : mapping of dotted name to str
        Comment put after each replaced value.
    header : sequence of str
        Comment lines put at the top (without ``#``).

    Raises
    ------
    ConfigError
        A name that is not a one-line value of the file.
    """
    lines = nominal.splitlines()
    stack: list[tuple[int, str]] = []
    found: set[str] = set()
    out = []
    for line in lines:
        m = _KEY.match(line)
        if m is None or line.lstrip().startswith("#"):
            out.append(line)
            continue
        indent = len(m["indent"])
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path = [k for _, k in stack if k not in ("/**", "ros__parameters")] + [m["key"]]
        name = ".".join(path)
        rest = m["rest"].split("#", 1)[0].strip()
        if not rest:
            stack.append((indent, m["key"]))
        if name in values and rest:
            note = notes.get(name, "")
            line = f"{m['indent']}{m['key']}: {_format(values[name])}"
            line += f"   # {note}" if note else ""
            found.add(name)
        out.append(line)
    missing = sorted(set(values) - found)
    if missing:
        raise ConfigError(f"parameters {missing} are not one-line values of the nominal file: "
                          "cannot write them in its layout")
    return "\n".join([*(f"# {h}" if h else "#" for h in header), *out]) + "\n"


def write_calibrated(nominal_path: str | Path, out_path: str | Path, node: str,
                     values: Mapping[str, Any], notes: Mapping[str, str],
                     header: Sequence[str]) -> None:
    """Write the calibrated file and check that it reads back with ``values``.

    Raises
    ------
    ConfigError
        Unreadable nominal file, a value that does not read back, or an
        output that cannot be written.
    """
    try:
        nominal = Path(nominal_path).read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"nominal parameter file '{nominal_path}': {err.strerror}") from err
    text = calibrated_text(nominal, values, notes, header)
    out = Path(out_path)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"cannot write '{out}': {err.strerror}") from err
    back = load_ros_params(out, node)
    for name, value in values.items():
        got = back.get(name)
        want = list(value) if isinstance(value, (list, tuple)) else value
        same = (got is not None and (list(got) if isinstance(got, (list, tuple)) else got))
        if isinstance(want, list):
            ok = isinstance(same, list) and len(same) == len(want) and all(
                abs(a - b) <= 1e-5 * max(abs(b), 1e-300) for a, b in zip(same, want, strict=True))
        else:
            ok = isinstance(same, (int, float)) and abs(same - want) <= 1e-5 * abs(want)
        if not ok:
            raise ConfigError(f"'{out}': {name} reads back as {got!r}, expected {value!r}")
