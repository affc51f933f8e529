"""``make paper``: the papers' figures, from runs recorded over DDS and reviewed from bags.

    python -m rotor_compose.review.paper [--out runs/paper] [--duration S] [--reuse]

Runs, each with ``rig ... --mode lockstep --bag`` (plant, controller and
identifier as separate processes over Fast DDS, every topic recorded):

- TRMS ``pitch_disturbance`` and ``yaw_disturbance`` (paper Figs. 2 and 3);
- helicopter ``paper_comparison`` with the differential, integral and
  integral-with-disturbance identification schemes (paper Figs. 3-14).

Then reads each bag back (``rotor_bag``), draws the paper's figures
(``OUT/fig_*.png``) and writes the measured numbers of each figure
(``OUT/figures.json``, in the names of docs/figures.md) and an index
(``OUT/index.md``). docs/reproduction.md sets them beside the papers' words.
``--reuse`` reviews the bags already in ``OUT/bags`` instead of running again.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rotor_bag import paper_plots as pp
from rotor_bag.figures import review
from rotor_bag.plot import run_series
from rotor_bag.reader import BagError, read_bag
from rotor_base.resources import default_config


@dataclass(frozen=True)
class PaperRun:
    """One recorded run of the reproduction."""

    name: str
    rig: str
    scenario: str
    adaptation: str = "none"

    def command(self, bag: Path, duration: float | None) -> list[str]:
        """The ``rig`` command line that records it."""
        # The papers' controllers exactly (config/*_paper.yaml), not the engineered defaults.
        law = "tsmc" if self.rig == "trms" else "mfc"
        cmd = [sys.executable, "-m", "rotor_compose.bringup.cli", self.rig, "--scenario",
               self.scenario, "--mode", "lockstep", "--seed", "0", "--json", "--bag",
               str(bag), "--overwrite", "--controller-params",
               str(default_config(f"{law}_paper.yaml"))]
        if self.adaptation != "none":
            cmd += ["--adaptation", self.adaptation]
        if duration is not None:
            cmd += ["--duration", str(duration)]
        return cmd


RUNS = (PaperRun("trms_pitch", "trms", "pitch_disturbance"),
        PaperRun("trms_yaw", "trms", "yaw_disturbance"),
        *(PaperRun(f"heli_{a}", "heli3dof", "paper_comparison", a)
          for a in pp.HELI_FIGURES))


def record(run: PaperRun, bags: Path, duration: float | None, reuse: bool) -> Path:
    """Record one run over DDS (or reuse its bag); return the bag folder."""
    bag = bags / run.name
    if reuse and (bag / "metadata.yaml").exists():      # a bag that was closed
        sys.stderr.write(f"paper: reusing {bag}\n")
        return bag
    sys.stderr.write(f"paper: recording {run.name} ({run.rig} {run.scenario}"
                     f"{'' if run.adaptation == 'none' else ', ' + run.adaptation}) over "
                     "DDS, lock-step...\n")
    res = subprocess.run(run.command(bag, duration), capture_output=True, text=True,
                         check=False)
    try:
        summary = json.loads(res.stdout)
    except json.JSONDecodeError:
        summary = {}
    # rig exits 1 also when a node had to be ended at the end (exit -6 or -9: it did not
    # stop within 5 s of SIGINT, seen for rls_node on a loaded machine; --log has where
    # it was). The run and its bag
    # are complete then; say so and go on. Anything else is a failed run.
    late_stop = (res.returncode == 1 and summary and not summary.get("timed_out")
                 and bag.exists())
    if res.returncode != 0 and not late_stop:
        raise RuntimeError(f"rig failed for {run.name} (exit {res.returncode}): "
                           f"{res.stderr.strip()[-500:]}")
    if late_stop:
        sys.stderr.write(f"paper: {run.name}: run complete, but node exit codes "
                         f"{summary.get('exit_codes')}\n")
    return bag


def figures_of(run: PaperRun, bag_path: Path, out: Path) -> dict[str, Any]:
    """Draw a run's figures; return their measured numbers."""
    bag = read_bag(bag_path)
    rep = review(bag)
    fig = rep["rigs"][run.rig]
    common = {"bag": str(bag_path), "figures": {k: fig[k] for k in
                                                ("samples", "duration", "event_time",
                                                 "rms_error", "peak_error", "final_error",
                                                 "settling_time", "control_effort_rms",
                                                 "saturation_fraction") if k in fig}}
    if run.rig == "trms":
        number = 2 if run.scenario.startswith("pitch") else 3
        axis = "pitch" if number == 2 else "yaw"
        path = pp.trms_figure(bag, number, axis, out / f"fig_trms_{number}.png")
        return {f"TRMS Fig. {number}": {**common, "png": path.name}}
    s = run_series(bag, "heli3dof")         # decoded once for the run's figures
    f_el, f_tr, f_p1 = pp.HELI_FIGURES[run.adaptation]
    outs = {
        f"heli Fig. {f_el}": {**common, "png": pp.heli_output_figure(
            s, f_el, "elevation", out / f"fig_heli_{f_el:02d}.png").name},
        f"heli Fig. {f_tr}": {**common, "png": pp.heli_output_figure(
            s, f_tr, "travel", out / f"fig_heli_{f_tr:02d}.png").name},
        f"heli Fig. {f_p1}": {"bag": str(bag_path), "p1": pp.estimate_numbers(s, "p1"),
                              "at_bounds_p1_p10": pp.parameters_at_bounds(s),
                              "png": pp.heli_estimate_figure(
                                  s, f_p1, "p1", out / f"fig_heli_{f_p1:02d}.png").name}}
    if run.adaptation == "integral_disturbance":
        for name, number in pp.HELI_DISTURBANCE_FIGURES.items():
            outs[f"heli Fig. {number}"] = {
                "bag": str(bag_path), name: pp.estimate_numbers(s, name),
                "png": pp.heli_estimate_figure(s, number, name,
                                               out / f"fig_heli_{number:02d}.png").name}
    return outs


