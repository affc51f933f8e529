"""``trms_udp_firmware``: the emulated TRMS as a rig's firmware behind a UDP socket,
free of ROS: the "rig" side of the example driver (docs/drivers.md).

    trms_udp_firmware [--host 127.0.0.1] [--port 47800] [--params-file config/trms.yaml]
                      [-p initial.at_rest:=false ...] [--drop-every N] [--corrupt-every N]

It answers HELLO with INFO; from the first START on, its rig clock runs and it
streams one SAMPLE per sample period to its owner: the driver that said HELLO and
then START while it had none (the emulator's quantised encoders and tachometers,
stamped with the acquisition time on the wall clock, and the voltages it holds).
Only the owner's START, COMMAND, MOTORS_OFF, STOP and KEEPALIVE count; another
peer's START is REFUSED, its other frames ignored, as long as the owner holds it,
alive or dead, until a deliberate release: the owner's STOP, or SIGHUP to this
process (the operator, after a look at the rig). Other peers are answered at
most 5 times a second each and logged at most once per 5 s each. COMMAND sets
the voltages, MOTORS_OFF and STOP zero them. Its own watchdog, on rig time, zeroes the motors
``command_timeout`` after the last valid COMMAND: the second link of the safety
chain, which holds when the driver dies. ``--drop-every`` / ``--corrupt-every``
spoil every Nth SAMPLE on purpose (a lossy link). Exits 0 on SIGINT or SIGTERM,
motors off; 1 when the rig fails (a model that diverges), motors off; 2 on bad
arguments.
"""

from __future__ import annotations

import argparse
import logging
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rotor_base.bounded import load_yaml
from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, load_ros_params, split_params
from rotor_base.resources import default_config
from rotor_base.rt_sched import SchedParams, apply_realtime_priority
from rotor_plant.emulated import EmulatedHardware, reading_sample
from rotor_plant.plant_core import core_for
from rotor_plant.plant_params import PlantNodeParams
from rotor_plant.trms.rig import TrmsReading, TrmsRig, TrmsRigParams
from rotor_plant.trms.udp import frames as uf
from rotor_plant.trms.udp.errors import FrameError

LOG = logging.getLogger("trms_udp_firmware")
#: The default UDP port of the example link.
DEFAULT_PORT = 47800
# A peer other than the owner is answered (INFO, REFUSED) at most _ANSWER_RATE times a
# second, in bursts of _ANSWER_BURST, and logged at most once per _LOG_PERIOD with a
# count of what was not logged: a flood of HELLOs from a foreign port wrote an INFO line
# and sent a reply larger than the HELLO for each of 12 000 frames in 3 s, and cost the
# driver 530 samples.
_ANSWER_RATE = 5.0
_ANSWER_BURST = 5.0
_LOG_PERIOD = 5.0
# Peers remembered (their handshake, their rate limits); the least recently heard is
# forgotten first.
_MAX_PEERS = 64


