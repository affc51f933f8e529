"""The contract's conformance checks, as plain functions of what a probe saw (no ROS).

``contract_check`` (:mod:`rotor_driver.contract_check_node`) collects samples,
diagnostics and graph information from a live back end and hands them to these
functions; each returns :class:`CheckResult` lines, one per named check. The
rules are those of docs/contract.md ("Conformance").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rotor_base import contract, registry


@dataclass(frozen=True)
class CheckResult:
    """One named check: passed, failed, or a warning (passed, with a remark)."""

    name: str
    ok: bool
    detail: str
    warning: bool = False

    def line(self) -> str:
        """``PASS name: detail``, ``WARN ...`` or ``FAIL ...``."""
        word = "FAIL" if not self.ok else ("WARN" if self.warning else "PASS")
        return f"{word} {self.name}: {self.detail}"


@dataclass(frozen=True)
class RigSpec:
    """What the check expects of one rig beyond the topic names (docs/contract.md): its
    contract (joints, commands, sample period, voltage limits) and, from its registry
    entry, the encoders' resolution and the command the check sends."""

    rig: contract.RigContract
    counts_per_rev: tuple[int, ...]
    check_volts: tuple[float, ...]
    speed_bound: float = 2000.0

    @property
    def voltage_limits(self) -> tuple[tuple[float, float], ...]:
        """Per command entry, the contract's (lowest, highest) voltage [V]."""
        return self.rig.voltage_limits

    @property
    def sample_period(self) -> float:
        """The contract's sample period [s]."""
        return self.rig.sample_period


def rig_spec(name: str) -> RigSpec:
    """The check's expectations of registered rig ``name`` (``rotor_base.registry``).

    Raises
    ------
    rotor_base.registry.RegistryError
        No rig of that name.
    """
    entry = registry.rig_entry(name)
    return RigSpec(entry.contract, entry.counts_per_rev, entry.check_volts)


#: The stamp rule: strictly increasing; at least ``ON_GRID`` of the steps within
#: ``STEP_TOLERANCE`` x Ts of a whole number n >= 1 of sample periods; and every stamp
#: within ``JITTER_BOUND`` x Ts of its own place on the grid the stamps define (a line
#: through them, one place per sample period), no two in one place. Acquisition jitter
#: moves a stamp about its place (a late wake-up and an early one make a step as short
#: as 0.2 Ts: allowed); a burst, a duplicate or stamps taken at receipt put several
#: stamps in one place or far from theirs. A step of n Ts is n - 1 missed samples:
#: allowed (counted by the plant, and by the ``samples`` check as too few). The rule
#: judges the stamps, not the back end's punctuality: a driver starved of CPU on a
#: loaded machine misses samples, and its stamps are still right.
STEP_TOLERANCE = 0.25
ON_GRID = 0.95
JITTER_BOUND = 0.4
#: The stamp clock of a live back end (real time, not a replay or lock-step): the median
#: of receipt - stamp on the probe's wall clock within [-STAMP_AHEAD, STAMP_BEHIND] s.
#: Stamps on another clock (CLOCK_MONOTONIC: years off) or ahead of their receipt switch
#: off the controllers' stale-sample rule (``max_sample_age``, 0.1 s), so a frozen
#: controller would answer its backlog; beyond that age every sample is stale to them.
STAMP_AHEAD = 0.002
STAMP_BEHIND = 0.1
#: Delivery of a live back end's samples (receipt - stamp): FAIL when the median exceeds
#: ``LATENCY_FAIL`` s (a quarter of ``max_sample_age``: a controller answering such
#: samples acts on the rig's past), WARN when the 99th percentile exceeds
#: ``LATENCY_WARN``. A sample received within ``BACK_TO_BACK`` x Ts of the previous one
#: came in one batch with it; WARN when more than ``BATCH_WARN`` of the samples come in
#: batches of at least ``BATCH`` (a starved probe does this now and then), FAIL beyond
#: ``BATCH_FAIL`` (a link that buffers frames: a USB-serial latency timer).
LATENCY_WARN = 0.01
LATENCY_FAIL = 0.025
BACK_TO_BACK = 0.25
BATCH = 8
BATCH_WARN = 0.05
BATCH_FAIL = 0.5
#: A joint the contract fixes at rest (``rest_pose``) reads within this many counts of
#: it while the motors are off and the rig is still.
REST_COUNTS = 2
#: ``command_applied`` and ``clamping``: a reported voltage equals the one expected within
#: this [V] (a DAC's read-back: 0.500611 V for 0.5 V passes).
APPLIED_TOL = 1e-3
#: ``watchdog``: the motors go off no later than ``command_timeout`` + this [s] after the
#: last command (the plant's supervisor period, one sample, the command's transport and a
#: loaded machine's scheduling; a watchdog twice too slow still fails).
WATCHDOG_SLACK = 0.05
#: The samples check: fewer encoder samples than this cannot be judged (FAIL); of the
#: sample instants the stamps span, at least ``PRESENT_WARN`` present (WARN below), and
#: below ``PRESENT_FAIL`` a FAIL.
MIN_TO_JUDGE = 50
PRESENT_WARN = 0.9
PRESENT_FAIL = 0.5
#: The period of the stamps' grid may differ from Ts by this fraction (the rate check).
RATE_TOLERANCE = 0.02
#: Encoder and tachometer samples paired (same stamp): at least this fraction.
PAIRED = 0.99

