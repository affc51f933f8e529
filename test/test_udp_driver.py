"""The example driver over a real I/O boundary: the emulated TRMS as firmware behind a
UDP socket (``trms_udp_firmware``) and ``trms_udp_driver`` on the kit.

The frame codec and sequence tracking without ROS; the firmware as a process driven
from a plain socket in the test; the driver as a real process over Fast DDS, with a
relay in the test between driver and firmware that spoils frames on the wire and
watches what the firmware reports after the driver is killed.
"""

from __future__ import annotations

import contextlib
import math
import signal
import socket
import struct
import sys
import threading
import time
import zlib

import numpy as np
import pytest
from conftest import CONFIG, skipped_on_the_grid, start_firmware
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_driver_kit import QOS, Diag, _log

from rotor_compose.bringup.udp_pair import free_port
from rotor_plant.trms.udp import frames as uf
from rotor_plant.trms.udp.errors import FrameError

TS = 0.002
Q = 2 * math.pi / 4096
FIRMWARE = "rotor_plant.trms.udp.firmware"


# ------------------------------------------------------------------ frames, no ROS
@pytest.mark.parametrize(("ftype", "payload"), [
    (uf.FrameType.HELLO, b""),
    (uf.FrameType.COMMAND, uf.command_payload((1.25, -2.5))),
    (uf.FrameType.INFO, uf.info_payload(uf.Info(0.002, 2, 2, ((-2.5, 2.5), (-2.5, 2.5))))),
    (uf.FrameType.SAMPLE, uf.sample_payload(uf.SampleFrame(
        1_800_000_000_123_456_789, (0.1, -0.2), (150.0, -3.5), (1.0, 0.0), uf.FLAG_WATCHDOG,
        3, 7))),
])
def test_frames_round_trip(ftype, payload) -> None:
    frame = uf.decode(uf.encode(ftype, 2**32 + 5, payload))
    assert (frame.type, frame.seq, frame.payload) == (ftype, 5, payload)


def test_payloads_round_trip() -> None:
    s = uf.SampleFrame(123, (0.5, -0.25), (1.0, 2.0), (0.3, 0.1), 1, 2, 9)
    assert uf.parse_sample(uf.sample_payload(s)) == s
    info = uf.Info(0.002, 3, 0, ((0.0, 5.0), (0.0, 5.0)))
    assert uf.parse_info(uf.info_payload(info)) == info
    assert uf.parse_command(uf.command_payload((0.5, -0.5))) == (0.5, -0.5)


def _reframe(data: bytes) -> bytes:
    """``data`` with its CRC made right again (to reach the checks behind the CRC)."""
    return data[:-4] + struct.pack("<I", zlib.crc32(data[:-4]))


GOOD = uf.encode(uf.FrameType.COMMAND, 1, uf.command_payload((1.0, 0.5)))


@pytest.mark.parametrize(("data", "match"), [
    (GOOD[:13], "expected at least 14"),
    *[(GOOD[:i] + bytes([GOOD[i] ^ 0x01]) + GOOD[i + 1:], "CRC mismatch")
      for i in (0, 3, 5, 9, 10, 20, len(GOOD) - 1)],
    (_reframe(b"XX" + GOOD[2:]), "magic 0x5858"),
    (_reframe(GOOD[:2] + b"\x02" + GOOD[3:]), "version 2"),
    (_reframe(GOOD[:4] + b"\x20\x00" + GOOD[6:]), "length field 32"),
    (_reframe(GOOD[:3] + b"\x7f" + GOOD[4:]), "unknown frame type 0x7f"),
])
def test_a_damaged_frame_is_refused_naming_the_check(data, match) -> None:
    with pytest.raises(FrameError, match=match):
        uf.decode(data)


@pytest.mark.parametrize(("payload", "match"), [
    (uf.command_payload((math.nan, 0.0)), "expected finite"),
    (uf.command_payload((1.0, 1.0))[:-1], "expected 17"),
    (b"", "empty"),
])
def test_a_bad_command_payload_is_refused(payload, match) -> None:
    with pytest.raises(FrameError, match=match):
        uf.parse_command(payload)