class _Peer:
    """What the firmware remembers of a sender that is not its owner."""

    def __init__(self, now: float) -> None:
        self.said_hello = False        # answered INFO: the first half of the handshake
        self.tokens = _ANSWER_BURST
        self.refilled = now
        self.heard = now
        self.logged = -_LOG_PERIOD
        self.unlogged = 0
        self.seq = 0                   # of the frames sent to it

    def may_answer(self, now: float) -> bool:
        self.tokens = min(_ANSWER_BURST, self.tokens + (now - self.refilled) * _ANSWER_RATE)
        self.refilled = now
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class Firmware:
    """The firmware's loops around an emulated rig.

    The owner rule: START is taken only from a peer that said HELLO first (and was
    answered INFO) while the firmware has no owner; that peer is then its owner, and
    START, COMMAND, MOTORS_OFF, STOP and KEEPALIVE count only from it. Another peer's
    START is REFUSED, its other frames are ignored (counted in ``foreign_frames``),
    for as long as the owner holds it: a driver that dies (SIGKILL) holds it on, and
    its motors stay off by the watchdog. The owner is released only deliberately: by
    its STOP (the driver's close), or by the operator (:meth:`release`, SIGHUP to the
    process). Peers other than the owner are answered and logged rate-limited.

    Parameters
    ----------
    hw : EmulatedHardware
        The rig (its core's watchdog, on rig time, is the firmware's watchdog).
    sock : socket.socket
        Bound UDP socket.
    drop_every, corrupt_every : int
        Spoil every Nth SAMPLE (0: never): not sent / one byte flipped.
    """

    def __init__(self, hw: EmulatedHardware, sock: socket.socket, drop_every: int = 0,
                 corrupt_every: int = 0) -> None:
        self.hw = hw
        self.sock = sock
        self.drop_every = drop_every
        self.corrupt_every = corrupt_every
        self.stop = threading.Event()
        self.started = threading.Event()
        self.release_asked = threading.Event()
        self.peer: tuple[str, int] | None = None       # the owner
        self.peers: dict[tuple[str, int], _Peer] = {}
        self.seq = 0                 # of the frames to the owner (other peers: their own)
        self.rx = uf.SequenceTracker()
        self.frames_corrupt = 0
        self.foreign_frames = 0
        self.refused = 0
        self.samples_sent = 0
        self.failure = ""
        self._tx_lock = threading.Lock()

    def _send(self, ftype: uf.FrameType, payload: bytes, to: tuple[str, int],
              spoil: bool = False) -> None:
        # Frames are numbered per peer: an answer to another peer must not show as a
        # frame lost in the owner's sequence (a HELLO flood did, one per answer).
        with self._tx_lock:
            stranger = self.peers.get(to) if to != self.peer else None
            if stranger is None:
                data = uf.encode(ftype, self.seq, payload)
                self.seq += 1
            else:
                data = uf.encode(ftype, stranger.seq, payload)
                stranger.seq += 1
        if spoil:
            data = data[:12] + bytes([data[12] ^ 0x5A]) + data[13:]
        try:
            self.sock.sendto(data, to)
        except OSError as err:             # the driver's port is gone: keep the rig safe
            LOG.warning("send to %s failed: %s", to, err)

    def release(self) -> None:
        """Ask the receive loop to drop the owner (thread- and signal-safe): motors off,
        no more samples to it, the next peer to say HELLO and START owns the firmware."""
        self.release_asked.set()

    def _released(self) -> None:
        self.release_asked.clear()
        owner = self.peer
        self.hw.motors_off()
        self.peer = None
        if owner is None:
            LOG.info("release asked: no owner to release")
        else:
            LOG.warning("released %s:%d as asked: motors off, not streaming; the next "
                        "driver to say HELLO and START owns the rig", *owner)

    # ---------------------------------------------------------------- receive
    def serve(self) -> None:
        """Receive and act on frames until :attr:`stop` is set (the main thread)."""
        self.sock.settimeout(0.05)
        while not self.stop.is_set():
            if self.release_asked.is_set():
                self._released()
            try:
                data, addr = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            except OSError as err:
                LOG.error("receive failed: %s", err)
                continue
            try:
                frame = uf.decode(data)
                self.handle(frame, addr)
            except FrameError as err:
                self.frames_corrupt += 1
                LOG.debug("dropped a frame from %s: %s", addr, err)

    def _stranger(self, addr: tuple[str, int], now: float) -> _Peer:
        peer = self.peers.get(addr)
        if peer is None:
            if len(self.peers) >= _MAX_PEERS:
                del self.peers[min(self.peers, key=lambda a: self.peers[a].heard)]
            peer = self.peers[addr] = _Peer(now)
        peer.heard = now
        return peer

    @staticmethod
    def _log(peer: _Peer, now: float, level: int, text: str) -> None:
        """Log ``text`` about a peer at most once per _LOG_PERIOD (with a count of the
        frames not logged since)."""
        if now - peer.logged < _LOG_PERIOD:
            peer.unlogged += 1
            return
        more = f" ({peer.unlogged} more frames from it not logged)" if peer.unlogged else ""
        LOG.log(level, "%s%s", text, more)
        peer.logged, peer.unlogged = now, 0

    def _info(self) -> bytes:
        return uf.info_payload(uf.Info(self.hw.core.sample_period, 2, 2,
                                       self.hw.voltage_limits))

    def handle(self, frame: uf.Frame, addr: tuple[str, int]) -> None:
        """Act on one valid frame from ``addr`` (the owner rule: see the class)."""
        now = time.monotonic()
        if addr != self.peer:
            self._from_stranger(frame, addr, now)
            return
        if frame.type == uf.FrameType.HELLO:
            self._send(uf.FrameType.INFO, self._info(), addr)
            return
        if frame.type == uf.FrameType.START:
            self.rx.reset()                          # the owner restarts its stream
            self.rx.accept(frame.seq)
            return
        if not self.rx.accept(frame.seq):
            return
        if frame.type == uf.FrameType.COMMAND:
            volts = uf.parse_command(frame.payload)
            if len(volts) != len(self.hw.voltage_limits):
                raise FrameError(f"COMMAND with {len(volts)} voltages: expected "
                                 f"{len(self.hw.voltage_limits)}")
            self.hw.write(volts)                     # the rig clamps to its amplifier
        elif frame.type in (uf.FrameType.MOTORS_OFF, uf.FrameType.STOP):
            self.hw.motors_off()
            if frame.type == uf.FrameType.STOP:
                self.peer = None
                LOG.info("STOP from %s:%d: motors off, not streaming, no owner", *addr)

    def _from_stranger(self, frame: uf.Frame, addr: tuple[str, int], now: float) -> None:
        """A frame from a peer that is not the owner."""
        peer = self._stranger(addr, now)
        where = f"{addr[0]}:{addr[1]}"
        if frame.type == uf.FrameType.HELLO:
            peer.said_hello = True
            if peer.may_answer(now):
                self._send(uf.FrameType.INFO, self._info(), addr)
            self._log(peer, now, logging.INFO, f"HELLO from {where}")
            return
        if frame.type == uf.FrameType.START and self.peer is None and peer.said_hello:
            with self._tx_lock:              # its numbering goes on from its INFO
                self.seq = peer.seq
                del self.peers[addr]
                self.peer = addr
            self.rx.reset()
            self.rx.accept(frame.seq)
            if not self.started.is_set():
                self.hw.start_clock()
                self.started.set()
                LOG.info("rig clock started")
            LOG.info("START from %s: it owns the rig now; streaming to it", where)
            return
        if frame.type == uf.FrameType.START:
            self.refused += 1
            owner = self.peer
            why = (f"streaming to {owner[0]}:{owner[1]}, its owner (one driver at a time; "
                   "released by its STOP, or by SIGHUP to the firmware)" if owner is not None
                   else "no HELLO from this port before START: say HELLO first")
            if peer.may_answer(now):
                self._send(uf.FrameType.REFUSED, why.encode(), addr)
            self._log(peer, now, logging.WARNING, f"START from {where} refused: {why}")
            return
        self.foreign_frames += 1
        self._log(peer, now, logging.WARNING, f"{frame.type.name} from {where} ignored: not "
                  "the owner (START after HELLO makes a driver the owner)")

    # ---------------------------------------------------------------- samples
    def stream(self) -> None:
        """Take the rig's samples and send them to the driver (a thread of its own).
        A failure of the rig (a diverging model) stops the motors and the firmware."""
        try:
            self._stream()
        except Exception as err:
            self.failure = f"sample loop failed: {type(err).__name__}: {err}"
            self.hw.motors_off()
            LOG.error("%s: motors off, stopping", self.failure)
            self.stop.set()

    def _stream(self) -> None:
        while not self.started.wait(0.05):
            if self.stop.is_set():
                return
        core = self.hw.core
        while not self.stop.is_set():
            sample = self.hw.read_sample()
            peer = self.peer
            if sample is None or peer is None:
                continue
            self.samples_sent += 1
            k = self.samples_sent
            if self.drop_every and k % self.drop_every == 0:
                with self._tx_lock:
                    self.seq += 1                    # lost on the wire: a sequence gap
                continue
            frame = uf.SampleFrame(
                sample.stamp(), sample.angles, sample.speeds,
                tuple(float(v) for v in self.hw.applied_voltage()),
                uf.FLAG_WATCHDOG if core.watchdog_active else 0,
                core.counters.watchdog_trips, core.counters.missed_samples)
            self._send(uf.FrameType.SAMPLE, uf.sample_payload(frame), peer,
                       spoil=bool(self.corrupt_every and k % self.corrupt_every == 0))


