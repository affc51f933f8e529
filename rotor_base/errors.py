"""Exception classes shared by the cores and the nodes.

They subclass built-ins so that callers who do not know this project can
still catch them as ``ValueError`` or ``RuntimeError``.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A parameter or configuration file is invalid.

    The message names the parameter, the bad value and what was expected.
    """


class ModelError(ValueError):
    """A model is asked for something it cannot give (for example, no hover point)."""


class CommandError(ValueError):
    """A motor command is malformed (wrong length or not finite)."""