def test_sequence_gaps_count_lost_frames_and_duplicates_are_dropped() -> None:
    t = uf.SequenceTracker()
    assert [t.accept(s) for s in (2**32 - 2, 2**32 - 1, 1, 1, 0, 5)] == \
        [True, True, True, False, False, True]
    assert (t.lost, t.out_of_order) == (1 + 3, 2)        # 0 (wrapped) and 2, 3, 4 missing
    t.reset()
    assert t.accept(100)
    assert t.lost == 4


# ------------------------------------------------------------ the link, no ROS
class LyingFirmware:
    """A socket in the test that answers HELLO with a given INFO and START with given
    frames: a firmware for another rig, or a broken one."""

    def __init__(self, info: uf.Info, after_start: list[tuple[uf.FrameType, bytes]]) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.info, self.after_start = info, after_start
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seq = 0
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            kind = uf.decode(data).type
            replies = ([(uf.FrameType.INFO, uf.info_payload(self.info))]
                       if kind == uf.FrameType.HELLO else
                       self.after_start if kind == uf.FrameType.START else [])
            for ftype, payload in replies:
                self.sock.sendto(uf.encode(ftype, seq, payload), addr)
                seq += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()


TRMS_INFO = uf.Info(TS, 2, 2, ((-2.5, 2.5), (-2.5, 2.5)))


def _link(port: int):
    from rotor_plant.trms.udp.link import UdpLink
    return UdpLink("127.0.0.1", port, ((-2.5, 2.5), (-2.5, 2.5)), TS, 0.3, 2.0)


@pytest.mark.parametrize(("info", "match"), [
    (uf.Info(0.001, 2, 2, ((-2.5, 2.5), (-2.5, 2.5))), "reports Ts 0.001 s"),
    (uf.Info(TS, 3, 0, ((-2.5, 2.5), (-2.5, 2.5))), "3 encoders, 0 tachometers"),
    (uf.Info(TS, 2, 2, ((-10.0, 10.0), (-2.5, 2.5))), r"limits \(\(-10.0, 10.0\)"),
])
def test_the_driver_refuses_a_firmware_of_another_rig(info, match) -> None:
    from rotor_plant.trms.udp.errors import LinkError
    fw = LyingFirmware(info, [])
    try:
        with pytest.raises(LinkError, match=match):
            _link(fw.port).open()
    finally:
        fw.close()


def _read_forever(link) -> None:
    while True:
        link.read_sample()


@pytest.mark.parametrize(("frames", "match"), [
    ([(uf.FrameType.REFUSED, b"streaming to 127.0.0.1:1")],
     "refused START: streaming to 127.0.0.1:1"),
    ([(uf.FrameType.SAMPLE, uf.sample_payload(uf.SampleFrame(1, (0.0,), (0.0, 0.0),
                                                             (0.0, 0.0))))],
     "1 positions and 2 velocities: expected 2, 2"),
    ([], "dead: no valid sample frame for 0.3"),
])
def test_the_link_raises_naming_what_the_firmware_did(frames, match) -> None:
    from rotor_plant.trms.udp.errors import LinkError
    fw = LyingFirmware(TRMS_INFO, frames)
    link = _link(fw.port)
    try:
        link.open()
        link.start_stream()
        with pytest.raises(LinkError, match=match):
            _read_forever(link)
    finally:
        link.close()
        fw.close()
    assert all(math.isnan(v) for v in link.applied_voltage())