def make_hardware(flat: dict[str, Any]) -> tuple[EmulatedHardware, int]:
    """The emulated TRMS of the firmware from flat parameters (config/trms.yaml layout)
    and its real-time priority. ``mode``, ``stop_after`` and the start-up waits belong
    to a plant node and are ignored: a rig's firmware runs until switched off.

    Raises
    ------
    ConfigError
        An unknown or invalid parameter.
    """
    sched_names = {"realtime_priority"}
    sched = build(SchedParams, {k: v for k, v in flat.items() if k in sched_names})
    rig_flat, node_flat = split_params(TrmsRigParams, {k: v for k, v in flat.items()
                                                       if k not in sched_names})
    node_flat = {k: v for k, v in node_flat.items()
                 if k not in ("mode", "stop_after", "wait_for_controller", "await_subscribers",
                              "lockstep_timeout", "diagnostics_rate")}
    node = build(PlantNodeParams, node_flat)
    rig_params = build(TrmsRigParams, rig_flat)
    rig = TrmsRig(rig_params, np.random.default_rng(node.seed))
    core = core_for(rig, 2, node.sensor_rate, node.plant_rate, node.command_timeout, 0.0,
                    rig_params.faults, node.seed, TrmsReading)

    return EmulatedHardware(core, reading_sample, rig.voltage_limits), sched.realtime_priority


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="trms_udp_firmware", description=__doc__.split("\n\n")[0],
                                 epilog="Frame format and watchdogs: docs/drivers.md.")
    ap.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: "
                    "this host only; another address lets any host that reaches it become "
                    "the owner while there is none)")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT,
                    help=f"UDP port to bind (default {DEFAULT_PORT})")
    ap.add_argument("--port-file", type=Path, metavar="PATH", help="once bound, write the "
                    "port to PATH (with --port 0, the kernel's choice: no race for a free "
                    "port; trms_udp_pair uses it)")
    ap.add_argument("--params-file", type=Path, help="the rig's parameters in trms_node's "
                    "layout (default: the package's config/trms.yaml)")
    ap.add_argument("-p", dest="overrides", action="append", default=[], metavar="NAME:=VALUE",
                    help="override one parameter, as trms_node takes it (repeatable)")
    ap.add_argument("--drop-every", type=int, default=0, metavar="N",
                    help="do not send every Nth sample frame (a lossy link; 0: never)")
    ap.add_argument("--corrupt-every", type=int, default=0, metavar="N",
                    help="flip a byte of every Nth sample frame (0: never)")
    return ap