#: Plant diagnostics keys docs/contract.md requires; ``voltage_<name>`` per command entry.
REQUIRED_KEYS = ("mode", "rig_time", "finished", "watchdog_active", "commands_valid",
                 "rejected_nonfinite", "rejected_length", "clamped", "watchdog_trips",
                 "lockstep_timeouts", "missed_samples", "samples")
#: Keys added later: a warning when missing.
OPTIONAL_KEYS = ("command_publishers", "plant_publishers")


@dataclass(frozen=True)
class SensorMsg:
    """One JointState as seen: stamp [ns], names, values (position or velocity), and
    when it was received [ns, wall clock]."""

    stamp_ns: int
    names: tuple[str, ...]
    values: tuple[float, ...]
    received_ns: int = 0


class FirstSamples:
    """When to give up waiting for a back end's first samples.

    ``wait`` [s] bounds the first sample from ``start`` (monotonic seconds); every sample that
    arrives then gives the next one ``grace`` seconds more. A back end slow to start (a replay
    reading its bag on a loaded machine) is so not judged on the few samples that beat the
    deadline, and one that goes quiet after a few is still given up on within ``grace``.
    """

    def __init__(self, start: float, wait: float, grace: float = 1.0) -> None:
        self.deadline = start + wait
        self.grace = grace
        self.seen = 0

    def expired(self, now: float, samples: int) -> bool:
        """Whether to stop waiting at ``now`` [s] with ``samples`` received so far."""
        if samples > self.seen:
            self.seen = samples
            self.deadline = max(self.deadline, now + self.grace)
        return now >= self.deadline


def _result(name: str, problems: Sequence[str], good: str) -> CheckResult:
    return CheckResult(name, not problems, "; ".join(problems) if problems else good)


def check_topics(spec: RigSpec, types: dict[str, list[str]], sensors_only: bool
                 ) -> list[CheckResult]:
    """Topics and their types (``types``: topic name -> type names, from the graph)."""
    ns = spec.rig.namespace
    want = {f"{ns}/{contract.TOPIC_ENCODERS}": "sensor_msgs/msg/JointState"}
    if spec.rig.tacho_joints:
        want[f"{ns}/{contract.TOPIC_TACHOMETERS}"] = "sensor_msgs/msg/JointState"
    if not sensors_only:
        want[f"{ns}/{contract.TOPIC_MOTOR_VOLTAGE}"] = "std_msgs/msg/Float64MultiArray"
        want[f"{ns}/{contract.TOPIC_DIAGNOSTICS}"] = "diagnostic_msgs/msg/DiagnosticArray"
    problems = [f"{t}: {types.get(t, ['missing'])}, expected [{ty}]" for t, ty in want.items()
                if types.get(t) != [ty]]
    return [_result("topics", problems, ", ".join(sorted(want)))]


