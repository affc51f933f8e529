"""``rotor_sim``: closed-loop runs in one process, without ROS.

    rotor_sim trms [--scenario pitch_disturbance] [--seed N] [--json] [--csv FILE]
    rotor_sim trms|heli3dof --controller my_pkg.my_law:MyController [--scenario ...] [--json]
    rotor_sim heli3dof [--scenario nominal] [--adaptation none|differential|integral|
                       integral_disturbance] [--compare] [--json] [--csv FILE]

Same plant core, controller core, identifier core, sensors and sample times as
the nodes; the order of operations is the lock-step handshake's, so ``rig
... --mode lockstep`` gives the same trajectory for the same scenario and
seed (for the helicopter with adaptation, see rotor_compose.simulation.heli_loop). ``--compare``
runs the helicopter with no adaptation and the three identification schemes
and prints the table of Sections 4-5. The figures are those of
docs/figures.md, under the same names as ``rig`` and ``bag_review`` print them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from rotor_base import registry
from rotor_base.errors import ConfigError, ModelError
from rotor_base.paramspec import load_ros_params
from rotor_base.protocols import ControllerOutputError
from rotor_base.resources import default_config
from rotor_base.scenarios import Scenario, load_scenarios, pick
from rotor_base.vocabulary import format_figures
from rotor_compose.simulation import heli_loop, trms_loop
from rotor_compose.simulation.heli_report import format_comparison, format_heli_summary


def format_summary(title: str, s: dict) -> str:
    """Human-readable summary of :func:`rotor_base.metrics.regulation_summary`, in the
    names of :mod:`rotor_base.vocabulary`."""
    return "\n".join([title, *format_figures(s)])


def add_run_arguments(ap: argparse.ArgumentParser) -> None:
    """The arguments ``rotor_sim`` and ``rig`` share: what to run, with which files."""
    ap.add_argument("rig", choices=registry.rig_choices(ap.error),
                    help="which rig (rotor_base/registry.py)")
    ap.add_argument("--scenario", help="scenario name from the rig's scenarios file, "
                    "config/<rig>_scenarios.yaml (default: pitch_disturbance for trms, "
                    "nominal for heli3dof)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    ap.add_argument("--duration", type=float, help="override the scenario's duration [s]")
    ap.add_argument("--params-file", help="plant parameters (default config/<rig>.yaml)")
    ap.add_argument("--controller-params", help="controller parameters (default "
                    "config/tsmc.yaml or config/mfc.yaml)")
    ap.add_argument("--identifier-params", help="heli3dof: identifier parameters "
                    "(default config/rls.yaml)")
    ap.add_argument("--adaptation", choices=heli_loop.ADAPTATIONS, default="none",
                    help="heli3dof: identification scheme (rig: starts rls_node), or none "
                    "(the controller keeps its nominal model)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")


def scenario_for(rig: str, name: str | None, duration: float | None) -> Scenario:
    """The named scenario of a rig (its default when ``name`` is None).

    Raises
    ------
    ConfigError
        An unknown rig or scenario.
    """
    entry = registry.rig_entry(rig)
    return pick(load_scenarios(default_config(entry.scenarios)),
                name or entry.default_scenario, duration)


def heli_setup(args: argparse.Namespace, scenario: Scenario,
               adaptation: str) -> heli_loop.HeliRunSetup:
    """One helicopter run's parameters from the command line's files."""
    return heli_loop.setup_run(
        load_ros_params(args.params_file or default_config("heli3dof.yaml"), "heli3dof_node"),
        load_ros_params(args.controller_params or default_config("mfc.yaml"), "mfc_node"),
        load_ros_params(args.identifier_params or default_config("rls.yaml"), "rls_node"),
        scenario, args.seed, adaptation)


def run_trms(args: argparse.Namespace, scenario: Scenario) -> None:
    """``rotor_sim trms``: our TSMC's own loop (compiled where it covers the run)."""
    setup = trms_loop.setup_run(
        load_ros_params(args.params_file or default_config("trms.yaml"), "trms_node"),
        load_ros_params(args.controller_params or default_config("tsmc.yaml"), "tsmc_node"),
        scenario, args.seed)
    t0 = time.perf_counter()
    run = trms_loop.run_closed_loop(setup)
    wall = time.perf_counter() - t0
    summary = {"scenario": scenario.name, "seed": args.seed,
               **trms_loop.summarize(setup, run), "wall_time": wall}
    emit_run(args, summary, run, trms_loop.COLUMNS, lambda: format_summary(
        f"rotor_sim trms, scenario {scenario.name}, seed {args.seed} ({wall:.2f} s wall)",
        summary))