# ------------------------------------------------------------------ firmware, no ROS
class FakeDriver:
    """A plain UDP socket that speaks to the firmware as a driver would."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self.fw = ("127.0.0.1", port)
        self.seq = 0
        self.sample_seqs: list[int] = []   # the firmware's sequence number of each sample

    def send(self, ftype: uf.FrameType, payload: bytes = b"") -> None:
        self.sock.sendto(uf.encode(ftype, self.seq, payload), self.fw)
        self.seq += 1

    def frame(self) -> uf.Frame | None:
        try:
            return uf.decode(self.sock.recvfrom(2048)[0])
        except TimeoutError:
            return None

    def connect(self, timeout: float = 60.0) -> uf.Info:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.send(uf.FrameType.HELLO)
            f = self.frame()
            if f is not None and f.type == uf.FrameType.INFO:
                return uf.parse_info(f.payload)
        raise AssertionError("the firmware never answered HELLO")

    def samples(self, n: int, command: tuple[float, ...] | None = None
                ) -> list[uf.SampleFrame]:
        out = []
        while len(out) < n:
            if command is not None:
                self.send(uf.FrameType.COMMAND, uf.command_payload(command))
            f = self.frame()
            assert f is not None, "the firmware stopped streaming"
            if f.type == uf.FrameType.SAMPLE:
                out.append(uf.parse_sample(f.payload))
                self.sample_seqs.append(f.seq)
        return out


def test_the_firmware_streams_quantised_wall_clock_samples_and_its_watchdog_stops_the_motors(
        procs) -> None:
    _, port = start_firmware(procs, "-p", "initial.at_rest:=false", "-p",
                             "initial.rotors_at_hover:=true")
    d = FakeDriver(port)
    info = d.connect()
    assert info == uf.Info(TS, 2, 2, ((-2.5, 2.5), (-2.5, 2.5)))
    d.send(uf.FrameType.START)
    first = d.samples(50)
    # Stamps: the acquisition time on the wall clock, Ts apart; encoders quantised.
    assert abs(first[-1].stamp_ns - time.time_ns()) < 0.1e9
    # On the Ts grid; a sample the firmware missed on a loaded machine is a longer step,
    # counted in the next frame's missed_samples (frames lost on the socket aside).
    skipped_on_the_grid([s.stamp_ns for s in first], TS)
    seqs = d.sample_seqs[-len(first):]
    for a, b, sa, sb in zip(first, first[1:], seqs, seqs[1:], strict=False):
        if sb == sa + 1:
            assert round((b.stamp_ns - a.stamp_ns) * 1e-9 / TS) - 1 == (
                b.missed_samples - a.missed_samples), (a, b)
    angles = np.array([s.positions for s in first])
    np.testing.assert_allclose(angles / Q, np.round(angles / Q), atol=1e-9)
    # Off until the first command (the watchdog holds them), then what was commanded.
    assert first[0].applied == (0.0, 0.0)
    assert first[0].flags & uf.FLAG_WATCHDOG
    on = d.samples(100, command=(1.0, 0.5))[-1]
    assert on.applied == (1.0, 0.5)
    assert not on.flags & uf.FLAG_WATCHDOG
    # A corrupted COMMAND is not applied.
    bad = uf.encode(uf.FrameType.COMMAND, d.seq, uf.command_payload((2.0, 2.0)))
    d.sock.sendto(bad[:-1] + bytes([bad[-1] ^ 0xFF]), d.fw)
    assert d.samples(20)[-1].applied == (1.0, 0.5)
    # Silence (the driver died): motors off within command_timeout (0.1 s) of rig time.
    after = d.samples(100)
    off = next(s for s in after if s.applied == (0.0, 0.0))
    assert off.flags & uf.FLAG_WATCHDOG
    assert off.watchdog_trips == 1
    assert (off.stamp_ns - on.stamp_ns) * 1e-9 <= 0.1 + 2 * TS + 20 * TS


@pytest.mark.parametrize("args", [["--port", "70000"], ["-p", "model.J_mr:=-1.0"],
                                  ["-p", "nonsense"], ["--params-file", "/nonexistent.yaml"],
                                  ["--port", "0", "--port-file", "/nonexistent/dir/port"]])
def test_the_firmware_refuses_bad_arguments_in_one_line(args, procs) -> None:
    fw = procs.run([sys.executable, "-m", FIRMWARE, *args])
    assert fw.wait(60) == 2
    assert "Traceback" not in _log(fw)


# ------------------------------------------------------------- the driver over DDS
class Relay:
    """A UDP relay between driver and firmware that spoils every Nth firmware frame
    (flips a byte or drops it) and keeps every SAMPLE the firmware sends."""

    def __init__(self, fw_port: int, corrupt_every: int = 0, drop_every: int = 0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.fw = ("127.0.0.1", fw_port)
        self.driver: tuple[str, int] | None = None
        self.corrupt_every, self.drop_every = corrupt_every, drop_every
        self.from_fw = self.corrupted = self.dropped = 0
        # Sample frames that never reached the relay (gaps in the firmware's numbers): a
        # firmware's --drop-every, or this thread starved while its socket overflowed.
        self.missed_in = 0
        self._last_seq: int | None = None
        self.samples: list[uf.SampleFrame] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            if addr != self.fw:
                self.driver = addr
                self.sock.sendto(data, self.fw)
                continue
            frame = uf.decode(data)
            if frame.type != uf.FrameType.SAMPLE:
                self.sock.sendto(data, self.driver)
                continue
            self.samples.append(uf.parse_sample(frame.payload))
            self.from_fw += 1
            if self._last_seq is not None and frame.seq > self._last_seq + 1:
                self.missed_in += frame.seq - self._last_seq - 1
            self._last_seq = frame.seq
            if self.drop_every and self.from_fw % self.drop_every == 0:
                self.dropped += 1
                continue
            if self.corrupt_every and self.from_fw % self.corrupt_every == 0:
                i = 10 + self.from_fw % (len(data) - 10)
                data = data[:i] + bytes([data[i] ^ 0x10]) + data[i + 1:]
                self.corrupted += 1
            with contextlib.suppress(OSError):      # the driver is gone
                self.sock.sendto(data, self.driver)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()


@pytest.fixture
def relay_factory():
    made: list[Relay] = []

    def make(*args, **kwargs) -> Relay:
        made.append(Relay(*args, **kwargs))
        return made[-1]
    yield make
    for r in made:
        r.close()




def _driver(procs, port: int, *ros: str):
    # A loaded machine may take long to start the firmware (imports, compiled kernels).
    return procs.node("rotor_plant.trms.udp.driver_node", "-p", f"port:={port}", "-p",
                      "connect_timeout:=150.0", *ros,
                      params_file=CONFIG / "trms_udp.yaml")


# The relay is a thread of the test process: on a loaded machine it may stall for more than
# the driver's 0.5 s link_timeout (measured: once in two suites beside two hogs), and the
# driver then rightly declares the link dead and exits. Tests through the relay are about
# frames and the firmware's watchdog, not the dead-link policy (tested without a relay).
RELAYED = ("-p", "link_timeout:=5.0")


def _commanding(ros_node, volts=(0.3, 0.1)):
    pub = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
    return lambda: pub.publish(Float64MultiArray(data=list(volts)))


@pytest.mark.parametrize(("where", "corrupt", "drop"), [("relay", 10, 0), ("relay", 0, 10),
                                                        ("firmware", 0, 10)])
def test_corrupt_and_lost_frames_are_counted_and_survived(where, corrupt, drop, procs,
                                                          ros_node, relay_factory) -> None:
    spoil = ("--corrupt-every", str(corrupt), "--drop-every", str(drop))
    _, fw_port = start_firmware(procs, *(spoil if where == "firmware" else ()))
    relay = relay_factory(fw_port, *((corrupt, drop) if where == "relay" else (0, 0)))
    d = Diag(ros_node)
    enc: list[JointState] = []
    ros_node.create_subscription(JointState, "/trms/encoders", enc.append, QOS)
    _driver(procs, relay.port, *RELAYED)
    command = _commanding(ros_node)

    def counted() -> bool:
        command()
        v = d.values()
        return int(v.get("frames_corrupt", 0)) + int(v.get("frames_lost", 0)) >= 100
    assert ros_node.spin_until(counted, 180), d.values()
    v = d.values()
    # What truly failed to reach the driver, as the relay saw it (a starved relay loses
    # frames on its own socket too: measured 0.196 lost for 1 in 10 dropped, once).
    truth = (relay.dropped + relay.corrupted + relay.missed_in) / (relay.from_fw
                                                                    + relay.missed_in)
    ok, bad, lost = (int(v[k]) for k in ("frames_ok", "frames_corrupt", "frames_lost"))
    assert bad + lost > 0
    if corrupt:
        # A corrupt frame is dropped, so its number is missing too: both counts.
        assert bad / (ok + bad) == pytest.approx(1 / corrupt, abs=0.02)
        assert (lost - bad) / (ok + lost) == pytest.approx(
            relay.missed_in / (relay.from_fw + relay.missed_in), abs=0.02)
    else:
        assert bad == 0
        assert lost / (ok + lost) == pytest.approx(truth, abs=0.02)
        assert truth >= 1 / drop - 0.02                 # at least the loss injected
    # Survived: samples keep flowing (9 of 10 of them), the loop goes on.
    n = len(enc)
    assert ros_node.spin_until(lambda: (command(), len(enc) > n + 500)[1], 30)
    # (A loaded machine may stall the relay for 0.1 s: a passing ERROR, not the point.)
    assert ros_node.spin_until(lambda: (command(), d.seen[-1].level == DiagnosticStatus.OK
                                        and d.seen[-1].message == "running"
                                        and d.values()["voltage_main"] == "0.300000")[1], 30), \
        [s.message for s in d.seen[-5:]]


@pytest.mark.parametrize("how", ["SIGKILL", "SIGSTOP"])
def test_a_dead_link_stops_the_motors_reports_error_naming_it_and_exits_1(how, procs, ros_node
                                                                            ) -> None:
    fw, port = start_firmware(procs)
    d = Diag(ros_node)
    driver = _driver(procs, port)
    command = _commanding(ros_node, (1.0, 0.5))
    assert ros_node.spin_until(lambda: (command(), d.values().get("voltage_main")
                                        == "1.000000")[1], 180)
    fw.send_signal(getattr(signal, how))
    try:
        assert ros_node.spin_until(lambda: (command(), driver.poll() is not None)[1], 30)
        assert driver.returncode == 1
        ros_node.spin_until(lambda: any("dead" in s.message for s in d.seen), 5)
        # Stalled (motors off) after command_timeout, then dead after link_timeout.
        stalled = [s for s in d.seen if "stalled" in s.message]
        dead = [s for s in d.seen if "dead" in s.message]
        assert dead
        assert dead[-1].level == DiagnosticStatus.ERROR
        assert f"link udp://127.0.0.1:{port} dead" in dead[-1].message
        # What the rig holds is not known any more: the firmware's watchdog has it.
        assert d.values(dead[-1])["voltage_main"] == "nan"
        assert all(s.level == DiagnosticStatus.ERROR for s in stalled)
        assert "Traceback" not in _log(driver)
    finally:
        if how == "SIGSTOP":
            fw.send_signal(signal.SIGCONT)
    if how == "SIGSTOP":
        assert procs.stop(fw, signal.SIGINT, 20) == 0
        assert "motors off" in _log(fw)


def test_the_firmware_stops_the_motors_when_the_driver_is_killed(procs, ros_node,
                                                                 relay_factory) -> None:
    """The safety chain's second link: SIGKILL leaves the driver no time to say anything."""
    _, fw_port = start_firmware(procs)
    relay = relay_factory(fw_port)
    driver = _driver(procs, relay.port, *RELAYED)
    command = _commanding(ros_node, (1.0, 0.5))
    assert ros_node.spin_until(lambda: (command(), bool(relay.samples) and
                                        relay.samples[-1].applied == (1.0, 0.5))[1], 180)
    driver.send_signal(signal.SIGKILL)
    driver.wait(10)
    n = len(relay.samples)
    assert ros_node.spin_until(lambda: any(s.applied == (0.0, 0.0)
                                           for s in relay.samples[n:]), 30)
    last_on = max(s.stamp_ns for s in relay.samples if s.applied == (1.0, 0.5))
    off = next(s for s in relay.samples[n:] if s.applied == (0.0, 0.0))
    assert off.flags & uf.FLAG_WATCHDOG
    assert off.watchdog_trips >= 1
    # On the firmware's own clock: off within its command_timeout (0.1 s) plus a sample.
    assert (off.stamp_ns - last_on) * 1e-9 <= 0.1 + 2 * TS


