"""Time series read from a bag: a JointState topic's named values, and the closed loop of
any controller's run (TRMS: angles from hover, the command, saturation; helicopter: the
readings, the scenario's reference, the command)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from rotor_bag.reader import BagContents, BagError, decode
from rotor_base import contract
from rotor_base.answers import AnswerPairing
from rotor_base.bounded import brief
from rotor_base.errors import ConfigError
from rotor_base.paramspec import build
from rotor_base.reference_model import ReferenceParams, TrackingReference
from rotor_base.stamps import msg_ns, stamp_seconds


def _stamp(msg: Any) -> int:
    return msg_ns(msg.header.stamp)


def named_series(bag: BagContents, topic: str, field: str = "position"
                 ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Stamps [ns] and the named values of a JointState topic (one array per name)."""
    msgs = [m for _, m in decode(bag, topic)] if topic in bag.messages else []
    if not msgs:
        return np.zeros(0, dtype=np.int64), {}
    names = list(msgs[0].name)
    stamps = np.array([_stamp(m) for m in msgs], dtype=np.int64)
    values = np.array([list(getattr(m, field)) if len(getattr(m, field)) == len(names)
                       else [np.nan] * len(names) for m in msgs], dtype=float)
    return stamps, {n: values[:, i] for i, n in enumerate(names)}


def number(params: dict[str, Any], key: str, owner: str, text: bool = False) -> float:
    """A stored value that must be a number (:class:`BagError` if the bag says otherwise;
    0 if absent). ``owner``: whose it is, for the message (``tsmc_node``, ``the run info``);
    ``text``: the value is stored as text (the run info's are)."""
    value = params.get(key, 0.0)
    if text and isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    elif not isinstance(value, bool) and isinstance(value, (int, float)):
        return float(value)
    raise BagError(f"stored parameter '{key}' of {owner} is {brief(value)}: expected a "
                   "number")


def require(series: dict[str, np.ndarray], names: tuple[str, ...], topic: str) -> None:
    """Raise :class:`BagError` naming what ``topic`` lacks of ``names``."""
    missing = [n for n in names if n not in series]
    if missing:
        raise BagError(f"'{topic}' has no {', '.join(repr(n) for n in missing)} "
                       f"(its names: {', '.join(series) or 'none'})")


@dataclass(frozen=True)
class TrmsLoop:
    """One TRMS run's closed loop as the figures need it.

    Attributes
    ----------
    stamps : ndarray of int, shape (n,)
        The samples' stamps [ns].
    errors : ndarray, shape (n, 2)
        Pitch and yaw from hover [rad]: encoder reading + offset.
    volts : ndarray, shape (n, 2)
        The command in force at each sample [V].
    saturated : ndarray of bool, shape (n,)
    source : str
        ``tsmc_state`` (our controller's own account) or ``motor_voltage`` (any
        controller: the commands paired with the samples they answered).
    """

    stamps: np.ndarray
    errors: np.ndarray
    volts: np.ndarray
    saturated: np.ndarray
    source: str


def stored_offsets(params: dict[str, dict[str, Any]], rig: contract.RigContract
                   ) -> tuple[str, dict[str, Any]] | None:
    """The node of ``rig``'s namespace whose stored parameters hold ``pitch_offset`` and
    ``yaw_offset`` (a controller told the encoder offsets: ``law_node``, ``tsmc_node``, a
    user's node started with them) and those parameters; None when there is none."""
    for node, values in sorted(params.items()):
        if (node.startswith(rig.namespace + "/") and "pitch_offset" in values
                and "yaw_offset" in values):
            return node, values
    return None