def _run_any(args: argparse.Namespace, scenario: Scenario) -> None:
    from rotor_compose.simulation.any_controller import load_controller, simulate

    factory = load_controller(args.controller)
    t0 = time.perf_counter()
    try:
        res = simulate(factory, args.rig, scenario, args.seed, args.params_file)
    except ControllerOutputError as err:
        sys.stderr.write(f"rotor_sim: {args.controller}: {err}\n")
        sys.exit(1)
    wall = time.perf_counter() - t0
    summary = {"controller": args.controller, **res.summary, "wall_time": wall}
    counters = ("clamped_commands", "rejected_length", "rejected_nonfinite", "watchdog_trips",
                "unanswered_samples")
    from rotor_compose.bringup.rig_user import misbehaviour

    # What the controller did wrong, in rig's words (rig_user.misbehaviour), from the
    # plant core's counts: the same lines offline as over DDS.
    n = len(res.rows)
    rejected = summary["rejected_length"] + summary["rejected_nonfinite"]
    summary["controller_faults"] = misbehaviour({
        "commands_seen": n - summary["unanswered_samples"],
        "plant_counters": {"samples": n, "clamped": summary["clamped_commands"],
                           "commands_valid": n - summary["unanswered_samples"] - rejected,
                           **{k: summary[k] for k in ("rejected_length", "rejected_nonfinite",
                                                      "watchdog_trips")}}})
    emit_run(args, summary, res.rows, res.columns, lambda: "\n".join([
        format_summary(f"rotor_sim {args.rig} --controller {args.controller}, scenario "
                       f"{scenario.name}, seed {args.seed} ({wall:.2f} s wall)", summary),
        "  plant: " + ", ".join(f"{k} {summary[k]}" for k in counters),
        *(f"  controller: {line}" for line in summary["controller_faults"])]))


def run_heli(args: argparse.Namespace, scenario: Scenario) -> None:
    """``rotor_sim heli3dof``: our MFC and identifier's own loop."""
    schemes = heli_loop.ADAPTATIONS if args.compare else (args.adaptation,)
    summaries: list[dict[str, Any]] = []
    run = np.zeros((0, len(heli_loop.COLUMNS)))
    for scheme in schemes:
        setup = heli_setup(args, scenario, scheme)
        if args.compare:
            sys.stderr.write(f"rotor_sim: {scheme} ({len(summaries) + 1}/{len(schemes)})...\n")
        t0 = time.perf_counter()
        run = heli_loop.run_closed_loop(setup)
        wall = time.perf_counter() - t0
        summaries.append({"scenario": scenario.name, "seed": args.seed,
                          **heli_loop.summarize(setup, run), "wall_time": wall})
    if args.compare:
        title = (f"rotor_sim heli3dof --compare, scenario {scenario.name}, seed {args.seed}, "
                 f"{scenario.duration:g} s")
        emit_run(args, {"scenario": scenario.name, "runs": summaries}, None, (),
              lambda: format_comparison(title, summaries))
        return
    s = summaries[0]
    emit_run(args, s, run, heli_loop.COLUMNS, lambda: format_heli_summary(
        f"rotor_sim heli3dof, scenario {scenario.name}, seed {args.seed} "
        f"({s['wall_time']:.2f} s wall)", s))


def _run_montecarlo(args: argparse.Namespace, scenario: Scenario) -> None:
    import os

    from rotor_compose.simulation import montecarlo as mc

    dist = mc.load_distributions(args.distributions or default_config("trms_montecarlo.yaml"))
    if args.controller:     # refused here, once, not in every worker
        from rotor_compose.simulation.any_controller import load_controller

        load_controller(args.controller)
    specs = mc.make_specs(
        args.runs, args.seed,
        load_ros_params(args.params_file or default_config("trms.yaml"), "trms_node"),
        load_ros_params(args.controller_params or default_config("tsmc.yaml"), "tsmc_node"),
        scenario, dist, args.controller or "")
    jobs = args.jobs or os.cpu_count() or 1
    t0 = time.perf_counter()
    with mc.progress_bar(len(specs), f"rotor_sim: {args.runs} runs",
                         True if args.progress else None) as progress:
        try:
            rows = (mc.run_dask(specs, args.dask or None, jobs, progress)
                    if args.dask is not None else mc.run_local(specs, jobs, progress))
        except ControllerOutputError as err:
            sys.stderr.write(f"rotor_sim: {args.controller}: {err}\n")
            sys.exit(1)
    wall = time.perf_counter() - t0
    stats = mc.statistics(rows)
    if args.csv:
        mc.write_table(args.csv, rows)
        sys.stderr.write(f"rotor_sim: wrote {args.csv} (one row per run)\n")
    if args.plot:
        mc.plot(args.plot, rows)
        sys.stderr.write(f"rotor_sim: wrote {args.plot} (histograms of the figures)\n")
    engine = "dask" if args.dask is not None else f"{jobs} processes"
    summary = {"scenario": scenario.name, "runs": args.runs, "seed": args.seed,
               "controller": args.controller or "tsmc_node",
               "distributions": {k: list(v) for k, v in dist.items()}, "engine": engine,
               "wall_time": wall, "simulated_time": args.runs * scenario.duration,
               "statistics": stats}
    if args.controller:
        summary["plant_counts"] = {k: int(sum(r[k] for r in rows)) for k in mc.LAW_COUNTERS}
    who = f" --controller {args.controller}" if args.controller else ""
    counts = summary.get("plant_counts", {})

    def text() -> str:
        table = mc.format_statistics(
            f"rotor_sim trms{who} --runs {args.runs}, scenario {scenario.name} "
            f"({scenario.duration:g} s each), {engine}, {wall:.1f} s wall", stats, args.runs)
        return table + ("\nplant, over all runs: " + ", ".join(
            f"{k} {v}" for k, v in counts.items()) if counts else "")

    emit_run(args, summary, None, (), text)