def check_qos(endpoints: dict[str, list[tuple[str, str]]]) -> list[CheckResult]:
    """QoS of the back end's endpoints: ``endpoints`` maps a label (``encoders
    publisher``) to the (reliability, durability) names of each such endpoint."""
    problems = []
    for label, profiles in endpoints.items():
        if not profiles:
            problems.append(f"no {label}")
        for rel, dur in profiles:
            if (rel, dur) != ("RELIABLE", "VOLATILE"):
                problems.append(f"{label} is {rel}/{dur}, expected RELIABLE/VOLATILE")
    return [_result("qos", problems, "RELIABLE/VOLATILE: " + ", ".join(endpoints))]


def check_samples(spec: RigSpec, enc: Sequence[SensorMsg], tach: Sequence[SensorMsg],
                  min_samples: int) -> list[CheckResult]:
    """Joint names, units and ranges, rate, the stamp rule, pairing, quantisation."""
    rig = spec.rig
    if len(enc) < MIN_TO_JUDGE:
        return [CheckResult("samples", False, f"{len(enc)} encoder samples, expected about "
                            f"{min_samples}: too few to check the rest")]
    # Missing samples are judged on the stamps: of the sample instants the stamps span, how
    # many arrived. How many arrived per second of the probe's clock only warns: a replay
    # of a lock-step bag recorded slower than real time plays slower, and a starved probe
    # takes its samples late, neither losing one.
    stamps = [m.stamp_ns for m in enc]
    slots = round((max(stamps) - min(stamps)) * 1e-9 / spec.sample_period) + 1
    present = len(set(stamps)) / slots
    detail = (f"{len(enc)} encoder samples ({min_samples} expected in the window); "
              f"{100 * present:.1f} % of the {slots} sample instants they span")
    if present < PRESENT_FAIL:
        return [CheckResult("samples", False, detail + f", expected >= "
                            f"{100 * PRESENT_WARN:g} %: too few to check the rest")]
    out = [CheckResult("samples", True, detail, warning=present < PRESENT_WARN
                       or len(enc) < min_samples)]
    bad_names = [m.names for m in enc if m.names != rig.encoder_joints
                 or len(m.values) != len(rig.encoder_joints)]
    if rig.tacho_joints:
        bad_names += [m.names for m in tach if m.names != rig.tacho_joints
                      or len(m.values) != len(rig.tacho_joints)]
    elif tach:
        bad_names.append(("tachometers published by a rig without them",))
    out.append(_result("joint_names", [f"{len(bad_names)} samples with names or lengths "
                                       f"{bad_names[0]}, expected {rig.encoder_joints}"
                                       f"{' / ' + str(rig.tacho_joints) if tach else ''}"]
                       if bad_names else [], f"{rig.encoder_joints} {rig.tacho_joints}"))
    angles = np.array([m.values for m in enc if len(m.values) == len(rig.encoder_joints)])
    speeds = np.array([m.values for m in tach if len(m.values) == len(rig.tacho_joints)])
    problems = _bound_problems(angles, rig.encoder_joints, 2 * math.pi, "rad",
                               rig.free_joints)
    problems += _bound_problems(speeds, rig.tacho_joints, spec.speed_bound, "rad/s", ())
    free = f"; {', '.join(rig.free_joints)} free (no bound)" if rig.free_joints else ""
    out.append(_result("units", problems, f"angles in rad within 2 pi, speeds in rad/s "
                       f"within {spec.speed_bound:g}, finite{free}"))
    out += check_stamps(spec, [m.stamp_ns for m in enc])
    if rig.tacho_joints:
        have = {m.stamp_ns for m in tach}
        paired = sum(m.stamp_ns in have for m in enc) / len(enc)
        out.append(CheckResult("pairing", paired >= PAIRED,
                               f"{100 * paired:.1f} % of encoder samples have a tachometer "
                               f"sample with the same stamp (expected >= {100 * PAIRED:g} %)"))
    if angles.size:
        q = 2 * math.pi / np.array(spec.counts_per_rev, dtype=float)
        off = np.abs(angles / q - np.round(angles / q))
        worst = float(np.max(off))
        out.append(CheckResult("quantisation", worst < 1e-6,
                               f"angles on multiples of 2 pi/{spec.counts_per_rev} rad "
                               f"(worst {worst:.2g} of a step)"))
    return out


