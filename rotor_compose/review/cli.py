"""``bag_review``: the review of :mod:`rotor_bag.review` plus the fit of a plant model.

    bag_review BAG [BAG ...] [--json] [--plot FILE.png] [--csv DIR] [--model FILE ...]

The bag tools know no plant model (rank 2); this composition does. For an
identification run (the controller's excitation stored in the bag), and for
any bag given ``--model``, it replays the recorded motor commands through
the project's model, open loop in segments started from the measured state
(as ``rotor_calibrate`` does, docs/calibration.md), and reports measured
against predicted: the residual figures ``fit_samples``, ``fit_rms_residual``,
``fit_percent`` (docs/figures.md) in the summary and the JSON, and panels of
measured against predicted angles with their residuals in ``--plot``.

The models: the one the bag was recorded with (the plant node's parameters,
which the recorder stores; a real rig's driver stores none, so there is none
for a real rig's bag) and each ``--model FILE`` (a plant parameter file, e.g.
the calibrated one). A calibrated file that names the bag's content hash in
its header was fitted on this very bag: the review says so (in-sample).
``python -m rotor_bag.review`` is the same review without the fit.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rotor_bag import layout
from rotor_bag.figures import node_parameters
from rotor_bag.prediction import Prediction, residual_figures
from rotor_bag.reader import BagContents, BagError
from rotor_bag.review import parser, run
from rotor_base import registry
from rotor_base.errors import ConfigError, ModelError
from rotor_base.paramspec import load_ros_params
from rotor_compose.calibration.data import CalibrationDataError, RigRecord, record_of

SEGMENT = 3.0           # [s] replayed open loop from a measured state (rotor_calibrate's)


def recorded_plant(bag: BagContents, rig: str) -> dict[str, Any] | None:
    """The plant node's parameters stored in the bag (flat), ``None`` when there are none.

    Parameters stored empty (an empty list reads back as ``None``) are left
    out: the model takes its defaults for them, as the node did.
    """
    node = registry.rig_entry(rig).node_name
    stored = next((v for k, v in node_parameters(bag).items()
                   if k.rsplit("/", 1)[-1] == node), None)
    if not stored:
        return None
    return {k: v for k, v in stored.items() if v is not None}


def plant_sections(rig: str, flat: Mapping[str, Any], source: str) -> dict[str, Any]:
    """The plant-model sections of a parameter file's flat parameters, checked: they build
    the rig's model (names, types, ranges) and name nothing of another node.

    Raises
    ------
    ConfigError
        What is wrong, naming ``source``.
    """
    from rotor_base.paramspec import build, split_params

    entry = registry.rig_entry(rig)
    cls = registry.resolve(entry.plant).params
    sections, rest = split_params(cls, dict(flat))
    # A file of another node (a controller's, the other rig's) would otherwise predict
    # with the model's defaults for everything it does not name: refused instead.
    stray = sorted(k for k in rest if "." in k)
    if stray or not sections:
        raise ConfigError(f"{source}: " + (f"'{stray[0]}' is not a parameter of "
                                           f"{entry.node_name}" if stray else "no plant "
                                           "parameters") + f": expected a {rig} plant "
                          f"parameter file (config/{rig}.yaml's layout)")
    build(cls, sections)
    return sections


def predict(record: RigRecord, flat: Mapping[str, Any], label: str, source: str,
            segment: float = SEGMENT) -> Prediction:
    """The readings a plant file's model predicts for one bag's recorded commands.

    Raises
    ------
    ConfigError
        The parameters do not build the rig's model (wrong names, types, ranges).
    """
    sections = plant_sections(record.rig, flat, source)
    predictor = registry.served(record.rig, "predict", "bag_review --model")
    pred: Prediction = predictor(record, flat, sections, label, source, segment)
    return pred


def predict_trms(record: RigRecord, flat: Mapping[str, Any], sections: Mapping[str, Any],
                 label: str, source: str, segment: float) -> Prediction:
    """The TRMS's prediction (the registry's ``predict``): rotor_calibrate's segments."""
    del sections
    from rotor_compose.calibration.trms import CHANNELS, TrmsCalibration, TrmsFitOptions

    cal = TrmsCalibration([record], flat, TrmsFitOptions(segment=segment))
    pred = cal.predict(cal.nominal_values())[0]
    out = np.full_like(pred, np.nan)
    mask = cal.runs[0]["mask"]
    out[mask] = pred[mask]
    return Prediction(label, source, CHANNELS, ("rad", "rad", "rad/s", "rad/s"),
                      record.t, record.y, out,
                      f"segments of {segment:g} s from the smoothed measured state, "
                      "start rates fitted per segment")


