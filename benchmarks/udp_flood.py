"""What a HELLO flood from a foreign port costs the UDP example firmware's owner.

    python benchmarks/udp_flood.py [--seconds 3] [--rate 4000] [--json]

Starts ``trms_udp_firmware``, makes a plain socket its owner (HELLO, START, a
COMMAND every sample), and measures over ``--seconds`` of its stream, first
quiet, then with another socket sending HELLOs at ``--rate`` per second (the
issue's flood: 12 000 in 3 s): samples the owner received, samples sent and not
received (stamp grid minus the firmware's own ``missed_samples``), gaps in the
firmware's sequence numbers (what the driver counts as ``frames_lost``), samples
the firmware itself missed, INFO answers the flooder got, and the lines the
firmware logged. No ROS.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from common import emit

from rotor_compose.bringup.udp_pair import bound_port
from rotor_plant.trms.udp import frames as uf


class Owner:
    """The driver: HELLO, START, then a COMMAND per SAMPLE received."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self.fw = ("127.0.0.1", port)
        self.seq = 0

    def send(self, ftype: uf.FrameType, payload: bytes = b"") -> None:
        self.sock.sendto(uf.encode(ftype, self.seq, payload), self.fw)
        self.seq += 1

    def connect(self) -> None:
        while True:
            self.send(uf.FrameType.HELLO)
            try:
                if uf.decode(self.sock.recvfrom(2048)[0]).type == uf.FrameType.INFO:
                    break
            except TimeoutError:
                continue
        self.send(uf.FrameType.START)

    def stream(self, seconds: float) -> dict[str, int]:
        """Receive for ``seconds``: samples, lost frames, the firmware's missed samples."""
        rx = uf.SequenceTracker()
        samples, missed0, missed = 0, None, 0
        first = last = 0
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                frame = uf.decode(self.sock.recvfrom(2048)[0])
            except TimeoutError:
                continue
            if frame.type != uf.FrameType.SAMPLE or not rx.accept(frame.seq):
                continue
            s = uf.parse_sample(frame.payload)
            samples += 1
            first, last = first or s.stamp_ns, s.stamp_ns
            missed0 = s.missed_samples if missed0 is None else missed0
            missed = s.missed_samples - missed0
            self.send(uf.FrameType.COMMAND, uf.command_payload((1.0, 0.5)))
        grid = round((last - first) / 2e6) + 1
        return {"samples": samples, "frames_lost": rx.lost, "missed_samples": missed,
                "not_received": grid - samples - missed}


def flood(port: int, rate: float, stop: threading.Event, out: dict[str, int]) -> None:
    """HELLOs at ``rate`` per second from a port of its own; count the answers."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    hello = uf.encode(uf.FrameType.HELLO, 0)
    sent = answers = 0
    t0 = time.monotonic()
    while not stop.is_set():
        due = int((time.monotonic() - t0) * rate)
        while sent < due:
            try:
                sock.sendto(hello, ("127.0.0.1", port))
            except BlockingIOError:
                break
            sent += 1
        try:
            while True:
                sock.recvfrom(2048)
                answers += 1
        except BlockingIOError:
            pass
        time.sleep(0.001)
    out.update(sent=sent, answers=answers)
    sock.close()


def run(seconds: float, rate: float) -> list[dict[str, Any]]:
    """The figures: one row each, quiet and flooded."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "fw.log"
        with open(log, "wb") as f:
            fw = subprocess.Popen([sys.executable, "-m", "rotor_plant.trms.udp.firmware", "--port",
                                   "0", "--port-file", str(Path(tmp) / "port")], stdout=f,
                                  stderr=subprocess.STDOUT)
        try:
            port = bound_port(Path(tmp) / "port", fw, 120.0)
            owner = Owner(port)
            owner.connect()
            owner.stream(1.0)                                   # settle
            quiet = owner.stream(seconds)
            lines0 = len(log.read_text().splitlines())
            stop, counts = threading.Event(), {}
            t = threading.Thread(target=flood, args=(port, rate, stop, counts))
            t.start()
            flooded = owner.stream(seconds)
            stop.set()
            t.join()
            lines = len(log.read_text().splitlines()) - lines0
        finally:
            fw.send_signal(2)
            fw.wait(10)
    expected = round(seconds / 0.002)
    rows = []
    for label, r in (("quiet", quiet), (f"flood of {counts['sent']} HELLOs", flooded)):
        rows += [{"figure": f"{label}: samples received of {expected}", "value": r["samples"]},
                 {"figure": f"{label}: samples sent and not received",
                  "value": r["not_received"]},
                 {"figure": f"{label}: gaps in the sequence numbers (the driver's "
                  "frames_lost)", "value": r["frames_lost"]},
                 {"figure": f"{label}: samples the firmware missed",
                  "value": r["missed_samples"]}]
    rows += [{"figure": "flood: INFO answers to the flooder", "value": counts["answers"]},
             {"figure": "flood: lines the firmware logged", "value": lines}]
    return rows


def main() -> None:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rate", type=float, default=4000.0, help="HELLOs per second")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    emit("udp_flood", run(args.seconds, args.rate), args.json)


if __name__ == "__main__":
    main()
