"""``bag_review``: what happened in a recorded run.

    bag_review BAG [BAG ...] [--json] [--plot FILE.png] [--csv DIR]

A BAG is a bag folder (rosbag2's layout, ``metadata.yaml`` inside) or an
``.mcap`` file. Prints the bag's summary (recording span, topics, types,
counts, rates, lost samples, receive gaps) and the control figures of each rig
it recognises, in the names and definitions of docs/figures.md, the same as
``rig`` printed for the run: TRMS regulation error after the scenario's event
(RMS, peak, final, settling), helicopter tracking error over the run and
settling after each reference step, the identifier's final estimates, control
effort, saturation, watchdog trips. ``--json`` prints the same as one object.
Several bags: their figures side by side (``--plot``: the runs overlaid). A
bag that was not closed (hard kill) is read up to its last
complete chunk and reported with exit code 3, as is a bag some of whose
messages do not decode (they are skipped, counted and named); a path that is not
a readable ROS 2 bag, or whose contents contradict the topic contract (joint
names, state names, stored parameters), is one line on stderr and exit code 2.

The ``bag_review`` command is this review plus the fit of a plant model to an
identification run (``rotor_compose.review.cli``: the bag tools know no
model); ``python -m rotor_bag.review`` is the review without the fit.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rotor_bag import cdr
from rotor_bag.figures import BAND, review
from rotor_bag.prediction import Prediction, format_fit
from rotor_bag.reader import (
    BagContents,
    BagError,
    add_budget_arguments,
    budget_of,
    decode,
    read_bag,
)
from rotor_base import contract, registry
from rotor_base.vocabulary import BY_KEY, FIGURES, format_figures, value_text

EXIT_BAD_BAG = 2
EXIT_INCOMPLETE = 3


def _f(x: Any, unit: str = "", fmt: str = ".4f") -> str:
    return "-" if x is None else f"{x:{fmt}}{unit}"


def _run_title(r: dict[str, Any]) -> str:
    run = r.get("run") or {}
    if not run:
        return "run not described (recorded without rig --bag)"
    parts = [f"{k} {run[k]}" for k in ("rig", "scenario", "seed", "adaptation", "mode")
             if k in run]
    return ", ".join(parts)


def format_rig(rig: str, fig: dict[str, Any]) -> list[str]:
    """The printed figures of one rig of a bag (names of :mod:`rotor_base.vocabulary`)."""
    lines = [f"{rig}:"]
    if "error" in fig:
        return [*lines, f"  {fig['error']}"]
    lines += format_figures(fig)
    for d in fig.get("disturbances", ()):
        lines.append(f"  disturbance {d['axis']} {d['torque']:g} N m for {d['duration']:g} s "
                     f"at t = {d['time']:g} s")
    for st in fig.get("reference_steps", ()):
        # The tracking error's settling (the reference model is smooth: an error that
        # never left the band settled at once, 0 s; "-": not before the next step).
        lines.append(f"  {st['output']} reference step at {st['time']:.3f} s: tracking error "
                     f"within {BAND:g} rad after {_f(st['step_settling_time'], ' s', '.3f')}")
    lines.append(f"  watchdog trips: {fig['watchdog_trips']}")
    for w in fig.get("faults", ()):
        lines.append(f"  fault {w['fault']} from {w['start']:g} s to {w['end']:g} s "
                     f"{w['values'] or ''}".rstrip())
    if fig.get("final_estimates"):
        est = fig["final_estimates"]
        lines.append("  final estimates: " + ", ".join(
            f"{k} {est[k]:.4g}" for k in est if k.startswith("p")))
    return lines


def format_review(path: str, r: dict[str, Any]) -> str:
    """The human-readable report of one bag."""
    lines = [f"bag {path}: {r['messages']} messages; recording span "
             f"{r['recording_span']:.3f} s (first to last message received, start-up "
             "included)" + ("" if r["complete"] else f"  [INCOMPLETE: {r['problem']}]"),
             f"  {_run_title(r)}"]
    prov = r["provenance"]
    if prov:
        lines.append(f"  recorded {prov.get('recorded_at', '?')} by rotor-rig "
                     f"{prov.get('version', '?')} ({prov.get('git', '') or 'no git'})")
    lines.append(f"  {'topic':30s} {'type':36s} {'count':>7s} {'rate Hz':>8s} {'lost':>5s} "
                 f"{'max receive gap s':>18s}")
    for topic, e in r["topics"].items():
        lost = "-" if e["lost_samples"] is None else str(e["lost_samples"])
        lines.append(f"  {topic:30s} {e['type']:36s} {e['count']:7d} "
                     f"{_f(e['rate'], fmt='.1f'):>8s} {lost:>5s} "
                     f"{_f(e['max_receive_gap'], fmt='.4f'):>18s}")
    lines.append("  (lost: samples missing on the stamp grid; max receive gap: jitter of the "
                 "receive times, not loss; docs/figures.md)")
    if r["nodes"]:
        lines.append("  parameters stored for: " + ", ".join(r["nodes"]))
    for rig, fig in r["rigs"].items():
        lines += format_rig(rig, fig)
        ex = fig.get("excitation")
        if ex:
            lines.append(f"  identification run: {ex['kind']} excitation of +-{ex['amplitude']} V "
                         f"on the commands from {ex['start']:g} s to {ex['end']:g} s (seed "
                         f"{ex['seed']}); fit it with rotor_calibrate")
            how = (f"a new sign every {ex['bit_time']:g} s" if ex["kind"] == "prbs"
                   else f"{ex['n_sines']} sines")
            lo, hi = ex["band_hz"]
            lines.append(f"  excitation band {lo:g} .. {hi:.3g} Hz ({how}), faded in and out "
                         f"over {ex['ramp']:g} s")
        if fig.get("fit"):
            lines += format_fit(fig["fit"])
    return "\n".join(lines)


# The chatter figure's parts as the comparison table names them (docs/chatter.md).
CHATTER_LABELS = (("mean_abs_dv", "mean |dV| per sample"), ("p99_abs_dv", "p99 |dV|"),
                  ("max_abs_dv", "max |dV|"), ("large_step_fraction", "steps > 0.5 V"),
                  ("hf_rms", "rms above the cutoff"))


def _whole_run(c: dict[str, Any]) -> dict[str, Any]:
    return c.get("whole_run") or {}


def _chatter_value(c: dict[str, Any], part: str, motor: str) -> str:
    value = c.get(part, {}).get(motor)
    if part == "large_step_fraction" and value is not None:
        return _f(100.0 * value, fmt=".2f")
    return _f(value)


def _compare_rows(reports: Sequence[dict[str, Any]]) -> list[tuple[str, list[str]]]:
    """(label, one text per bag) of every figure that some bag of the comparison has."""
    rows: list[tuple[str, list[str]]] = [
        ("run", [_run_title(r) for r in reports]),
        ("recording span [s]", [f"{r['recording_span']:.3f}" for r in reports])]
    rig_names = list(dict.fromkeys(k for r in reports for k in r["rigs"]))
    for rig in rig_names:
        figs = [r["rigs"].get(rig, {}) for r in reports]
        for f in FIGURES:
            if f.scope != "run" or not any(f.key in g for g in figs):
                continue
            unit = f" [{f.unit}]" if f.unit else ""
            if f.per == "chatter":
                # A mapping of figures per motor (docs/chatter.md): one row per figure,
                # scope and motor (it was formatted as one number, and the comparison
                # crashed).
                for scope, pick in (("", lambda c: c), ("whole run ", _whole_run)):
                    for part, label in CHATTER_LABELS:
                        per_motor = list(dict.fromkeys(
                            m for g in figs
                            for m in pick(g.get(f.key) or {}).get(part, {})))
                        for m in per_motor:
                            rows.append((f"{rig} {f.label} {scope}{label} {m}"
                                         f"{' [%]' if part == 'large_step_fraction' else unit}",
                                         [_chatter_value(pick(g.get(f.key) or {}), part, m)
                                          for g in figs]))
                continue
            if f.per == "output":
                names = list(dict.fromkeys(n for g in figs for n in g.get(f.key, {})))
                after = " after the event" if f.key in ("rms_error", "peak_error") and any(
                    g.get("event_time") for g in figs) else ""
                for n in names:
                    rows.append((f"{rig} {f.label}{after} {n}{unit}",
                                 [value_text(f, g[f.key].get(n)) if f.key in g else "-"
                                  for g in figs]))
            elif f.per == "motor":
                width = max(len(g.get(f.key, ())) for g in figs)
                motors = registry.rig_entry(rig).contract.command_names
                for i in range(width):
                    motor = motors[i] if i < len(motors) else str(i + 1)
                    rows.append((f"{rig} {f.label} {motor}{unit}",
                                 [value_text(f, g[f.key][i]) if len(g.get(f.key, ())) > i
                                  else "-" for g in figs]))
            else:
                rows.append((f"{rig} {f.label}{unit}",
                             [value_text(f, g.get(f.key)) for g in figs]))
        rows += _fit_rows(rig, figs)
    return rows


def _fit_rows(rig: str, figs: Sequence[dict[str, Any]]) -> list[tuple[str, list[str]]]:
    """Rows of the fit figures: per model and signal, one text per bag ("-": not fitted)."""
    preds = [{p["model"]: p for p in (g.get("fit") or {}).get("predictions", ())
              if "error" not in p} for g in figs]
    rows: list[tuple[str, list[str]]] = []
    for model in dict.fromkeys(m for by_model in preds for m in by_model):
        first = next(by_model[model] for by_model in preds if model in by_model)
        for key in ("fit_rms_residual", "fit_percent"):
            f = BY_KEY[key]
            for channel, unit in first["units"].items():
                unit = unit if key == "fit_rms_residual" else "%"
                rows.append((f"{rig} {f.label} {channel} [{unit}], {model}",
                             [value_text(f, by_model[model][key].get(channel))
                              if model in by_model else "-" for by_model in preds]))
    return rows


def format_comparison(paths: Sequence[str], reports: Sequence[dict[str, Any]]) -> str:
    """The figures of several bags side by side, one column per bag."""
    rows = _compare_rows(reports)
    names = [Path(p).name or p for p in paths]
    width = max(12, *(len(n) + 2 for n in names),
                *(len(v) + 2 for _, vals in rows[1:] for v in vals))
    label_w = max(len(label) for label, _ in rows) + 2
    lines = [f"{len(paths)} bags compared:"]
    lines += [f"  [{k + 1}] {p}: {_run_title(r)}" for k, (p, r)
              in enumerate(zip(paths, reports, strict=True))]
    lines.append(" " * label_w + "".join(f"{f'[{k + 1}]':>{width}s}" for k in range(len(names))))
    for label, vals in rows[1:]:
        lines.append(f"{label:{label_w}s}" + "".join(f"{v:>{width}s}" for v in vals))
    return "\n".join(lines)


def _cell(value: Any) -> Any:
    # A ROS byte (DiagnosticStatus.level) arrives as bytes: write the number.
    if isinstance(value, (bytes, bytearray)):
        return int.from_bytes(value, "little") if len(value) <= 8 else value.hex()
    return value


def _flatten(msg: Any, prefix: str = "") -> dict[str, Any]:
    """A message as flat columns (arrays: one column per element)."""
    out: dict[str, Any] = {}
    names = cdr.fields(msg)
    if names is None:
        return {prefix or "value": _cell(msg)}
    for name in names:
        value = getattr(msg, name)
        key = f"{prefix}{name}"
        if cdr.fields(value) is not None:
            out.update(_flatten(value, key + "."))
        elif isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
            items = value.tolist() if hasattr(value, "tolist") else list(value)
            if items and cdr.fields(items[0]) is not None:
                for i, item in enumerate(items):
                    out.update(_flatten(item, f"{key}.{i}."))
            else:
                out.update({f"{key}.{i}": _cell(v) for i, v in enumerate(items)})
        else:
            out[key] = _cell(value)
    return out


def _stamp_s(msg: Any) -> float:
    return int(msg.header.stamp.sec) + int(msg.header.stamp.nanosec) * 1e-9


def _rows(topic: str, ros_type: str, msgs: list[tuple[int, Any]]) -> list[dict[str, Any]]:
    """CSV rows of one topic: named columns for the contract's types.

    JointState: ``stamp`` [s] and one column per joint (``pitch``, ``yaw``: the
    position), ``<joint>.velocity`` and ``<joint>.effort`` where filled;
    ``motor_voltage``: one column per motor (``main``, ``tail``); DiagnosticArray:
    one row per status with its ``level`` as a number and one column per key;
    any other type: its flattened fields.
    """
    rows: list[dict[str, Any]] = []
    commands = {f"{c.namespace}/{contract.TOPIC_MOTOR_VOLTAGE}": c.command_names
                for c in (contract.TRMS, contract.HELI3DOF)}
    for log_time, m in msgs:
        row: dict[str, Any] = {"log_time_ns": log_time}
        if ros_type == "sensor_msgs/msg/JointState":
            row["stamp"] = _stamp_s(m)
            for i, name in enumerate(m.name):
                for field in ("position", "velocity", "effort"):
                    values = getattr(m, field)
                    if len(values) > i:
                        row[name if field == "position" else f"{name}.{field}"] = values[i]
            rows.append(row)
        elif ros_type == "std_msgs/msg/Float64MultiArray" and topic in commands:
            names = commands[topic]
            row.update({names[i] if i < len(names) else f"data.{i}": v
                        for i, v in enumerate(m.data)})
            rows.append(row)
        elif ros_type == "diagnostic_msgs/msg/DiagnosticArray":
            for st in m.status:
                rows.append({**row, "stamp": _stamp_s(m), "name": st.name,
                             "level": _cell(st.level), "message": st.message,
                             "hardware_id": st.hardware_id,
                             **{kv.key: kv.value for kv in st.values}})
        else:
            rows.append({**row, **_flatten(m)})
    return rows


def export_csv(bag: BagContents, directory: Path) -> list[Path]:
    """One CSV per topic (``log_time_ns`` and named columns, see :func:`_rows`)."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for topic in sorted(bag.messages):
        rows = _rows(topic, bag.types[topic], decode(bag, topic))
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