def _index(numbers: dict[str, Any]) -> str:
    lines = ["# The papers' figures, regenerated (`make paper`)", "",
             "Each run recorded over DDS (`rig --mode lockstep --bag`), figures drawn from "
             "the bag. docs/reproduction.md sets them beside the papers.", ""]
    for name, entry in numbers.items():
        lines.append(f"## {name}\n\n![{name}]({entry['png']})\n")
        lines.append("```\n" + json.dumps({k: v for k, v in entry.items() if k != "png"},
                                          indent=1) + "\n```\n")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``python -m rotor_compose.review.paper``."""
    ap = argparse.ArgumentParser(prog="paper", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/paper", help="output folder (default runs/paper)")
    ap.add_argument("--duration", type=float, help="shorten every run to S seconds (a quick "
                    "check; the paper's figures need the scenarios' full length)")
    ap.add_argument("--reuse", action="store_true", help="review the bags already in "
                    "OUT/bags instead of recording them again")
    ap.add_argument("--only", choices=[r.name for r in RUNS], action="append",
                    help="only this run (repeatable)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    bags = out / "bags"
    bags.mkdir(parents=True, exist_ok=True)
    numbers: dict[str, Any] = {}
    try:
        for run in RUNS:
            if args.only and run.name not in args.only:
                continue
            numbers.update(figures_of(run, record(run, bags, args.duration, args.reuse),
                                      out))
    except (RuntimeError, BagError, OSError) as err:
        sys.stderr.write(f"paper: {err}\n")
        sys.exit(1)
    numbers = dict(sorted(numbers.items(), key=lambda kv: (kv[0].split()[0],
                                                           int(kv[0].split()[-1]))))
    (out / "figures.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    (out / "index.md").write_text(_index(numbers), encoding="utf-8")
    sys.stderr.write(f"paper: wrote {len(numbers)} figures to {out}/ (fig_*.png), their "
                     f"numbers to {out}/figures.json, an index to {out}/index.md\n")


if __name__ == "__main__":
    main()
