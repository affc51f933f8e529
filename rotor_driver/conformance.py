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
#: ``STEP_TOLERANCE`` x Ts of a whole number n >= 1 of sample periods; none shorter
#: than ``MIN_STEP`` x Ts (a burst or a duplicate). A step of n Ts is n - 1 missed
#: samples: allowed (counted by the plant, and by the ``samples`` check as too few).
#: The rule judges the stamps, not the back end's punctuality: a driver starved of
#: CPU on a loaded machine misses samples, and its stamps are still right.
STEP_TOLERANCE = 0.25
ON_GRID = 0.95
MIN_STEP = 0.5
#: The samples check: fewer encoder samples than this cannot be judged (FAIL); of the
#: sample instants the stamps span, at least ``PRESENT_WARN`` present (WARN below), and
#: below ``PRESENT_FAIL`` a FAIL.
MIN_TO_JUDGE = 50
PRESENT_WARN = 0.9
PRESENT_FAIL = 0.5
#: The median step may differ from Ts by this fraction (the rate check).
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
    problems = []
    if angles.size and not (np.all(np.isfinite(angles)) and np.all(np.abs(angles) < 2 * math.pi)):
        problems.append("encoder angles not finite or beyond 2 pi rad")
    if speeds.size and not (np.all(np.isfinite(speeds))
                            and np.all(np.abs(speeds) < spec.speed_bound)):
        problems.append(f"tachometer speeds not finite or beyond {spec.speed_bound:g} rad/s")
    out.append(_result("units", problems, "angles in rad, speeds in rad/s, finite"))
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
    wall = [m.received_ns - m.stamp_ns for m in enc if m.received_ns]
    if wall:
        lag = float(np.median(wall)) * 1e-9
        out.append(CheckResult("stamp_clock", True,
                               f"median receipt - stamp {lag * 1e3:.2f} ms" if abs(lag) < 0.1
                               else f"stamps {lag:.3g} s from the wall clock: not a live "
                               "back end's clock (lock-step or replay?); controllers' "
                               "stale-sample rule does not apply", warning=abs(lag) >= 0.1))
    return out


def check_stamps(spec: RigSpec, stamps: Sequence[int]) -> list[CheckResult]:
    """The rate and the stamp rule on a sequence of encoder stamps [ns]."""
    ts = spec.sample_period
    steps = np.diff(np.asarray(stamps, dtype=np.int64)).astype(np.float64) * 1e-9
    if steps.size == 0:
        return [CheckResult("stamps", False, "fewer than two samples")]
    median = float(np.median(steps))
    rate = CheckResult("rate", abs(median - ts) <= RATE_TOLERANCE * ts,
                       f"median step {median * 1e3:.4f} ms, expected {ts * 1e3:g} ms "
                       f"+- {100 * RATE_TOLERANCE:g} %")
    problems = []
    if np.any(steps <= 0):
        problems.append(f"{int(np.sum(steps <= 0))} steps not increasing")
    if np.any(steps < MIN_STEP * ts):
        problems.append(f"{int(np.sum(steps < MIN_STEP * ts))} steps shorter than "
                        f"{MIN_STEP:g} Ts")
    periods = np.maximum(np.round(steps / ts), 1.0)
    on_grid = float(np.mean(np.abs(steps - periods * ts) <= STEP_TOLERANCE * ts))
    if on_grid < ON_GRID:
        problems.append(f"{100 * on_grid:.1f} % of steps within {100 * STEP_TOLERANCE:g} % "
                        f"of a whole number of Ts, expected >= {100 * ON_GRID:g} %")
    missed = int(np.sum(periods - 1.0))
    good = (f"increasing, {100 * on_grid:.1f} % of steps within {100 * STEP_TOLERANCE:g} % "
            f"of a whole number of Ts, shortest {float(np.min(steps)) * 1e3:.3f} ms, "
            f"{missed} missed sample{'' if missed == 1 else 's'}")
    return [rate, _result("stamps", problems, good)]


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
