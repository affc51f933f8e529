"""Named scenarios of a closed-loop run (config/trms_scenarios.yaml)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rotor_base.bounded import load_yaml
from rotor_base.errors import ConfigError


@dataclass(frozen=True)
class Scenario:
    """One scenario: duration [s], event time [s], plant and controller parameter overrides."""

    name: str
    description: str
    duration: float
    event_time: float
    plant: Mapping[str, Any]
    controller: Mapping[str, Any] = dataclasses.field(default_factory=dict)


def load_scenarios(path: str | Path) -> dict[str, Scenario]:
    """Read a scenarios file.

    Raises
    ------
    ConfigError
        Missing file, bad YAML, or an entry without a positive duration.
    """
    path = Path(path)
    try:
        tree = load_yaml(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"scenario file '{path}': {err}") from err
    if not isinstance(tree, Mapping):
        raise ConfigError(f"scenario file '{path}': expected a mapping of scenario names")
    out = {}
    for name, entry in tree.items():
        try:
            duration = float(entry["duration"])
            event = float(entry.get("event_time", 0.0))
            plant = dict(entry.get("plant") or {})
            controller = dict(entry.get("controller") or {})
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise ConfigError(f"scenario '{name}' in '{path}': needs duration, event_time, "
                              f"plant and (optionally) controller mappings ({err})") from err
        if not duration > 0:
            raise ConfigError(f"scenario '{name}': duration = {duration}: expected > 0")
        out[str(name)] = Scenario(str(name), str(entry.get("description", "")).strip(),
                                  duration, event, plant, controller)
    return out


def pick(scenarios: Mapping[str, Scenario], name: str,
         duration: float | None = None) -> Scenario:
    """The named scenario (with its duration replaced when ``duration`` is given).

    Raises
    ------
    ConfigError
        Unknown name (the known ones are listed) or a duration that is not > 0.
    """
    if name not in scenarios:
        raise ConfigError(f"unknown scenario '{name}' (known: {', '.join(sorted(scenarios))})")
    if duration is None:
        return scenarios[name]
    if not duration > 0:
        raise ConfigError(f"--duration {duration}: expected > 0")
    return dataclasses.replace(scenarios[name], duration=duration)
