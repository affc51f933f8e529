"""``rotor_calibrate``: fit the emulator's plant model to a rig's recorded runs.

    rotor_calibrate trms BAG [BAG ...] --out FILE [--report DIR] [--params-file NOMINAL]
    rotor_calibrate heli3dof BAG [BAG ...] --out FILE [--report DIR]

Reads only what a real rig's bag has (encoders, tachometers, the motor
voltages sent, the recorder's provenance), fits the project's own model
(grey box) with scipy's least squares, and writes a plant parameter file in
the layout of the nominal one (fitted values replaced, the rest kept) plus a
report: fitted values with 95 % intervals, what the data cannot tell apart,
measured against predicted signals (docs/calibration.md). A fit that cannot serve
(intervals spanning decades, a hover beyond the amplifier, no excitation, a prediction
on held-out data worse than the nominal model's) is refused: exit code 3, the report
written, the parameter file not (:mod:`rotor_compose.calibration.verdict`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rotor_bag.metadata import project_version
from rotor_base import registry
from rotor_base.errors import ConfigError, ModelError
from rotor_base.paramspec import load_ros_params
from rotor_base.resources import default_config
from rotor_compose.calibration.data import CalibrationDataError, file_digest, load_record
from rotor_compose.calibration.fit import FitResult
from rotor_compose.calibration.param_file import write_calibrated
from rotor_compose.calibration.report import plot_fit, report_text, rms_table, write_json
from rotor_compose.calibration.verdict import judge


@dataclass(frozen=True)
class Calibrator:
    """One rig's calibration, as its registry entry names it (``calibration``).

    Attributes
    ----------
    options : callable
        ``options(args) -> options`` of the fit, from the command line.
    fit : callable
        ``fit(bags, nominal_file, options) -> (FitResult, values, notes, parts)``.
    how : str
        How it fits, for the summary's first line.
    hover : callable
        ``hover(param_file) -> {command name: V}``: the hover voltages of a plant
        parameter file's model (raises ``ModelError`` or ``ConfigError`` without one).
    holdout : callable
        ``holdout(records, nominal_file, options, share) -> (cost nominal, cost fitted)``:
        fitted on the first ``1 - share`` of each bag, the prediction cost on the rest.
    """

    options: Callable[[argparse.Namespace], Any]
    fit: Callable[[Sequence[str], str, Any],
                  tuple[FitResult, dict[str, Any], dict[str, str], dict[str, Any]]]
    how: str
    hover: Callable[[str], dict[str, float]]
    holdout: Callable[[Sequence[Any], str, Any, float], tuple[float, float]]


def calibrate_trms(bags: Sequence[str], nominal_file: str, options: Any
                   ) -> tuple[FitResult, dict[str, Any], dict[str, str], dict[str, Any]]:
    """Fit the TRMS; return the fit, values to write, their notes and the report's parts."""
    from rotor_compose.calibration.trms import CHANNELS, STRUCTURAL, TrmsCalibration

    records = [load_record(b, "trms") for b in bags]
    cal = TrmsCalibration(records, load_ros_params(nominal_file, "trms_node"), options)
    result = cal.fit()
    nominal_pred = cal.predict(cal.nominal_values())
    fitted_pred = cal.predict(result.value)
    masks = [run["mask"] for run in cal.runs]
    ys = [run["y"] for run in cal.runs]
    units = ("rad", "rad", "rad/s", "rad/s")
    names = [r.path.name for r in records]
    values = {n: float(v) for n, v in zip(result.names, result.value, strict=True)}
    notes = {n: f"fitted from {', '.join(names)} (95 %: {lo:.4g} .. {hi:.4g}; nominal {a:.4g})"
             for n, a, lo, hi in zip(result.names, result.nominal, result.low, result.high,
                                     strict=True)}
    parts = {"records": records, "structural": STRUCTURAL,
             "model": "rotor_plant.trms.model (Lagrangian model (1) of Ekbote et al., DC "
                      "motors rotor_plant.trms.dc_motor, RK4 as the rig), simulation error "
                      f"over {options.segment:g} s segments",
             "rms": rms_table(CHANNELS, units, [y[m] for y, m in zip(ys, masks, strict=True)],
                              [p[m] for p, m in zip(nominal_pred, masks, strict=True)],
                              [p[m] for p, m in zip(fitted_pred, masks, strict=True)]),
             "plot": (CHANNELS, units, records[0].y, _masked(nominal_pred[0], masks[0]),
                      _masked(fitted_pred[0], masks[0]), cal.runs[0]["seg"][:, 0])}
    return result, values, notes, parts


