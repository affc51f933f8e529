"""A tolerant, bounded reader of our MCAP bags (the review tool's own reader).

It reads the file front to back, chunk by chunk, so that a bag cut short by a
hard kill (no summary, no footer) still gives every message of its complete
chunks. Untrusted input is bounded: a record or chunk that declares more than
``limit`` bytes is refused before anything is allocated. Messages are decoded
by the ROS type support itself (``rclpy.serialization``), independently of the
``mcap_ros2`` and ``rosbags`` decoders.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zstandard
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader, breakup_chunk

from rotor_bag import msgdefs as definitions

MAGIC = b"\x89MCAP0\r\n"
# What the mcap library raises on damaged input (it has no common base class).
_DAMAGE = (McapError, ValueError, EOFError, OSError, KeyError, IndexError, struct.error,
           UnicodeDecodeError, MemoryError, OverflowError, RuntimeError, zstandard.ZstdError)
DEFAULT_LIMIT = 512 * 2**20         # bytes of one record or one decompressed chunk


class BagError(ValueError):
    """The file is not a bag we can read (foreign, corrupt beyond its first chunk)."""


@dataclass
class BagContents:
    """Everything read from a bag.

    Attributes
    ----------
    messages : dict of topic to list of (log_time ns, publish_time ns, cdr bytes)
    types : dict of topic to ``pkg/msg/Type``
    metadata : list of (name, mapping)
    complete : bool
        The file ended with its footer (closed cleanly).
    problem : str
        Why reading stopped early ("" if complete).
    statistics : Statistics or None
    """

    messages: dict[str, list[tuple[int, int, bytes]]] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    complete: bool = False
    problem: str = ""
    statistics: Statistics | None = None
    profile: str = ""

    def count(self, topic: str) -> int:
        """Number of messages on ``topic``."""
        return len(self.messages.get(topic, ()))


def _chunk_records(chunk: Chunk, limit: int) -> list[Any]:
    if chunk.uncompressed_size > limit:
        raise BagError(f"a chunk declares {chunk.uncompressed_size} bytes (limit {limit})")
    if chunk.compression not in ("", "zstd", "lz4"):
        raise BagError(f"chunk compression '{chunk.compression}' is not supported")
    # Size checked first: decompression then allocates at most `limit` bytes.
    return breakup_chunk(chunk, validate_crc=True)


def read_bag(path: str | Path, limit: int = DEFAULT_LIMIT) -> BagContents:
    """Read a bag front to back.

    Raises
    ------
    BagError
        Not an MCAP file, not a ``ros2`` profile, unreadable, or damaged
        before any message. Damage after the first message ends the reading
        with ``complete = False`` and ``problem`` set instead.
    """
    path = Path(path)
    try:
        f = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as err:
        raise BagError(f"cannot open '{path}' ({err.strerror})") from err
    out = BagContents()
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    with f:
        if f.read(8) != MAGIC:
            raise BagError(f"'{path}' is not an MCAP file (wrong magic)")
        f.seek(0)
        reader = StreamReader(f, emit_chunks=True, record_size_limit=limit)
        try:
            for record in reader.records:
                for rec in (_chunk_records(record, limit) if isinstance(record, Chunk)
                            else (record,)):
                    _take(rec, out, channels, schemas)
                if isinstance(record, Footer):
                    out.complete = True
        except _DAMAGE as err:
            at_end = f.tell() >= path.stat().st_size
            out.problem = ("the file ends in the middle of a record (truncated)" if at_end
                           else f"damaged record ({_describe(err)})")
    if not out.profile:
        raise BagError(f"'{path}' has no readable MCAP header ({out.problem or 'empty'})")
    if out.profile != "ros2":
        raise BagError(f"'{path}' is an MCAP file of profile '{out.profile}', not a ROS 2 bag")
    if not out.complete and not out.problem:
        out.problem = "the file ends before its footer (not closed: killed or still open)"
    return out


def _describe(err: BaseException) -> str:
    text = str(err) or type(err).__name__
    return text.splitlines()[0][:200]


def _take(rec: Any, out: BagContents, channels: dict[int, Channel],
          schemas: dict[int, Schema]) -> None:
    from mcap.records import Header

    if isinstance(rec, Header):
        out.profile = rec.profile
    elif isinstance(rec, Schema):
        schemas[rec.id] = rec
    elif isinstance(rec, Channel):
        channels[rec.id] = rec
        out.types[rec.topic] = schemas[rec.schema_id].name if rec.schema_id in schemas else ""
        out.messages.setdefault(rec.topic, [])
    elif isinstance(rec, Message):
        ch = channels.get(rec.channel_id)
        if ch is None:
            raise BagError(f"a message refers to unknown channel {rec.channel_id}")
        out.messages[ch.topic].append((rec.log_time, rec.publish_time, rec.data))
    elif isinstance(rec, Metadata):
        out.metadata.append((rec.name, dict(rec.metadata)))
    elif isinstance(rec, Statistics):
        out.statistics = rec


def message_class(ros_type: str) -> Any:
    """The Python message class of ``pkg/msg/Type`` (BagError if not installed)."""
    try:
        return definitions.message_class(ros_type)
    except definitions.DefinitionError as err:
        raise BagError(str(err)) from err


def decode(bag: BagContents, topic: str) -> list[tuple[int, Any]]:
    """``(log_time, message)`` of every message on ``topic``, decoded by rclpy."""
    from rclpy.serialization import deserialize_message

    cls = message_class(bag.types[topic])
    out = []
    for log_time, _, data in bag.messages.get(topic, ()):
        try:
            out.append((log_time, deserialize_message(data, cls)))
        except Exception as err:
            raise BagError(f"a message on '{topic}' does not decode as {bag.types[topic]} "
                           f"({type(err).__name__})") from err
    return out
