"""Hostile bags, generated here: alias bombs in stored parameters, many-message
decompression bombs inside the expansion budget, contract topics of another type, and
``bag_repair`` given what it must not trust (a corrupt last chunk, a wrong input
with ``--overwrite``, a bag folder). Every tool answers within its budget with one
line and a documented exit code (2 refused, 3 incomplete), never a traceback, and
never touches an output before its input is read whole."""

from __future__ import annotations

import io
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest
import yaml
import zstandard
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.opcode import Opcode
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from test_lying_bags import write_run

from rotor_bag.msgdefs import full_definition
from rotor_bag.reader import read_bag
from rotor_bag.writer import BagWriter, QosDescription
from rotor_control.tsmc.node import STATE_NAMES

# Most cases run the tools as commands, for their exit codes and their peak RSS.
pytestmark = pytest.mark.process

PEAK = ("import resource, runpy, sys\n"
        "sys.argv = sys.argv[1:]\n"
        "try:\n    runpy.run_module(sys.argv[0], run_name='__main__')\n"
        "finally:\n"
        "    sys.stderr.write(f'\\nrss {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}')\n")


def tool(module: str, *args: str, timeout: float = 120) -> tuple[int, str, str, int]:
    """``python -m MODULE ARGS``: exit code, stdout, stderr (without the RSS line) and peak
    RSS [KiB]."""
    res = subprocess.run([sys.executable, "-c", PEAK, module, *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=timeout, check=False)
    err, _, rss = res.stderr.rpartition("\nrss ")
    return res.returncode, res.stdout, err.strip(), int(rss)


def one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, lines[:5]
    assert "Traceback" not in err
    return lines[0]


# ------------------------------------------------------------------- alias bombs
def alias_bomb(levels: int, width: int, key: str = "pitch_offset") -> str:
    """YAML whose last key expands through ``levels`` of ``width`` aliases to
    ``width ** levels`` strings (a "billion laughs" of that size)."""
    lines = ['l0: &l0 "lol"']
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]")
    lines.append(f"{key}: *l{levels}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("key", ["pitch_offset", "nothing_reads_this"])
def test_an_alias_bomb_in_stored_parameters_is_refused_in_one_line(key, tmp_path) -> None:
    """Before: the value was formatted into an error message after expansion (a 386 KB
    file ran past 60 s and 1.7 GB). 10**7 strings here: the old review printed them."""
    text = alias_bomb(7, 10, key)
    assert len(text) < 1000
    path = write_run(tmp_path / "bomb.mcap", params={"node": "/trms/tsmc_node",
                                                     "parameters": text})
    code, _, err, rss_kib = tool("rotor_bag.review", str(path))
    assert code == 2, err[:500]
    line = one_line(err)
    assert "alias bomb" in line
    assert len(line) < 400
    _, _, _, baseline = tool("rotor_bag.review", str(write_run(tmp_path / "ok.mcap")))
    assert rss_kib < baseline + 64 * 1024


def test_an_alias_bomb_in_a_bag_folders_metadata_is_refused(tmp_path) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "metadata.yaml").write_text(
        alias_bomb(7, 10, "x") + "rosbag2_bagfile_information: {storage_identifier: mcap, "
        "relative_file_paths: *l7}\n")
    for module in ("rotor_bag.review", "rotor_bag.repair"):
        args = [str(folder)] + ([str(tmp_path / "out.mcap")] if "repair" in module else [])
        code, _, err, _ = tool(module, *args)
        assert code == 2, err[:500]
        assert len(one_line(err)) < 400


_json = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
                     | st.text(max_size=20),
                     lambda inner: st.lists(inner, max_size=5)
                     | st.dictionaries(st.text(max_size=8), inner, max_size=5),
                     max_leaves=40)


@settings(max_examples=200, deadline=None)
@given(value=_json)
def test_yaml_without_aliases_loads_as_pyyaml_loads_it(value) -> None:
    from rotor_base.bounded import load_yaml

    text = yaml.safe_dump(value)
    assert load_yaml(text) == yaml.safe_load(text)


@settings(max_examples=200, deadline=None)
@given(levels=st.integers(1, 9), width=st.integers(1, 12))
def test_aliases_load_within_the_bound_and_are_refused_beyond(levels, width) -> None:
    from rotor_base.bounded import MAX_EXPANDED, YamlExpansionError, brief, load_yaml

    strings = width ** levels
    try:
        value = load_yaml(alias_bomb(levels, width))
    except YamlExpansionError:
        assert strings * 4 > MAX_EXPANDED // 4          # refused only when truly large
        return
    assert strings * 4 <= MAX_EXPANDED                   # loaded only when bounded
    assert len(brief(value)) < 400


