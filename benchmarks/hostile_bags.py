"""Time and peak RSS of ``bag_review`` and ``bag_repair`` on the issue's hostile bags,
at their full size, generated here (the tests' generators, test/test_hostile_bags.py).

    python benchmarks/hostile_bags.py [--json] [--only NAME ...]

The bags: a stored parameter that is a YAML alias bomb (9 levels of 9 aliases, the
issue's 386 KB file expands the same way); a 1 MB file of two 100 MB zstd chunks
of 6.7 million empty messages (inside the 200x expansion budget); the same with
six chunks for ``bag_repair``; a valid 300-sample run for the baseline. Each tool
runs in a process of its own with the default budget; the figures are its exit
code, its wall time and its peak RSS (``/usr/bin/time``), and its line on stderr.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from common import ROOT, emit

sys.path.insert(0, str(ROOT / "test"))

from test_hostile_bags import alias_bomb, empty_messages_bomb
from test_lying_bags import write_run


def measure(cmd: list[str]) -> dict[str, Any]:
    """Exit code, wall time [s], peak RSS [MiB] and last stderr line of one process.

    Measured by ``/usr/bin/time`` (a small process of its own: a child forked from this
    one would start from this one's peak, which holds the generated bags)."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as times:
        proc = subprocess.run(["/usr/bin/time", "-o", times.name, "-f", "%e %M", *cmd],
                              cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, check=False)
        seconds, kib = times.read().split()[-2:]
    lines = proc.stderr.strip().splitlines()
    return {"exit": proc.returncode, "seconds": float(seconds),
            "peak_rss_mib": round(int(kib) / 1024, 1), "line": lines[-1][:160] if lines else ""}


def bags(where: Path) -> dict[str, Path]:
    """The hostile bags of the issue, and a valid one."""
    per_chunk = 100 * 2**20 // 31                      # 31-byte empty message records
    return {
        "valid 300-sample run": write_run(where / "valid.mcap"),
        "alias bomb (9 x 9) under pitch_offset": write_run(
            where / "alias.mcap", params={"node": "/trms/tsmc_node",
                                          "parameters": alias_bomb(9, 9)}),
        "2 chunks of 100 MB, 6.7 M empty messages": empty_messages_bomb(
            where / "many2.mcap", 2, per_chunk, pad=1_100_000),
        "6 chunks of 100 MB, 20 M empty messages": empty_messages_bomb(
            where / "many6.mcap", 6, per_chunk, pad=3_300_000),
    }


def run(only: list[str]) -> list[dict[str, Any]]:
    """One row per bag and tool."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in bags(Path(tmp)).items():
            if only and not any(o in name for o in only):
                continue
            for tool, extra in (("rotor_compose.review.cli", []),
                                ("rotor_bag.repair", [str(Path(tmp) / "out.mcap"),
                                                      "--overwrite"])):
                m = measure([sys.executable, "-m", tool, str(path), *extra])
                label = "bag_review" if "review" in tool else "bag_repair"
                rows.append({"figure": f"{label}, {name} ({path.stat().st_size} B)",
                             "value": f"exit {m['exit']}, {m['seconds']} s, "
                             f"{m['peak_rss_mib']} MiB", "line": m["line"]})
    return rows


def main() -> None:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--only", nargs="*", default=[])
    args = ap.parse_args()
    rows = run(args.only)
    emit("hostile_bags", rows, args.json)
    if not args.json:
        for r in rows:
            sys.stdout.write(f"    {r['line']}\n")


if __name__ == "__main__":
    main()
