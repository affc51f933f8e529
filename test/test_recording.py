"""mcap_recorder over real DDS, read back by three independent readers; rig --bag."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli, run_module
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_bag.reader import decode, read_bag
from rotor_bag.review import main as review_main

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)


def _recorder(procs, path: Path, *extra: str):
    return procs.node("rotor_bag.recorder_node", "-p", f"path:={path}", *extra)


def _recorder_subscribed(node, topic: str) -> bool:
    return any(i.node_name == "mcap_recorder"
               for i in node.get_subscriptions_info_by_topic(topic))


def _joint(k: int) -> JointState:
    msg = JointState(name=["a", "b"], position=[0.001 * k, -1.5 * k], velocity=[float(k)])
    msg.header.stamp.sec, msg.header.stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
    return msg


def _three_readers(path: Path) -> dict[str, dict[str, list]]:
    """Messages per topic as decoded by mcap_ros2, rosbags and our reader."""
    out: dict[str, dict[str, list]] = {"mcap_ros2": {}, "rosbags": {}, "ours": {}}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            out["mcap_ros2"].setdefault(channel.topic, []).append(msg)
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_KILTED)) as r:
        for conn, _, raw in r.messages():
            out["rosbags"].setdefault(conn.topic, []).append(r.deserialize(raw, conn.msgtype))
    bag = read_bag(path)
    for topic in bag.messages:
        out["ours"][topic] = [m for _, m in decode(bag, topic)]
    return out


def test_three_readers_agree_with_what_was_published(procs, ros_node, tmp_path) -> None:
    """Reliable, best-effort and late-starting publishers, 3 readers, same messages."""
    path = tmp_path / "run.mcap"
    reliable = ros_node.create_publisher(JointState, "/t/reliable", RELIABLE)
    best_effort = ros_node.create_publisher(Float64MultiArray, "/t/best_effort", BEST_EFFORT)
    rec = _recorder(procs, path, "-p", "regex:=^/t/")
    assert ros_node.spin_until(lambda: _recorder_subscribed(ros_node, "/t/reliable")
                               and _recorder_subscribed(ros_node, "/t/best_effort")
                               and reliable.get_subscription_count() > 0
                               and best_effort.get_subscription_count() > 0, 30)
    late = None
    sent_be: list[list[float]] = []
    for k in range(2000):
        reliable.publish(_joint(k))
        if k % 4 == 0:
            sent_be.append([float(k), 0.5])
            best_effort.publish(Float64MultiArray(data=sent_be[-1]))
        if k == 1000:               # a publisher that appears while the recorder runs
            late = ros_node.create_publisher(JointState, "/t/late", RELIABLE)
            assert ros_node.spin_until(lambda p=late: p.get_subscription_count() > 0, 30)
        if late is not None and k > 1000:
            late.publish(_joint(-k))
        if k % 50 == 0:
            ros_node.spin_until(lambda: False, 0.002)
    ros_node.spin_until(lambda: False, 0.5)
    rec.send_signal(signal.SIGINT)
    assert rec.wait(30) == 0
    got = _three_readers(path)
    for name, topics in got.items():
        assert len(topics["/t/reliable"]) == 2000, name
        assert len(topics["/t/late"]) == 999, name
        # Best effort on loopback: nothing is lost at this rate, but the contract of
        # best effort allows it; every message recorded must be one that was sent.
        assert len(topics["/t/best_effort"]) >= 0.95 * len(sent_be), name
        for k, msg in enumerate(topics["/t/reliable"]):
            ref = _joint(k)
            assert list(msg.name) == ref.name
            assert list(msg.position) == list(ref.position)
            assert list(msg.velocity) == list(ref.velocity)
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == \
                (ref.header.stamp.sec, ref.header.stamp.nanosec)
        sent = {tuple(d) for d in sent_be}
        assert all(tuple(m.data) in sent for m in topics["/t/best_effort"])
    assert [list(m.data) for m in got["ours"]["/t/best_effort"]] == \
        [list(m.data) for m in got["rosbags"]["/t/best_effort"]]
    with path.open("rb") as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    assert summary is not None
    assert summary.statistics.message_count == sum(len(v) for v in got["ours"].values())
    schemas = {s.name: s for s in summary.schemas.values()}
    assert schemas["sensor_msgs/msg/JointState"].encoding == "ros2msg"
    assert b"MSG: std_msgs/Header" in schemas["sensor_msgs/msg/JointState"].data
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr"
        assert "offered_qos_profiles" in ch.metadata
    be = next(c for c in summary.channels.values() if c.topic == "/t/best_effort")
    assert "reliability: best_effort" in be.metadata["offered_qos_profiles"]
    assert "version: 9" in meta["rosbag2"]["serialized_metadata"]
    assert meta["rotor_rig"]["version"]


def test_sigterm_closes_and_a_hard_kill_keeps_the_written_chunks(procs, ros_node,
                                                                tmp_path) -> None:
    pub = ros_node.create_publisher(JointState, "/t/data", RELIABLE)
    paths = {sig: tmp_path / f"{sig.name}.mcap" for sig in (signal.SIGTERM, signal.SIGKILL)}
    recs = {sig: _recorder(procs, p, "-p", "regex:=^/t/", "-p", "chunk_size:=4096", "-p",
                           "flush_period:=0.1") for sig, p in paths.items()}

    def both_subscribed() -> bool:
        return sum(i.node_name == "mcap_recorder"
                   for i in ros_node.get_subscriptions_info_by_topic("/t/data")) == 2 \
            and pub.get_subscription_count() == 2

    assert ros_node.spin_until(both_subscribed, 30)
    for k in range(3000):
        pub.publish(_joint(k))
        if k % 100 == 0:
            ros_node.spin_until(lambda: False, 0.005)
    ros_node.spin_until(lambda: False, 1.0)            # > flush_period: chunks reach the OS
    for sig, rec in recs.items():
        rec.send_signal(sig)
        rec.wait(30)
    assert recs[signal.SIGTERM].returncode == 0
    clean = read_bag(paths[signal.SIGTERM])
    assert clean.complete
    assert clean.count("/t/data") == 3000
    killed = read_bag(paths[signal.SIGKILL])
    assert not killed.complete
    assert 2000 < killed.count("/t/data") <= 3000     # all but the open chunk
    review = run_cli(review_main, str(paths[signal.SIGKILL]), "--json")
    assert review.returncode == 3
    assert json.loads(review.stdout)["topics"]["/t/data"]["count"] == killed.count("/t/data")
    assert "incomplete" in review.stderr
    assert "Traceback" not in review.stderr


def test_recorder_refuses_to_overwrite(procs, tmp_path) -> None:
    path = tmp_path / "exists.mcap"
    path.write_bytes(b"precious")
    rec = _recorder(procs, path)
    assert rec.wait(30) == 2
    assert path.read_bytes() == b"precious"
    with open(rec.log_path, encoding="utf-8") as f:  # type: ignore[attr-defined]
        assert "exists" in f.read()


@pytest.mark.slow
def test_rig_bag_loses_nothing_and_review_reports_the_rigs_figures(recorded_runs,
                                                                   tmp_path) -> None:
    """A lock-step run (about 2.5x real time: 2500 messages/s on five topics), recorded in
    rosbag2's folder layout (the suite's shared TRMS run): rosbags reads the folder, and
    rig, rotor_sim and bag_review give the same figures for the run under the same
    names."""
    run = recorded_runs("trms")
    bag, summary, wall = run.bag, run.summary, run.wall
    # Every process of the graph was stopped and reported (two modules are called "node").
    assert set(summary["exit_codes"]) == {"recorder", "trms_node", "tsmc_node"}
    assert f"recorded the run to {bag}" in run.stderr
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "rig_0.mcap"]
    review = run_cli(review_main, str(bag), "--json",
                             "--plot", str(tmp_path / "run.png"), "--csv",
                             str(tmp_path / "csv"))
    assert review.returncode == 0, review.stderr
    assert f"wrote {tmp_path / 'run.png'}" in review.stderr
    r = json.loads(review.stdout)
    counts = {t: e["count"] for t, e in r["topics"].items()}
    for topic in ("encoders", "tachometers", "motor_voltage", "tsmc_state"):
        assert counts[f"/trms/{topic}"] == 4000, topic      # 8 s at 500 Hz, every one
    for topic in ("/trms/encoders", "/trms/tachometers", "/trms/tsmc_state", "/clock"):
        assert r["topics"][topic]["lost_samples"] == 0, topic
    assert counts["/clock"] == 4000
    assert r["run"] == {"rig": "trms", "scenario": "pitch_disturbance", "seed": 4,
                        "event_time": 2.0, "duration": 8.0, "mode": "lockstep"}
    fig = r["rigs"]["trms"]
    assert fig["plant_counters"]["samples"] == "4000"
    assert fig["duration"] == pytest.approx(7.998, abs=1e-9)
    # The span is on the recorder's wall clock (receive times): within rig's own wall time.
    # Lock-step runs faster than real time, so it may be shorter than the run's duration
    # (7.70 s for these 8 s on a fast CI host).
    assert 0.0 < r["recording_span"] < wall
    # rosbags' AnyReader opens the folder (metadata.yaml) and finds what bag_review counted.
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
        seen = {c.topic: c.msgcount for c in reader.connections}
        assert seen == counts
        assert reader.message_count == r["messages"]
    # One run, one set of figures: what rig saw live, what the bag holds, what the
    # closed loop without ROS computes (lock-step is deterministic).
    sim = run_module("rotor_compose.simulation.cli", "trms", "--duration", "8", "--seed", "4",
                     "--json")
    assert sim.returncode == 0, sim.stderr
    offline = json.loads(sim.stdout)
    for key in ("rms_error", "peak_error", "final_error"):
        for k in ("pitch", "yaw"):
            np.testing.assert_allclose(fig[key][k], summary[key][k], rtol=1e-12)
            np.testing.assert_allclose(offline[key][k], summary[key][k], rtol=1e-12)
    for key in ("settling_time", "saturation_fraction", "samples", "duration", "event_time"):
        assert fig[key] == pytest.approx(summary[key], abs=1e-9), key
        assert offline[key] == pytest.approx(summary[key], abs=1e-9), key
    np.testing.assert_allclose(fig["control_effort_rms"], summary["control_effort_rms"],
                               rtol=1e-12)
    # One chatter figure: the bag's review says what rig said live (docs/chatter.md).
    np.testing.assert_allclose(fig["chatter"]["windows"], summary["chatter"]["windows"],
                               atol=1e-9)
    for key in ("mean_abs_dv", "hf_rms"):
        for motor in ("main", "tail"):
            np.testing.assert_allclose(fig["chatter"][key][motor],
                                       summary["chatter"][key][motor], rtol=1e-9)
    assert {"/trms/trms_node", "/trms/tsmc_node"} <= set(r["nodes"])
    assert (tmp_path / "run.png").stat().st_size > 20_000
    enc_csv = (tmp_path / "csv" / "trms__encoders.csv").read_text().splitlines()
    assert enc_csv[0] == "log_time_ns,stamp,pitch,yaw"
    assert len(enc_csv) == 4001


@pytest.mark.parametrize("damage", ["wrong_magic", "text_file", "truncated_header",
                                    "foreign_profile", "huge_length", "empty"])
def test_review_gives_one_clear_line_for_a_bad_file(damage: str, tmp_path) -> None:
    path = tmp_path / f"{damage}.mcap"
    if damage == "wrong_magic":
        path.write_bytes(b"\x89MCAQ0\r\n" + bytes(200))
    elif damage == "text_file":
        path.write_text("just some notes\n")
    elif damage == "truncated_header":
        path.write_bytes(b"\x89MCAP0\r\n\x01\x10")
    elif damage == "foreign_profile":
        from mcap.writer import Writer
        with path.open("wb") as f:
            w = Writer(f)
            w.start(profile="", library="test")
            w.finish()
    elif damage == "huge_length":
        path.write_bytes(b"\x89MCAP0\r\n\x01" + (2**62).to_bytes(8, "little") + bytes(64))
    else:
        path.write_bytes(b"")
    t0 = time.monotonic()
    res = run_cli(review_main, str(path))
    assert time.monotonic() - t0 < 30
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("bag_review: ")
    assert "Traceback" not in res.stderr


def test_foxglove_bridge_serves_the_live_graph(procs, ros_node) -> None:
    """A Foxglove WebSocket client sees the rig's topics and receives their CDR."""
    import json as _json
    import socket
    import struct

    import websocket
    from rclpy.serialization import deserialize_message

    with socket.socket() as s:                     # a free port for this test
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    pub = ros_node.create_publisher(JointState, "/trms/encoders", RELIABLE)
    procs.node("rotor_bag.foxglove_node", "-p", f"port:={port}")
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 30)
    ws = None
    deadline = time.monotonic() + 20
    while ws is None and time.monotonic() < deadline:
        try:
            ws = websocket.create_connection(f"ws://127.0.0.1:{port}",
                                             subprotocols=["foxglove.sdk.v1"], timeout=5)
        except OSError:
            ros_node.spin_until(lambda: False, 0.2)
    assert ws is not None
    try:
        channels: dict[str, dict] = {}
        while "/trms/encoders" not in channels:
            frame = ws.recv()
            if isinstance(frame, str):
                op = _json.loads(frame)
                channels.update({c["topic"]: c for c in op.get("channels", [])})
        ch = channels["/trms/encoders"]
        assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == \
            ("cdr", "ros2msg", "sensor_msgs/msg/JointState")
        ws.send(_json.dumps({"op": "subscribe",
                             "subscriptions": [{"id": 7, "channelId": ch["id"]}]}))
        got = None
        for k in range(500):
            pub.publish(_joint(k))
            ros_node.spin_until(lambda: False, 0.01)
            ws.settimeout(0.05)
            try:
                frame = ws.recv()
            except websocket.WebSocketTimeoutException:
                continue
            if isinstance(frame, bytes) and frame[0] == 1:
                assert struct.unpack("<I", frame[1:5])[0] == 7
                got = deserialize_message(frame[13:], JointState)
                break
        assert got is not None
        assert list(got.name) == ["a", "b"]
    finally:
        ws.close()


