"""Bags that are valid MCAP but lie: ``bag_review`` and ``bag_replay`` answer with one
line and a documented exit code (2: not a bag we can review, 3: reviewed in part),
never a traceback; memory stays bounded; a type name from a bag never imports a
module."""

from __future__ import annotations

import re
import struct
import subprocess
import sys
import zlib
from collections.abc import Callable
from pathlib import Path

import pytest
import zstandard
from conftest import ROOT, run_cli
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType, Writer
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from rotor_bag.msgdefs import full_definition
from rotor_bag.review import main as review_main
from rotor_control.tsmc.node import STATE_NAMES

ENC, STATE = "/trms/encoders", "/trms/tsmc_state"


def write_run(path: Path, *, enc_names=("pitch", "yaw"), state_names=STATE_NAMES,
              enc_schema: bool = True, schema_text: bytes | None = None,
              state_stamp_offset: int = 0, params: dict[str, str] | None = None,
              truncate: int | None = None, extra: Callable[[Writer], None] | None = None,
              n: int = 300) -> Path:
    """A small TRMS run (encoders and tsmc_state at 500 Hz), with the lies asked for."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg",
                                full_definition("sensor_msgs/msg/JointState").encode())
        if schema_text is not None:     # the encoders' schema lies, tsmc_state's does not
            sid_enc = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", schema_text)
        else:
            sid_enc = sid
        enc = w.register_channel(ENC, "cdr", sid_enc if enc_schema else 0)
        st = w.register_channel(STATE, "cdr", sid)
        w.add_metadata("ros_parameters", params or {
            "node": "/trms/tsmc_node", "parameters": "pitch_offset: 0.1\nyaw_offset: 0.0\n"})
        for k in range(n):
            t = 1_000_000_000 + 2_000_000 * k
            m = JointState(name=list(enc_names), position=[0.01, 0.0][:len(enc_names)])
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
            data = serialize_message(m)
            if truncate is not None and k == truncate:
                data = data[:len(data) // 2]
            w.add_message(enc, log_time=t, publish_time=t, data=data)
            s = JointState(name=list(state_names), position=[0.0] * len(state_names))
            s.header.stamp.sec, s.header.stamp.nanosec = divmod(t + state_stamp_offset,
                                                                1_000_000_000)
            w.add_message(st, log_time=t, publish_time=t, data=serialize_message(s))
        if extra is not None:
            extra(w)
        w.finish()
    return path


def review(path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``bag_review PATH ARGS`` (in this process: the same parsing, checks and messages)."""
    return run_cli(review_main, str(path), *args)


def _no_schema(w: Writer) -> None:
    ch = w.register_channel("/trms/mystery", "cdr", 0)
    w.add_message(ch, log_time=1, publish_time=1, data=b"\x00\x01\x00\x00")


def _zen(w: Writer) -> None:
    sid = w.register_schema("this/msg/Zen", "ros2msg", b"string data\n")
    ch = w.register_channel("/trms/zen", "cdr", sid)
    w.add_message(ch, log_time=1, publish_time=1, data=b"\x00\x01\x00\x00\x01\x00\x00\x00\x00")


LIES = {
    "encoders with other joint names": ({"enc_names": ("elevation", "travel")}, (), 2,
                                        "'pitch'"),
    "tsmc_state without names": ({"state_names": ()}, (), 2, "voltage_main"),
    "no stamp shared by encoders and tsmc_state": ({"state_stamp_offset": 1000}, (), 0,
                                                   "no encoder sample has the stamp"),
    "encoders on a channel with no schema": ({"enc_schema": False}, (), 2, "has no schema"),
    "a channel with no schema, listed": ({"extra": _no_schema}, (), 0, "/trms/mystery"),
    "a channel with no schema, exported": ({"extra": _no_schema}, ("--csv", "CSV"), 2,
                                           "has no schema"),
    # Decoded from its own schema: no module of that name is looked for or imported.
    "a schema naming a module, not a message package": ({"extra": _zen}, ("--csv", "CSV"), 0,
                                                        "wrote 3 CSV files"),
    # The contract's topics are read by field name: their stored definitions must be ROS's.
    "encoders whose schema renames position": (
        {"schema_text": full_definition("sensor_msgs/msg/JointState").replace(
            "float64[] position", "float64[] angles").encode()}, (), 2,
        "definition of sensor_msgs/msg/JointState is not ROS 2's"),
    "encoders whose schema does not parse": (
        {"schema_text": b"float64[ position\n"}, (), 2, "does not parse as ros2msg"),
    "encoders whose schema is 2 MiB long": (
        {"schema_text": b"# padding\n" * 200_000 + b"float64 x\n"}, (), 2,
        "no ROS message definition is that long"),
    "ros_parameters metadata that is not YAML": (
        {"params": {"node": "/trms/tsmc_node", "parameters": "a: [1, 2\n"}}, (), 2,
        "not YAML"),
    "ros_parameters metadata that is a list": (
        {"params": {"node": "/trms/tsmc_node", "parameters": "- 1\n- 2\n"}}, (), 2,
        "expected a mapping"),
    "a string where a number belongs": (
        {"params": {"node": "/trms/tsmc_node", "parameters": "pitch_offset: high\n"}}, (), 2,
        "'pitch_offset'"),
    "one truncated message": ({"truncate": 150}, (), 3, "1 messages do not decode"),
}


