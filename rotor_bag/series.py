"""Time series read from a bag: a JointState topic's named values, and the TRMS closed loop
(angles from hover, the command, saturation) of any controller's run."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rotor_bag.reader import BagContents, BagError, decode
from rotor_base import contract
from rotor_base.bounded import brief
from rotor_base.stamps import msg_ns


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


def trms_closed_loop(bag: BagContents, tsmc: dict[str, Any], run: dict[str, Any]
                     ) -> TrmsLoop | str:
    """The closed loop of a TRMS run, or why there is none (a sentence; a topic without
    the names the contract gives it raises :class:`BagError`).

    With ``tsmc_state`` in the bag (our controller), the command and the saturation are
    the controller's, the offsets its parameters (``tsmc``). Without it (any controller,
    ``rig trms --controller``), the command is ``motor_voltage`` paired with the newest
    encoder sample recorded before it (as ``rig``'s monitor pairs them; the topic has no
    stamp), held between answers, ``saturated`` a command at a limit of the contract, and
    the offsets those ``rig`` stored in the run info (``pitch_offset``, ``yaw_offset``).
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
    if "pitch_offset" not in run or "yaw_offset" not in run:
        return ("no tsmc_state, and no encoder offsets in the run info (a bag of rig trms "
                "--controller has them)")
    angles = np.column_stack([enc["pitch"], enc["yaw"]])
    log_enc = np.array([log for log, _ in decode(bag, f"{ns}/{contract.TOPIC_ENCODERS}")],
                       dtype=np.int64)
    by_log = np.argsort(log_enc, kind="stable")
    lo, hi = np.array(contract.TRMS.voltage_limits).T
    volts = np.full((len(t_enc), 2), np.nan)
    topic = f"{ns}/{contract.TOPIC_MOTOR_VOLTAGE}"
    for log, msg in decode(bag, topic) if topic in bag.messages else ():
        data = np.array(msg.data, dtype=float)
        j = int(np.searchsorted(log_enc[by_log], log, side="right")) - 1
        if j >= 0 and data.shape == (2,) and np.all(np.isfinite(data)):
            volts[by_log[j]] = np.clip(data, lo, hi)
    order = np.argsort(t_enc, kind="stable")
    t_enc, angles, volts = t_enc[order], angles[order], volts[order]
    if np.all(np.isnan(volts)):
        return f"no valid command on {topic}"
    # Held between answers, as the plant holds them (0 V before the first).
    filled = np.where(np.isnan(volts[:, 0]), -1, np.arange(len(volts)))
    filled = np.maximum.accumulate(filled)
    held = np.where(filled[:, None] >= 0, volts[np.maximum(filled, 0)], 0.0)
    offsets = [number(run, f"{n}_offset", "the run info", text=True) for n in ("pitch", "yaw")]
    at_limit = contract.at_limit(held, contract.TRMS.voltage_limits)
    return TrmsLoop(t_enc, angles + offsets, held, at_limit, "motor_voltage")