def test_a_recursive_anchor_is_refused() -> None:
    from rotor_base.bounded import YamlExpansionError, load_yaml

    with pytest.raises(YamlExpansionError, match="refers to itself"):
        load_yaml("a: &a [1, *a]\n")


# ----------------------------------------------------------- many-message bombs
def _zstd_chunk(records: bytes) -> bytes:
    data = zstandard.ZstdCompressor(level=3).compress(records)
    body = (struct.pack("<QQQI", 0, 0, len(records), zlib.crc32(records))
            + struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", len(data)) + data)
    return struct.pack("<BQ", Opcode.CHUNK, len(body)) + body


def empty_messages_bomb(path: Path, chunks: int, per_chunk: int, pad: int = 0) -> Path:
    """A small file of ``chunks`` zstd chunks of ``per_chunk`` empty messages each, and
    ``pad`` bytes of noise in an attachment (the issue's: 2 chunks of 100 MB, 6.7 million
    messages, in 1 MB: inside the expansion budget, which bounds bytes, not messages)."""
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE, use_chunking=False)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        cid = w.register_channel("/bomb", "cdr", sid)
        message = struct.pack("<BQHIQQ", Opcode.MESSAGE, 22, cid, 0, 0, 0)
        record = _zstd_chunk(message * per_chunk)
        # (An attachment also writes out the schema and channel the writer buffers.)
        w.add_attachment(0, 0, "noise", "application/octet-stream", os.urandom(pad))
        for _ in range(chunks):
            f.write(record)
        w.finish()
    return path


def test_the_budget_bounds_messages_not_only_bytes(tmp_path) -> None:
    from rotor_bag.reader import Budget, BudgetError

    path = empty_messages_bomb(tmp_path / "many.mcap", 2, 150_000)
    assert path.stat().st_size < 100_000
    with pytest.raises(BudgetError, match="more than 100000 messages"):
        read_bag(path, budget=Budget(max_messages=100_000))
    assert read_bag(path, budget=Budget(max_messages=300_000)).count("/bomb") == 300_000
    code, _, err, rss_kib = tool("rotor_bag.review", str(path), "--max-messages", "100000")
    assert code == 2
    assert "more than 100000 messages" in one_line(err)
    _, _, _, baseline = tool("rotor_bag.review", str(write_run(tmp_path / "ok.mcap")))
    assert rss_kib < baseline + 64 * 1024


def test_the_default_budget_scales_with_the_file() -> None:
    """An honest bag of any length passes the default: messages are 1 000 000 or one per
    byte of the file, decompressed bytes 200x the file (a recorded message costs about 53
    bytes of file); a set budget is what it says."""
    from rotor_bag.reader import Budget

    small, hour = Budget().meter(Path("a.mcap"), 10), Budget().meter(Path("b.mcap"), 480e6)
    assert (small.max_messages, small.max_bytes) == (1_000_000, 64 * 2**20)
    assert (hour.max_messages, hour.max_bytes) == (480e6, 200 * 480e6)
    set_ = Budget(max_messages=10, max_bytes=2**20).meter(Path("c.mcap"), 480e6)
    assert (set_.max_messages, set_.max_bytes) == (10, 2**20)


def test_lz4_chunks_are_read_within_their_declared_size(tmp_path) -> None:
    """rosbag2's other MCAP compression reads as zstd does; a chunk that inflates to more
    than it declares is damaged, never inflated further."""
    import lz4.frame
    from mcap.exceptions import McapError

    from rotor_bag.reader import _inflate

    path = write_run(tmp_path / "zstd.mcap")
    lz4_path = tmp_path / "lz4.mcap"
    reference = read_bag(path)
    with open(lz4_path, "wb") as f:
        w = Writer(f, chunk_size=4096, compression=CompressionType.LZ4)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg",
                                full_definition("sensor_msgs/msg/JointState").encode())
        ids = {t: w.register_channel(t, "cdr", sid) for t in reference.messages}
        for topic, msgs in reference.messages.items():
            for log, pub, data in msgs:
                w.add_message(ids[topic], log_time=log, publish_time=pub, data=data)
        w.finish()
    assert read_bag(lz4_path).messages == reference.messages
    big = lz4.frame.compress(bytes(10_000))
    with pytest.raises(McapError, match="declares 100 bytes uncompressed and inflates to more"):
        _inflate(Chunk(message_start_time=0, message_end_time=0, uncompressed_size=100,
                       uncompressed_crc=0, compression="lz4", data=big))


