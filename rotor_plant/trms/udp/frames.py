"""The frame format of the example UDP link between a rig's firmware and its driver,
free of ROS (docs/drivers.md, "Example: a driver over UDP").

Every frame, either way, little-endian::

    offset size  field
    0      2     magic 0x5252 ("RR")
    2      1     version (1)
    3      1     type (:class:`FrameType`)
    4      2     payload length [bytes]
    6      4     sequence number (per sender, +1 per frame, wraps at 2**32)
    10     n     payload
    10+n   4     CRC-32 (zlib.crc32) of bytes 0 .. 10+n-1

A receiver drops a frame that fails any check (:class:`FrameError`) and counts it;
sequence gaps count lost frames (:class:`SequenceTracker`).
"""

from __future__ import annotations

import enum
import math
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

from rotor_plant.trms.udp.errors import FrameError

MAGIC = 0x5252
VERSION = 1
HEADER = struct.Struct("<HBBHI")
CRC = struct.Struct("<I")
#: The largest payload either side sends or accepts [bytes].
MAX_PAYLOAD = 512
_SEQ_MOD = 2**32


class FrameType(enum.IntEnum):
    """Frame types: driver to firmware below 0x80, firmware to driver from 0x80."""

    HELLO = 0x01        #: who are you? (the firmware answers INFO)
    START = 0x02        #: stream samples to me (the rig's clock starts at the first START)
    COMMAND = 0x03      #: hold these voltages
    MOTORS_OFF = 0x04   #: zero voltage now (not a watchdog trip)
    STOP = 0x05         #: motors off, stop streaming to me
    KEEPALIVE = 0x06    #: I am here (the driver, at least every 0.1 s while streaming)
    INFO = 0x81         #: sample period, channel counts, voltage limits
    SAMPLE = 0x82       #: one sensor sample with the applied voltages and the firmware's state
    REFUSED = 0x83      #: START refused (payload: the reason, UTF-8)


#: SAMPLE flag: the firmware's own watchdog holds the motors off.
FLAG_WATCHDOG = 0x01


@dataclass(frozen=True)
class Frame:
    """A decoded frame."""

    type: FrameType
    seq: int
    payload: bytes = b""


def encode(ftype: FrameType, seq: int, payload: bytes = b"") -> bytes:
    """One frame as bytes (``seq`` taken modulo 2**32).

    Raises
    ------
    FrameError
        A payload longer than :data:`MAX_PAYLOAD`.
    """
    if len(payload) > MAX_PAYLOAD:
        raise FrameError(f"payload of {len(payload)} bytes: expected at most {MAX_PAYLOAD}")
    head = HEADER.pack(MAGIC, VERSION, int(ftype), len(payload), seq % _SEQ_MOD) + payload
    return head + CRC.pack(zlib.crc32(head))


def decode(data: bytes) -> Frame:
    """The frame in ``data`` (one datagram).

    Raises
    ------
    FrameError
        Naming the first check that fails: size, CRC, magic, version, length, type.
    """
    if len(data) < HEADER.size + CRC.size:
        raise FrameError(f"frame of {len(data)} bytes: expected at least "
                         f"{HEADER.size + CRC.size}")
    (crc,) = CRC.unpack_from(data, len(data) - CRC.size)
    if zlib.crc32(data[:-CRC.size]) != crc:
        raise FrameError(f"CRC mismatch: frame says {crc:#010x}, bytes give "
                         f"{zlib.crc32(data[:-CRC.size]):#010x}")
    magic, version, ftype, length, seq = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise FrameError(f"magic {magic:#06x}: expected {MAGIC:#06x}")
    if version != VERSION:
        raise FrameError(f"version {version}: expected {VERSION}")
    if length != len(data) - HEADER.size - CRC.size:
        raise FrameError(f"length field {length}: the frame holds "
                         f"{len(data) - HEADER.size - CRC.size} payload bytes")
    try:
        kind = FrameType(ftype)
    except ValueError as err:
        raise FrameError(f"unknown frame type {ftype:#04x}") from err
    return Frame(kind, seq, data[HEADER.size:-CRC.size])


def _floats(values: Sequence[float]) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def _unfloats(payload: bytes, offset: int, n: int) -> tuple[float, ...]:
    return struct.unpack_from(f"<{n}d", payload, offset)


def _check_size(what: str, payload: bytes, size: int) -> None:
    if len(payload) != size:
        raise FrameError(f"{what} payload of {len(payload)} bytes: expected {size}")


# --------------------------------------------------------------------- COMMAND
def command_payload(volts: Sequence[float]) -> bytes:
    """COMMAND payload: count (u8), then the voltages [V] (f64 each)."""
    return struct.pack("<B", len(volts)) + _floats(volts)


