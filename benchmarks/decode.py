"""Decoding a bag's messages: the bag tools' decoder against the two others there are, and
the review of the whole bag.

    python benchmarks/decode.py [--bag DIR | --duration 60] [--repeat 3] [--json]

Without ``--bag`` it records one lock-step TRMS run of ``--duration`` rig seconds first
(``rig trms --mode lockstep --bag``). Every message of the bag is read once into memory,
then decoded by each option in turn (the best of ``--repeat`` passes, messages per
second): ``rosbags``' typesystem from the bag's own schemas (``rotor_bag/cdr.py``, what
``bag_review`` uses), ``mcap_ros2``'s decoder (also from the schemas), rclpy's C type
support (``deserialize_message``; needs the ROS venv). Then the wall time of
``bag_review DIR`` as a user runs it (start-up, read, decode, figures). The choice in
docs/recording.md was made on these figures (issue 26).
"""

from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from common import ROOT, best_of, emit
from lockstep import _env

from rotor_bag.cdr import decoder as rosbags_decoder

Raw = list[tuple[Any, Any, bytes]]     # (schema, channel, data) of every message


def record(duration: float, out: Path) -> Path:
    """One lock-step TRMS run recorded to ``out`` (a bag folder)."""
    domain = int(os.environ.get("ROS_DOMAIN_ID", 101 - os.getpid() % 10))
    subprocess.run([sys.executable, "-m", "rotor_compose.bringup.cli", "trms", "--mode",
                    "lockstep", "--duration", str(duration), "--bag", str(out)],
                   env=_env(domain), cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return out


def read_raw(bag: Path) -> Raw:
    """Every message's schema, channel and bytes, from the bag's MCAP files."""
    from mcap.reader import make_reader  # after the recording

    raw: Raw = []
    for path in sorted(bag.glob("*.mcap")) if bag.is_dir() else [bag]:
        with path.open("rb") as f:
            for schema, channel, message in make_reader(f).iter_messages():
                raw.append((schema, channel, bytes(message.data)))
    return raw


def _per_schema(raw: Raw, make: Callable[[Any], Callable[[bytes], Any]]) -> Callable[[], int]:
    """A pass decoding every message with a decoder made once per schema."""
    made: dict[int, Callable[[bytes], Any]] = {}
    for schema, _, _ in raw:
        if schema.id not in made:
            made[schema.id] = make(schema)

    def run() -> int:
        for schema, _, data in raw:
            made[schema.id](data)
        return len(raw)
    return run


def options(raw: Raw) -> dict[str, Callable[[], int]]:
    """The decoders there are here, each as a pass over ``raw``."""
    out = {"rosbags (rotor_bag.cdr, the tools')": _per_schema(
        raw, lambda s: rosbags_decoder(s.name, s.encoding, s.data, known=False))}
    try:
        from mcap_ros2.decoder import DecoderFactory  # optional
    except ImportError:
        pass
    else:
        factory = DecoderFactory()
        out["mcap_ros2 DecoderFactory"] = _per_schema(
            raw, lambda s: factory.decoder_for("cdr", s))
    try:
        from rclpy.serialization import deserialize_message  # optional
    except ImportError:
        pass
    else:
        def rclpy_for(schema: Any) -> Callable[[bytes], Any]:
            package, _, name = schema.name.split("/")
            cls = getattr(importlib.import_module(f"{package}.msg"), name)
            return lambda data: deserialize_message(data, cls)
        out["rclpy deserialize_message"] = _per_schema(raw, rclpy_for)
    return out


def review_seconds(bag: Path, repeat: int) -> float:
    """Best wall time of ``bag_review BAG`` [s]."""
    def run() -> None:
        subprocess.run([sys.executable, "-m", "rotor_compose.review.cli", str(bag)], cwd=ROOT,
                       check=True, stdout=subprocess.DEVNULL)
    return best_of(run, repeat)[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", type=Path, help="an existing bag folder (else one is recorded)")
    ap.add_argument("--duration", type=float, default=60.0,
                    help="rig seconds of the recorded run (without --bag)")
    ap.add_argument("--repeat", type=int, default=3, help="passes per option; the best counts")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bag = args.bag
        if bag is None:
            sys.stderr.write(f"decode: recording a {args.duration:g} s TRMS run...\n")
            bag = record(args.duration, Path(tmp) / "bag")
        raw = read_raw(bag)
        rows = [{"figure": "messages in the bag", "value": f"{len(raw):,}"}]
        for name, run in options(raw).items():
            sys.stderr.write(f"decode: {name}...\n")
            seconds = best_of(run, args.repeat)[0]
            rows.append({"figure": f"{name} [messages/s]",
                         "value": f"{len(raw) / seconds:,.0f}", "rate": len(raw) / seconds})
        t0 = time.perf_counter()
        rows.append({"figure": "bag_review of the bag, wall [s]",
                     "value": f"{review_seconds(bag, args.repeat):.2f}"})
        sys.stderr.write(f"decode: done in {time.perf_counter() - t0:.0f} s\n")
    emit(f"decoding a bag ({bag.name})", rows, args.json)


if __name__ == "__main__":
    main()
