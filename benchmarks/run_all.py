"""Run every benchmark and print one table (``make bench``).

    python benchmarks/run_all.py [--quick] [--json]

``--quick`` shortens the long runs (real time 20 s instead of 60 s, 200
Monte Carlo runs instead of 1000) for a first look; docs/performance.md
quotes the full run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from common import machine

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    plan = [("floor.py", ["--rounds", "2000", "--sleep-seconds", "10"] if args.quick else []),
            ("offline.py", []),
            ("montecarlo.py", ["--runs", "200"] if args.quick else []),
            ("chatter.py", ["--quick"] if args.quick else []),
            ("lockstep.py", ["--duration", "10" if args.quick else "30"]),
            ("realtime.py", ["--duration", "20" if args.quick else "60"]),
            ("decode.py", ["--duration", "20"] if args.quick else []),
            ("udp_driver.py", ["--scenarios", "pitch_disturbance"] if args.quick else [])]
    results = []
    for script, extra in plan:
        sys.stderr.write(f"bench: {script} {' '.join(extra)}...\n")
        out = subprocess.run([sys.executable, str(HERE / script), *extra, "--json"],
                             capture_output=True, text=True, timeout=1800, check=False)
        if out.returncode != 0:
            sys.stderr.write(f"bench: {script} failed:\n{out.stderr}\n")
            results.append({"benchmark": script, "error": out.stderr.strip()[-500:]})
            continue
        results.append(json.loads(out.stdout))
    if args.json:
        sys.stdout.write(json.dumps({"machine": machine(), "results": results}, indent=2)
                         + "\n")
        return
    m = machine()
    sys.stdout.write(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}\n")
    sys.stdout.write(f"{'benchmark / figure':68s} {'value':>16s}  goal\n")
    for r in results:
        if "error" in r:
            sys.stdout.write(f"{r['benchmark']}: FAILED\n")
            continue
        sys.stdout.write(f"{r['benchmark']}\n")
        for f in r["figures"]:
            sys.stdout.write(f"  {f['figure']:66s} {f['value']:>16s}  {f.get('goal', '')}\n")


if __name__ == "__main__":
    main()