def _masked(pred: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = np.array(pred, dtype=float)
    out[~mask] = np.nan
    return out


def _trms_options(args: argparse.Namespace) -> Any:
    from rotor_compose.calibration.trms import DEFAULT_FIT, TrmsFitOptions

    fit = tuple(f"model.{n}" if "." not in n else n
                for n in args.fit.split(",")) if args.fit else DEFAULT_FIT
    return TrmsFitOptions(fit=fit, segment=args.segment, zero=args.zero, skip=args.skip)


def _heli_options(args: argparse.Namespace) -> Any:
    from rotor_compose.calibration.heli import HeliFitOptions

    return HeliFitOptions(skip=args.skip)


def _calibrate_heli(bags: Sequence[str], nominal_file: str, options: Any
                    ) -> tuple[FitResult, dict[str, Any], dict[str, str], dict[str, Any]]:
    from rotor_compose.calibration.heli import calibrate_heli

    return calibrate_heli(bags, nominal_file, options)


def _trms_hover(path: str) -> dict[str, float]:
    from rotor_compose.analysis.trms import load_trms_params
    from rotor_plant.trms.dc_motor import voltage_for_torque
    from rotor_plant.trms.model import TrmsModel, hover_point

    params = load_trms_params(path)
    hp = hover_point(TrmsModel(params.model))
    return {"main": voltage_for_torque(params.motor_main, hp.tau_m, hp.omega_m),
            "tail": voltage_for_torque(params.motor_tail, hp.tau_r, hp.omega_r)}


def _heli_hover(path: str) -> dict[str, float]:
    from rotor_compose.analysis.heli import load_heli_params
    from rotor_plant.heli3dof.model import hover_voltage
    from rotor_plant.heli3dof.rig import true_p

    params, _ = load_heli_params(path)
    v = hover_voltage(true_p(params))
    return {"front": v, "back": v}


def _trms_holdout(records: Sequence[Any], nominal_file: str, options: Any, share: float
                  ) -> tuple[float, float]:
    from rotor_compose.calibration.trms import holdout_costs

    return holdout_costs(records, load_ros_params(nominal_file, "trms_node"), options, share)


def _heli_holdout(records: Sequence[Any], nominal_file: str, options: Any, share: float
                  ) -> tuple[float, float]:
    from rotor_compose.calibration.heli import holdout_costs

    return holdout_costs(records, load_ros_params(nominal_file, "heli3dof_node"), options,
                         share)


#: The two rigs' calibrations (``rotor_base.registry``'s ``calibration``).
TRMS = Calibrator(_trms_options, calibrate_trms, "{evaluations} model evaluations",
                  _trms_hover, _trms_holdout)
HELI3DOF = Calibrator(_heli_options, _calibrate_heli, "linear least squares per axis",
                      _heli_hover, _heli_holdout)
#: The share of each bag held out of a second fit, to judge its prediction.
HOLDOUT_SHARE = 0.25


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Calibrate, write the file and the report; return the summary."""
    entry = registry.rig_entry(args.rig)
    calibrator: Calibrator = registry.served(args.rig, "calibration", "rotor_calibrate")
    nominal_file = args.params_file or str(default_config(entry.params))
    options = calibrator.options(args)
    t0 = time.perf_counter()
    result, values, notes, parts = calibrator.fit(args.bags, nominal_file, options)
    wall = time.perf_counter() - t0
    records = parts["records"]
    versions = sorted({f"{r.version.get('version', '?')} {r.version.get('git', '')}".strip()
                       for r in records})
    me = project_version()
    calibrated_by = f"rotor-rig {me['version']}" + (f" ({me['git']})" if me["git"] else "")
    nominal_digest = file_digest(nominal_file)
    header = [f"CALIBRATED by rotor_calibrate {args.rig} ({calibrated_by}) from "
              f"{len(records)} bag(s):",
              *(f"  {r.path} sha256 {r.sha256} ({r.duration:.1f} s, recorded by "
                f"rotor-rig {r.version.get('version', '?')} {r.version.get('git', '')}"
                .rstrip() + ")" for r in records),
              f"  model: {args.rig}, {parts['model']}",
              f"  starting point: {nominal_file} sha256 {nominal_digest}",
              f"  fitted: {', '.join(result.names)} (see the comments on their lines)",
              f"  on {time.strftime('%Y-%m-%d %H:%M:%S %z')}",
              "  Report: " + (str(Path(args.report) / "report.md") if args.report else "none"),
              ""]
    # Written beside the destination first: the verdict reads the fitted model from it,
    # and a refused fit must not replace (or become) the file a user points a rig at.
    out = Path(args.out)
    trial = out.with_name(f".{out.name}.trial")
    write_calibrated(nominal_file, str(trial), entry.node_name, values, notes, header)
    try:
        hover: dict[str, float] | str = calibrator.hover(str(trial))
    except (ModelError, ConfigError, ValueError) as err:
        hover = str(err)
    try:
        held_out: tuple[float, float] | str = calibrator.holdout(
            records, nominal_file, options, HOLDOUT_SHARE)
    except (ConfigError, ModelError, CalibrationDataError) as err:
        held_out = str(err)      # too little held out to judge (said, not refused)
    verdict = judge(result, records, hover, entry.contract.voltage_limits,
                    entry.contract.command_names, held_out)
    if verdict.refused:
        trial.unlink()
    else:
        trial.replace(out)
    summary = {"rig": args.rig,
               "bags": [{"path": str(r.path), "sha256": r.sha256, "duration": r.duration,
                         "usable_fraction": float(r.valid.mean()), "unusable": r.unusable,
                         "commands_paired_by": r.paired_by, "recorded_by": r.version}
                        for r in records],
               "recorded_by": versions, "calibrated_by": me, "model": parts["model"],
               "nominal_file": nominal_file, "nominal_sha256": nominal_digest,
               "out": args.out, "wall_time": wall, **result.as_dict(),
               "prediction_rms": parts["rms"],
               "written": {} if verdict.refused else values,
               "hover_voltage": hover if isinstance(hover, dict) else None,
               "held_out": ({"share": HOLDOUT_SHARE, "cost_nominal": held_out[0],
                             "cost_fitted": held_out[1]} if isinstance(held_out, tuple)
                            else {"share": HOLDOUT_SHARE, "not_judged": held_out}),
               "verdict": verdict.as_dict()}
    if args.report:
        rep = Path(args.report)
        rep.mkdir(parents=True, exist_ok=True)
        (rep / "report.md").write_text(report_text(
            args.rig, records, parts["model"], nominal_file, result, parts["structural"],
            parts["rms"], calibrated_by, nominal_digest, verdict.as_dict()),
            encoding="utf-8")
        write_json(rep / "report.json", summary)
        plot_fit(rep / "fit.png", records[0], *parts["plot"])
    return summary


def format_summary(s: dict[str, Any]) -> str:
    """The printed summary."""
    calibrator: Calibrator = registry.served(s["rig"], "calibration", "rotor_calibrate")
    how = calibrator.how.format(**s)
    wrote = "REFUSED, wrote no file" if s["verdict"]["refused"] else f"wrote {s['out']}"
    lines = [f"rotor_calibrate {s['rig']}: {len(s['bags'])} bag(s), {how}, "
             f"{s['wall_time']:.1f} s; {wrote}",
             f"  cost {s['cost_nominal']:.4g} (nominal) -> {s['cost']:.4g} (fitted)"]
    for n, p in s["parameters"].items():
        lines.append(f"  {n:24s} {p['nominal']:11.5g} -> {p['fitted']:11.5g}  95 % "
                     f"[{p['low95']:.5g}, {p['high95']:.5g}]")
    bad = [c["combination"] for c in s["combinations"] if not c["identified"]]
    lines.append("  not identified: " + ("; ".join(bad) if bad else "none (every combination "
                                         "of the fitted parameters is determined)"))
    lines += [f"  REFUSED: {why}" for why in s["verdict"]["refused"]]
    lines += [f"  WARN: {why}" for why in s["verdict"]["warnings"]]
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line of ``rotor_calibrate`` (also for scripts: ``run(parse_args([...]))``)."""
    ap = argparse.ArgumentParser(prog="rotor_calibrate", description=__doc__.split("\n\n")[0],
                                 epilog="Exit codes: 0 the file written; 2 bad options or "
                                 "bags; 3 a fit that cannot serve, refused (the report "
                                 "written, the file not; docs/calibration.md).")
    ap.add_argument("rig", choices=registry.rig_choices(ap.error, "calibration"),
                    help="which rig")
    ap.add_argument("bags", nargs="+", help="bags of the rig (.mcap files or rosbag2 folders)")
    ap.add_argument("--out", required=True, help="calibrated plant parameter file to write")
    ap.add_argument("--report", help="folder for report.md, report.json and fit.png")
    ap.add_argument("--params-file", help="nominal plant parameters, the starting point and "
                    "everything not fitted (default config/<rig>.yaml)")
    ap.add_argument("--fit", help="trms: comma-separated model parameters to fit (default "
                    "k_fv,k_fh,m_cb,f_rv,f_rh,B_mr,B_tr,k_tm,k_tr)")
    ap.add_argument("--segment", type=float, default=3.0, help="trms: length of the replayed "
                    "segments [s] (default 3)")
    ap.add_argument("--zero", choices=["rest", "hover"], default="rest", help="trms: where "
                    "the pitch encoder read zero: the rig switched on at rest (default; the "
                    "identification scenario) or at pitch 0")
    ap.add_argument("--skip", type=float, default=0.0, help="seconds at the start of each "
                    "bag not used (default 0)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = ap.parse_args(argv)
    if not args.segment > 0 or not args.skip >= 0:
        ap.error(f"--segment {args.segment} must be > 0 and --skip {args.skip} >= 0")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``rotor_calibrate``."""
    args = parse_args(argv)
    try:
        summary = run(args)
    except (CalibrationDataError, ConfigError, ModelError) as err:
        sys.stderr.write(f"rotor_calibrate: {err}\n")
        sys.exit(2)
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=2, default=_plain) + "\n")
    else:
        sys.stdout.write(format_summary(summary) + "\n")
    refused = summary["verdict"]["refused"]
    if refused:
        # One line on stderr, the reasons in the summary and the report (docs/calibration.md).
        where = f"; report in {args.report}" if args.report else ""
        more = f" (and {len(refused) - 1} more)" if len(refused) > 1 else ""
        sys.stderr.write(f"rotor_calibrate: refused, {args.out} not written: "
                         f"{refused[0]}{more}{where}\n")
        sys.exit(3)


def _plain(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


if __name__ == "__main__":
    main()