def trms_closed_loop(bag: BagContents, tsmc: dict[str, Any], run: dict[str, Any],
                     told: tuple[str, dict[str, Any]] | None = None) -> TrmsLoop | str:
    """The closed loop of a TRMS run, or why there is none (a sentence; a topic without
    the names the contract gives it raises :class:`BagError`).

    With ``tsmc_state`` in the bag (our controller), the command and the saturation are
    the controller's, the offsets its parameters (``tsmc``). Without it (any controller,
    ``rig trms --controller``), the command is ``motor_voltage`` paired with the sample it
    answered from the recorder's receive times (as ``rig``'s monitor pairs them; the topic
    has no stamp: :mod:`rotor_base.answers`), held between answers, ``saturated`` a
    command at a limit of the contract, and the offsets those ``rig`` stored in the run
    info (``pitch_offset``, ``yaw_offset``).
    """
    ns = contract.TRMS.namespace
    t_enc, enc = named_series(bag, f"{ns}/{contract.TOPIC_ENCODERS}")
    if not len(t_enc):
        return "no encoder samples"
    require(enc, contract.TRMS.encoder_joints, f"{ns}/encoders")
    t_st, st = named_series(bag, f"{ns}/{contract.TOPIC_TSMC_STATE}")
    if len(t_st):
        require(st, ("voltage_main", "voltage_tail", "saturated"), f"{ns}/tsmc_state")
        common, ie, is_ = np.intersect1d(t_enc, t_st, return_indices=True)
        if not len(common):
            return "no encoder sample has the stamp of a tsmc_state sample"
        offsets = [number(tsmc, f"{n}_offset", "tsmc_node") for n in ("pitch", "yaw")]
        errors = np.column_stack([enc["pitch"][ie], enc["yaw"][ie]]) + offsets
        volts = np.column_stack([st["voltage_main"][is_], st["voltage_tail"][is_]])
        return TrmsLoop(common, errors, volts, st["saturated"][is_] > 0.5, "tsmc_state")
    in_run = "pitch_offset" in run and "yaw_offset" in run
    if not in_run and told is None:
        return ("no tsmc_state, and no encoder offsets in the run info (a bag of rig trms "
                "--controller has them) or in a controller's stored parameters "
                "(pitch_offset, yaw_offset)")
    angles = np.column_stack([enc["pitch"], enc["yaw"]])
    topic = f"{ns}/{contract.TOPIC_MOTOR_VOLTAGE}"
    t_enc, angles, held = _held_commands(bag, contract.TRMS, run, t_enc, angles)
    if held is None:
        return f"no valid command on {topic}"
    # A run started by hand (a real rig's) has no run info: the offsets the controller
    # was given then.
    where, values, text = ("the run info", run, True) if in_run or told is None else (
        told[0], told[1], False)
    offsets = [number(values, f"{n}_offset", where, text=text) for n in ("pitch", "yaw")]
    at_limit = contract.at_limit(held, contract.TRMS.voltage_limits)
    return TrmsLoop(t_enc, angles + offsets, held, at_limit, "motor_voltage")


@dataclass(frozen=True)
class ContractLoop:
    """One run of any rig from the contract's topics alone.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times from the first sample [s].
    angles : ndarray, shape (n, m)
        Encoder angles plus the offsets the run info stores (``encoder_offsets``; 0
        without) [rad].
    volts : ndarray, shape (n, k)
        The command in force [V] (``motor_voltage`` paired as rig's monitor pairs it).
    saturated : ndarray of bool, shape (n,)
    """

    t: np.ndarray
    angles: np.ndarray
    volts: np.ndarray
    saturated: np.ndarray


def contract_closed_loop(bag: BagContents, rig: contract.RigContract, run: dict[str, Any]
                         ) -> ContractLoop | str:
    """The closed loop of a run of any rig from its encoders and ``motor_voltage``, or why
    there is none (a sentence)."""
    ns = rig.namespace
    t_enc, enc = named_series(bag, f"{ns}/{contract.TOPIC_ENCODERS}")
    if not len(t_enc):
        return "no encoder samples"
    require(enc, rig.encoder_joints, f"{ns}/encoders")
    angles = np.column_stack([enc[n] for n in rig.encoder_joints])
    t_enc, angles, held = _held_commands(bag, rig, run, t_enc, angles)
    if held is None:
        return f"no valid command on {ns}/{contract.TOPIC_MOTOR_VOLTAGE}"
    offsets = np.zeros(len(rig.encoder_joints))
    stored = run.get("encoder_offsets")          # text: "0.1,-0.2" (rig --controller)
    if stored is not None:
        parts = str(stored).split(",")
        if len(parts) != len(offsets):
            raise BagError(f"run info's encoder_offsets is {brief(stored)}: expected "
                           f"{len(offsets)} numbers, one per encoder joint")
        offsets = np.array([number({"o": p}, "o", "the run info's encoder_offsets",
                                   text=True) for p in parts])
    return ContractLoop((t_enc - t_enc[0]) * 1e-9, angles + offsets, held,
                        contract.at_limit(held, rig.voltage_limits))


