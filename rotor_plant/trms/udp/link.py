"""The example driver's hardware: a rig's firmware at the other end of a UDP socket,
free of ROS. :class:`UdpLink` implements :class:`rotor_driver.kit.Hardware`;
``trms_udp_driver`` (:mod:`rotor_plant.trms.udp.driver_node`) puts it in the kit's shell.

A real serial driver differs only in the transport (a pyserial port, framing by
the length field instead of by datagram): docs/drivers.md.
"""

from __future__ import annotations

import contextlib
import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from rotor_base.paramspec import spec
from rotor_driver.kit import Sample
from rotor_plant.trms.udp import frames as uf
from rotor_plant.trms.udp.errors import FrameError, LinkError

#: While streaming, the driver sends a frame at least this often [s] (KEEPALIVE if
#: nothing else): the firmware holds its stream for the driver it hears from.
KEEPALIVE_PERIOD = 0.1


@dataclass(frozen=True)
class UdpDriverParams:
    """Parameters of ``trms_udp_driver`` (config/trms_udp.yaml)."""

    host: str = spec("127.0.0.1", "address of the rig's firmware")
    port: int = spec(47800, "UDP port of the rig's firmware", low=1, high=65535)
    mode: str = spec("realtime", "realtime only: a real rig cannot wait for its controller "
                     "(lock-step is the emulator's)", choices=("realtime",))
    command_timeout: float = spec(0.1, "the shell's watchdog: motors off after this long "
                                  "without a valid command [s]", low=0.001, high=60.0)
    link_timeout: float = spec(0.5, "no valid sample frame for this long: the link is dead, "
                               "motors off, ERROR, exit 1 [s] (after command_timeout the "
                               "shell has already stopped the motors)", low=0.01, high=60.0)
    connect_timeout: float = spec(30.0, "at start-up, wait this long for the firmware to "
                                  "answer HELLO [s]", low=0.1, high=600.0)
    diagnostics_rate: float = spec(2.0, "diagnostics rate [Hz]", low=0.1, high=100.0)
    wait_for_controller: bool = spec(False, "send START (the rig's clock and samples start) "
                                     "only once a controller is connected")
    await_subscribers: str = spec("", "comma-separated fully qualified node names that must "
                                  "also subscribe the samples before START")
    stop_after: float = spec(0.0, "end the run after this long of samples [s]: motors off, "
                             "STOP, exit 0; 0 = run until stopped", low=0.0, high=1e7)