def _bound_problems(values: np.ndarray, joints: Sequence[str], bound: float, unit: str,
                    free: Sequence[str]) -> list[str]:
    """Per joint: the first non-finite value, else the largest beyond ``bound``."""
    out: list[str] = []
    if not values.size:
        return out
    for j, name in enumerate(joints):
        col = values[:, j]
        bad = col[~np.isfinite(col)]
        if bad.size:
            out.append(f"{name} {bad[0]!r} in {bad.size} samples, expected finite")
        elif name not in free and np.any(np.abs(col) >= bound):
            worst = float(col[np.argmax(np.abs(col))])
            out.append(f"{name} {worst:.6g} {unit} beyond +-{bound:.6g} {unit} "
                       f"({int(np.sum(np.abs(col) >= bound))} samples)")
    return out


def check_stamp_clock(enc: Sequence[SensorMsg], live: bool) -> tuple[list[CheckResult], float]:
    """The stamps' clock against the probe's wall clock: for a ``live`` back end the
    median receipt - stamp within [-STAMP_AHEAD, STAMP_BEHIND] (FAIL beyond); for a
    replay or lock-step a WARN when they are not the wall clock. Also returns that
    median [s] (0 when there are no receipt times): the offset of the stamps' clock."""
    wall = [m.received_ns - m.stamp_ns for m in enc if m.received_ns]
    if not wall:
        return [], 0.0
    lag = float(np.median(wall)) * 1e-9
    within = -STAMP_AHEAD <= lag <= STAMP_BEHIND
    if within:
        detail = f"median receipt - stamp {lag * 1e3:.2f} ms"
    elif live:
        detail = (f"median receipt - stamp {lag:.6g} s, expected within "
                  f"[-{STAMP_AHEAD * 1e3:g}, {STAMP_BEHIND * 1e3:g}] ms: stamps "
                  f"{'ahead of their receipt' if lag < 0 else 'on another clock or late'}"
                  "; the controllers' stale-sample rule (max_sample_age) cannot work")
    else:
        detail = (f"stamps {lag:.3g} s from the wall clock: not a live back end's clock "
                  "(lock-step or replay); the controllers' stale-sample rule does not apply")
    return [CheckResult("stamp_clock", within or not live, detail,
                        warning=not within and not live)], lag


def check_delivery(spec: RigSpec, enc: Sequence[SensorMsg]) -> list[CheckResult]:
    """How a live back end's samples arrive: latency (receipt - stamp) and batches
    (receipts within BACK_TO_BACK Ts of each other)."""
    got = [m for m in enc if m.received_ns]
    if len(got) < MIN_TO_JUDGE:
        return []
    ts = spec.sample_period
    late = np.array([m.received_ns - m.stamp_ns for m in got], dtype=np.float64) * 1e-9
    median, p99 = float(np.median(late)), float(np.percentile(late, 99))
    rec = np.sort(np.array([m.received_ns for m in got], dtype=np.int64))
    joined = np.diff(rec) * 1e-9 < BACK_TO_BACK * ts
    # Runs of samples received back to back: a batch of n is n - 1 joined steps.
    sizes, run = [], 1
    for j in joined:
        if j:
            run += 1
        else:
            sizes.append(run)
            run = 1
    sizes.append(run)
    batched = sum(n for n in sizes if n >= BATCH) / len(got)
    detail = (f"receipt - stamp {median * 1e3:.2f} ms median (FAIL above "
              f"{LATENCY_FAIL * 1e3:g}), {p99 * 1e3:.2f} ms p99 (WARN above "
              f"{LATENCY_WARN * 1e3:g}); {100 * batched:.1f} % of the samples in batches "
              f"of {BATCH} or more, largest {max(sizes)} (WARN above {100 * BATCH_WARN:g} %, "
              f"FAIL above {100 * BATCH_FAIL:g} %)")
    fail = median > LATENCY_FAIL or batched > BATCH_FAIL
    warn = p99 > LATENCY_WARN or batched > BATCH_WARN
    return [CheckResult("delivery", not fail, detail, warning=warn and not fail)]