@pytest.mark.parametrize("case", list(LIES))
def test_a_lying_bag_gives_one_line_and_a_documented_exit_code(case: str,
                                                               tmp_path: Path) -> None:
    kwargs, args, code, text = LIES[case]
    path = write_run(tmp_path / "lie.mcap", **kwargs)
    out = review(path, *(str(tmp_path / a) if a == "CSV" else a for a in args))
    assert out.returncode == code, out.stderr
    assert "Traceback" not in out.stderr
    assert "Beautiful is better than ugly" not in out.stdout + out.stderr   # `import this`
    assert text in out.stdout + out.stderr
    if code == 2:
        assert len(out.stderr.splitlines()) == 1
    if code == 3:                                  # the rest is reviewed
        assert re.search(r"closed-loop samples:\s+299\b", out.stdout), out.stdout


def test_a_bad_crc_on_the_first_chunk_is_exit_2(tmp_path: Path) -> None:
    raw = bytearray(write_run(tmp_path / "ok.mcap").read_bytes())
    from mcap.opcode import Opcode

    at = raw.index(bytes([Opcode.CHUNK]), 8)
    # Chunk: opcode 1, length 8, start 8, end 8, uncompressed size 8, crc 4.
    crc_at = at + 1 + 8 + 8 + 8 + 8
    raw[crc_at:crc_at + 4] = struct.pack("<I", struct.unpack_from("<I", raw, crc_at)[0] ^ 1)
    path = tmp_path / "crc.mcap"
    path.write_bytes(bytes(raw))
    out = review(path)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "damaged before its first message" in out.stderr
    assert len(out.stderr.splitlines()) == 1


def _bomb(path: Path, chunks: int = 5, size: int = 480 * 2**20) -> Path:
    """A small file of ``chunks`` chunks, each a zstd frame that inflates to ``size``
    bytes (one message record of zeros), each declaring that size."""
    from mcap.opcode import Opcode

    head = struct.pack("<BQHIQQ", Opcode.MESSAGE, size - 9, 1, 0, 0, 0)
    comp = zstandard.ZstdCompressor(level=1).compressobj(size=size)
    crc, data, left = zlib.crc32(head), comp.compress(head), size - len(head)
    block = bytes(2**20)
    while left:
        piece = block[:min(left, len(block))]
        crc = zlib.crc32(piece, crc)
        data += comp.compress(piece)
        left -= len(piece)
    data += comp.flush()
    body = (struct.pack("<QQQI", 0, 0, size, crc) + struct.pack("<I", 4) + b"zstd"
            + struct.pack("<Q", len(data)) + data)
    record = struct.pack("<BQ", Opcode.CHUNK, len(body)) + body
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE, use_chunking=False)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        w.register_channel("/bomb", "cdr", sid)
        for _ in range(chunks):
            f.write(record)
        w.finish()
    return path


