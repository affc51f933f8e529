"""The graph survives bad input and faults (docs/reliability.md has the table)."""

from __future__ import annotations

import math
import re
import signal
import time
from pathlib import Path

import pytest
from conftest import CONFIG, skipped_on_the_grid
from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from rotor_bag.figures import review
from rotor_bag.reader import BagError, read_bag
from rotor_bag.writer import BagWriter, QosDescription
from rotor_base import contract
from rotor_ident.identifier import HeliIdentifier, IdentParams

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _values(msg: DiagnosticArray, suffix: str) -> dict[str, str] | None:
    for status in msg.status:
        if status.name.endswith(suffix):
            return {kv.key: kv.value for kv in status.values} | {"_message": status.message}
    return None


def _stamp(m: JointState) -> int:
    return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec


class Watch:
    """The latest diagnostics of each kind, and every encoder sample."""

    def __init__(self, node, ns: str = "/trms") -> None:
        self.diag: dict[str, dict[str, str]] = {}
        self.enc: list[JointState] = []
        node.create_subscription(DiagnosticArray, f"{ns}/diagnostics", self._on_diag, QOS)
        # As deep as the recorder's readers: this probe must not lose samples of its own
        # while the test is busy (at depth 1000 it lost thousands at load 19).
        node.create_subscription(JointState, f"{ns}/encoders", self.enc.append,
                                 QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for suffix in (": plant", ": controller"):
            v = _values(msg, suffix)
            if v is not None:
                self.diag[suffix] = v

    def plant(self, key: str) -> str | None:
        return self.diag.get(": plant", {}).get(key)


def test_command_bursts_bad_values_and_wrong_types_never_reach_the_state(procs,
                                                                          ros_node) -> None:
    w = Watch(ros_node)
    pub = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
    wrong = ros_node.create_publisher(String, "/trms/motor_voltage_typo", QOS)
    procs.node("rotor_plant.trms.node", params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0 and len(w.enc) > 10,
                               30)
    bad = [[math.nan, 0.0], [0.0, -math.inf], [1.0], [], [1.0, 2.0, 3.0], [1e308, -1e308]]
    n0 = len(w.enc)
    # 4000 commands in bursts of 20 (idle: about 5 kHz, 10x the sample rate; a count, not
    # a time window: beside two suites and two CPU hogs the loop made 2880 in a second).
    for k in range(4000):
        pub.publish(Float64MultiArray(data=bad[k % len(bad)] if k % 2 else [0.5, 0.1]))
        wrong.publish(String(data="1.0, 2.0"))
        if k % 20 == 19:
            ros_node.spin_until(lambda: False, 0.002)
    assert ros_node.spin_until(lambda: int(w.plant("rejected_nonfinite") or 0) > 0
                               and len(w.enc) > n0 + 400, 10)
    # Still on its 2 ms schedule (how many samples a loaded machine skips is counted by
    # the plant, checked in test_trms_dds; this reader may drop some during the burst).
    skipped_on_the_grid([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                         for m in w.enc[n0:]])
    assert all(math.isfinite(a) for m in w.enc for a in m.position)
    assert int(w.plant("rejected_length")) > 0
    assert int(w.plant("clamped")) > 0                 # 1e308 is finite: clamped, counted
    # Silence: the watchdog turns the motors off, the next valid command on.
    assert ros_node.spin_until(lambda: w.plant("watchdog_active") == "true", 5)
    assert w.plant("voltage_main") == "0.000000"

    def commanding() -> bool:
        pub.publish(Float64MultiArray(data=[0.5, 0.1]))
        return w.plant("watchdog_active") == "false" and w.plant("voltage_main") == "0.500000"

    assert ros_node.spin_until(commanding, 5)


@pytest.mark.parametrize(("args", "names"), [
    (["-p", "model.m_mr:=heavy"], ["model.m_mr", "a finite number"]),
    (["-p", "model.m_mr:=-0.4"], ["model.m_mr", "in (0, 5]"]),
    (["--params-file", "/nonexistent/trms.yaml"], ["/nonexistent/trms.yaml"]),
    (["--params-file", "UNKNOWN_KEY"], ["unknown parameter", "modle.m_mr"]),
    (["-p", "faults.command_loss:=[0.0,1.0]"], ["faults.command_loss", "groups of 3"]),
])
def test_bad_parameters_stop_the_node_with_one_clear_line(args, names, procs,
                                                          tmp_path: Path) -> None:
    if "UNKNOWN_KEY" in args:
        bad = tmp_path / "bad.yaml"
        bad.write_text("/**:\n  ros__parameters:\n    modle:\n      m_mr: 0.4\n")
        args = ["--params-file", str(bad)]
    proc = procs.node("rotor_plant.trms.node", *args)
    assert proc.wait(30) == 2
    with open(proc.log_path, encoding="utf-8") as f:  # type: ignore[attr-defined]
        lines = [ln for ln in f.read().splitlines() if ln.strip()]
    ours = [ln for ln in lines if "refusing to start" in ln]
    assert len(ours) == 1
    assert all(n in ours[0] for n in names), ours[0]
    assert not any("Traceback" in ln for ln in lines)
    # rcl itself adds one line of its own for a file it cannot parse.
    assert len(lines) <= 2


def test_runtime_parameter_changes_are_refused(procs, ros_node) -> None:
    procs.node("rotor_plant.trms.node", "-r", "__ns:=/trms", params_file=CONFIG / "trms.yaml")
    set_client = ros_node.create_client(SetParameters, "/trms/trms_node/set_parameters")
    get_client = ros_node.create_client(GetParameters, "/trms/trms_node/get_parameters")
    assert ros_node.spin_until(lambda: set_client.service_is_ready()
                               and get_client.service_is_ready(), 30)
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0)
    fut = set_client.call_async(SetParameters.Request(
        parameters=[Parameter(name="model.m_mr", value=value)]))
    assert ros_node.spin_until(fut.done, 10)
    assert not fut.result().results[0].successful
    fut = get_client.call_async(GetParameters.Request(names=["model.m_mr"]))
    assert ros_node.spin_until(fut.done, 10)
    assert fut.result().values[0].double_value == pytest.approx(0.405)