class UdpLink:
    """A rig's firmware over UDP, as the kit's hardware interface.

    Parameters
    ----------
    host, port : str, int
        The firmware's address.
    voltage_limits : tuple of (float, float)
        What the driver accepts [V]; the firmware must report the same (INFO).
    sample_period : float
        Expected Ts [s]; the firmware must report the same.
    link_timeout : float
        No valid SAMPLE for this long [s]: :meth:`read_sample` raises :class:`LinkError`.
    connect_timeout : float
        :meth:`open` waits this long [s] for INFO.
    stop_after : float
        :attr:`finished` after this long of sample time [s] (0: never).
    cancelled : callable
        Polled while :meth:`open` waits: True gives up (a signal arrived).
    """

    def __init__(self, host: str, port: int,  # noqa: PLR0913, PLR0917 (the link's parameters)
                 voltage_limits: tuple[tuple[float, float], ...],
                 sample_period: float, link_timeout: float, connect_timeout: float,
                 stop_after: float = 0.0, n_positions: int = 2, n_velocities: int = 2,
                 cancelled: Callable[[], bool] = lambda: False) -> None:
        self.cancelled = cancelled
        self.hardware_id = f"udp://{host}:{port}"
        try:
            self.addr = (socket.gethostbyname(host), port)
        except OSError as err:
            raise LinkError(f"{self.hardware_id}: cannot resolve {host!r} ({err})") from err
        self.voltage_limits = voltage_limits
        self.sample_period = sample_period
        self.link_timeout = link_timeout
        self.connect_timeout = connect_timeout
        self.stop_after = stop_after
        self.n_pos, self.n_vel = n_positions, n_velocities
        self.finished = False
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # One short timeout for every receive (settimeout would also change it under a
        # send from another thread); _receive loops to its own deadline.
        self.sock.settimeout(0.02)
        self.rx = uf.SequenceTracker()
        self.frames_ok = 0
        self.frames_corrupt = 0
        self.streaming = False
        self.dead = ""
        self.last: uf.SampleFrame | None = None
        self._first_stamp = 0
        self._heard = time.monotonic()
        self._seq = 0
        self._sent = 0.0
        self._tx_lock = threading.Lock()

    # ---------------------------------------------------------------- frames
    def _send(self, ftype: uf.FrameType, payload: bytes = b"") -> None:
        with self._tx_lock:
            data = uf.encode(ftype, self._seq, payload)
            self._seq += 1
            self.sock.sendto(data, self.addr)
            self._sent = time.monotonic()

    def keepalive(self, now: float) -> None:
        """KEEPALIVE when nothing was sent for :data:`KEEPALIVE_PERIOD` while streaming
        (a driver with no controller yet still holds the firmware's stream)."""
        if self.streaming and not self.dead and now - self._sent >= KEEPALIVE_PERIOD:
            with contextlib.suppress(OSError):
                self._send(uf.FrameType.KEEPALIVE)

    def _receive(self, deadline: float) -> uf.Frame | None:
        """The next valid frame from the firmware before ``deadline`` (monotonic), or None.
        Corrupt frames are counted and skipped; so are duplicates and late ones."""
        while True:
            if time.monotonic() >= deadline:
                return None
            try:
                data, addr = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            except ConnectionRefusedError:
                continue                      # ICMP port unreachable: no firmware (yet)
            if addr != self.addr:
                continue                      # not our rig
            try:
                frame = uf.decode(data)
            except FrameError:
                self.frames_corrupt += 1
                continue
            if frame.type == uf.FrameType.INFO:
                self.rx.reset()
            if not self.rx.accept(frame.seq):
                continue
            self.frames_ok += 1
            return frame

    # ------------------------------------------------------------- interface
    def open(self) -> None:
        """HELLO until the firmware answers INFO; check it describes this rig.

        Raises
        ------
        LinkError
            No answer within ``connect_timeout``, or an INFO for another rig.
        InterruptedError
            ``cancelled()`` became true while waiting.
        """
        self.sock.bind((_local(self.addr[0]), 0))
        end = time.monotonic() + self.connect_timeout
        hellos = 0
        while time.monotonic() < end:
            if self.cancelled():
                raise InterruptedError(f"{self.hardware_id}: interrupted while waiting for "
                                       "the firmware's INFO")
            self._send(uf.FrameType.HELLO)
            hellos += 1
            frame = self._receive(min(end, time.monotonic() + 0.2))
            if frame is not None and frame.type == uf.FrameType.INFO:
                self._check_info(uf.parse_info(frame.payload))
                self._heard = time.monotonic()
                return
        raise LinkError(f"{self.hardware_id}: no answer to {hellos} HELLO frames within "
                        f"{self.connect_timeout:g} s ({self.frames_corrupt} corrupt frames "
                        "received; is trms_udp_firmware running there?)")

    def _check_info(self, info: uf.Info) -> None:
        want = (self.sample_period, self.n_pos, self.n_vel, self.voltage_limits)
        got = (info.sample_period, info.n_positions, info.n_velocities, info.voltage_limits)
        if not (math.isclose(got[0], want[0], rel_tol=1e-9) and got[1:] == want[1:]):
            raise LinkError(f"{self.hardware_id}: the firmware reports Ts {got[0]:g} s, "
                            f"{got[1]} encoders, {got[2]} tachometers, limits {got[3]}: "
                            f"expected {want[0]:g} s, {want[1]}, {want[2]}, {want[3]}")

    def start_stream(self) -> None:
        """START: the firmware streams samples to this socket from now on."""
        self._heard = time.monotonic()
        self._send(uf.FrameType.START)
        self.streaming = True

    def read_sample(self) -> Sample | None:
        """The next SAMPLE as a kit sample (stamp = the firmware's acquisition time).

        Raises
        ------
        LinkError
            No valid SAMPLE for ``link_timeout`` (firmware dead or frozen, cable out).
        """
        frame = self._receive(self._heard + self.link_timeout)
        if frame is None:
            self.dead = (f"link {self.hardware_id} dead: no valid sample frame for "
                         f"{time.monotonic() - self._heard:.3f} s")
            raise LinkError(self.dead)
        if frame.type == uf.FrameType.REFUSED:
            self.dead = (f"{self.hardware_id} refused START: "
                         f"{frame.payload.decode('utf-8', 'replace')}")
            raise LinkError(self.dead)
        if frame.type != uf.FrameType.SAMPLE:
            return None
        s = uf.parse_sample(frame.payload)
        if len(s.positions) != self.n_pos or len(s.velocities) != self.n_vel:
            raise LinkError(f"{self.hardware_id}: sample with {len(s.positions)} positions "
                            f"and {len(s.velocities)} velocities: expected {self.n_pos}, "
                            f"{self.n_vel}")
        self._heard = time.monotonic()
        self.last = s
        if not self._first_stamp:
            self._first_stamp = s.stamp_ns
        if self.stop_after > 0 and (s.stamp_ns - self._first_stamp) * 1e-9 >= (
                self.stop_after - 1e-9):
            self.finished = True
        return Sample.at(s.stamp_ns, s.positions, s.velocities)

    def write(self, volts: tuple[float, ...]) -> None:
        """COMMAND ``volts`` (validated and clamped by the shell)."""
        self._send(uf.FrameType.COMMAND, uf.command_payload(volts))

    def motors_off(self) -> None:
        """MOTORS_OFF (best effort on a dead link: the firmware's watchdog backs it up)."""
        with contextlib.suppress(OSError):
            self._send(uf.FrameType.MOTORS_OFF)

    def close(self) -> None:
        """STOP (motors off, no more samples to us), then close the socket."""
        with contextlib.suppress(OSError):
            self._send(uf.FrameType.STOP)
        self.sock.close()

    def applied_voltage(self) -> tuple[float, ...]:
        """The voltages the firmware last reported holding; NaN: not known (no sample
        yet, or the link is dead and the firmware's watchdog is all that is left)."""
        if self.last is None or self.dead:
            return (math.nan,) * len(self.voltage_limits)
        return self.last.applied

    def status(self) -> dict[str, str]:
        """Link counters and the firmware's state."""
        s = self.last
        out = {"link": self.dead or ("up" if self.streaming else "connected"),
               "frames_ok": str(self.frames_ok), "frames_corrupt": str(self.frames_corrupt),
               "frames_lost": str(self.rx.lost),
               "frames_out_of_order": str(self.rx.out_of_order),
               "last_frame_age": f"{time.monotonic() - self._heard:.3f}"}
        if s is not None:
            out.update({"firmware_watchdog_active": str(bool(s.flags & uf.FLAG_WATCHDOG)).lower(),
                        "firmware_watchdog_trips": str(s.watchdog_trips),
                        "missed_samples": str(s.missed_samples)})
        return out


def _local(host: str) -> str:
    """The local address to bind to reach ``host`` (loopback for a loopback firmware)."""
    return "127.0.0.1" if host.startswith("127.") else "0.0.0.0"
