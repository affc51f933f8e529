"""A tolerant, bounded reader of our MCAP bags (the review tool's own reader).

It reads the file front to back, chunk by chunk, so that a bag cut short by a
hard kill (no summary, no footer) still gives every message of its complete
chunks. Untrusted input is bounded: a record or chunk that declares more than
``limit`` bytes is refused before anything is allocated. Messages are decoded
from the definitions stored in the bag, without ROS (:mod:`rotor_bag.cdr`).
"""

from __future__ import annotations

import argparse
import io
import struct
import time
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader

from rotor_bag import cdr, layout
from rotor_bag import msgdefs as definitions
from rotor_base import contract
from rotor_base.bounded import brief, clip

MAGIC = b"\x89MCAP0\r\n"
# What the mcap library raises on damaged input (it has no common base class).
_DAMAGE = (McapError, ValueError, EOFError, OSError, KeyError, IndexError, struct.error,
           UnicodeDecodeError, MemoryError, OverflowError, RuntimeError, zstandard.ZstdError)
DEFAULT_LIMIT = 512 * 2**20         # bytes of one record or one decompressed chunk
# All chunks together may declare at most this many times the file's size (at least
# 64 MiB): zstd packs our CDR about 5-20x; a 77 KB file of 5 chunks declaring
# 480 MiB each (a decompression bomb) drove the review to 3 GB.
MAX_EXPANSION = 200
#: The default budget of reading and reviewing one bag (docs/recording.md): the
#: decompressed bytes of all its chunks, its messages, and the wall time of reading and
#: decoding it. By default bytes and messages scale with the file, so an honest bag of
#: any length passes: at most 200x its size decompressed (at least 64 MiB), and 1 000 000
#: messages or one per byte of the file, whichever is more. A recorded message costs the
#: file about 53 bytes in zstd (an 8 s TRMS run: 20 168 messages in 1.07 MB), so an hour
#: at 500 Hz on five topics (9 million messages, about 480 MB) passes; a 1 MB file of 6.7
#: million empty messages in two 100 MB chunks ran the review past 300 s at 1.5 GB before
#: there was a message budget.
DEFAULT_MAX_MESSAGES = 1_000_000
DEFAULT_MAX_SECONDS = 300.0
_MIN_BYTES = 64 * 2**20
_TIME_EVERY = 4096                  # messages between two looks at the clock


class BagError(ValueError):
    """The file is not a bag we can read (foreign, corrupt beyond its first chunk)."""


class ContractTypeError(BagError):
    """A topic of the contract is declared with another type than the contract's."""


class BudgetError(BagError):
    """Reading the bag would cost more than its :class:`Budget` (raised, never taken for
    damage): the bag is refused."""


@dataclass(frozen=True)
class Budget:
    """What reading and reviewing one bag may cost at most.

    Attributes
    ----------
    max_bytes : int or None
        Decompressed bytes of all chunks together; in any case at most
        :data:`MAX_EXPANSION` times the file's size (but never less than 64 MiB).
    max_messages : int or None
        Messages in the bag; ``None``: :data:`DEFAULT_MAX_MESSAGES` or the file's size in
        bytes, whichever is more.
    max_seconds : float
        Wall time of reading the bag and decoding its messages [s].
    record_limit : int
        Bytes of one record or one decompressed chunk.
    """

    max_bytes: int | None = None
    max_messages: int | None = None
    max_seconds: float = DEFAULT_MAX_SECONDS
    record_limit: int = DEFAULT_LIMIT

    def meter(self, path: Path, size: int) -> Meter:
        """A meter of this budget for the file ``path`` of ``size`` bytes, started now."""
        messages = (self.max_messages if self.max_messages is not None
                    else max(DEFAULT_MAX_MESSAGES, size))
        cap = max(_MIN_BYTES, MAX_EXPANSION * size)
        return Meter(self, path, cap if self.max_bytes is None else min(self.max_bytes, cap),
                     messages)


class Meter:
    """What is left of a :class:`Budget` while one bag is read and decoded."""

    def __init__(self, budget: Budget, path: Path, max_bytes: int, max_messages: int) -> None:
        self.budget = budget
        self.path = path
        self.max_bytes = max_bytes
        self.max_messages = max_messages
        self.bytes = 0
        self.messages = 0
        self.deadline = time.monotonic() + budget.max_seconds

    def take_chunk(self, size: int) -> None:
        """Account for a chunk that declares ``size`` bytes uncompressed (before it is
        inflated)."""
        self.bytes += size
        if self.bytes > self.max_bytes:
            raise BudgetError(f"'{self.path}': its chunks declare more than {self.max_bytes} "
                              f"bytes uncompressed (the budget: {MAX_EXPANSION}x the "
                              "file's size, or --max-bytes; refused: a decompression "
                              "bomb?)")

    def take_message(self) -> None:
        """Account for one message."""
        self.messages += 1
        if self.messages > self.max_messages:
            raise BudgetError(f"'{self.path}': more than {self.max_messages} messages "
                              "(the budget: --max-messages, by default 1000000 or one per "
                              "byte of the file; refused)")
        if not self.messages % _TIME_EVERY:
            self.check_time()

    def check_time(self) -> None:
        """Raise :class:`BudgetError` once the budget's time is spent."""
        if time.monotonic() > self.deadline:
            raise BudgetError(f"'{self.path}': not read and decoded within "
                              f"{self.budget.max_seconds:g} s (the budget, --max-seconds; "
                              "refused)")


