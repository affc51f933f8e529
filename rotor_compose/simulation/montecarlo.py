"""Monte Carlo runs of a closed loop: parameters drawn per run, figures per run, statistics.

    rotor_sim trms --runs 1000 [--jobs 2] [--dask [ADDRESS]] [--distributions F]
    rotor_sim trms --runs 100 --controller my_pkg.my_law:MyController

A run is defined by :class:`RunSpec` (plain data: the parameter files' flat
mappings, the drawn overrides, the scenario, the seed) and computed by
:func:`run_one`, a pure function of it. The local runner maps it over a
process pool; the Dask runner hands the same specs to a distributed
scheduler (a local cluster by default, or the one at ADDRESS); same specs,
same results. A user's controller is named in the spec (``law``, its ``module:Class``),
so each worker imports and builds it anew for each run: no state of one run reaches
the next, and run i is what ``rotor_sim trms --controller ... --seed SEED+i`` gives on
run i's drawn plant (Dask's workers must be able to import the module).

Distributions (config/trms_montecarlo.yaml) name plant parameters::

    model.k_fv: {uniform_rel: 0.1}      # nominal x U(0.9, 1.1)
    model.m_mr: {normal_rel: 0.03}      # nominal x (1 + N(0, 0.03))
    initial.pitch: {uniform: [-0.2, 0.2]}
    tachometers.noise_std: {normal: [0.5, 0.1]}   # mean, std
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from tqdm import tqdm

from rotor_base.bounded import load_yaml
from rotor_base.errors import ConfigError
from rotor_base.scenarios import Scenario

KINDS = ("uniform", "normal", "uniform_rel", "normal_rel")
FIGURES = ("settling_time", "peak_pitch", "peak_yaw", "rms_pitch", "rms_yaw",
           "saturation_fraction")


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, as plain (picklable) data."""

    index: int
    seed: int
    plant: Mapping[str, Any]
    controller: Mapping[str, Any]
    scenario: Scenario
    overrides: Mapping[str, float]
    law: str = ""          # a user's controller (module:Class) instead of TSMC


def load_distributions(path: str | Path) -> dict[str, tuple[str, Any]]:
    """Parameter name to ``(kind, argument)``.

    Raises
    ------
    ConfigError
        Missing file, bad YAML, unknown kind or a malformed argument.
    """
    try:
        tree = load_yaml(Path(path).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"distributions file '{path}': {err}") from err
    if not isinstance(tree, Mapping):
        raise ConfigError(f"distributions file '{path}': expected a mapping of parameters")
    out = {}
    for name, entry in tree.items():
        if not (isinstance(entry, Mapping) and len(entry) == 1 and next(iter(entry)) in KINDS):
            raise ConfigError(f"distribution of '{name}': expected one of {', '.join(KINDS)}")
        kind, arg = next(iter(entry.items()))
        ok = (isinstance(arg, (int, float)) and arg >= 0) if kind.endswith("_rel") else (
            isinstance(arg, list) and len(arg) == 2 and all(isinstance(a, (int, float))
                                                           for a in arg))
        if not ok:
            raise ConfigError(f"distribution of '{name}': {kind}: {arg!r} is not a valid "
                              "argument (a spread >= 0, or [a, b])")
        out[str(name)] = (kind, arg)
    return out


def draw(distributions: Mapping[str, tuple[str, Any]], nominal: Mapping[str, Any],
         rng: np.random.Generator) -> dict[str, float]:
    """One set of parameter values (in sorted name order, so draws are reproducible)."""
    out = {}
    for name in sorted(distributions):
        kind, arg = distributions[name]
        if kind.endswith("_rel"):
            if name not in nominal:
                raise ConfigError(f"distribution of '{name}': relative, but the parameter "
                                  "has no value in the plant's parameter file")
            base = float(nominal[name])
            factor = (rng.uniform(1 - arg, 1 + arg) if kind == "uniform_rel"
                      else 1 + rng.normal(0.0, arg))
            out[name] = base * float(factor)
        elif kind == "uniform":
            out[name] = float(rng.uniform(arg[0], arg[1]))
        else:
            out[name] = float(rng.normal(arg[0], arg[1]))
    return out


def make_specs(n: int, seed: int, plant: Mapping[str, Any], controller: Mapping[str, Any],
               scenario: Scenario, distributions: Mapping[str, tuple[str, Any]],
               law: str = "") -> list[RunSpec]:
    """The specs of ``n`` runs: run ``i`` has sensor seed ``seed + i`` and its own draws.

    ``law``: a user's controller (``module:Class``) instead of TSMC (whose parameters,
    ``controller``, it then leaves unused).
    """
    nominal = {**plant, **scenario.plant}
    return [RunSpec(i, seed + i, plant, controller, scenario,
                    draw(distributions, nominal, np.random.default_rng([seed, i])), law)
            for i in range(n)]


#: The counts of what the plant did with a user's controller's commands, per run.
LAW_COUNTERS = ("clamped_commands", "rejected_length", "rejected_nonfinite",
                "watchdog_trips", "unanswered_samples")