def predict_heli(record: RigRecord, flat: Mapping[str, Any], sections: Mapping[str, Any],
                 label: str, source: str, segment: float) -> Prediction:
    """The helicopter's prediction (the registry's ``predict``)."""
    del flat
    from rotor_base.paramspec import build
    from rotor_compose.calibration.heli import CHANNELS as HELI_CHANNELS
    from rotor_compose.calibration.heli import predict as heli_predict
    from rotor_plant.heli3dof.rig import HeliRigParams, true_p

    base = build(HeliRigParams, sections)
    return Prediction(label, source, HELI_CHANNELS, ("rad", "rad", "rad"), record.t,
                      record.y, heli_predict(true_p(base), record, base, segment),
                      f"segments of {segment:g} s from the measured angles, rates from a "
                      "local fit")


def _in_sample(model_file: str, digest: str) -> str:
    """What a calibrated file's header says of the bag (fitted on it, or nothing)."""
    try:
        head = Path(model_file).read_text(encoding="utf-8").split("/**", 1)[0]
    except OSError:
        return ""
    return ("fitted on this bag (in-sample: the header of the file names its sha256)"
            if digest and digest in head else "")


def _model_sources(bag: BagContents, rig: str, node: str, models: list[str],
                   problems: list[str]) -> list[tuple[str, str, Mapping[str, Any]]]:
    """The plant models to predict the bag with, as (label, source, flat parameters): the
    recorded plant's (when the bag stores them, else a problem said) and each --model
    file's, checked before any predicts (``BagError`` naming a bad file)."""
    sources: list[tuple[str, str, Mapping[str, Any]]] = []
    stored = recorded_plant(bag, rig)
    if stored is None:
        problems.append(f"no {node} parameters stored in the bag (a real rig's driver "
                        "stores none): give --model FILE")
    else:
        sources.append(("recorded plant", f"{node} parameters stored in the bag", stored))
    for m in models:
        # Each file checked before any model predicts (a typo is refused at once).
        try:
            flat = load_ros_params(m, node)
            plant_sections(rig, flat, m)
        except (ConfigError, OSError) as err:
            raise BagError(f"--model {m}: {' '.join(str(err).split())}") from err
        # Labelled by the file's name; by its path when two files share a name.
        same_name = sum(Path(x).name == Path(m).name for x in models) > 1
        sources.append((m if same_name else Path(m).name, m, flat))
    return sources


def fit_report(path: str, bag: BagContents, report: dict[str, Any],
               args: argparse.Namespace) -> list[Prediction]:
    """Add the ``fit`` entry to each rig of an identification run (or with ``--model``).

    Returns the predictions, for the plot. A model that cannot predict this
    bag is reported in the entry, not raised; a ``--model`` file that cannot
    be read is a ``BagError``-like end of the review (exit 2).
    """
    drawn: list[Prediction] = []
    models = list(args.model or [])
    for rig, fig in report["rigs"].items():
        if "error" in fig or not (fig.get("excitation") or models):
            continue
        node = registry.rig_entry(rig).node_name
        entry: dict[str, Any] = {"how": f"open loop in {args.segment:g} s segments from the "
                                 "measured state", "predictions": [], "problems": []}
        fig["fit"] = entry
        if registry.rig_entry(rig).predict is None:
            entry["error"] = f"not predicted: rig '{rig}' has no plant model prediction"
            continue
        try:
            record = record_of(bag, layout.data_file(path), rig)
        except CalibrationDataError as err:
            entry["error"] = f"not predicted: {err}"
            continue
        digest = record.sha256
        entry["bag_sha256"] = digest
        sources = _model_sources(bag, rig, node, models, entry["problems"])
        for label, source, params in sources:
            try:
                pred = predict(record, params, label, source, args.segment)
            except (ConfigError, ModelError, TypeError, ValueError) as err:
                if source in models:        # the user's file: refused, as an unreadable one
                    raise BagError(f"--model {source}: {' '.join(str(err).split())}") from err
                entry["predictions"].append({"model": label, "source": source,
                                             "error": f"not predicted: {err}"})
                continue
            figures = residual_figures(pred)
            if source in models:
                note = _in_sample(source, digest)
                if note:
                    figures["in_sample"] = note
            entry["predictions"].append(figures)
            drawn.append(pred)
    return drawn


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``bag_review``."""
    ap = parser(description="What happened in a recorded run, and how well a plant model "
                "predicts it (identification runs, --model).")
    ap.add_argument("--model", action="append", metavar="FILE", help="a plant parameter file "
                    "(e.g. rotor_calibrate's --out) whose model's prediction of the bag is "
                    "shown beside the recorded plant's; repeatable; also for a bag that is "
                    "not an identification run")
    ap.add_argument("--segment", type=float, default=SEGMENT, help="length of the replayed "
                    f"segments of the fit [s] (default {SEGMENT:g}, rotor_calibrate's)")
    args = ap.parse_args(argv)
    if not args.segment > 0:
        ap.error(f"--segment {args.segment}: expected a length > 0 [s]")
    run(args, fit_report)


if __name__ == "__main__":
    main()