def add_budget_arguments(ap: argparse.ArgumentParser) -> None:
    """The budget's options of a bag tool's command line (``bag_review``, ``bag_repair``)."""
    ap.add_argument("--max-messages", type=int, default=None, metavar="N",
                    help=f"refuse a bag of more messages (default {DEFAULT_MAX_MESSAGES} or "
                    "one per byte of the file, whichever is more)")
    ap.add_argument("--max-bytes", type=int, default=None, metavar="B",
                    help=f"refuse a bag whose chunks inflate to more bytes (in any case at "
                    f"most {MAX_EXPANSION}x the file's size, at least 64 MiB)")
    ap.add_argument("--max-seconds", type=float, default=DEFAULT_MAX_SECONDS, metavar="S",
                    help=f"refuse a bag not read and decoded within S s (default "
                    f"{DEFAULT_MAX_SECONDS:g})")


def budget_of(args: argparse.Namespace) -> Budget:
    """The :class:`Budget` of parsed :func:`add_budget_arguments` options.

    Raises
    ------
    BagError
        A budget that is not positive.
    """
    budget = Budget(max_bytes=args.max_bytes, max_messages=args.max_messages,
                    max_seconds=args.max_seconds)
    messages = budget.max_messages
    if any(n is not None and n <= 0 for n in (budget.max_bytes, messages)) \
            or not budget.max_seconds > 0:
        raise BagError(f"budget --max-bytes {budget.max_bytes}, --max-messages "
                       f"{messages}, --max-seconds {budget.max_seconds:g}: "
                       "expected positive numbers")
    return budget


@dataclass
class BagContents:
    """Everything read from a bag.

    Attributes
    ----------
    messages : dict of topic to list of (log_time ns, publish_time ns, cdr bytes)
    types : dict of topic to ``pkg/msg/Type``
    schemas : dict of topic to (type name, schema encoding, schema bytes)
        The message definitions the bag stores, which :func:`decode` decodes from.
    metadata : list of (name, mapping)
    complete : bool
        The file ended with its footer (closed cleanly).
    problem : str
        Why reading stopped early ("" if complete).
    statistics : Statistics or None
    meter : Meter or None
        The budget's meter: decoding the messages goes on spending its time.
    decoded : dict of topic to list of (log_time ns, message)
        What :func:`decode` made of a topic, kept: a review asks for a topic several
        times (figures, tables, the fit), and decoding is most of its cost.
    """

    messages: dict[str, list[tuple[int, int, bytes]]] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    schemas: dict[str, tuple[str, str, bytes]] = field(default_factory=dict, repr=False)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    complete: bool = False
    problem: str = ""
    statistics: Statistics | None = None
    profile: str = ""
    skipped: dict[str, int] = field(default_factory=dict)
    meter: Meter | None = field(default=None, compare=False, repr=False)
    decoded: dict[str, list[tuple[int, Any]]] = field(default_factory=dict, compare=False,
                                                      repr=False)

    @property
    def undecodable(self) -> int:
        """Messages that :func:`decode` skipped (truncated or damaged bytes)."""
        return sum(self.skipped.values())

    def count(self, topic: str) -> int:
        """Number of messages on ``topic``."""
        return len(self.messages.get(topic, ()))


def _damaged(what: str) -> McapError:
    return McapError(what)


def _inflate(chunk: Chunk) -> bytes:
    """A chunk's records, decompressed to at most the size it declares (a chunk that
    inflates to more or less is damaged, whatever its compressed frame says)."""
    size = chunk.uncompressed_size
    if chunk.compression == "":
        data = bytes(chunk.data)
    elif chunk.compression == "zstd":
        # At most one byte more than declared is inflated, whatever the frame says.
        reader = zstandard.ZstdDecompressor().stream_reader(chunk.data, read_across_frames=True)
        data = reader.read(size + 1)
        while len(data) <= size:
            piece = reader.read(size + 1 - len(data))
            if not piece:
                break
            data += piece
    elif chunk.compression == "lz4":
        # rosbag2's other MCAP compression; as for zstd, never more than declared + 1.
        import lz4.frame

        try:
            data = lz4.frame.LZ4FrameDecompressor().decompress(bytes(chunk.data),
                                                               max_length=size + 1)
        except RuntimeError as err:       # lz4 reports a corrupt frame so
            raise _damaged(f"a chunk's lz4 frame does not decode ({err})") from err
    else:
        raise BagError(f"chunk compression {brief(chunk.compression)} is not supported "
                       "(zstd, lz4 or none; the recorder writes zstd)")
    if len(data) != size:
        raise _damaged(f"a chunk declares {size} bytes uncompressed and inflates to "
                       f"{'more' if len(data) > size else len(data)}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise _damaged(f"crc validation failed in Chunk, expected: {chunk.uncompressed_crc}, "
                       f"calculated: {zlib.crc32(data)}")
    return data