def test_foxglove_layout_is_the_generated_one_and_names_contract_topics() -> None:
    from rotor_bag.foxglove_layout import layout_json

    text = (ROOT / "config" / "foxglove_layout.json").read_text()
    assert text == layout_json(), "regenerate: python -m rotor_bag.foxglove_layout"
    for topic in ("/trms/encoders", "/trms/tsmc_state", "/heli3dof/mfc_state",
                  "/heli3dof/rls_estimates"):
        assert f'"{topic}.' in text


@pytest.mark.slow
def test_review_of_a_helicopter_run_with_the_identifier(recorded_runs, tmp_path) -> None:
    """The shared helicopter run (lock-step, paper_comparison, the identifier in the
    integral form with disturbances): bag_review gives rig's figures."""
    run = recorded_runs("heli3dof")
    bag, summary = run.bag, run.summary
    review = run_cli(review_main, str(bag), "--json",
                             "--plot", str(tmp_path / "heli.png"))
    assert review.returncode == 0, review.stderr
    fig = json.loads(review.stdout)["rigs"]["heli3dof"]
    assert fig["samples"] == 4000
    for key in ("rms_error", "peak_error", "final_error"):
        for k in ("elevation", "travel"):
            np.testing.assert_allclose(fig[key][k], summary[key][k], rtol=1e-12)
    for key in ("saturation_fraction", "guarded_fraction", "duration"):
        assert fig[key] == pytest.approx(summary[key], abs=1e-12), key
    # The identifier's last estimate; rig reports the model in use at the last sample,
    # which is the estimate of at most one update (10 ms) before.
    np.testing.assert_allclose(fig["final_estimates"]["p11"], summary["final_p"]["p11"],
                               rtol=0.01)
    steps = [s for s in fig["reference_steps"] if s["output"] == "travel"]
    assert [s["time"] for s in steps] == pytest.approx([7.5])   # u_M2 switches at 7.5 s (23)
    assert (tmp_path / "heli.png").stat().st_size > 20_000