def check_rest_pose(spec: RigSpec, enc: Sequence[SensorMsg], motors_off: bool | None
                    ) -> list[CheckResult]:
    """The joints the contract fixes at rest (``rest_pose``) read their value, to within
    REST_COUNTS counts, while the motors are off and the rig still (else a WARN: not
    checked)."""
    rig = spec.rig
    if not rig.rest_pose:
        return []
    if motors_off is None:
        return []
    if not motors_off:
        return [CheckResult("rest_pose", True, "not checked: the motors were not off "
                            "while sampling", warning=True)]
    out = []
    for name, value in rig.rest_pose:
        j = rig.encoder_joints.index(name)
        q = 2 * math.pi / spec.counts_per_rev[j]
        col = np.array([m.values[j] for m in enc if len(m.values) == len(rig.encoder_joints)])
        if not col.size:
            continue
        if float(np.ptp(col)) > REST_COUNTS * q:
            out.append(CheckResult("rest_pose", True, f"not checked: {name} moved "
                                   f"{float(np.ptp(col)):.4g} rad while sampling",
                                   warning=True))
            continue
        got = float(np.median(col))
        ok = abs(got - value) <= (REST_COUNTS + 0.5) * q
        out.append(CheckResult(
            "rest_pose", ok, f"{name} {got:.6g} rad at rest with the motors off, expected "
            f"{value:g} rad within {REST_COUNTS} counts ({REST_COUNTS * q:.4g} rad)"
            + ("" if ok else ": offset the readings by whole counts so that the rest "
               "reads the contract's value (docs/drivers.md, section 4)")))
    return out


def check_stamps(spec: RigSpec, stamps: Sequence[int]) -> list[CheckResult]:
    """The rate and the stamp rule on a sequence of encoder stamps [ns]."""
    ts = spec.sample_period
    steps = np.diff(np.asarray(stamps, dtype=np.int64)).astype(np.float64) * 1e-9
    if steps.size == 0:
        return [CheckResult("stamps", False, "fewer than two samples")]
    # The rate is the period of the grid the stamps define (a line through them, one
    # place per sample period), not the median step: a driver starved of CPU that
    # misses every other sample has a median step of 2 Ts and its stamps are still right
    # (a loaded suite failed an honest driver so: "median step 3.8370 ms").
    jitter, shared, _ = grid_jitter(stamps, ts)
    # The period from the distinct increasing stamps: a repeated stamp is the stamp
    # rule's to fail, not a faster clock.
    increasing = np.unique(np.asarray(stamps, dtype=np.int64))
    period = grid_jitter(list(increasing), ts)[2] if len(increasing) > 1 else ts
    rate = CheckResult("rate", abs(period - ts) <= RATE_TOLERANCE * ts,
                       f"period of the stamps' grid {period * 1e3:.4f} ms (median step "
                       f"{float(np.median(steps)) * 1e3:.4f} ms), expected {ts * 1e3:g} ms "
                       f"+- {100 * RATE_TOLERANCE:g} %")
    problems = []
    if np.any(steps <= 0):
        first = int(np.argmax(steps <= 0))
        problems.append(f"{int(np.sum(steps <= 0))} steps not increasing (the first after "
                        f"sample {first}: {steps[first] * 1e3:.3f} ms)")
    periods = np.maximum(np.round(steps / ts), 1.0)
    on_grid = float(np.mean(np.abs(steps - periods * ts) <= STEP_TOLERANCE * ts))
    if on_grid < ON_GRID:
        problems.append(f"{100 * on_grid:.1f} % of steps within {100 * STEP_TOLERANCE:g} % "
                        f"of a whole number of Ts, expected >= {100 * ON_GRID:g} %")
    worst = int(np.argmax(np.abs(jitter)))
    beyond = int(np.sum(np.abs(jitter) > JITTER_BOUND * ts))
    if beyond:
        problems.append(f"{beyond} stamps more than {JITTER_BOUND:g} Ts from their place on "
                        f"the grid (worst {jitter[worst] * 1e3:+.3f} ms at sample {worst}): "
                        "a burst, or stamps taken at receipt, not acquisition jitter")
    if shared:
        problems.append(f"{shared} stamps in a place on the grid already taken (a burst or "
                        "a duplicate)")
    slots = round((int(stamps[-1]) - int(stamps[0])) * 1e-9 / ts) + 1
    missed = max(slots - len(stamps), 0)
    good = (f"increasing, {100 * on_grid:.1f} % of steps within {100 * STEP_TOLERANCE:g} % "
            f"of a whole number of Ts, jitter within {abs(jitter[worst]) * 1e3:.3f} ms of the "
            f"grid (bound {JITTER_BOUND:g} Ts), shortest step "
            f"{float(np.min(steps)) * 1e3:.3f} ms, {missed} missed "
            f"sample{'' if missed == 1 else 's'}")
    return [rate, _result("stamps", problems, good)]


