"""Shared helpers of the benchmark scripts: timing, process CPU, output."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "system": platform.platform()}


def best_of(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, Any]:
    """Smallest wall time [s] of ``repeat`` calls, and the last result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def emit(name: str, rows: list[dict[str, Any]], as_json: bool) -> None:
    """Print the benchmark's figures: a table, or one JSON object."""
    if as_json:
        sys.stdout.write(json.dumps({"benchmark": name, "machine": machine(), "figures": rows},
                                    indent=2) + "\n")
        return
    sys.stdout.write(f"{name}\n")
    for r in rows:
        goal = f"  (goal {r['goal']})" if r.get("goal") else ""
        sys.stdout.write(f"  {r['figure']:58s} {r['value']:>12}{goal}\n")