def test_the_budget_bounds_time_and_bytes(tmp_path) -> None:
    path = empty_messages_bomb(tmp_path / "many.mcap", 2, 100_000)
    code, _, err, _ = tool("rotor_bag.review", str(path), "--max-seconds", "1e-9")
    assert code == 2
    assert "not read and decoded within 1e-09 s" in one_line(err)
    code, _, err, _ = tool("rotor_bag.review", str(path), "--max-bytes", "1000000")
    assert code == 2
    assert "decompression bomb" in one_line(err)


def test_bag_repair_applies_the_same_budget_and_leaves_no_output(tmp_path) -> None:
    """Before: no budget at all (298 s and 109 MB written from the issue's file)."""
    path = empty_messages_bomb(tmp_path / "many.mcap", 3, 100_000)
    out = tmp_path / "out.mcap"
    code, _, err, _ = tool("rotor_bag.repair", str(path), str(out), "--max-messages",
                           "150000")
    assert code == 2
    assert "more than 150000 messages" in one_line(err)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [path]            # no partial file left either


# ------------------------------------------------------- contract topic types
def _typed_bag(path: Path, topic: str, ros_type: str, msg) -> Path:
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="test")
        js = w.register_schema("sensor_msgs/msg/JointState", "ros2msg",
                               full_definition("sensor_msgs/msg/JointState").encode())
        sid = w.register_schema(ros_type, "ros2msg", full_definition(ros_type).encode())
        # The rig's other topics as the contract has them, so that the review reaches
        # the lying one.
        good = {"/trms/encoders": ("pitch", "yaw"), "/trms/tsmc_state": STATE_NAMES}
        chans = {t: w.register_channel(t, "cdr", js) for t in good
                 if t != topic and topic.startswith("/trms/")}
        chans[topic] = w.register_channel(topic, "cdr", sid)
        for k in range(50):
            t = 1_000_000_000 + 2_000_000 * k
            for name, ch in chans.items():
                if name == topic:
                    data = serialize_message(msg)
                else:
                    m = JointState(name=list(good[name]), position=[0.0] * len(good[name]))
                    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
                    data = serialize_message(m)
                w.add_message(ch, log_time=t, publish_time=t, data=data)
        w.finish()
    return path


@pytest.mark.parametrize(("topic", "ros_type", "msg"), [
    ("/trms/encoders", "std_msgs/msg/String", String(data="pitch")),
    ("/trms/tsmc_state", "std_msgs/msg/Float64MultiArray", Float64MultiArray(data=[1.0])),
    ("/trms/diagnostics", "sensor_msgs/msg/JointState", JointState(name=["a"])),
    ("/heli3dof/encoders", "std_msgs/msg/String", String(data="x")),
])
def test_a_contract_topic_of_another_type_is_one_line(topic, ros_type, msg,
                                                      tmp_path) -> None:
    """Before: ``'String' object has no attribute 'name'`` (a traceback): the fields
    were read before the type was checked."""
    path = _typed_bag(tmp_path / "typed.mcap", topic, ros_type, msg)
    code, _, err, _ = tool("rotor_bag.review", str(path))
    assert code == 2, err[-2000:]
    line = one_line(err)
    assert topic in line
    assert ros_type in line


# ----------------------------------------------------------------- bag_repair
def _killed(path: Path, n: int = 600) -> Path:
    """A recording that was never closed (a hard kill): chunks, no summary, no footer."""
    w = BagWriter(path, chunk_size=2048)
    w.add_topic("/t/data", "sensor_msgs/msg/JointState", [QosDescription()])
    for k in range(n):
        m = JointState(name=["a", "b"], position=[0.001 * k, float(k)])
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 2_000_000, 1_000_000_000)
        w.write("/t/data", serialize_message(m), k, k)
    w.flush()
    return path