#: What a composition adds to the review of one bag (``rotor_compose.review.cli``: the
#: fit of a plant model): called with the bag's path, its contents, its report (which it
#: may extend, JSON-ready) and the parsed arguments; returns the predictions to draw.
Extension = Callable[[str, BagContents, dict[str, Any], argparse.Namespace],
                     list[Prediction]]


def parser(prog: str = "bag_review", description: str | None = None
           ) -> argparse.ArgumentParser:
    """The command line of the review (a composition adds its options to it)."""
    ap = argparse.ArgumentParser(prog=prog, description=description or __doc__.split("\n\n")[0],
                                 epilog="The figures, their names and definitions: "
                                 "docs/figures.md.")
    ap.add_argument("bags", nargs="+", metavar="BAG", help="a bag: its folder (rosbag2 "
                    "layout) or its .mcap file; several bags are compared side by side")
    ap.add_argument("--json", action="store_true", help="print the report as one JSON object "
                    "(several bags: a list)")
    ap.add_argument("--plot", metavar="FILE.png", help="draw the run into this image "
                    "(several bags: overlaid)")
    ap.add_argument("--csv", metavar="DIR", help="export each topic as DIR/<topic>.csv "
                    "(several bags: DIR/<bag>/<topic>.csv)")
    add_budget_arguments(ap)
    return ap


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``python -m rotor_bag.review`` (``bag_review`` without a model's fit)."""
    run(parser().parse_args(argv))


def run(args: argparse.Namespace, extend: Extension | None = None,
        prog: str = "bag_review") -> None:
    """Review the bags of ``args`` (see :func:`parser`), print, exit with the review's code.

    ``extend`` adds to each bag's report (see :data:`Extension`); its
    ``BagError`` and ``OSError`` end the review like the bag's own.
    """
    bags: list[BagContents] = []
    reports: list[dict[str, Any]] = []
    predictions: list[list[Prediction]] = []
    try:
        budget = budget_of(args)
        for path in args.bags:
            bag = read_bag(path, budget=budget)
            bags.append(bag)
            reports.append(review(bag))
            predictions.append(extend(path, bag, reports[-1], args) if extend else [])
        written = _write_files(args, bags, reports, predictions)
    except BagError as err:
        sys.stderr.write(f"{prog}: {err}\n")
        sys.exit(EXIT_BAD_BAG)
    except registry.RegistryError as err:       # a rig's plugin that does not load
        sys.stderr.write(f"{prog}: {err}\n")
        sys.exit(2)
    except OSError as err:
        sys.stderr.write(f"{prog}: {err.filename or ''}: {err.strerror}\n")
        sys.exit(EXIT_BAD_BAG)
    if args.json:
        payload: Any = reports[0] if len(reports) == 1 else reports
        sys.stdout.write(json.dumps(payload, indent=2) + "\n")
    elif len(reports) == 1:
        sys.stdout.write(format_review(args.bags[0], reports[0]) + "\n")
    else:
        sys.stdout.write(format_comparison(args.bags, reports) + "\n")
    for text in written:
        sys.stderr.write(f"{prog}: wrote {text}\n")
    if _say_partial(args.bags, bags, prog):
        sys.exit(EXIT_INCOMPLETE)


def _write_files(args: argparse.Namespace, bags: list[BagContents],
                 reports: list[dict[str, Any]], predictions: list[list[Prediction]]
                 ) -> list[str]:
    """The plot and the CSV files asked for; what was written, in words."""
    written = []
    if args.plot:
        from rotor_bag.plot import plot_compare, plot_run
        if len(bags) == 1:
            plot_run(bags[0], reports[0], Path(args.plot), predictions[0])
        else:
            plot_compare(bags, reports, [Path(p).name for p in args.bags], Path(args.plot))
        written.append(f"{args.plot} (plot)")
    if args.csv:
        for path, bag in zip(args.bags, bags, strict=True):
            out = Path(args.csv) if len(bags) == 1 else Path(args.csv) / Path(path).stem
            files = export_csv(bag, out)
            written.append(f"{len(files)} CSV files in {out}/ (one per topic)")
    return written


def _say_partial(paths: Sequence[str], bags: list[BagContents], prog: str) -> bool:
    """Say which bags were read only in part; whether any was."""
    partial = False
    for path, bag in zip(paths, bags, strict=True):
        if bag.undecodable:
            counts = ", ".join(f"{t} {n}" for t, n in sorted(bag.skipped.items()))
            sys.stderr.write(f"{prog}: {path}: {bag.undecodable} messages do not decode "
                             f"and were skipped ({counts}); figures cover the rest\n")
        if not bag.complete:
            sys.stderr.write(f"{prog}: {path} is incomplete: {bag.problem}; "
                             "figures cover what was read\n")
        partial = partial or bool(bag.undecodable) or not bag.complete
    return partial


if __name__ == "__main__":
    main()