def parse_command(payload: bytes) -> tuple[float, ...]:
    """The voltages of a COMMAND payload (finite: a NaN is refused here too).

    Raises
    ------
    FrameError
        Wrong size or a non-finite voltage.
    """
    if not payload:
        raise FrameError("COMMAND payload empty: expected a count and voltages")
    n = payload[0]
    _check_size("COMMAND", payload, 1 + 8 * n)
    volts = _unfloats(payload, 1, n)
    if not all(math.isfinite(v) for v in volts):
        raise FrameError(f"COMMAND voltages {volts}: expected finite values")
    return volts


# ------------------------------------------------------------------------ INFO
INFO_HEAD = struct.Struct("<dBBB")


@dataclass(frozen=True)
class Info:
    """What the firmware says of itself (the answer to HELLO)."""

    sample_period: float                              #: [s]
    n_positions: int
    n_velocities: int
    voltage_limits: tuple[tuple[float, float], ...]   #: per command entry, (low, high) [V]


def info_payload(info: Info) -> bytes:
    """INFO payload: Ts (f64), position, velocity and command counts (u8 each), then
    (low, high) per command entry (f64 each)."""
    flat = [x for pair in info.voltage_limits for x in pair]
    return INFO_HEAD.pack(info.sample_period, info.n_positions, info.n_velocities,
                          len(info.voltage_limits)) + _floats(flat)


def parse_info(payload: bytes) -> Info:
    """The :class:`Info` of an INFO payload (raises :class:`FrameError`)."""
    if len(payload) < INFO_HEAD.size:
        raise FrameError(f"INFO payload of {len(payload)} bytes: expected at least "
                         f"{INFO_HEAD.size}")
    ts, n_pos, n_vel, n_cmd = INFO_HEAD.unpack_from(payload)
    _check_size("INFO", payload, INFO_HEAD.size + 16 * n_cmd)
    flat = _unfloats(payload, INFO_HEAD.size, 2 * n_cmd)
    return Info(ts, n_pos, n_vel, tuple(zip(flat[0::2], flat[1::2], strict=True)))


# ---------------------------------------------------------------------- SAMPLE
SAMPLE_HEAD = struct.Struct("<QBBBBII")


@dataclass(frozen=True)
class SampleFrame:
    """One SAMPLE: the sensors at one acquisition instant, and the firmware's state."""

    stamp_ns: int                     #: acquisition time, wall clock [ns]
    positions: tuple[float, ...]      #: encoder angles [rad]
    velocities: tuple[float, ...]     #: tachometer speeds [rad/s]
    applied: tuple[float, ...]        #: the voltages the motors hold [V]
    flags: int = 0                    #: :data:`FLAG_WATCHDOG`
    watchdog_trips: int = 0           #: the firmware watchdog's trips so far
    missed_samples: int = 0           #: samples the firmware could not take in time


def sample_payload(s: SampleFrame) -> bytes:
    """SAMPLE payload: stamp (u64 ns), flags, position, velocity and voltage counts (u8
    each), watchdog trips and missed samples (u32 each), then the values (f64 each)."""
    return SAMPLE_HEAD.pack(s.stamp_ns, s.flags, len(s.positions), len(s.velocities),
                            len(s.applied), s.watchdog_trips % _SEQ_MOD,
                            s.missed_samples % _SEQ_MOD) + _floats(
        (*s.positions, *s.velocities, *s.applied))


def parse_sample(payload: bytes) -> SampleFrame:
    """The :class:`SampleFrame` of a SAMPLE payload (raises :class:`FrameError`)."""
    if len(payload) < SAMPLE_HEAD.size:
        raise FrameError(f"SAMPLE payload of {len(payload)} bytes: expected at least "
                         f"{SAMPLE_HEAD.size}")
    stamp, flags, n_pos, n_vel, n_volt, trips, missed = SAMPLE_HEAD.unpack_from(payload)
    n = n_pos + n_vel + n_volt
    _check_size("SAMPLE", payload, SAMPLE_HEAD.size + 8 * n)
    v = _unfloats(payload, SAMPLE_HEAD.size, n)
    return SampleFrame(stamp, v[:n_pos], v[n_pos:n_pos + n_vel], v[n_pos + n_vel:], flags,
                       trips, missed)


# -------------------------------------------------------------------- sequence
class SequenceTracker:
    """Counts lost and out-of-order frames of one sender from their sequence numbers.

    A gap of g numbers counts g lost frames; a number at or behind the last one
    (a duplicate or a late frame) counts as out of order and is to be dropped.
    :meth:`reset` starts over (the sender restarted).
    """

    def __init__(self) -> None:
        self.last: int | None = None
        self.lost = 0
        self.out_of_order = 0

    def reset(self) -> None:
        """Forget the last number: the next frame starts a new count."""
        self.last = None

    def accept(self, seq: int) -> bool:
        """Account for a frame numbered ``seq``; False: drop it (duplicate or late)."""
        if self.last is None:
            self.last = seq
            return True
        gap = (seq - self.last) % _SEQ_MOD
        if gap == 0 or gap >= _SEQ_MOD // 2:
            self.out_of_order += 1
            return False
        self.lost += gap - 1
        self.last = seq
        return True