# A known hole, not closed (the team's notes of sessions 9 and 10). Over Fast DDS's shared
# memory a process restarted after a SIGKILL matched and received nothing, 3 runs of 3 in the
# two-worker full suite (eProsima/Fast-DDS#5053); the graph now runs on UDP only
# (config/fastdds_localhost.xml, test_transport). Over UDP, in 4 two-worker runs: one idle
# full suite saw the restarted plant's samples reach neither this test's probe (then spun by
# a SingleThreadedExecutor) nor acknowledged by one reader in 71 s; one run of three files
# failed later in the test (the plant's stop found a reader behind: a starved real-time
# reader loses what falls out of the writers' history, which this test holds it to); two
# passed, as does the test alone. Expected to fail (not strict) until the first is found:
# it still runs, and a pass shows as XPASS.
@pytest.mark.xfail(reason="a node restarted after SIGKILL may go unheard (sessions 9-10 "
                   "notes)", strict=False)
@pytest.mark.slow
def test_killing_and_restarting_nodes(procs, ros_node, tmp_path: Path) -> None:
    """Controller killed: the watchdog stops the motors; restarted: control resumes.
    Plant killed: the controller reports no data, nothing crashes, the recorder
    keeps every message across the events."""
    w = Watch(ros_node)
    bag = tmp_path / "events.mcap"
    rec = procs.node("rotor_bag.recorder_node", "-p", f"path:={bag}", "-p", "regex:=^/trms/")
    plant_args = ("-p", "initial.at_rest:=false", "-p", "initial.rotors_at_hover:=true")
    tsmc = CONFIG / "tsmc.yaml"
    overrides = ("-p", "pitch_offset:=0.0")
    plant = procs.node("rotor_plant.trms.node", *plant_args, params_file=CONFIG / "trms.yaml")
    ctrl = procs.node("rotor_control.tsmc.node", *overrides, params_file=tsmc)
    assert ros_node.spin_until(lambda: w.plant("watchdog_active") == "false" and w.enc and any(
        i.node_name == "mcap_recorder"
        for i in ros_node.get_subscriptions_info_by_topic("/trms/encoders")), 30)
    ros_node.spin_until(lambda: False, 0.5)          # let the recorder's match settle
    since = _stamp(w.enc[-1])                         # from here on, nothing may be lost
    ctrl.send_signal(signal.SIGKILL)
    ctrl.wait(10)
    assert ros_node.spin_until(lambda: w.plant("watchdog_active") == "true", 5)
    assert int(w.plant("watchdog_trips")) >= 1
    assert ros_node.spin_until(lambda: w.plant("voltage_main") == "0.000000", 5)
    ctrl = procs.node("rotor_control.tsmc.node", *overrides, params_file=tsmc)
    # The bound covers a new process's start: beside two suites and two CPU hogs, the
    # restarted controller took 25 s to log "up" (imports, compiled kernels from cache).
    assert ros_node.spin_until(lambda: w.plant("watchdog_active") == "false", 120)
    plant.send_signal(signal.SIGKILL)
    plant.wait(10)
    killed_at = time.time_ns()        # every stamp of the first plant is before this
    assert ros_node.spin_until(lambda: w.diag.get(": controller", {}).get(
        "_message", "").startswith("no_data"), 10)
    # await_subscribers asks for both sample topics.
    ros_node.create_subscription(JointState, "/trms/tachometers", lambda m: None, QOS)
    # Restarted as a lab would with a recorder running: the plant starts its clock
    # once the controller, the recorder and this probe have matched it (DDS discovery
    # of a new process takes a moment; samples sent before would reach nobody: waiting
    # for the recorder only, the probe missed the first 41 of the restarted plant's
    # samples in one of two suites run at once beside two CPU hogs).
    plant = procs.node("rotor_plant.trms.node", *plant_args, "-p", "wait_for_controller:=true",
                       "-p", "await_subscribers:=/mcap_recorder,/test_probe",
                       params_file=CONFIG / "trms.yaml")
    # The old plant's last word was watchdog_active false too: wait for the new
    # plant's samples themselves.
    assert ros_node.spin_until(lambda: sum(_stamp(m) >= killed_at for m in w.enc[-300:])
                               > 200, 60)
    assert ros_node.spin_until(lambda: w.plant("watchdog_active") == "false", 30)
    assert ros_node.spin_until(lambda: w.diag[": controller"]["_message"] == "ok", 10)
    assert ctrl.poll() is None
    assert rec.poll() is None
    procs.stop(plant)
    ros_node.spin_until(lambda: False, 1.0)
    procs.stop(ctrl)
    assert procs.stop(rec) == 0
    recorded = read_bag(bag)
    assert recorded.complete
    # Every sample this probe saw across the kills and restarts was recorded too.
    from rclpy.serialization import deserialize_message

    seen = [(_stamp(m), tuple(m.position)) for m in w.enc if _stamp(m) > since]
    kept = [(_stamp(m), tuple(m.position)) for m in
            (deserialize_message(d, JointState) for _, _, d in
             recorded.messages["/trms/encoders"])]
    assert len(seen) > 500                            # samples of both plant instances
    kept = [k for k in kept if k[0] > since]
    # What reliable KEEP_LAST delivery promises: while writer and reader live, every
    # sample reaches the reader, unless it falls further behind than the writer's
    # history (contract.PUBLISHER_DEPTH). A writer that is SIGKILLed takes what it still
    # held unacknowledged with it, so the two readers may differ in the last
    # PUBLISHER_DEPTH samples of the killed plant, and nowhere else. Measured over 16
    # runs beside two CPU hogs (load 4-19): 15 differed nowhere before the kill; at
    # load 19 the recorder lacked samples up to 7 s back: it fell further behind than
    # the 2 s history, which DDS does not repair and this test cannot hold. The
    # restarted plant is stopped cleanly (SIGINT): it stops sampling, then waits for
    # its readers, so both hold all of its samples; before, the last one to three
    # missed one reader in 6 of 16 runs.
    first = [k for k in seen if k[0] < killed_at]
    first_kept = [k for k in kept if k[0] < killed_at]
    tail = max(k[0] for k in first + first_kept) - contract.PUBLISHER_DEPTH * 2_000_000
    assert [k for k in first if k[0] <= tail] == [k for k in first_kept if k[0] <= tail]
    # The restarted plant: everything the probe saw is in the bag, in order. The probe is
    # only a witness; it may hold fewer (its executor is polled, and an idle suite saw it
    # miss the last 169 samples the recorder kept), never more.
    kept_after = [k for k in kept if k[0] >= killed_at]
    seen_after = [k for k in seen if k[0] >= killed_at]
    assert len(seen_after) > 100
    missing = sorted(set(seen_after) - set(kept_after))
    assert missing == [], f"{len(missing)} samples the probe saw are not in the bag"
    assert kept_after == sorted(kept_after)


