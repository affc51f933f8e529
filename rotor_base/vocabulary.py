"""One vocabulary for the figures of a run: one name, one unit, one definition each.

``rig``, ``rotor_sim`` and ``bag_review`` compute a run's figures with
:func:`rotor_base.metrics.regulation_summary`, key them in their JSON by
:attr:`Figure.key` and print them with :attr:`Figure.label`, from the table
:data:`FIGURES`; ``docs/figures.md`` is generated from the same table
(``python -m rotor_base.vocabulary > docs/figures.md``; a test checks it is up
to date). A new figure is one :class:`Figure` entry here and its computation
in :mod:`rotor_base.metrics`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Figure:
    """A figure of a run as every tool names, prints and documents it.

    Attributes
    ----------
    key : str
        Name in the JSON of every tool.
    label : str
        Name in the printed summaries.
    unit : str
        Unit of the printed value ("" for counts).
    per : str
        ``"output"`` (a mapping output name -> value), ``"motor"`` (a list, one
        per motor command) or ``""`` (one number).
    definition : str
        What it is, exactly (docs/figures.md).
    scale : float
        Printed value = stored value * scale (fractions printed as %).
    fmt : str
        Format of the printed value.
    scope : str
        ``"run"`` (closed-loop figures), ``"bag"`` (a recording's topic figures),
        ``"fit"`` (a model's prediction of an identification run, ``bag_review``) or
        ``"step"`` (per reference step, ``bag_review``).
    """

    key: str
    label: str
    unit: str
    per: str
    definition: str
    scale: float = 1.0
    fmt: str = ".4f"
    scope: str = "run"


FIGURES: tuple[Figure, ...] = (
    Figure("samples", "closed-loop samples", "", "",
           "Samples that have both the measurement and the controller's answer to it "
           "(joined by sample stamp).", fmt="d"),
    Figure("duration", "duration", "s", "",
           "Time from the first to the last closed-loop sample, by sample stamp "
           "(a 12 s run at 2 ms has 6000 samples and lasts 11.998 s). Not the recording's "
           "span: see `recording_span`.", fmt=".3f"),
    Figure("event_time", "event at", "s", "",
           "The scenario's event (the disturbance pulse of `pitch_disturbance` at 2 s; 0 "
           "without one) from which the figures marked *after the event* are taken; the "
           "time axis starts at the first closed-loop sample.", fmt="g"),
    Figure("settling_time", "settling time", "s", "",
           "Time from `event_time` until every output's |error| stays within `band` to the "
           "end of the run; none (*not settled*) if it is outside at the last sample.",
           fmt=".3f"),
    Figure("band", "settling band", "rad", "",
           "Half-width of the settling band (0.02 rad).", fmt="g"),
    Figure("rms_error", "rms error", "rad", "output",
           "sqrt(mean(error^2)) over the samples from `event_time` to the end of the run "
           "(the whole run when `event_time` is 0). TRMS: error = angle minus the hover "
           "set point (pitch, yaw); helicopter: error = reference-model output minus "
           "measured output (elevation e1, travel e2)."),
    Figure("peak_error", "peak |error|", "rad", "output",
           "max |error| over the samples from `event_time` to the end of the run."),
    Figure("final_error", "final |error|", "rad", "output",
           "max |error| over the last second of the run."),
    Figure("control_effort_rms", "control effort (rms)", "V", "motor",
           "sqrt(mean(v^2)) of each motor command over the whole run (TRMS main, tail; "
           "helicopter front, back).", fmt=".3f"),
    Figure("saturation_fraction", "saturated", "% of samples", "",
           "Share of the closed-loop samples whose command is at an actuator limit (TRMS "
           "+-2.5 V, helicopter 0..5 V), whoever clipped it, whole run. Any controller's "
           "(`--controller`, `simulate`, `bag_review` of its bag): the command the plant "
           "holds, at or beyond a limit, the same rule in every tool (the scorecard grades "
           "every row, ours too, by it); our controllers' in `rotor_sim`, `rig` and their "
           "bags: their own flag, the law asked beyond the limits (TSMC: before its "
           "command shaping, so it counts samples whose shaped command stays inside).",
           scale=100.0, fmt=".1f"),
    Figure("guarded_fraction", "law guarded", "% of samples", "",
           "Helicopter: share of the samples where the model-following law hit one of "
           "its guards (cos(theta) or total thrust near 0), whole run.", scale=100.0,
           fmt=".1f"),
    Figure("chatter", "command chatter", "V", "chatter",
           "How much the motor commands shake, per motor (docs/chatter.md), from the steps "
           "|V(k) - V(k-1)| between consecutive samples: `mean_abs_dv`, their mean [V per "
           "sample]; `p99_abs_dv` and `max_abs_dv`, their 99th percentile and largest "
           "[V]; `large_step_fraction`, the share of the steps above `step_threshold` "
           "(0.5 V) [-, printed in %]; and `hf_rms`, the RMS of the command above "
           "`cutoff_hz` (25 Hz) [V]. Taken over the holding phases (TRMS: before the event "
           "and from settling on; helicopter: the whole run; `windows`: those spans, "
           "[start, end) in s, a span that runs to the end of the run ending 1 s after its "
           "last sample so that the half-open span holds it) and, under `whole_run`, over "
           "the whole run, transients included (the scorecard's columns `hf_*` are the "
           "holding phases' RMS above 25 Hz, `dV_*`, `p99_*`, `max_*`, `big_*` the whole "
           "run's mean, p99, max |dV| and share of steps above 0.5 V, `*_m` main, `*_t` "
           "tail). `rotor_base.metrics.chatter_summary`."),
    Figure("reference_steps", "reference step", "s", "",
           "Helicopter, `bag_review` only: for each step of the square waves (23) "
           "(elevation `u_M1`, travel `u_M2`), its `time` and `step_settling_time`, the time "
           "from the step until the tracking error (the reference model's output minus the "
           "reading) stays within the band (0.02 rad) until the next step or the end of the "
           "run. The reference model is smooth (poles at -1), so a controller that tracks it "
           "well never leaves the band: 0 s. `-` (null): not within the band before the "
           "next step or the end.", scope="step"),
    Figure("recording_span", "recording span", "s", "",
           "A bag: time from the first to the last message the recorder received "
           "(receive times, wall clock), start-up and shutdown of the graph included. In "
           "real time it is longer than `duration`; a lock-step run goes faster than real "
           "time, so its span can be shorter.", fmt=".3f", scope="bag"),
    Figure("rate", "rate", "Hz", "",
           "A topic in a bag: (messages - 1) over the time from its first to its last "
           "receive time (wall clock). In real time the sample rate (500 Hz); in lock-step "
           "the rate at which the run went (a run at 0.4 times real time shows 200 Hz), not "
           "the plant's sample rate, which the stamps carry.", fmt=".1f", scope="bag"),
    Figure("lost_samples", "lost", "", "",
           "A sample topic in a bag (encoders, tachometers, controller state, /clock): "
           "samples missing on its stamp "
           "grid, (last stamp - first stamp) / period + 1 - distinct stamps, with period "
           "the median step between stamps. For the plant's own topics (encoders, "
           "tachometers) the grid runs from the first to the last sample the plant says it "
           "sent (its diagnostics' `first_stamp`, `last_stamp`) when those lie beyond the "
           "recorded stamps: samples missing at the head or the tail count too. Samples "
           "that never reached the recorder (or, in real time, that the plant skipped: "
           "`missed_samples`); 0 for a complete recording.", fmt="d", scope="bag"),
    Figure("max_receive_gap", "max receive gap", "s", "",
           "A topic in a bag: the largest interval between two receive times. Receive "
           "jitter (scheduling, DDS batching), not loss: see `lost_samples`.",
           scope="bag"),
    Figure("fit_samples", "samples predicted", "", "",
           "`bag_review` of an identification run (or with `--model FILE`), per model: the "
           "samples on which the model predicted every sensor signal. The model replays the "
           "recorded motor commands open loop in segments of 3 s, each started from the "
           "measured state, as `rotor_calibrate` does (docs/calibration.md); samples with a "
           "lost reading, successor or command are not predicted.", fmt="d", scope="fit"),
    Figure("fit_rms_residual", "rms residual", "unit of the signal", "output",
           "Per model and sensor signal (TRMS pitch, yaw [rad], main_speed, tail_speed "
           "[rad/s]; helicopter elevation, pitch, travel [rad]): sqrt(mean((measured - "
           "predicted)^2)) over `fit_samples`. For the calibrated file on the bag it was "
           "fitted on, the *calibrated* column of the calibration report's prediction "
           "error.", fmt=".4g", scope="fit"),
    Figure("fit_percent", "fit", "%", "output",
           "Per model and sensor signal: 100 (1 - ||measured - predicted|| / ||measured - "
           "mean(measured)||) over `fit_samples`, the share of the measured variation the "
           "model predicts (100 % exact; 0 % no better than the mean; negative: worse).",
           fmt=".1f", scope="fit"),
)

BY_KEY: dict[str, Figure] = {f.key: f for f in FIGURES}


def value_text(fig: Figure, value: Any) -> str:
    """One value as printed: scaled, formatted, "-" for a figure that has none."""
    if value is None:
        return "-"
    if fig.fmt == "d":
        return f"{int(value)}"
    return f"{value * fig.scale:{fig.fmt}}"


def figure_text(key: str, value: Any) -> str:
    """A figure's value with its unit: ``pitch 0.0891 rad, yaw 0.0220 rad``, ``1.2 %``."""
    fig = BY_KEY[key]
    unit = f" {fig.unit}" if fig.unit else ""
    if fig.per == "output":
        return ", ".join(f"{name} {value_text(fig, v)}{unit}" for name, v in value.items())
    if fig.per == "motor":
        return ", ".join(f"{value_text(fig, v)}{unit}" for v in value)
    return f"{value_text(fig, value)}{unit}"


def chatter_text(c: Mapping[str, Any]) -> list[str]:
    """The chatter figure as printed: per motor, mean, p99 and max |dV|, the share of
    steps above the threshold and the RMS above the cutoff; one text for the holding
    phases and (when the summary has it) one for the whole run."""
    def part(scope: str, figs: Mapping[str, Any]) -> str:
        out = []
        for m in figs["mean_abs_dv"]:
            mean, p99, top = (figs[k][m] for k in ("mean_abs_dv", "p99_abs_dv", "max_abs_dv"))
            share, hf = figs["large_step_fraction"][m], figs["hf_rms"][m]
            if mean is None:
                out.append(f"{m} -")
                continue
            out.append(f"{m} {mean:.4f}/{p99:.3f}/{top:.3f} V, {100 * share:.1f} % > "
                       f"{c['step_threshold']:g} V, hf {'-' if hf is None else f'{hf:.4f}'} V")
        return f"{scope} ({figs['samples']} samples): " + "; ".join(out)
    lines = [part("holding", c) + f"  (|dV| mean/p99/max per sample; share of steps > "
             f"{c['step_threshold']:g} V; rms above {c['cutoff_hz']:g} Hz)"]
    if c.get("whole_run") is not None:
        lines.append(part("whole run", c["whole_run"]))
    return lines


def format_figures(summary: Mapping[str, Any], keys: Iterable[str] | None = None,
                   indent: str = "  ") -> list[str]:
    """The printed lines of a run's figures, in the table's order, one per figure.

    ``settling_time`` is written with its band and event; ``chatter`` takes two
    lines (the holding phases, the whole run); a run that ends
    before its event (no sample after ``event_time``) says so instead of
    printing empty figures.
    """
    wanted = [f.key for f in FIGURES if f.scope == "run"] if keys is None else list(keys)
    lines = []
    if summary.get("event_in_run") is False:
        lines.append(f"{indent}the run ends at t = {summary.get('duration', 0.0):.3f} s, "
                     f"before its event at t = {summary['event_time']:g} s: no figures "
                     "after the event (run longer than the event, e.g. --duration 12)")
    for key in wanted:
        if key not in summary or key in ("band", "event_time"):
            continue
        value = summary[key]
        if key == "settling_time":
            if summary.get("event_in_run") is False:
                continue
            text = "not settled by the end" if value is None else f"{value:.3f} s"
            text += (f" (|error| <= {summary.get('band', 0.02):g} rad from t = "
                     f"{summary.get('event_time', 0.0):g} s)")
        elif key == "chatter":
            first, *more = chatter_text(value)
            lines.append(f"{indent}{BY_KEY[key].label + ':':30s} {first}")
            lines += [f"{indent}{'':30s} {m}" for m in more]
            continue
        elif BY_KEY[key].per == "output" and summary.get("event_in_run") is False \
                and key in ("rms_error", "peak_error"):
            continue
        else:
            text = figure_text(key, value)
        label = BY_KEY[key].label
        if key in ("rms_error", "peak_error") and summary.get("event_time", 0.0):
            label += " after the event"
        lines.append(f"{indent}{label + ':':30s} {text}")
    return lines


def markdown() -> str:
    """docs/figures.md: the table of every figure."""
    out = ["# Figures of a run: one name, one definition",
           "",
           "Generated from `rotor_base/vocabulary.py` (`python -m rotor_base.vocabulary > "
           "docs/figures.md`). `rig`, `rotor_sim` and `bag_review` compute every figure with "
           "the same function (`rotor_base.metrics.regulation_summary`) and use these names "
           "in their JSON (key) and their printed summaries (label); for one run they give "
           "the same numbers (`test/test_review.py`, `test/test_recording.py`).",
           "",
           "| key | printed as | unit | per | definition |",
           "|---|---|---|---|---|"]
    for f in FIGURES:
        per = {"output": "output", "motor": "motor", "chatter": "motor",
               "": "run" if f.scope == "run" else "topic"}[f.per]
        if f.scope == "bag" and f.per == "":
            per = "bag" if f.key == "recording_span" else "topic"
        if f.scope == "fit":
            per = "model and signal" if f.per == "output" else "model"
        if f.scope == "step":
            per = "step"
        out.append(f"| `{f.key}` | {f.label} | {f.unit or '-'} | {per} | {f.definition} |")
    out += ["",
            "A run shorter than its event (`rig trms --duration 2` on `pitch_disturbance`) "
            "has no figures after the event: the JSON says `\"event_in_run\": false` and "
            "holds `null` for them, the printed summary says so in words.", ""]
    return "\n".join(out)


if __name__ == "__main__":
    import sys

    sys.stdout.write(markdown())