def _chunk_spans(raw: bytes) -> list[tuple[int, int]]:
    """(start, end) offsets of the chunk records of an MCAP file."""
    f = io.BytesIO(raw)
    spans, before = [], 8
    try:
        for rec in StreamReader(f, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                spans.append((before, f.tell()))
            before = f.tell()
    except Exception:
        pass
    return spans


def test_bag_repair_says_incomplete_when_the_last_chunk_is_corrupt(tmp_path) -> None:
    """Before: exit 0, "complete", for a copy that lacked the corrupt chunk's messages:
    a chunk failing its check at the very end of the file was taken for a truncation."""
    killed = _killed(tmp_path / "killed.mcap")
    raw = killed.read_bytes()
    start, end = _chunk_spans(raw)[-1]
    cut = bytearray(raw[:end])                # the file ends with its last chunk
    cut[(start + end) // 2] ^= 0x55
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(cut))
    review = subprocess.run([sys.executable, "-m", "rotor_bag.review", str(bad)], cwd=ROOT,
                            capture_output=True, text=True, timeout=120, check=False)
    assert review.returncode == 3, review.stderr
    out = tmp_path / "out.mcap"
    res = subprocess.run([sys.executable, "-m", "rotor_bag.repair", str(bad), str(out)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 3, res.stdout + res.stderr
    assert "damaged chunk" in res.stderr
    assert "INCOMPLETE" in res.stderr
    assert read_bag(out).count("/t/data") < 600


def test_bag_repair_overwrite_never_touches_the_output_before_the_input_is_read(
        tmp_path) -> None:
    """Before: ``--overwrite`` emptied OUT, then found IN was not a bag (a 406 KB bag
    became 0 bytes)."""
    out = write_run(tmp_path / "precious.mcap")
    before = out.read_bytes()
    for name, content in (("notes.txt", b"just notes\n"), ("empty.mcap", b""),
                          ("header.mcap", b"\x89MCAP0\r\n\x01\x10")):
        wrong = tmp_path / name
        wrong.write_bytes(content)
        res = subprocess.run([sys.executable, "-m", "rotor_bag.repair", str(wrong), str(out),
                              "--overwrite"], cwd=ROOT, capture_output=True, text=True,
                             timeout=120, check=False)
        assert res.returncode == 2, res.stderr
        one_line(res.stderr)
        assert out.read_bytes() == before, name
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["precious.mcap", "notes.txt", "empty.mcap", "header.mcap"])


@pytest.mark.parametrize("closed", [True, False], ids=["closed", "killed"])
def test_bag_repair_reads_a_bag_folder(closed, tmp_path) -> None:
    """Before: "Is a directory" (exit 2) for the recorder's default layout."""
    folder = tmp_path / "run"
    _killed(folder)
    n = read_bag(folder).count("/t/data")       # the chunks written before the "kill"
    assert n > 500
    if closed:
        w = BagWriter(tmp_path / "closed")
        w.add_topic("/t/data", "sensor_msgs/msg/JointState", [QosDescription()])
        for _, _, data in read_bag(folder).messages["/t/data"]:
            w.write("/t/data", data, 1, 1)
        w.close()
        folder = tmp_path / "closed"
    out = tmp_path / "out.mcap"
    res = subprocess.run([sys.executable, "-m", "rotor_bag.repair", str(folder), str(out)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    assert f"{n} messages" in res.stdout
    assert read_bag(out).complete


def _boundaries(raw: bytes) -> set[int]:
    """Offsets at which a record of an MCAP file ends."""
    f = io.BytesIO(raw)
    ends = {8}
    try:
        for _ in StreamReader(f, emit_chunks=True).records:
            ends.add(f.tell())
    except Exception:
        pass
    return ends


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_bag_repair_is_complete_only_when_nothing_was_lost(data, tmp_path_factory) -> None:
    """A killed recording cut anywhere: the copy is "complete" (no problem, exit 0) only
    when the cut fell between two records, else the report says where reading stopped
    (exit 3), or nothing is written (exit 2)."""
    from rotor_bag.reader import BagError
    from rotor_bag.repair import repair

    where = tmp_path_factory.mktemp("cut")
    raw = _killed(where / "killed.mcap", 300).read_bytes()
    # (The file's length varies from run to run: the writer stores the time.)
    pos = 9 + data.draw(st.integers(0, 2**20)) % (len(raw) - 9)
    bad = where / "bad.mcap"
    bad.write_bytes(raw[:pos])
    out = where / "out.mcap"
    try:
        report = repair(bad, out)
    except BagError:
        assert not out.exists()
        return
    copied = read_bag(out).count("/t/data")
    assert copied <= 300
    assert (report.problem == "") == (pos in _boundaries(raw)), (pos, report.problem)