def load_params(path: Path, overrides: Sequence[str]) -> dict[str, Any]:
    """Flat parameters of the file (trms_node's sections) with ``NAME:=VALUE`` overrides
    (values in YAML syntax, as rcl reads them)."""
    flat = load_ros_params(path, "trms_node")
    for item in overrides:
        name, sep, text = item.partition(":=")
        if not sep or not name:
            raise ConfigError(f"override {item!r}: expected NAME:=VALUE")
        try:
            flat[name] = load_yaml(text)
        except yaml.YAMLError as err:
            raise ConfigError(f"override {item!r}: value is not YAML ({err})") from err
    return flat


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``trms_udp_firmware``."""
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO,
                        format="[%(levelname)s] [%(created).6f] [%(name)s]: %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.set())
    if not 0 <= args.port <= 65535 or args.drop_every < 0 or args.corrupt_every < 0:
        print("trms_udp_firmware: --port must be 0-65535, --drop-every and --corrupt-every "
              ">= 0", file=sys.stderr)
        return 2
    try:
        hw, priority = make_hardware(load_params(args.params_file or default_config("trms.yaml"),
                                                 args.overrides))
    except ConfigError as err:
        print(f"trms_udp_firmware: refusing to start: {err}", file=sys.stderr)
        return 2
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((args.host, args.port))
    except OSError as err:
        print(f"trms_udp_firmware: cannot bind udp://{args.host}:{args.port}: {err.strerror}",
              file=sys.stderr)
        return 2
    host, port = sock.getsockname()
    if args.port_file is not None:
        # Written whole, then renamed: a reader never sees half a number.
        tmp = args.port_file.with_name(args.port_file.name + ".tmp")
        try:
            tmp.write_text(f"{port}\n", encoding="utf-8")
            tmp.replace(args.port_file)
        except OSError as err:
            print(f"trms_udp_firmware: cannot write --port-file {args.port_file}: {err}",
                  file=sys.stderr)
            sock.close()
            return 2
    fw = Firmware(hw, sock, args.drop_every, args.corrupt_every)
    fw.stop = stop
    signal.signal(signal.SIGHUP, lambda signum, frame: fw.release())
    if not host.startswith("127."):
        LOG.warning("bound to udp://%s:%d: any host that reaches this port may own the rig "
                    "while it has no owner (the owner rule is not authentication)", host, port)
    LOG.info("scheduling: %s", apply_realtime_priority(priority))
    streamer = threading.Thread(target=fw.stream, name="firmware-samples", daemon=True)
    streamer.start()
    LOG.info("firmware up on udp://%s:%d", host, port)
    try:
        fw.serve()
    finally:
        hw.motors_off()
        stop.set()
        streamer.join(timeout=2.0)
        sock.close()
        LOG.info("stopped: motors off (%d samples sent, %d corrupt frames received, "
                 "%d lost, %d STARTs refused, %d frames of other peers ignored)",
                 fw.samples_sent, fw.frames_corrupt, fw.rx.lost, fw.refused,
                 fw.foreign_frames)
    return 1 if fw.failure else 0


if __name__ == "__main__":
    sys.exit(main())
