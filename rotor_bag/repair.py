"""``bag_repair``: a complete, indexed copy of a bag that was not closed.

    bag_repair BROKEN[.mcap] REPAIRED.mcap [--overwrite] [--max-messages N] ...

A recorder killed hard (SIGKILL, power loss) or stopped by a full disk leaves
an MCAP file without summary and footer: ``bag_review`` reads it (exit 3), but
readers that go by the index (``mcap``'s indexed reader, ``rosbags``) see no
messages. This reads the file front to back with the review's bounded reader,
as far as it is intact, and writes every schema, channel, message and metadata
record into a new file with chunk indexes, summary, statistics and the rosbag2
metadata record, as ``ros2 bag reindex`` does for a rosbag2 directory.
The input is never modified.

The input is a bag folder (rosbag2's layout, the recorder's default) or its
``.mcap`` file. It is read within the review's budget (decompressed bytes,
messages, time: ``rotor_bag.reader.Budget``). The copy is written beside the
output and renamed onto it only when whole, so a wrong input never touches an
existing output, even with ``--overwrite``.

Exit codes: 0 the copy holds everything the input holds (the input ended at a
record boundary or with its footer), 3 something was lost: the input ends
inside a record or a record is damaged, the copy holds what was readable before
it (the reason is printed), 2 nothing could be read, the input is beyond the
budget, or the output exists or cannot be written (the output is unchanged).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from rotor_bag.reader import (
    DEFAULT_LIMIT,
    BagError,
    Budget,
    BudgetError,
    RecordStream,
    add_budget_arguments,
    budget_of,
    open_bag,
)
from rotor_bag.writer import ROSBAG2_VERSION

EXIT_DAMAGED = 3
EXIT_FAILED = 2


@dataclass
class RepairReport:
    """What a repair copied.

    Attributes
    ----------
    messages : int
        Messages written to the copy.
    problem : str
        Why reading stopped before the end of the input ("" if it did not).
    """

    messages: int = 0
    problem: str = ""


class _Copy:
    """Writes the records read from the input into an indexed MCAP file."""

    def __init__(self, out: Any) -> None:
        self.writer = Writer(out, compression=CompressionType.ZSTD)
        self.started = False
        self.schemas: dict[int, int] = {}
        self.names: dict[int, str] = {}
        self.channels: dict[int, int] = {}
        self.topics: dict[int, tuple[str, str, dict[str, str]]] = {}
        self.counts: dict[int, int] = {}
        self.span = [0, 0]
        self.messages = 0
        self.had_rosbag2 = False

    def take(self, rec: Any) -> None:
        if isinstance(rec, Header):
            self.writer.start(profile=rec.profile, library=f"{rec.library} (bag_repair)")
            self.started = True
        elif not self.started:
            raise BagError("the file does not begin with an MCAP header")
        elif isinstance(rec, Schema):
            self.schemas[rec.id] = self.writer.register_schema(rec.name, rec.encoding, rec.data)
            self.names[rec.id] = rec.name
        elif isinstance(rec, Channel):
            self.channels[rec.id] = self.writer.register_channel(
                rec.topic, rec.message_encoding, self.schemas.get(rec.schema_id, 0),
                dict(rec.metadata))
            self.topics[rec.id] = (rec.topic, self.names.get(rec.schema_id, ""),
                                   dict(rec.metadata))
        elif isinstance(rec, Message):
            if rec.channel_id not in self.channels:
                raise BagError(f"a message refers to unknown channel {rec.channel_id}")
            self.writer.add_message(self.channels[rec.channel_id], log_time=rec.log_time,
                                    data=rec.data, publish_time=rec.publish_time,
                                    sequence=rec.sequence)
            self.counts[rec.channel_id] = self.counts.get(rec.channel_id, 0) + 1
            self.span = ([rec.log_time, rec.log_time] if not self.messages else
                         [min(self.span[0], rec.log_time), max(self.span[1], rec.log_time)])
            self.messages += 1
        elif isinstance(rec, Metadata):
            self.had_rosbag2 |= rec.name == "rosbag2"
            self.writer.add_metadata(rec.name, dict(rec.metadata))
        elif isinstance(rec, Attachment):
            self.writer.add_attachment(rec.create_time, rec.log_time, rec.name,
                                       rec.media_type, rec.data)

    def finish(self, name: str) -> None:
        if not self.had_rosbag2:
            # What the recorder writes at its close (rosbag2's metadata.yaml, version 9).
            self.writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
                self._rosbag2(name), sort_keys=False)})
        self.writer.finish()

    def _rosbag2(self, name: str) -> dict[str, Any]:
        start, duration = self.span[0], self.span[1] - self.span[0]
        return {
            "version": ROSBAG2_VERSION, "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.messages,
            "topics_with_message_count": [
                {"topic_metadata": {"name": topic, "type": ros_type,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": meta.get("offered_qos_profiles", ""),
                                    "type_description_hash": meta.get("topic_type_hash", "")},
                 "message_count": self.counts.get(cid, 0)}
                for cid, (topic, ros_type, meta) in self.topics.items()],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [name],
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration},
                       "message_count": self.messages}],
            "custom_data": {}, "ros_distro": "kilted",
        }


def repair(src: str | Path, dst: str | Path, *, overwrite: bool = False,
           limit: int = DEFAULT_LIMIT, budget: Budget | None = None) -> RepairReport:
    """Write a complete, indexed copy of ``src`` (a bag folder or its ``.mcap`` file,
    closed or not) to the file ``dst``, within ``budget`` (the review's).

    The copy is written beside ``dst`` and renamed onto it only once it is whole: a
    wrong input, a bag beyond the budget or a failed write leave ``dst`` as it was.

    Raises
    ------
    BagError
        ``src`` is not an MCAP file, ``dst`` exists (without ``overwrite``) or is the
        input or a folder.
    BudgetError
        ``src`` costs more than the budget.
    OSError
        ``dst`` cannot be written.
    """
    budget = budget or Budget(record_limit=limit)
    dst = Path(dst)
    if dst.is_dir():
        raise BagError(f"'{dst}' is a folder: expected the .mcap file to write")
    if dst.exists() and not overwrite:
        raise BagError(f"'{dst}' exists (pass --overwrite to replace it)")
    src, f = open_bag(src)
    report = RepairReport()
    with f:
        if dst.resolve() == src.resolve():
            raise BagError("the repaired copy must be another file than the input")
        tmp = dst.with_name(f".{dst.name}.{os.getpid()}.partial")
        try:
            with open(tmp, "wb") as out:
                copy = _Copy(out)
                stream = RecordStream(f, src, budget.meter(src, src.stat().st_size))
                try:
                    for rec in stream:
                        copy.take(rec)
                except BudgetError:
                    raise
                except BagError as err:     # a record that contradicts an earlier one
                    stream.stopped(err)
                if not copy.started:
                    raise BagError(f"'{src}' has no readable MCAP header"
                                   f"{f' ({stream.problem})' if stream.problem else ''}")
                copy.finish(dst.name)
            tmp.replace(dst)
        finally:
            tmp.unlink(missing_ok=True)
    report.messages = copy.messages
    report.problem = stream.problem
    return report


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``bag_repair``."""
    ap = argparse.ArgumentParser(prog="bag_repair", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", help="the incomplete bag: its folder or its .mcap file (left "
                    "unchanged)")
    ap.add_argument("output", help="the repaired .mcap file to write")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing output "
                    "(only once the copy is whole)")
    add_budget_arguments(ap)
    args = ap.parse_args(argv)
    try:
        report = repair(args.bag, args.output, overwrite=args.overwrite,
                        budget=budget_of(args))
    except BagError as err:
        sys.stderr.write(f"bag_repair: {err}\n")
        sys.exit(EXIT_FAILED)
    except OSError as err:
        sys.stderr.write(f"bag_repair: {err.filename or args.output}: {err.strerror}\n")
        sys.exit(EXIT_FAILED)
    sys.stdout.write(f"bag_repair: wrote {args.output}: {report.messages} messages, indexed\n")
    if report.problem:
        sys.stderr.write(f"bag_repair: {args.bag}: reading stopped at a {report.problem}; "
                         "the copy holds what came before: INCOMPLETE\n")
        sys.exit(EXIT_DAMAGED)


if __name__ == "__main__":
    main()
