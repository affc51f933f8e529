"""What a calibration may read from a bag: the recorded commands and sensors, nothing else.

A real rig's bag has the encoders, the tachometers (TRMS) and the motor
voltages that went to the rig, plus the recorder's provenance record. That is
all :func:`load_record` takes, with one record of the controller's where it
exists: the command it sent for each sample, stamped with that sample (our
controllers' state topics), which pairs the commands with the samples exactly. Never
the emulator's state, never the plant node's stored parameters (a driver's would not
be the physics). Bags are files or rosbag2 folders (``metadata.yaml`` beside one
``.mcap``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rotor_bag.figures import named_series, provenance
from rotor_bag.reader import BagContents, BagError, decode, read_bag
from rotor_base import contract, registry
from rotor_base.errors import ConfigError

Array = NDArray[np.float64]

# Joint names of the contract, in the order the fit uses.
SENSORS = {"trms": ((contract.TOPIC_ENCODERS, "position", contract.TRMS.encoder_joints),
                    (contract.TOPIC_TACHOMETERS, "velocity", contract.TRMS.tacho_joints)),
           "heli3dof": ((contract.TOPIC_ENCODERS, "position",
                         contract.HELI3DOF.encoder_joints),)}


class CalibrationDataError(ValueError):
    """A bag that does not hold what a calibration needs (which bag, what is missing)."""


@dataclass(frozen=True)
class RigRecord:
    """One bag's samples of a rig, on the sample grid.

    Attributes
    ----------
    path : Path
        The ``.mcap`` file read.
    rig : str
        ``trms`` or ``heli3dof``.
    t : ndarray, shape (N,)
        Sample times [s] from the first sample (the encoders' header stamps).
    y : ndarray, shape (N, m)
        Sensor readings: TRMS ``pitch, yaw`` [rad], ``main, tail`` speed [rad/s];
        helicopter ``elevation, pitch, travel`` [rad]; ``nan`` where none was recorded.
    u : ndarray, shape (N, 2)
        The motor command in force from sample k to sample k+1 [V] (the last
        ``motor_voltage`` published after sample k and before sample k+1).
    valid : ndarray of bool, shape (N,)
        Sample k is usable: finite readings, sample k+1 recorded, its command
        recorded. A fit replays only runs of valid samples.
    paired_by : str
        How the commands were paired with the samples: the stamps of the controller's
        state topic (``"stamps of /trms/tsmc_state"``) or the publish order
        (:func:`pair_by_publish_order`).
    unusable : dict of str to int
        Why samples are not usable, by reason (a sample may have several):
        ``readings`` (not finite), ``next_sample`` (the next sample not recorded),
        ``command`` (no command paired with it).
    version : dict
        The recorder's provenance record (project version, git commit, command).
    sha256 : str
        SHA-256 of the ``.mcap`` file's content ("" for a run that is not a file).
    """

    path: Path
    rig: str
    t: Array
    y: Array
    u: Array
    valid: NDArray[np.bool_]
    version: dict[str, str] = field(default_factory=dict)
    sha256: str = ""
    paired_by: str = ""
    unusable: dict[str, int] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


def split_record(rec: RigRecord, share: float) -> tuple[RigRecord, RigRecord]:
    """The record cut in two at ``1 - share`` of its samples: (head, tail), the tail
    held out of a fit to judge its prediction. The head's last sample is not usable
    (its next one is in the tail)."""
    cut = round(len(rec.t) * (1.0 - share))

    def part(a: int, b: int) -> RigRecord:
        valid = rec.valid[a:b].copy()
        if b < len(rec.t) and len(valid):
            valid[-1] = False
        return replace(rec, t=rec.t[a:b], y=rec.y[a:b], u=rec.u[a:b], valid=valid)

    return part(0, cut), part(cut, len(rec.t))


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's content (hex): names a bag whatever its path or copy."""
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def resolve_bag(path: str | Path) -> Path:
    """The ``.mcap`` file of a bag given as a file or as a rosbag2 folder.

    Raises
    ------
    CalibrationDataError
        No such path, or a folder without exactly one ``.mcap`` file.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if len(files) != 1:
            raise CalibrationDataError(f"bag folder '{path}' holds {len(files)} .mcap files "
                                       "(expected exactly one)")
        return files[0]
    if not path.exists():
        raise CalibrationDataError(f"bag '{path}' does not exist")
    return path


def load_record(path: str | Path, rig: str) -> RigRecord:
    """Read one bag of ``rig`` into a :class:`RigRecord`.

    Commands are put on the sample grid by the stamp of the sample they answer,
    where the controller says it: our controllers publish, stamped with each sample,
    the command they sent for it (``tsmc_state``, ``mfc_state``: the law's
    ``answers`` in the registry). A bag without such a topic (a user's controller)
    is paired by the publish times the recorder stores
    (:func:`pair_by_publish_order`). Either way the command paired with sample k is
    taken as applied from sample k on, which is what the plant does in lock-step and,
    to within the controller's latency, in real time.

    Raises
    ------
    CalibrationDataError
        Not a readable bag, no samples of this rig, no commands, or sensor
        messages that cannot be paired by stamp.
    """
    if rig not in SENSORS:
        raise ConfigError(f"rig '{rig}': expected one of {', '.join(SENSORS)}")
    mcap = resolve_bag(path)
    try:
        bag = read_bag(mcap)
    except BagError as err:
        raise CalibrationDataError(f"bag '{mcap}': {err}") from err
    return record_of(bag, mcap, rig)


def record_of(bag: BagContents, mcap: Path, rig: str) -> RigRecord:
    """The :class:`RigRecord` of a bag already read (``mcap``: its file, for messages).

    Raises
    ------
    CalibrationDataError
        As :func:`load_record`.
    """
    ns = registry.rig_entry(rig).contract.namespace
    columns: list[Array] = []
    stamps: NDArray[np.int64] | None = None
    log_times: NDArray[np.int64] | None = None
    for topic, attr, names in SENSORS[rig]:
        full = f"{ns}/{topic}"
        t_ns, series = named_series(bag, full, attr)
        missing = [n for n in names if n not in series]
        if len(t_ns) < 10 or missing:
            raise CalibrationDataError(f"bag '{mcap}': {full} has {len(t_ns)} samples"
                                       + (f", no joints {missing}" if missing else "")
                                       + f": a {rig} calibration needs its sensors")
        if stamps is None:
            stamps = t_ns
            # Publish (source) times, not receive times: the plant publishes sample k
            # before the controller answers it and the answer before sample k+1, on one
            # clock; the recorder may receive them in another order under load.
            log_times = np.array([m[1] for m in bag.messages[full]], dtype=np.int64)
            columns.extend(series[n] for n in names)
            continue
        # Pair the tachometers with the encoders by stamp (the contract: the same stamp).
        idx = np.searchsorted(t_ns, stamps)
        ok = (idx < len(t_ns)) & (t_ns[np.minimum(idx, len(t_ns) - 1)] == stamps)
        if ok.mean() < 0.5:
            raise CalibrationDataError(f"bag '{mcap}': only {100 * ok.mean():.1f} % of the "
                                       f"encoder samples have a {topic} sample of the same "
                                       "stamp")
        for n in names:
            col = np.full(len(stamps), np.nan)
            col[ok] = series[n][idx[ok]]
            columns.append(col)
    if stamps is None or log_times is None:
        raise CalibrationDataError(f"bag '{mcap}': no sensor topics")
    y = np.column_stack(columns)
    order = np.argsort(stamps, kind="stable")
    stamps, log_times, y = stamps[order], log_times[order], y[order]
    steps = np.diff(stamps)
    ts = float(np.median(steps)) if len(steps) else 0.0
    by_stamp = _answers_by_stamp(bag, ns, rig, stamps)
    if by_stamp is not None:
        u, has_cmd, paired_by = by_stamp
    else:
        u, has_cmd = _commands_on_grid(bag, f"{ns}/{contract.TOPIC_MOTOR_VOLTAGE}",
                                       log_times, ts, mcap)
        paired_by = "publish order"
    # A sample is usable when its readings are finite, the next sample is the next one
    # on the grid (nothing lost in between: a recorder under load can drop messages)
    # and the command that answered it was recorded.
    contiguous = np.append(np.abs(steps - ts) <= 0.25 * ts, False)
    finite = np.all(np.isfinite(y), axis=1)
    valid = finite & contiguous & has_cmd
    # The last sample has no next one by nature: not a reason.
    unusable = {"readings": int(np.sum(~finite)), "next_sample": int(np.sum(~contiguous[:-1])),
                "command": int(np.sum(~has_cmd))}
    if valid.mean() < 0.5:
        why = ", ".join(f"{n} without {what}" for what, n in (
            ("finite readings", unusable["readings"]),
            ("the next sample", unusable["next_sample"]),
            ("a command paired (" + paired_by + ")", unusable["command"])) if n)
        raise CalibrationDataError(f"bag '{mcap}': only {100 * valid.mean():.1f} % of the "
                                   f"{len(valid)} samples are usable: {why}")
    t = (stamps - stamps[0]) * 1e-9
    return RigRecord(mcap, rig, t, y, u, valid, provenance(bag), file_digest(mcap),
                     paired_by, unusable)


def _answers_by_stamp(bag: BagContents, ns: str, rig: str, stamps: NDArray[np.int64]
                      ) -> tuple[Array, NDArray[np.bool_], str] | None:
    """The command sent for each sample, from a controller's state topic stamped with the
    sample it answers (the rig's laws' ``answers`` in the registry); ``None`` when the
    bag has no such topic."""
    for law in registry.rig_entry(rig).laws:
        answers = registry.law_entry(law).answers
        topic = f"{ns}/{answers[0]}" if answers is not None else ""
        if answers is None or topic not in bag.messages:
            continue
        t_ns, series = named_series(bag, topic, "position")
        if len(t_ns) == 0 or any(n not in series for n in answers[1]):
            continue
        values = np.column_stack([series[n] for n in answers[1]])
        order = np.argsort(t_ns, kind="stable")
        t_ns, values = t_ns[order], values[order]
        idx = np.minimum(np.searchsorted(t_ns, stamps), len(t_ns) - 1)
        has = (t_ns[idx] == stamps) & np.all(np.isfinite(values[idx]), axis=1)
        u = np.zeros((len(stamps), values.shape[1]))
        u[has] = values[idx[has]]
        return u, has, f"stamps of {topic}"
    return None


def _commands_on_grid(bag: BagContents, topic: str, sample_log: NDArray[np.int64],
                      ts: float, mcap: Path) -> tuple[Array, NDArray[np.bool_]]:
    msgs = decode(bag, topic) if topic in bag.messages else []
    if not msgs:
        raise CalibrationDataError(f"bag '{mcap}': no commands on {topic}: a calibration "
                                   "replays the recorded commands")
    cmd_log = np.array([m[1] for m in bag.messages[topic]], dtype=np.int64)
    values = np.array([list(m.data)[:2] if len(m.data) == 2 else [np.nan, np.nan]
                       for _, m in msgs], dtype=float)
    # Rejected commands (wrong length, non-finite) never reached the rig: skipped.
    keep = np.all(np.isfinite(values), axis=1)
    cmd_log, values = cmd_log[keep], values[keep]
    order = np.argsort(cmd_log, kind="stable")
    cmd_log, values = cmd_log[order], values[order]
    j = pair_by_publish_order(sample_log, cmd_log, round(ts / 2))
    has = j >= 0
    u = np.zeros((len(sample_log), 2))
    u[has] = values[j[has]]
    return u, has


def pair_by_publish_order(samples: NDArray[np.int64], commands: NDArray[np.int64],
                          burst: int) -> NDArray[np.int64]:
    """Which command answered each sample, from publish times alone.

    The rule for a bag whose controller does not stamp its answers. Samples published
    less than ``burst`` [ns] apart (half a sample period) came in one burst (a link that
    delivers several samples at once); a controller answers each, in order, after the
    burst. So a command answers the oldest sample of the newest burst published before
    it that has no answer yet, and, when all have one, replaces the newest one's
    answer (the last command before the next burst counts, as the plant applies the
    last it receives). Outside bursts this is: the last command published after
    sample k and before sample k+1 answers k. A sample the controller did not answer
    (stale, lost on its way) in a burst shifts the answers of that burst only.

    Parameters
    ----------
    samples : ndarray of int, shape (N,)
        The samples' publish times [ns], in the order of their stamps.
    commands : ndarray of int, shape (M,)
        The commands' publish times [ns], sorted.
    burst : int
        Samples published closer than this [ns] are one burst.

    Returns
    -------
    ndarray of int, shape (N,)
        Index into ``commands`` of each sample's command, -1 for none.
    """
    out = np.full(len(samples), -1, dtype=np.int64)
    if len(samples) == 0:
        return out
    # Bursts: runs of samples each published less than `burst` after the previous one.
    starts = np.flatnonzero(np.append(True, np.diff(samples) >= burst))
    ends = np.append(starts[1:], len(samples))
    first_pub = samples[starts]
    for c, t_c in enumerate(commands.tolist()):
        b = int(np.searchsorted(first_pub, t_c, side="right")) - 1
        if b < 0:
            continue                      # a command before any sample answers none
        lo, hi = int(starts[b]), int(ends[b])
        hi = lo + int(np.searchsorted(samples[lo:hi], t_c, side="right"))
        free = np.flatnonzero(out[lo:hi] < 0)
        out[lo + int(free[0]) if len(free) else hi - 1] = c
    return out