def test_a_second_driver_on_the_firmware_is_refused_and_the_first_keeps_its_stream(
        procs, ros_node) -> None:
    """Before KEEPALIVE, a driver with no controller yet lost its stream to a second
    driver's START (and died of a dead link)."""
    _, port = start_firmware(procs)
    d = Diag(ros_node)
    first = _driver(procs, port)
    assert ros_node.spin_until(lambda: int(d.values().get("samples", 0)) > 0, 180)
    second = _driver(procs, port)
    assert second.wait(180) == 1
    assert "refused START: streaming to 127.0.0.1" in _log(second)
    # The first one never stopped streaming: no stall, no dead link, still up.
    samples = int(d.values()["samples"])
    assert ros_node.spin_until(lambda: int(d.values()["samples"]) > samples + 500, 30)
    assert first.poll() is None
    assert "dead" not in _log(first)
    assert "no sample for" not in _log(first)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_driver_waiting_for_its_firmware_stops_at_once_on_a_signal(sig, procs) -> None:
    """No firmware: the driver waits (connect_timeout 150 s) and a signal ends the wait."""
    driver = _driver(procs, free_port())
    assert _wait_for_log(driver, "waiting for the firmware", 120)
    driver.send_signal(sig)
    assert driver.wait(20) == 0                 # not after connect_timeout
    assert "Traceback" not in _log(driver)