def test_a_plant_stopped_while_a_reader_lags_leaves_every_sample_with_it(procs, ros_node,
                                                                        tmp_path: Path) -> None:
    """SIGINT to the plant while the recorder is frozen (SIGSTOP, 0.3 s): the plant stops
    sampling, then waits (at most 1 s) for its readers; the recorder and an independent
    subscriber hold every sample it says it published. (It waited while its sample thread
    still ran: the last one to three samples missed a reader in 6 of 16 stops under load;
    without the fix this test failed 1 run in 3.)"""
    w = Watch(ros_node)
    # await_subscribers asks for both sample topics.
    ros_node.create_subscription(JointState, "/trms/tachometers", lambda m: None, QOS)
    bag = tmp_path / "stop.mcap"
    rec = procs.node("rotor_bag.recorder_node", "-p", f"path:={bag}", "-p",
                     "regex:=^/trms/(encoders|tachometers)$")
    procs.node("rotor_control.tsmc.node", "-p", "pitch_offset:=0.0",
               params_file=CONFIG / "tsmc.yaml")
    # As rig starts it: the clock runs once the controller, the recorder and this probe
    # have matched, so each of them sees sample 0.
    plant = procs.node("rotor_plant.trms.node", "-p", "wait_for_controller:=true", "-p",
                       "await_subscribers:=/mcap_recorder,/test_probe",
                       params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: len(w.enc) > 100, 60)
    rec.send_signal(signal.SIGSTOP)
    ros_node.spin_until(lambda: False, 0.1)
    plant.send_signal(signal.SIGINT)
    ros_node.spin_until(lambda: False, 0.3)
    rec.send_signal(signal.SIGCONT)
    assert ros_node.spin_until(lambda: plant.poll() is not None, 20)
    assert plant.returncode == 0
    with open(plant.log_path, encoding="utf-8") as f:  # type: ignore[attr-defined]
        # "every reader has them", or not acknowledged within 1 s: readers acknowledge
        # at the writer's heartbeat (3 s), the samples themselves arrive at once.
        said = re.findall(r"stopped after (\d+) samples", f.read())
    assert len(said) == 1
    assert procs.stop(rec) == 0
    from rclpy.serialization import deserialize_message

    kept = [_stamp(deserialize_message(d, JointState))
            for _, _, d in read_bag(bag).messages["/trms/encoders"]]
    seen = [_stamp(m) for m in w.enc]
    assert len(kept) == len(seen) == int(said[0])
    assert kept == seen


