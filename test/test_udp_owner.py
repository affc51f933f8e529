"""The UDP example firmware's owner rule: START and COMMAND count only from the peer
that said HELLO and then START while the firmware had no owner; nobody else takes it
over, not even long after its driver died, until a deliberate release (the owner's
STOP, SIGHUP to the firmware); strangers are answered and logged rate-limited, and
a flood of them leaves the owner's stream running (benchmarks/udp_flood.py measures
what it costs)."""

from __future__ import annotations

import signal
import time

from conftest import start_firmware
from test_udp_driver import FakeDriver

from rotor_plant.trms.udp import frames as uf

TS = 0.002
FULL = (2.5, -2.5)


def _log(proc) -> str:
    with open(proc.log_path, encoding="utf-8", errors="replace") as f:
        return f.read()


def _frames(d: FakeDriver, seconds: float) -> list[uf.Frame]:
    """Every frame ``d`` receives for ``seconds`` (its socket's short timeout)."""
    d.sock.settimeout(0.05)
    out: list[uf.Frame] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        f = d.frame()
        if f is not None:
            out.append(f)
    return out


def _owner(port: int) -> FakeDriver:
    d = FakeDriver(port)
    d.connect()
    d.send(uf.FrameType.START)
    d.samples(20, command=(1.0, 0.5))
    return d


def _silent_for(d: FakeDriver, seconds: float) -> list[uf.SampleFrame]:
    """The owner says nothing while its samples span ``seconds`` of the firmware's own
    clock (a driver SIGKILLed: the firmware streams on to its dead port)."""
    got = d.samples(1)
    while (got[-1].stamp_ns - got[0].stamp_ns) * 1e-9 < seconds:
        got += d.samples(10)
    return got


def _refused(stranger: FakeDriver) -> list[uf.Frame]:
    stranger.connect()
    frames: list[uf.Frame] = []
    for _ in range(20):
        stranger.send(uf.FrameType.START)
        stranger.send(uf.FrameType.COMMAND, uf.command_payload(FULL))
        frames += _frames(stranger, 0.02)
    return frames + _frames(stranger, 0.3)


def test_a_stranger_never_takes_over_a_firmware_whose_driver_died(procs) -> None:
    """Before: more than 1 s after its driver was SIGKILLed, a stranger's START was taken
    and its (2.5, -2.5) V held (the firmware's watchdog does not help: it keeps
    commanding)."""
    fw, port = start_firmware(procs)
    owner = _owner(port)
    _silent_for(owner, 1.5)                       # > the old rule's 1 s
    stranger = FakeDriver(port)
    frames = _refused(stranger)
    assert not any(f.type == uf.FrameType.SAMPLE for f in frames)
    refusals = [f for f in frames if f.type == uf.FrameType.REFUSED]
    assert refusals
    assert f"streaming to 127.0.0.1:{owner.sock.getsockname()[1]}" in \
        refusals[0].payload.decode()
    # The owner's stream goes on, motors off by its watchdog, never the stranger's volts.
    after = owner.samples(200)
    assert all(s.applied != FULL for s in after)
    assert after[-1].applied == (0.0, 0.0)
    assert after[-1].flags & uf.FLAG_WATCHDOG
    assert fw.poll() is None


def test_start_without_hello_is_refused_and_a_hello_makes_it_the_owner(procs) -> None:
    _, port = start_firmware(procs)
    d = FakeDriver(port)
    d.connect()                                   # the firmware is up
    bare = FakeDriver(port)
    bare.send(uf.FrameType.START)
    bare.send(uf.FrameType.COMMAND, uf.command_payload(FULL))
    frames = _frames(bare, 0.5)
    assert [f.type for f in frames] == [uf.FrameType.REFUSED]
    assert "say HELLO first" in frames[0].payload.decode()
    bare.connect()
    bare.send(uf.FrameType.START)
    assert bare.samples(100, command=FULL)[-1].applied == FULL


def test_the_owners_stop_and_sighup_release_it_deliberately(procs) -> None:
    fw, port = start_firmware(procs)
    first = _owner(port)
    first.send(uf.FrameType.STOP)                 # the driver's close(): released
    second = FakeDriver(port)
    second.connect()
    second.send(uf.FrameType.START)
    assert second.samples(50, command=(0.5, 0.5))[-1].applied == (0.5, 0.5)
    # The second one dies without a word; the operator releases it, looking at the rig.
    third = FakeDriver(port)
    assert any(f.type == uf.FrameType.REFUSED for f in _refused(third))
    fw.send_signal(signal.SIGHUP)
    deadline = time.monotonic() + 60
    while "released 127.0.0.1" not in _log(fw):
        assert time.monotonic() < deadline, _log(fw)
        time.sleep(0.05)
    third.send(uf.FrameType.START)
    assert third.samples(50, command=(0.2, 0.1))[-1].applied == (0.2, 0.1)
    assert fw.poll() is None


def test_a_hello_flood_is_answered_and_logged_rate_limited_and_the_owner_streams_on(
        procs) -> None:
    """Before: an INFO line and an INFO reply (larger than the HELLO) per frame: 12 000
    lines in 3 s, and the driver lost 530 samples."""
    fw, port = start_firmware(procs)
    owner = _owner(port)
    flood = FakeDriver(port)
    before = len(_log(fw).splitlines())
    got = owner.samples(1)
    started = time.monotonic()
    sent = 0
    while sent < 5000:
        for _ in range(50):
            flood.send(uf.FrameType.HELLO)
            sent += 1
        got += owner.samples(1, command=(1.0, 0.5))
    answers = 0
    flood.sock.setblocking(False)
    try:
        while True:
            flood.sock.recvfrom(2048)
            answers += 1
    except BlockingIOError:
        pass
    elapsed = time.monotonic() - started
    # Answered at most 5 times a second after a burst of 5 (the firmware's own clock is
    # the test's here: both are this host's steady clock).
    assert answers <= 5 + 5 * (elapsed + 1.0), (answers, elapsed)
    lines = _log(fw).splitlines()[before:]
    assert len([ln for ln in lines if "HELLO from" in ln]) <= 2 + elapsed / 5.0, lines[-5:]
    # The owner's stream ran through it, commanded by the owner alone (how many samples
    # the flood cost: the benchmark's).
    assert got[-1].stamp_ns > got[0].stamp_ns
    assert any(s.applied == (1.0, 0.5) for s in owner.samples(600, command=(1.0, 0.5)))
    assert fw.poll() is None