def grid_jitter(stamps: Sequence[int], ts: float) -> tuple[np.ndarray, int, float]:
    """Each stamp's distance [s] from its place on the grid the stamps define, how many
    stamps fall in a place already taken, and the grid's period [s].

    The places: one on from the last for each step of about one period (a step of n
    periods, n places: missed samples), then a least-squares line through (place,
    stamp) (the back end's own clock rate and phase) and each stamp's nearest place on
    it, twice. Returns the residuals less their median, shape (n,), the count of
    repeated places and the line's slope.
    """
    t = (np.asarray(stamps, dtype=np.int64) - int(stamps[0])).astype(np.float64) * 1e-9
    slot = np.concatenate([[0.0], np.cumsum(np.maximum(np.round(np.diff(t) / ts), 1.0))])
    slope, icpt = ts, 0.0
    for _ in range(2):
        if np.ptp(slot) > 0:
            slope, icpt = (float(v) for v in np.polyfit(slot, t, 1))
        if not slope > 0:
            slope, icpt = ts, 0.0
        slot = np.round((t - icpt) / slope)
    resid = t - (icpt + slope * slot)
    return (resid - float(np.median(resid)), int(len(slot) - len(np.unique(slot))),
            float(slope))


def check_diagnostic_keys(spec: RigSpec, values: dict[str, str] | None, name: str
                          ) -> list[CheckResult]:
    """The plant's status: named ``"<node>: plant"``, with the contract's keys."""
    if values is None:
        return [CheckResult("diagnostics", False, "no status named '<node>: plant' on "
                            "diagnostics")]
    required = [*REQUIRED_KEYS, *(f"voltage_{n}" for n in spec.rig.command_names)]
    missing = [k for k in required if k not in values]
    optional = [k for k in OPTIONAL_KEYS if k not in values]
    out = [CheckResult("diagnostics", True, f"status '{name}'"),
           _result("diagnostics_keys", [f"missing {', '.join(missing)}"] if missing else [],
                   f"{len(required)} keys")]
    if optional:
        out.append(CheckResult("diagnostics_optional_keys", True,
                               f"missing {', '.join(optional)} (added later, optional)",
                               warning=True))
    return out


def voltages(spec: RigSpec, values: dict[str, str]) -> tuple[float, ...] | None:
    """The ``voltage_<name>`` values of a plant status, or None when absent/garbled."""
    try:
        return tuple(float(values[f"voltage_{n}"]) for n in spec.rig.command_names)
    except (KeyError, ValueError):
        return None


def counter(values: dict[str, str], key: str) -> int:
    """An integer diagnostics value (-1: absent or not an integer)."""
    try:
        return int(values.get(key, ""))
    except ValueError:
        return -1