def emit_run(args: argparse.Namespace, summary: dict[str, Any], run: np.ndarray | None,
             columns: Sequence[str], text: Any, prog: str = "rotor_sim") -> None:
    """Write a run as its command was asked: ``--csv`` the rows (named on stderr, as
    ``prog``), then ``--json`` the summary or else ``text()``, on stdout."""
    if args.csv and run is not None:
        np.savetxt(args.csv, run, delimiter=",", header=",".join(columns), comments="")
        sys.stderr.write(f"{prog}: wrote {args.csv} ({len(run)} samples, columns "
                         f"{', '.join(columns[:4])}, ...)\n")
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
    else:
        sys.stdout.write(text() + "\n")


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``rotor_sim``."""
    ap = argparse.ArgumentParser(prog="rotor_sim", description=__doc__.split("\n\n")[0],
                                 epilog="The figures, their names and definitions: "
                                 "docs/figures.md.")
    add_run_arguments(ap)
    ap.add_argument("--controller", metavar="MODULE:CLASS", help="run your controller "
                    "instead of ours (a class built from a ControllerContext, with "
                    "command_for(sample); docs/controllers.md); the figures are computed "
                    "from the contract's signals alone (heli3dof: against the scenario's "
                    "reference, which the context describes); with --runs (trms), each "
                    "run builds it anew")
    ap.add_argument("--compare", action="store_true", help="heli3dof: run no adaptation and "
                    "the three schemes, print the comparison table")
    ap.add_argument("--csv", help="write the per-sample trajectory to this CSV file (with "
                    "--runs: the per-run table)")
    mc = ap.add_argument_group("Monte Carlo (trms)")
    mc.add_argument("--runs", type=int, help="run N times, parameters drawn per run, "
                    "run i with seed SEED + i; prints statistics of the figures")
    mc.add_argument("--distributions", help="parameter distributions (default "
                    "config/trms_montecarlo.yaml)")
    mc.add_argument("--jobs", type=int, default=0, help="processes (default: one per core)")
    mc.add_argument("--dask", nargs="?", const="", metavar="ADDRESS", help="hand the runs "
                    "to Dask's distributed scheduler (a local cluster, or the scheduler at "
                    "ADDRESS, e.g. tcp://host:8786)")
    mc.add_argument("--plot", help="with --runs: histograms of the figures to this PNG")
    mc.add_argument("--progress", action="store_true", help="progress bar even when stderr "
                    "is not a terminal")
    args = ap.parse_args(argv)
    if args.runs is not None:
        if args.rig != "trms" or args.compare:
            ap.error("--runs is for trms (and not with --compare)")
        if args.runs < 1:
            ap.error(f"--runs {args.runs}: expected >= 1")
    if args.rig != "heli3dof" and (args.compare or args.adaptation != "none"
                                   or args.identifier_params):
        ap.error("--adaptation, --compare and --identifier-params are for heli3dof")
    if args.controller and (args.controller_params or args.adaptation != "none"
                            or args.compare or args.identifier_params):
        ap.error("--controller's parameters are its own (not --controller-params, which "
                 "are our controller's), and it runs without our identifier (--adaptation, "
                 "--compare, --identifier-params)")
    if args.compare and args.csv:
        ap.error("--csv writes one run; it does not combine with --compare")
    try:
        scenario = scenario_for(args.rig, args.scenario, args.duration)
        if args.runs is not None:
            _run_montecarlo(args, scenario)
            return
        if args.controller:
            _run_any(args, scenario)
            return
        law = registry.rig_entry(args.rig).default_law()
        if law.offline is None:     # the law's controller through the user's door
            args.controller = law.controller
            _run_any(args, scenario)
            return
        registry.resolve(law.offline)(args, scenario)
    except (ConfigError, ModelError) as err:
        sys.stderr.write(f"rotor_sim: {err}\n")
        sys.exit(2)


if __name__ == "__main__":
    main()