@pytest.mark.process          # the peak RSS of a fresh interpreter
def test_a_decompression_bomb_is_refused_with_bounded_memory(tmp_path: Path) -> None:
    path = _bomb(tmp_path / "bomb.mcap")
    assert path.stat().st_size < 200_000
    code = ("import resource, sys\n"
            "from rotor_bag.review import main\n"
            "try:\n    main([sys.argv[1]])\n"
            "finally:\n"
            "    sys.stderr.write(f'rss {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}')\n")

    def peak_kib(bag: Path) -> tuple[subprocess.CompletedProcess[str], int]:
        res = subprocess.run([sys.executable, "-c", code, str(bag)], cwd=ROOT,
                             capture_output=True, text=True, timeout=120, check=False)
        return res, int(res.stderr.rsplit("rss ", 1)[1])

    out, rss_kib = peak_kib(path)
    assert out.returncode == 2, out.stderr
    assert "decompression bomb" in out.stderr
    # Refused before a chunk is inflated: no more memory than reviewing a small valid bag
    # (the interpreter, numpy, matplotlib: the baseline), give or take 64 MiB. The chunks
    # declare 5 x 480 MiB.
    _, baseline_kib = peak_kib(write_run(tmp_path / "valid.mcap"))
    assert rss_kib < baseline_kib + 64 * 1024, (rss_kib, baseline_kib)


# --- property-based: generated lies ----------------------------------------------------
_names = st.lists(st.sampled_from(["pitch", "yaw", "elevation", "", "pitch "]), max_size=3)
_yaml_text = st.one_of(
    st.sampled_from(["pitch_offset: 0.1\n", "pitch_offset: high\n", "- 1\n", "a: [1, 2\n",
                     "disturbance.pitch: 5\n", "disturbance.pitch: [1, x]\n", "", "null\n",
                     "faults.encoder_glitch: abc\n", "!!python/object:os.system 'echo'\n"]),
    st.text(max_size=40))
_schema_name = st.one_of(st.sampled_from(["sensor_msgs/msg/JointState", "this/msg/Zen",
                                          "os/msg/system", "sensor_msgs/msg/Nope", "",
                                          "../../etc/msg/passwd", "sensor_msgs/JointState"]),
                         st.text(max_size=30))


@settings(max_examples=120, deadline=10000,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(enc_names=_names, state_names=st.sampled_from([STATE_NAMES, (), STATE_NAMES[:5]]),
       offset=st.sampled_from([0, 0, 1000, -2_000_000]), params_text=_yaml_text,
       node=st.sampled_from(["/trms/tsmc_node", "/trms/trms_node", ""]),
       truncate=st.one_of(st.none(), st.integers(0, 59)), schema=_schema_name,
       enc_schema=st.booleans(), csv=st.booleans())
# A schema named "\r" split the one-line error in three (an idle suite of session 16):
# names from a bag are now clipped with their control characters escaped.
@example(enc_names=["pitch", "yaw"], state_names=STATE_NAMES, offset=0,
         params_text="pitch_offset: 0.1\n", node="/trms/tsmc_node", truncate=None,
         schema="\r", enc_schema=True, csv=True)
def test_generated_lying_bags_give_one_line_or_a_review(enc_names, state_names, offset,
                                                        params_text, node, truncate, schema,
                                                        enc_schema, csv,
                                                        tmp_path_factory) -> None:
    """A one-line error with exit 2, a partial review with exit 3, or a review (0);
    never a traceback; never an import of a module a bag names; bounded memory."""
    import contextlib
    import io
    import sys as _sys
    import tracemalloc

    from rotor_bag.review import main

    def extra(w: Writer) -> None:
        sid = w.register_schema(schema, "ros2msg", b"string data\n")
        ch = w.register_channel("/trms/lie", "cdr", sid)
        w.add_message(ch, log_time=1, publish_time=1, data=b"\x00\x01\x00\x00\x00")

    path = write_run(tmp_path_factory.mktemp("lie") / "lie.mcap", enc_names=tuple(enc_names),
                     state_names=state_names, state_stamp_offset=offset,
                     params={"node": node, "parameters": params_text}, truncate=truncate,
                     extra=extra, enc_schema=enc_schema, n=60)
    csv_dir = path.parent / "csv"
    modules = set(_sys.modules)
    err, out = io.StringIO(), io.StringIO()
    tracemalloc.start()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            main([str(path), *(["--csv", str(csv_dir)] if csv else [])])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert code in (0, 2, 3), err.getvalue()
    lines = err.getvalue().splitlines()
    if code == 2:
        assert len(lines) == 1, lines
        assert lines[0].startswith("bag_review: ")
    if code == 3:
        assert all(ln.startswith("bag_review: ") for ln in lines)
    new = {m.split(".")[0] for m in set(_sys.modules) - modules}
    assert not new & {"this", "os", "etc", "antigravity"}, new
    assert peak < 64 * 2**20