def _held_commands(bag: BagContents, rig: contract.RigContract, run: dict[str, Any],
                   t_enc: np.ndarray, angles: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The samples in stamp order and the command in force at each [V], shape (n, k):
    ``motor_voltage`` paired with the samples by the recorder's receive times (lock-step,
    as the run info says: by the times the writers sent them;
    :class:`rotor_base.answers.AnswerPairing`), clipped to
    the limits, held between answers (0 V before the first), as the plant holds them;
    ``None`` when no command is valid."""
    ns = rig.namespace
    enc_topic = f"{ns}/{contract.TOPIC_ENCODERS}"
    topic = f"{ns}/{contract.TOPIC_MOTOR_VOLTAGE}"
    commands = decode(bag, topic) if topic in bag.messages else []
    lockstep = run.get("mode") == "lockstep"
    if lockstep and not ({enc_topic, topic} & set(bag.skipped)):
        # The order the plant and the controller sent them in (the writers' own stamps:
        # one clock, one machine): in lock-step the causal order itself. The recorder's
        # receive times are not: its executor takes a burst of one topic before the
        # other, and in a suite run 1 of 2 reviews paired a command with the sample after
        # the one it answered (bag_review's effort then differed from rig's).
        t_enc_sent = [pub for _, pub, _ in bag.messages[enc_topic]]
        t_cmd = [pub for _, pub, _ in bag.messages.get(topic, ())]
    else:
        t_enc_sent = [log for log, _ in decode(bag, enc_topic)]
        t_cmd = [log for log, _ in commands]
    # Both topics in that order (a sample before a command of the same time).
    events = sorted([(t, 0, k) for k, t in enumerate(t_enc_sent)]
                    + [(t, 1, k) for k, t in enumerate(t_cmd)])
    pairing = AnswerPairing(lockstep=lockstep)
    for _, kind, k in events:
        if kind == 0:
            pairing.sample(k)
        else:
            pairing.answer(k)
    lo, hi = np.array(rig.voltage_limits).T
    n_cmd = len(rig.command_names)
    volts = np.full((len(t_enc), n_cmd), np.nan)
    for j, k in pairing.answers.items():
        data = np.array(commands[k][1].data, dtype=float)
        if data.shape == (n_cmd,) and np.all(np.isfinite(data)):
            volts[j] = np.clip(data, lo, hi)
    order = np.argsort(t_enc, kind="stable")
    t_enc, angles, volts = t_enc[order], angles[order], volts[order]
    if np.all(np.isnan(volts)):
        return t_enc, angles, None
    filled = np.where(np.isnan(volts[:, 0]), -1, np.arange(len(volts)))
    filled = np.maximum.accumulate(filled)
    held = np.where(filled[:, None] >= 0, volts[np.maximum(filled, 0)], 0.0)
    return t_enc, angles, held


@dataclass(frozen=True)
class HeliLoop:
    """One helicopter run of any controller, from the contract's topics.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times from the first sample [s].
    angles : ndarray, shape (n, 3)
        Elevation, pitch, travel as read [rad].
    reference : ndarray, shape (n, 2)
        The reference model's elevation and travel [rad]
        (:class:`rotor_base.reference_model.TrackingReference` of the run info's reference).
    inputs : ndarray, shape (n, 2)
        The square waves (23) [rad].
    volts : ndarray, shape (n, 2)
        The command in force (front, back) [V].
    saturated : ndarray of bool, shape (n,)
    """

    t: np.ndarray
    angles: np.ndarray
    reference: np.ndarray
    inputs: np.ndarray
    volts: np.ndarray
    saturated: np.ndarray


def stored_reference(run: dict[str, Any]) -> ReferenceParams | None:
    """The scenario's reference ``rig heli3dof --controller`` stored in the run info
    (``reference.*``, each value as JSON), or None when there is none.

    Raises
    ------
    BagError
        A stored value that is not JSON, or a reference that does not validate.
    """
    flat = {k[len("reference."):]: v for k, v in run.items() if k.startswith("reference.")}
    if not flat:
        return None
    try:
        return build(ReferenceParams, {k: json.loads(v) for k, v in flat.items()})
    except (json.JSONDecodeError, TypeError) as err:
        raise BagError(f"the run info's reference is not JSON: {err}") from err
    except ConfigError as err:
        raise BagError(f"the run info's reference: {err}") from err


def heli_closed_loop(bag: BagContents, run: dict[str, Any]) -> HeliLoop | str:
    """The closed loop of a helicopter run without ``mfc_state`` (any controller), or why
    there is none: the encoders, the reference the run info stores, rebuilt from the
    readings as ``rig`` and ``simulate`` build it, and ``motor_voltage`` paired with the
    samples as for the TRMS (:func:`trms_closed_loop`)."""
    ns = contract.HELI3DOF.namespace
    t_enc, enc = named_series(bag, f"{ns}/{contract.TOPIC_ENCODERS}")
    if not len(t_enc):
        return "no encoder samples"
    require(enc, contract.HELI3DOF.encoder_joints, f"{ns}/encoders")
    reference = stored_reference(run)
    if reference is None:
        return ("no mfc_state, and no reference in the run info (a bag of rig heli3dof "
                "--controller has it)")
    angles = np.column_stack([enc[n] for n in contract.HELI3DOF.encoder_joints])
    t_enc, angles, held = _held_commands(bag, contract.HELI3DOF, run, t_enc, angles)
    if held is None:
        return f"no valid command on {ns}/{contract.TOPIC_MOTOR_VOLTAGE}"
    track = TrackingReference(reference)
    t = np.array([stamp_seconds(int(ns_) - int(t_enc[0])) for ns_ in t_enc])
    ref = [track.step(float(tk), float(a[0]), float(a[2])) for tk, a in zip(t, angles,
                                                                           strict=True)]
    return HeliLoop(t, angles, np.array([r.outputs for r in ref]),
                    np.array([r.inputs for r in ref]), held,
                    contract.at_limit(held, contract.HELI3DOF.voltage_limits))