def _small_bag(path: Path) -> bytes:
    from rclpy.serialization import serialize_message

    w = BagWriter(path, chunk_size=2048)
    w.add_topic("/trms/encoders", "sensor_msgs/msg/JointState", [QosDescription()])
    for k in range(300):
        msg = JointState(name=["pitch", "yaw"], position=[0.001 * k, 0.0])
        msg.header.stamp.nanosec = 2_000_000 * k
        w.write("/trms/encoders", serialize_message(msg), 1_000_000 * k, 1_000_000 * k)
    w.close()
    return path.read_bytes()


@settings(max_examples=150, deadline=5000, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_bags_give_an_error_or_a_review_never_a_crash(data, tmp_path_factory) -> None:
    """Truncations, flipped bytes and huge length fields, anywhere in a real bag."""
    base = tmp_path_factory.getbasetemp() / "fuzz_base.mcap"
    raw = bytearray(base.read_bytes() if base.exists() else _small_bag(base))
    kind = data.draw(st.sampled_from(["truncate", "flip", "length"]))
    pos = data.draw(st.integers(0, len(raw) - 1))
    if kind == "truncate":
        raw = raw[:pos]
    elif kind == "flip":
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] ^= data.draw(st.integers(1, 255))
    else:
        raw[pos:pos + 8] = (data.draw(st.integers(2**31, 2**64 - 1))).to_bytes(8, "little")
    path = tmp_path_factory.mktemp("fuzz") / "bag.mcap"
    path.write_bytes(bytes(raw))
    t0 = time.monotonic()
    try:
        bag = read_bag(path)
        review(bag)
    except BagError:
        pass
    assert time.monotonic() - t0 < 5.0


def test_identifier_without_excitation_keeps_its_covariance_and_bounds() -> None:
    """Five minutes at a constant hover input: no wind-up, estimates inside (22)."""
    p = IdentParams(form="integral_disturbance", valid_elevation_min=-1.0)
    ident = HeliIdentifier(p)
    for k in range(150_000):
        ident.observe(k * 0.002, (0.0, 0.0, 0.0), (3.82, 0.0), (0.0, 0.0))
    assert all(tr <= p.max_trace * (1 + 1e-9) for tr in ident.traces())
    est = ident.estimates()
    for v, lo, hi in zip(est[:10], p.low_p, p.high_p, strict=True):
        assert lo <= v <= hi
    assert all(math.isfinite(v) for v in est)


def test_a_chunk_declaring_a_huge_size_is_refused_before_allocation(tmp_path: Path) -> None:
    import struct
    import tracemalloc

    from mcap.opcode import Opcode

    raw = bytearray(_small_bag(tmp_path / "ok.mcap"))
    at = raw.index(bytes([Opcode.CHUNK]), 8)           # the first chunk record
    # Chunk: opcode, record length, start, end, uncompressed size, ...
    raw[at + 25:at + 33] = struct.pack("<Q", 2**40)
    path = tmp_path / "huge_chunk.mcap"
    path.write_bytes(bytes(raw))
    tracemalloc.start()
    try:
        bag = read_bag(path)
    except BagError:
        bag = None
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 64 * 2**20
    assert bag is None or not bag.complete


def test_bag_replay_refuses_a_bag_it_cannot_read(procs, tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n\x01" + bytes(20))
    proc = procs.node("rotor_bag.replay_node", "-p", f"bag:={bad}")
    assert proc.wait(30) == 2
    with open(proc.log_path, encoding="utf-8") as f:  # type: ignore[attr-defined]
        lines = [ln for ln in f.read().splitlines() if ln.strip()]
    assert len(lines) == 1
    assert "refusing to start" in lines[0]
    assert "bad.mcap" in lines[0]