def test_a_driver_without_firmware_refuses_to_start_in_one_line(procs) -> None:
    driver = _driver(procs, free_port(), "-p", "connect_timeout:=0.5")
    assert driver.wait(120) == 2
    assert "no answer to" in _log(driver)
    assert "Traceback" not in _log(driver)


def _wait_for_log(proc, text: str, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in _log(proc):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


@pytest.mark.realtime
def test_the_tsmc_loop_closes_and_settles_through_the_driver(procs, ros_env) -> None:
    """The benchmark's run, with a generous bound (benchmarks/udp_driver.py measures)."""
    import argparse

    from rotor_compose.bringup.cli import trms_graph
    from rotor_compose.bringup.graph_run import NodeProc, ros_value, run_graph

    graph, summarize, _ = trms_graph(argparse.Namespace(
        scenario="pitch_disturbance", duration=None, seed=0, params_file=None,
        controller_params=None))
    fw_args = []
    for name, value in graph.plant.overrides.items():
        fw_args += ["-p", f"{name}:={ros_value(value)}"]
    fw, port = start_firmware(procs, *fw_args)
    # Up before the run's clock starts (rig allows the graph 30 s beyond the run).
    FakeDriver(port).connect(180)
    graph.plant = NodeProc("rotor_plant.trms.udp.driver_node", CONFIG / "trms_udp.yaml",
                           {"port": port}, node="udp_driver_node")
    rows, info = run_graph(graph, "realtime", ros_env)
    s = summarize(rows)
    assert not info["timed_out"], info
    assert info["exit_codes"] == {"tsmc_node": 0, "udp_driver_node": 0}
    # The run covers the scenario's 12 s. How many samples a driver starved of CPU takes
    # in them is the machine's, not the driver's (an idle suite saw 2192 of 6000): the
    # stamps on the grid and the missed ones counted are held in the firmware tests.
    # Rows count from the first one seen; the plant's own account says where the run's
    # samples began and ended, so a short span names its missing end (idle 8, session 12:
    # 10.84 s, which end unknown).
    stream = info["plant_stream"]
    assert rows[-1][0] - rows[0][0] > 11.0, (len(rows), rows[0][0], rows[-1][0], stream,
                                             info["commands_seen"])
    # It settles within the run. How fast is the machine's too: 3-5 s idle, 7.9 s beside
    # two CPU hogs without SCHED_FIFO (the controller, starved, misses samples); the
    # figure is benchmarks/udp_driver.py's to report.
    assert s["settling_time"] is not None
    assert s["settling_time"] < 10.0
    assert fw.poll() is None                          # the rig stays on after the run


def test_a_firmware_that_cannot_start_is_reported_not_waited_for(procs, tmp_path) -> None:
    """trms_udp_pair and the tests read the port the firmware bound itself (--port 0,
    --port-file): a firmware that exits first is an error naming its exit code at once,
    not a driver waiting 150 s for HELLO answers (seen when a port picked free beforehand
    was taken by another process before the firmware bound it)."""
    from rotor_compose.bringup.udp_pair import FirmwareStartError, bound_port

    fw = procs.run([sys.executable, "-m", FIRMWARE, "--port", "0", "--port-file",
                    str(tmp_path / "port"), "-p", "model.J_mr:=-1.0"])
    with pytest.raises(FirmwareStartError, match="exited with code 2"):
        bound_port(tmp_path / "port", fw, 120.0)
    _, port = start_firmware(procs)
    assert 0 < port < 65536
    assert FakeDriver(port).connect(180) == uf.Info(TS, 2, 2, ((-2.5, 2.5), (-2.5, 2.5)))
