"""Lock-step with a recorder: what waiting for the readers' acknowledgements costs, and
what it saves when the recorder is starved or frozen.

    python benchmarks/recorded_lockstep.py [--duration 20] [--freeze 4] [--json]

Runs ``rig trms --mode lockstep --bag`` with the plant's ``lockstep_acked`` off
(``--no-ack``) and on (rig's default when it records): the real-time factor (rig
time per wall second of the plant, from its log) and the samples the bag lacks
(``bag_review``'s ``lost_samples`` on encoders, tachometers, tsmc_state and /clock).
``--freeze S`` also stops the recorder (SIGSTOP) for S wall seconds a third of the
way into the run.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, emit
from lockstep import _env, _wall_of_plant

TOPICS = ("/trms/encoders", "/trms/tachometers", "/trms/tsmc_state", "/clock")


def _recorder_pid(bag: Path) -> int | None:
    for proc in Path("/proc").iterdir():
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if "rotor_bag.recorder_node" in cmd and str(bag) in cmd:
            return int(proc.name)
    return None


def run(duration: float, acked: bool, freeze: float, domain: int) -> dict[str, float]:
    """One recorded lock-step run: real-time factor and samples lost per topic."""
    env = _env(domain)
    with tempfile.TemporaryDirectory() as tmp:
        bag, log = Path(tmp) / "bag", Path(tmp) / "nodes.log"
        rig = subprocess.Popen([sys.executable, "-m", "rotor_compose.bringup.cli", "trms",
                                "--mode", "lockstep", "--duration", str(duration),
                                "--bag", str(bag), "--log", str(log),
                                *([] if acked else ["--no-ack"])],
                               env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
        if freeze > 0:
            # A third of the run at about 2.5x real time, after start-up.
            while "plant up" not in (log.read_text() if log.exists() else ""):
                time.sleep(0.05)
            time.sleep(duration / 7.5 + 1.0)
            pid = _recorder_pid(bag)
            if pid is not None:
                os.kill(pid, signal.SIGSTOP)
                time.sleep(freeze)
                os.kill(pid, signal.SIGCONT)
        rig.wait(900)
        review = subprocess.run([sys.executable, "-m", "rotor_bag.review", str(bag), "--json"],
                                env=env, capture_output=True, text=True, timeout=300,
                                check=False)
        topics = json.loads(review.stdout)["topics"]
        lost = sum(int(topics[t]["lost_samples"] or 0) for t in TOPICS if t in topics)
        lost += sum(round(duration * 500) - topics[t]["count"] for t in TOPICS if t in topics
                    if topics[t]["lost_samples"] == 0 and topics[t]["count"] < duration * 500)
        return {"rtf": duration / _wall_of_plant(log), "lost": lost}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="rig seconds per run")
    ap.add_argument("--freeze", type=float, default=0.0,
                    help="also freeze the recorder this many wall seconds mid-run")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    domain = int(os.environ.get("ROS_DOMAIN_ID", 150 + os.getpid() % 50))
    rows = []
    for freeze in ([0.0, args.freeze] if args.freeze > 0 else [0.0]):
        for acked in (False, True):
            r = run(args.duration, acked, freeze, domain)
            what = f"lockstep_acked {str(acked).lower()}" + (
                f", recorder frozen {freeze:g} s" if freeze else "")
            rows.append({"figure": f"{what}: real-time factor", "value": f"{r['rtf']:.2f}x",
                         "rtf": r["rtf"]})
            rows.append({"figure": f"{what}: samples lost (4 topics)", "value": r["lost"],
                         "goal": "0" if acked else ""})
    emit(f"recorded lock-step, TRMS + TSMC, {args.duration:g} s", rows, args.json)


if __name__ == "__main__":
    main()
