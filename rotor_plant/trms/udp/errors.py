"""The UDP example link's errors. They subclass built-ins, as rotor_base.errors' do, so
that a caller who does not know this driver catches them as ``ValueError`` or
``ConnectionError``."""

from __future__ import annotations


class FrameError(ValueError):
    """A frame on the link is malformed: short, bad magic or version, wrong length, or
    failing its CRC. The message names what was wrong and what was expected."""


class LinkError(ConnectionError):
    """The link is dead: no valid frame within its timeout, or it cannot be opened.
    The message names the link."""