def chunk_records(chunk: Chunk, limit: int) -> Iterator[Any]:
    """The records of a chunk, one at a time (a chunk of millions of messages is never a
    list of them).

    Raises
    ------
    BagError
        The chunk declares more than ``limit`` bytes or an unknown compression (before
        anything is inflated).
    """
    if chunk.uncompressed_size > limit:
        raise BagError(f"a chunk declares {chunk.uncompressed_size} bytes (limit {limit})")
    data = _inflate(chunk)
    stream = ReadDataStream(io.BytesIO(data))
    n = len(data)
    while stream.count < n:
        opcode = stream.read1()
        length = stream.read8()
        if length > n - stream.count:
            raise _damaged(f"a record in a chunk declares {length} bytes, "
                           f"{n - stream.count} are left")
        if opcode == Opcode.CHANNEL:
            yield Channel.read(stream)
        elif opcode == Opcode.MESSAGE:
            yield Message.read(stream, length)
        elif opcode == Opcode.SCHEMA:
            yield Schema.read(stream)
        else:
            stream.read(length)


class RecordStream:
    """The records of one MCAP file front to back within a budget, chunks broken up.

    Iterate once. Afterwards: ``complete`` (the footer was read), ``problem`` (why
    reading stopped early, "" if at a record boundary) and ``lost`` (whether reading
    stopped inside a record or on a damaged one: something in the file is not in
    what was yielded). The budget's :class:`BudgetError` passes through.
    """

    def __init__(self, f: Any, path: Path, meter: Meter) -> None:
        self.f = f
        self.path = path
        self.size = path.stat().st_size
        self.meter = meter
        self.complete = False
        self.problem = ""
        self.lost = False

    def __iter__(self) -> Iterator[Any]:
        limit = self.meter.budget.record_limit
        reader = StreamReader(self.f, emit_chunks=True, record_size_limit=limit)
        boundary, in_chunk = 0, False
        try:
            for record in reader.records:
                self.meter.check_time()
                if isinstance(record, Chunk):
                    self.meter.take_chunk(record.uncompressed_size)
                    in_chunk = True
                    for rec in chunk_records(record, limit):
                        if isinstance(rec, Message):
                            self.meter.take_message()
                        yield rec
                    in_chunk = False
                else:
                    if isinstance(record, Message):
                        self.meter.take_message()
                    yield record
                if isinstance(record, Footer):
                    self.complete = True
                boundary = self.f.tell()
        except BudgetError:
            raise
        except _DAMAGE as err:
            self.stopped(err, at_boundary=not in_chunk and boundary >= self.size,
                         in_chunk=in_chunk)

    def stopped(self, err: BaseException, at_boundary: bool = False,
                in_chunk: bool = False) -> None:
        """Reading ended on ``err``: at a record boundary at the end of the file (nothing
        lost), or inside a record or on a damaged one (``lost``)."""
        if at_boundary:
            return
        self.lost = True
        if in_chunk:
            self.problem = f"damaged chunk ({_describe(err)})"
        elif self.f.tell() >= self.size:
            self.problem = "the file ends in the middle of a record (truncated)"
        else:
            self.problem = f"damaged record ({_describe(err)})"


def open_bag(path: str | Path) -> tuple[Path, Any]:
    """The MCAP file of a bag (its folder or the file) and that file, open for reading,
    its magic checked.

    Raises
    ------
    BagError
        Not a bag's layout, cannot be opened, or not an MCAP file.
    """
    try:
        path = layout.data_file(path)
    except layout.BagLayoutError as err:
        raise BagError(str(err)) from err
    try:
        f = open(path, "rb")  # noqa: SIM115 (the caller closes it)
    except OSError as err:
        raise BagError(f"cannot open '{path}' ({err.strerror})") from err
    try:
        magic = f.read(8)
        f.seek(0)
    except OSError as err:
        f.close()
        raise BagError(f"cannot read '{path}' ({err.strerror})") from err
    if magic != MAGIC:
        f.close()
        raise BagError(f"'{path}' is not an MCAP file (wrong magic)")
    return path, f


