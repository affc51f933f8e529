"""Untrusted text read with bounds: YAML whose aliases cannot expand without limit, and
values formatted into a message at a bounded length (no ROS).

A YAML alias refers to an anchored node; PyYAML builds one object for it, so a
"billion laughs" file of a few hundred KB loads at once, and what expands it is
whoever walks the value afterwards (a ``repr`` in an error message, a comparison,
``json.dumps``): ``bag_review`` grew past 1.7 GB formatting one stored parameter.
:func:`load_yaml` measures the value every alias expanded before it builds it and
refuses one that aliases make larger than :data:`MAX_EXPANDED` (a file without
aliases is never refused: its size is its text's). :func:`brief` formats any value
in at most a couple of hundred characters.
"""

from __future__ import annotations

import reprlib
from typing import Any

import yaml

#: A YAML document may expand through its aliases to at most this many units (one per
#: node plus one per character of a scalar), or to its own size if that is larger.
MAX_EXPANDED = 1_000_000

_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxset = _REPR.maxdict = 8
_REPR.maxstring = _REPR.maxother = 80
_REPR.maxlong = 40


class YamlExpansionError(yaml.YAMLError, ValueError):
    """A YAML document whose aliases expand it beyond the bound (an alias bomb) or that
    refers to itself."""


def brief(value: Any, limit: int = 200) -> str:
    """``repr(value)`` cut short: at most 8 items per level, 3 levels, 80 characters per
    string, ``limit`` characters in all (a value from a file goes into a message with
    this, never whole)."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def clip(text: str, limit: int = 120) -> str:
    r"""``text`` cut to ``limit`` characters, its control characters escaped (a name from
    a file, in a message: a lying file's ``\r`` or ``\n`` would otherwise split the one
    line an error is)."""
    out = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return out if len(out) <= limit else out[:limit] + f"... ({len(out)} characters)"


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _weight(node: yaml.Node) -> int:
    return 1 + (len(node.value) if isinstance(node, yaml.ScalarNode) else 0)


def expanded_size(root: yaml.Node) -> tuple[int, int]:
    """(expanded, own): the size of the value ``root`` builds with every alias expanded,
    and the size of its distinct nodes (units of :data:`MAX_EXPANDED`).

    Raises
    ------
    YamlExpansionError
        A node that contains itself (a recursive anchor).
    """
    size: dict[int, int] = {}
    own = 0
    visiting: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            visiting.discard(key)
            size[key] = _weight(node) + sum(size[id(c)] for c in _children(node))
            own += _weight(node)
            continue
        if key in size:
            continue
        if key in visiting:
            raise YamlExpansionError(f"a YAML anchor refers to itself (line "
                                     f"{node.start_mark.line + 1}): refused")
        visiting.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in _children(node) if id(c) not in size)
    return size[id(root)], own


class _BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that measures a document's expansion before building it."""

    max_expanded = MAX_EXPANDED

    def get_single_node(self) -> yaml.Node | None:
        node = super().get_single_node()
        if node is not None:
            expanded, own = expanded_size(node)
            if expanded > max(self.max_expanded, own):
                raise YamlExpansionError(
                    f"YAML aliases expand {own} units of text to {expanded} (more than "
                    f"{self.max_expanded}): refused (an alias bomb?)")
        return node


def load_yaml(text: str | bytes, max_expanded: int = MAX_EXPANDED) -> Any:
    """``yaml.safe_load(text)``, refusing a document that aliases expand beyond
    ``max_expanded`` units (or beyond its own size, if larger).

    Raises
    ------
    yaml.YAMLError
        Not YAML; :class:`YamlExpansionError` (also a ``ValueError``) for an alias bomb.
    """
    loader = _BoundedLoader(text)
    loader.max_expanded = max_expanded
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()
