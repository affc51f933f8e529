"""``bag_review``: what happened in a recorded run.

    bag_review BAG [--json] [--plot FILE.png] [--csv DIR]

Prints the bag's summary (duration, topics, types, counts, rates, gaps) and
the control figures of each rig it recognises: TRMS regulation error (RMS,
peak, settling after each disturbance), helicopter tracking error (RMS, peak,
settling after each reference step) and the identifier's final estimates,
control effort, saturation time, watchdog trips. ``--json`` prints the same as
one object. A bag that was not closed (hard kill) is read up to its last
complete chunk and reported with exit code 3; a file that is not a readable
ROS 2 bag is one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rotor_bag.figures import review
from rotor_bag.reader import BagContents, BagError, decode, read_bag

EXIT_BAD_BAG = 2
EXIT_INCOMPLETE = 3


def _f(x: Any, unit: str = "", fmt: str = ".4f") -> str:
    return "-" if x is None else f"{x:{fmt}}{unit}"


def format_review(path: str, r: dict[str, Any]) -> str:
    """The human-readable report."""
    lines = [f"bag {path}: {r['messages']} messages over {r['duration']:.3f} s"
             + ("" if r["complete"] else f"  [INCOMPLETE: {r['problem']}]")]
    prov = r["provenance"]
    if prov:
        lines.append(f"  recorded {prov.get('recorded_at', '?')} by rotor-rig "
                     f"{prov.get('version', '?')} ({prov.get('git', '') or 'no git'})")
    lines.append(f"  {'topic':32s} {'type':38s} {'count':>7s} {'rate Hz':>9s} "
                 f"{'max gap s':>10s} {'gaps':>5s}")
    for topic, e in r["topics"].items():
        lines.append(f"  {topic:32s} {e['type']:38s} {e['count']:7d} "
                     f"{_f(e['rate'], fmt='.1f'):>9s} {_f(e['max_gap'], fmt='.4f'):>10s} "
                     f"{e['gaps']:5d}")
    if r["nodes"]:
        lines.append("  parameters stored for: " + ", ".join(r["nodes"]))
    for rig, fig in r["rigs"].items():
        lines.append(f"{rig}:")
        if "error" in fig:
            lines.append(f"  {fig['error']}")
            continue
        lines.append(f"  {fig['samples']} closed-loop samples over {fig['duration']:.3f} s")
        for key, label in (("rms_error", "rms error"), ("peak_error", "peak |error|")):
            lines.append(f"  {label:14s} " + ", ".join(f"{k} {_f(v)} rad"
                                                      for k, v in fig[key].items()))
        for ev in fig.get("events", ()):
            lines.append(f"  after t = {ev['event_time']:g} s: settling "
                         f"{_f(ev['settling_time'], ' s', '.3f')}")
        for st in fig.get("reference_steps", ()):
            lines.append(f"  {st['output']} step at {st['time']:.3f} s: settling "
                         f"{_f(st['settling_time'], ' s', '.3f')}")
        lines.append("  control effort (rms) " + ", ".join(f"{v:.3f} V"
                                                         for v in fig["control_effort_rms"]))
        lines.append(f"  saturated {fig['saturation_time']:.3f} s; watchdog trips "
                     f"{fig['watchdog_trips']}")
        for w in fig.get("faults", ()):
            lines.append(f"  fault {w['fault']} from {w['start']:g} s to {w['end']:g} s "
                         f"{w['values'] or ''}".rstrip())
        if fig.get("final_estimates"):
            est = fig["final_estimates"]
            lines.append("  final estimates: " + ", ".join(
                f"{k} {est[k]:.4g}" for k in est if k.startswith("p")))
    return "\n".join(lines)


def _flatten(msg: Any, prefix: str = "") -> dict[str, Any]:
    """A message as flat columns (arrays: one column per element)."""
    out: dict[str, Any] = {}
    fields = getattr(msg, "get_fields_and_field_types", None)
    if fields is None:
        return {prefix or "value": msg}
    for name in fields():
        value = getattr(msg, name)
        key = f"{prefix}{name}"
        if hasattr(value, "get_fields_and_field_types"):
            out.update(_flatten(value, key + "."))
        elif isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
            items = list(value)
            if items and hasattr(items[0], "get_fields_and_field_types"):
                for i, item in enumerate(items):
                    out.update(_flatten(item, f"{key}.{i}."))
            else:
                out.update({f"{key}.{i}": v for i, v in enumerate(items)})
        else:
            out[key] = value
    return out


def export_csv(bag: BagContents, directory: Path) -> list[Path]:
    """One CSV per topic (``log_time_ns`` and the flattened message fields)."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for topic in sorted(bag.messages):
        rows = [{"log_time_ns": t, **_flatten(m)} for t, m in decode(bag, topic)]
        if not rows:
            continue
        columns = list(dict.fromkeys(k for row in rows for k in row))
        path = directory / (topic.strip("/").replace("/", "__") + ".csv")
        with path.open("w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=columns)
            w.writeheader()
            w.writerows(rows)
        written.append(path)
    return written


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``bag_review``."""
    ap = argparse.ArgumentParser(prog="bag_review", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", help="the .mcap file")
    ap.add_argument("--json", action="store_true", help="print the report as one JSON object")
    ap.add_argument("--plot", metavar="FILE.png", help="draw the run into this image")
    ap.add_argument("--csv", metavar="DIR", help="export each topic as DIR/<topic>.csv")
    args = ap.parse_args(argv)
    try:
        bag = read_bag(args.bag)
        report = review(bag)
        if args.plot:
            from rotor_bag.plot import plot_run
            plot_run(bag, report, Path(args.plot))
        if args.csv:
            export_csv(bag, Path(args.csv))
    except BagError as err:
        sys.stderr.write(f"bag_review: {err}\n")
        sys.exit(EXIT_BAD_BAG)
    except OSError as err:
        sys.stderr.write(f"bag_review: {err.filename or ''}: {err.strerror}\n")
        sys.exit(EXIT_BAD_BAG)
    if args.json:
        sys.stdout.write(json.dumps(report, indent=2) + "\n")
    else:
        sys.stdout.write(format_review(args.bag, report) + "\n")
    if not bag.complete:
        sys.stderr.write(f"bag_review: {args.bag} is incomplete: {bag.problem}; "
                         "figures cover what was read\n")
        sys.exit(EXIT_INCOMPLETE)


if __name__ == "__main__":
    main()