def read_bag(path: str | Path, limit: int = DEFAULT_LIMIT,
             budget: Budget | None = None) -> BagContents:
    """Read a bag (its folder, or its ``.mcap`` file) front to back, within ``budget``.

    Raises
    ------
    BagError
        Not an MCAP file, not a ``ros2`` profile, unreadable, or damaged
        before any message. Damage after the first message ends the reading
        with ``complete = False`` and ``problem`` set instead.
    BudgetError
        Reading would cost more than the budget (default :class:`Budget`).
    """
    budget = budget or Budget(record_limit=limit)
    path, f = open_bag(path)
    out = BagContents()
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    with f:
        out.meter = budget.meter(path, path.stat().st_size)
        stream = RecordStream(f, path, out.meter)
        try:
            for rec in stream:
                _take(rec, out, channels, schemas)
        except BudgetError:
            raise
        except BagError as err:         # a record that contradicts an earlier one
            stream.stopped(err)
        out.complete, out.problem = stream.complete, stream.problem
    if not out.profile:
        raise BagError(f"'{path}' has no readable MCAP header ({out.problem or 'empty'})")
    if out.profile != "ros2":
        raise BagError(f"'{path}' is an MCAP file of profile '{clip(out.profile)}', not a "
                       "ROS 2 bag")
    if out.problem and not any(out.messages.values()):
        # Damage before the first message: nothing to review (documented exit 2).
        raise BagError(f"'{path}': damaged before its first message ({out.problem})")
    if not out.complete and not out.problem:
        out.problem = "the file ends before its footer (not closed: killed or still open)"
    return out


def _describe(err: BaseException) -> str:
    text = str(err) or type(err).__name__
    return text.splitlines()[0][:200]


def _take(rec: Any, out: BagContents, channels: dict[int, Channel],
          schemas: dict[int, Schema]) -> None:
    if isinstance(rec, Header):
        out.profile = rec.profile
    elif isinstance(rec, Schema):
        schemas[rec.id] = rec
    elif isinstance(rec, Channel):
        channels[rec.id] = rec
        schema = schemas.get(rec.schema_id)
        out.types[rec.topic] = schema.name if schema is not None else ""
        if schema is not None:
            out.schemas[rec.topic] = (schema.name, schema.encoding, schema.data)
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


def checked_type(bag: BagContents, topic: str) -> str:
    """The type of ``topic`` in the bag, checked before any field of it is read: it has
    a schema, and a topic of the contract has the contract's type.

    Raises
    ------
    BagError
        No schema; :class:`ContractTypeError`: a contract topic of another type
        (``/trms/encoders`` as ``std_msgs/msg/String``: its fields are not what its
        readers expect).
    """
    ros_type = bag.types.get(topic, "")
    if not ros_type:
        raise BagError(f"topic '{clip(topic)}' has no schema: its messages cannot be "
                       "decoded")
    want = contract.topic_type(topic)
    if want is not None and ros_type != want:
        raise ContractTypeError(f"topic '{clip(topic)}' is of type {clip(ros_type)}: the "
                                f"contract (docs/contract.md) says {want}")
    return ros_type


def decode(bag: BagContents, topic: str) -> list[tuple[int, Any]]:
    """``(log_time, message)`` of every message on ``topic``, decoded from the definition
    the bag stores (:mod:`rotor_bag.cdr`; no ROS needed).

    A message whose bytes do not decode (truncated, damaged) is skipped and
    counted in ``bag.skipped[topic]``: one bad message must not hide a run. A topic is
    decoded once per bag (``bag.decoded``); each call returns a new list of the same
    messages, which callers must not change.

    Raises
    ------
    BagError
        The topic has no schema, or one that does not parse; a contract topic of another
        type than the contract's, or whose stored definition is not ROS 2's (its fields
        are not what the readers of the topic expect).
    BudgetError
        The bag's time budget ran out while decoding.
    """
    ros_type = checked_type(bag, topic)
    if topic in bag.decoded:
        return list(bag.decoded[topic])
    name, encoding, data = bag.schemas[topic]
    try:
        one = cdr.decoder(name, encoding, data, known=contract.topic_type(topic) is not None)
    except cdr.SchemaError as err:
        raise BagError(f"topic '{clip(topic)}' ({clip(ros_type)}): {err}") from err
    out = []
    skipped = 0
    for k, (log_time, _, raw) in enumerate(bag.messages.get(topic, ())):
        if bag.meter is not None and not k % _TIME_EVERY:
            bag.meter.check_time()
        try:
            out.append((log_time, one(raw)))
        except Exception:  # the generated decoder raises anything on bad bytes
            skipped += 1
    if skipped:
        bag.skipped[topic] = skipped
    bag.decoded[topic] = out
    return list(out)