def run_one(spec: RunSpec) -> dict[str, Any]:
    """One TRMS run's figures (a pure function of the spec).

    Raises
    ------
    ConfigError
        The spec's ``law`` does not load or build.
    rotor_base.protocols.ControllerOutputError
        Its answer is not a command.
    """
    t0 = time.perf_counter()
    scenario = dataclasses.replace(spec.scenario, plant={**spec.scenario.plant,
                                                         **spec.overrides})
    if spec.law:
        from rotor_compose.simulation.any_controller import load_controller, simulate

        s = simulate(load_controller(spec.law), "trms", scenario, spec.seed,
                     spec.plant).summary
        counters = {k: s[k] for k in LAW_COUNTERS}
    else:
        from rotor_compose.simulation.trms_loop import run_closed_loop, setup_run, summarize

        setup = setup_run(spec.plant, spec.controller, scenario, spec.seed)
        s, counters = summarize(setup, run_closed_loop(setup)), {}
    return {"run": spec.index, "seed": spec.seed, **spec.overrides,
            "settling_time": s["settling_time"],
            "peak_pitch": s["peak_error"]["pitch"], "peak_yaw": s["peak_error"]["yaw"],
            "rms_pitch": s["rms_error"]["pitch"], "rms_yaw": s["rms_error"]["yaw"],
            "saturation_fraction": s["saturation_fraction"], **counters,
            "wall_time": time.perf_counter() - t0}


def progress_bar(total: int, label: str, enabled: bool | None = None) -> tqdm:
    """A tqdm progress bar of ``total`` runs on stderr.

    ``enabled=None``: shown only when stderr is a terminal (a log or a CI job
    gets no carriage-return noise); ``True``: always; ``False``: never.
    """
    return tqdm(total=total, desc=label, unit="run", file=sys.stderr, dynamic_ncols=True,
                disable=(not sys.stderr.isatty()) if enabled is None else not enabled)


def run_local(specs: Sequence[RunSpec], jobs: int, progress: tqdm,
              fn: Callable[[RunSpec], dict[str, Any]] = run_one) -> list[dict[str, Any]]:
    """Run the specs on ``jobs`` processes (1: in this process), results in spec order."""
    if jobs <= 1:
        out = []
        for spec in specs:
            out.append(fn(spec))
            progress.update(1)
        return out
    import multiprocessing

    ctx = multiprocessing.get_context("fork" if sys.platform != "win32" else "spawn")
    chunk = max(1, len(specs) // (jobs * 16))
    results: list[dict[str, Any]] = []
    with ctx.Pool(jobs) as pool:
        for r in pool.imap(fn, specs, chunksize=chunk):
            results.append(r)
            progress.update(1)
    return results


def run_dask(specs: Sequence[RunSpec], address: str | None, jobs: int, progress: tqdm,
             fn: Callable[[RunSpec], dict[str, Any]] = run_one) -> list[dict[str, Any]]:
    """Run the specs on a Dask distributed scheduler (local cluster when no address)."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as err:
        raise ConfigError("--dask needs the 'distributed' package (pip install distributed)"
                          ) from err
    cluster = None if address else LocalCluster(n_workers=jobs, threads_per_worker=1,
                                                processes=True, dashboard_address=None)
    client = Client(address or cluster)
    try:
        futures = client.map(fn, list(specs), pure=True)
        for _ in as_completed(futures):
            progress.update(1)
        return list(client.gather(futures))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def statistics(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, float | int]]:
    """Per figure: count of defined values, mean, std, min, 5/50/95th percentile, max."""
    out: dict[str, dict[str, float | int]] = {}
    for name in FIGURES:
        values = np.array([r[name] for r in rows if r[name] is not None], dtype=float)
        if not values.size:
            out[name] = {"count": 0}
            continue
        p5, p50, p95 = np.percentile(values, [5, 50, 95])
        out[name] = {"count": int(values.size), "mean": float(values.mean()),
                     "std": float(values.std()), "min": float(values.min()), "p5": float(p5),
                     "p50": float(p50), "p95": float(p95), "max": float(values.max())}
    return out


def format_statistics(title: str, stats: Mapping[str, Mapping[str, Any]], n: int) -> str:
    """The statistics table."""
    lines = [title, f"{'figure':22s}{'runs':>6s}{'mean':>10s}{'std':>10s}{'min':>10s}"
                    f"{'p5':>10s}{'p50':>10s}{'p95':>10s}{'max':>10s}"]
    for name, s in stats.items():
        if not s.get("count"):
            lines.append(f"{name:22s}{0:6d}  (not settled in any run)")
            continue
        lines.append(f"{name:22s}{s['count']:6d}" + "".join(
            f"{s[k]:10.4f}" for k in ("mean", "std", "min", "p5", "p50", "p95", "max")))
    unsettled = n - int(stats["settling_time"].get("count", 0))
    lines.append(f"runs not settled by the end: {unsettled} of {n}")
    return "\n".join(lines)


def write_table(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """The per-run table as CSV (columns: run, seed, the drawn parameters, the figures)."""
    import csv

    columns = list(dict.fromkeys(k for r in rows for k in r))
    with Path(path).open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)


def plot(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Histograms of the figures across runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6))
    for ax, name in zip(axes.ravel(), FIGURES, strict=True):
        values = [r[name] for r in rows if r[name] is not None]
        ax.hist(values, bins=40, color="tab:blue")
        ax.set_title(f"{name} ({len(values)} of {len(rows)} runs)")
    fig.suptitle("Monte Carlo: figures across runs")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
