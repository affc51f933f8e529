"""``contract_check``: hold a live plant back end (emulator, real-rig driver, bag
replay) to the topic contract, sensor half and command half.

    contract_check trms --namespace /trms [--json]
    contract_check heli3dof --launch "heli3dof_node --ros-args --params-file heli3dof.yaml"
    contract_check trms --sensors-only            # a bag replay: no command half

Prints one line per check (``PASS``, ``WARN`` or ``FAIL`` and its name); exit
code 0 when every check passes, 1 when one fails, 2 on a usage error. The
command half sends low voltages (``--volts``; the clamping check holds a command
beyond the upper limits, then one beyond the lower ones, until a status reports
what was applied: the amplifier's limits for a diagnostics period each), then
stays silent for the watchdog check: run it on a real rig only with the rig free
to move. The rules are in docs/contract.md ("Conformance").
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import shlex
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base import contract, registry
from rotor_base.processes import stop
from rotor_driver import conformance as cf
from rotor_driver.conformance import CheckResult, RigSpec, SensorMsg
from rotor_ros.qos import contract_qos
from rotor_ros.runner import _executor

# Commands while the check drives the plant [Hz]: well inside any command_timeout >= 0.05 s.
_COMMAND_RATE = 100.0


def _stamp(msg: Any) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class ContractProbe(Node):
    """Subscribes a rig's contract topics, publishes its commands."""

    def __init__(self, spec: RigSpec, namespace: str) -> None:
        super().__init__("contract_check", namespace=namespace)
        self.spec = spec
        self.enc: list[SensorMsg] = []
        self.tach: list[SensorMsg] = []
        # (effective stamp [ns], status name, values) of the plant's statuses.
        self.diag: list[tuple[int, str, dict[str, str]]] = []
        qos = contract_qos(contract.PUBLISHER_DEPTH)
        self.sensor_subs = [
            self.create_subscription(JointState, contract.TOPIC_ENCODERS, self._on_enc, qos),
            self.create_subscription(JointState, contract.TOPIC_TACHOMETERS, self._on_tach, qos)]
        self.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, self._on_diag, qos)
        self.pub = self.create_publisher(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                         contract_qos())
        # Median receipt - stamp of the sensor half [ns]: from the stamps' clock to ours.
        self.clock_offset_ns = 0

    def _on_enc(self, msg: JointState) -> None:
        self.enc.append(SensorMsg(_stamp(msg), tuple(msg.name), tuple(msg.position),
                                  time.time_ns()))

    def _on_tach(self, msg: JointState) -> None:
        self.tach.append(SensorMsg(_stamp(msg), tuple(msg.name), tuple(msg.velocity),
                                   time.time_ns()))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.time_ns()
        stamp = _stamp(msg)
        # Diagnostics stamped on another time base (lock-step rig time): receipt time.
        when = stamp if abs(now - stamp) < 1_000_000_000 else now
        for status in msg.status:
            if status.name.endswith(": plant"):
                self.diag.append((when, status.name,
                                  {kv.key: kv.value for kv in status.values}))

    def send(self, data: Sequence[float]) -> None:
        """Publish one command."""
        self.pub.publish(Float64MultiArray(data=[float(v) for v in data]))


def _reports(spec: RigSpec, volts: tuple[float, ...], values: dict[str, str]) -> bool:
    """Whether a plant status reports ``volts`` applied (within APPLIED_TOL)."""
    got = cf.voltages(spec, values)
    return got is not None and all(math.isclose(a, b, abs_tol=cf.APPLIED_TOL)
                                   for a, b in zip(got, volts, strict=True))


class Check:
    """The command half's steps on a spinning probe."""

    def __init__(self, probe: ContractProbe, spin: Callable[[float], None],
                 command_timeout: float, wait: float) -> None:
        self.p = probe
        self.spin = spin
        self.timeout = command_timeout
        self.wait = wait

    def stream(self, volts: Sequence[float], seconds: float,
               extra: Sequence[Sequence[float]] = ()) -> int:
        """Send ``volts`` at _COMMAND_RATE for ``seconds``, ``extra`` commands once in
        the middle; return the wall time [ns] of the last command."""
        end = time.monotonic() + seconds
        sent_extra = False
        last = time.time_ns()
        while time.monotonic() < end:
            self.p.send(volts)
            last = time.time_ns()
            if not sent_extra and time.monotonic() > end - seconds / 2:
                for cmd in extra:
                    self.p.send(cmd)
                self.p.send(volts)
                sent_extra = True
            self.spin(1.0 / _COMMAND_RATE)
        return last

    def status_after(self, t_ns: int, keep: Sequence[float] | None = None,
                     until: Callable[[dict[str, str]], bool] | None = None
                     ) -> dict[str, str] | None:
        """The first plant status stamped after ``t_ns`` (with ``until``: the first that
        satisfies it, else the last one seen), commanding ``keep`` meanwhile. Waiting for
        a condition, not for one message, keeps a loaded probe (a gap in its commands
        that trips the watchdog) from failing a check that the plant passes."""
        end = time.monotonic() + self.wait
        last = None
        while time.monotonic() < end:
            for when, _, values in self.p.diag:
                if when > t_ns:
                    if until is None or until(values):
                        return values
                    last = values
            if keep is not None:
                self.p.send(keep)
            self.spin(1.0 / _COMMAND_RATE)
        return last

    def _clamping(self, spec: RigSpec, volts: tuple[float, ...], before: dict[str, str]
                  ) -> CheckResult:
        """Each limit in turn: a command 1 V beyond it, held until a status reports it;
        the voltage applied must be the limit (within APPLIED_TOL) and ``clamped`` grow."""
        problems, seen = [], []
        clamped = cf.counter(before, "clamped")
        for side, word in ((1, "upper"), (0, "lower")):
            limit = tuple(lim[side] for lim in spec.voltage_limits)
            beyond = tuple(v + (1.0 if side else -1.0) for v in limit)
            t = self.stream(beyond, 0.05)
            status = self.status_after(t, keep=beyond,
                                       until=functools.partial(_reports, spec, limit)) or {}
            got = cf.voltages(spec, status)
            seen.append(f"{beyond} -> {got}")
            for name, g, lim in zip(spec.rig.command_names, got or (None,) * len(limit),
                                    limit, strict=True):
                if g is None or not math.isclose(g, lim, abs_tol=cf.APPLIED_TOL):
                    problems.append(f"{name} {g} V applied for {lim + (1.0 if side else -1.0):g}"
                                    f" V, expected the {word} limit {lim:g} V +- "
                                    f"{cf.APPLIED_TOL:g}")
            if cf.counter(status, "clamped") <= clamped:
                problems.append(f"clamped {cf.counter(status, 'clamped')} after commands "
                                f"beyond the {word} limits (before: {clamped})")
            clamped = max(clamped, cf.counter(status, "clamped"))
            self.stream(volts, 0.05)
        return CheckResult("clamping", not problems, "; ".join(problems) if problems else
                           f"applied the limits {spec.voltage_limits} for commands 1 V "
                           f"beyond them ({'; '.join(seen)}), clamped counted")

    def _trip_time(self, watchdog: CheckResult, back: dict[str, str] | None, silence_ns: int,
                   before: dict[str, str]) -> CheckResult:
        """The watchdog's verdict with the time it took to trip: from the plant's
        ``held_from`` (the stamp of its last sample when the motors went off, on the
        stamps' clock, less the stamp clock's offset) after the last command."""
        if not watchdog.ok or back is None:
            return watchdog
        held = cf.counter(back, "held_from")
        if held <= 0 or held == cf.counter(before, "held_from"):
            return CheckResult(watchdog.name, True, watchdog.detail + "; trip time not "
                               "measured: the plant reports no new held_from", warning=True)
        took = (held + self.p.clock_offset_ns - silence_ns) * 1e-9
        bound = self.timeout + cf.WATCHDOG_SLACK
        ok = took <= bound
        return CheckResult(watchdog.name, ok, watchdog.detail + f"; the motors went off "
                           f"{took:.3f} s after the last command (expected at most "
                           f"command_timeout {self.timeout:g} + {cf.WATCHDOG_SLACK:g} s)")

    def run(self, spec: RigSpec, volts: tuple[float, ...]) -> list[CheckResult]:
        """Applied, clamped, rejected, watchdog, recovery; motors off at the end."""
        out: list[CheckResult] = []
        def applied(values: dict[str, str]) -> bool:
            got = cf.voltages(spec, values)
            return got is not None and values.get("watchdog_active") == "false" and all(
                math.isclose(a, b, abs_tol=cf.APPLIED_TOL) for a, b in zip(got, volts,
                                                                          strict=True))

        t = self.stream(volts, 1.0)
        before = self.status_after(t, keep=volts, until=applied)
        if before is None:
            return [CheckResult("command_applied", False, "no plant diagnostics while "
                                "commanding")]
        got = cf.voltages(spec, before)
        out.append(CheckResult("command_applied", applied(before),
            f"reported {got}, watchdog_active {before.get('watchdog_active')} while "
            f"commanding {volts}"))
        n = len(volts)
        bad = [[math.nan] * n, [0.0] * (n - 1) + [math.inf], [0.0] * (n - 1),
               [0.0] * (n + 1)]
        keys = ("rejected_nonfinite", "rejected_length")
        t = self.stream(volts, 1.0, extra=bad)
        after = self.status_after(t, keep=volts, until=lambda v: all(
            cf.counter(v, k) > cf.counter(before, k) for k in keys)) or {}
        d = {k: cf.counter(after, k) - cf.counter(before, k) for k in keys}
        out.append(CheckResult("reject_nonfinite", d["rejected_nonfinite"] == 2,
                               f"rejected_nonfinite +{d['rejected_nonfinite']} for 2 "
                               "non-finite commands (expected +2)"))
        out.append(CheckResult("reject_length", d["rejected_length"] == 2,
                               f"rejected_length +{d['rejected_length']} for 2 commands of "
                               "the wrong length (expected +2)"))
        out.append(self._clamping(spec, volts, after))
        t = self.stream(volts, 0.5)
        after = self.status_after(t, keep=volts, until=applied) or after
        trips = cf.counter(after, "watchdog_trips")
        silence = self.stream(volts, 0.2)
        deadline = silence + round((self.timeout + spec.sample_period) * 1e9)
        # The first status that says the motors are off (the trip time is judged from
        # held_from below, not from when a status happened to come).
        off = self.status_after(deadline, until=lambda v: v.get("watchdog_active") == "true")
        zero = off is not None and cf.voltages(spec, off) == (0.0,) * n
        watchdog = CheckResult(
            "watchdog", zero and off is not None and off.get("watchdog_active") == "true"
            and cf.counter(off, "watchdog_trips") > trips,
            f"after {self.timeout + spec.sample_period:.3f} s of silence: voltages "
            f"{cf.voltages(spec, off) if off else None}, watchdog_active "
            f"{off.get('watchdog_active') if off else None}, watchdog_trips "
            f"{trips} -> {cf.counter(off, 'watchdog_trips') if off else None}")
        t = self.stream(volts, 0.5)
        back = self.status_after(t, keep=volts, until=applied)
        got = cf.voltages(spec, back) if back else None
        out.append(self._trip_time(watchdog, back, silence, after))
        out.append(CheckResult("watchdog_recovery", back is not None and applied(back),
                               f"after commands resumed: voltages {got}, watchdog_active "
                               f"{back.get('watchdog_active') if back else None}"))
        for _ in range(5):
            self.p.send([0.0] * n if spec.voltage_limits[0][0] <= 0.0
                        else [lim[0] for lim in spec.voltage_limits])
            self.spin(0.01)
        return out


def run_checks(rig: str, namespace: str | None = None, duration: float = 2.0,
               command_timeout: float = 0.1, sensors_only: bool = False,
               volts: tuple[float, ...] | None = None, wait: float = 30.0,
               alive: Callable[[], bool] = lambda: True) -> list[CheckResult]:
    """Every check against the back end on ``namespace`` (default the rig's), with rclpy
    initialised by the caller. ``alive``: False stops waiting (a launched back end died)."""
    spec = cf.rig_spec(rig)
    probe = ContractProbe(spec, namespace or spec.rig.namespace)
    executor = _executor()
    executor.add_node(probe)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            executor.spin_once(timeout_sec=max(0.0, min(0.01, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    try:
        # ``wait`` bounds the first sample, each sample gives the next a second more.
        first = cf.FirstSamples(time.monotonic(), wait)
        while (len(probe.enc) < 10 and not first.expired(time.monotonic(), len(probe.enc))
               and alive()):
            spin(0.05)
        if len(probe.enc) < 10:
            return [CheckResult("samples", False, f"{len(probe.enc)} encoder samples within "
                                f"{wait:g} s on {probe.resolve_topic_name('encoders')}")]
        probe.enc.clear()
        probe.tach.clear()
        spin(duration)
        enc, tach = list(probe.enc), list(probe.tach)
        window = (enc[0].received_ns, enc[-1].received_ns) if enc else (0, 0)
        out = cf.check_topics(spec, dict(probe.get_topic_names_and_types()), sensors_only)
        out += cf.check_qos(_endpoints(probe, spec, sensors_only))
        out += cf.check_samples(spec, enc, tach, int(0.9 * duration / spec.sample_period))
        if sensors_only:
            return out + cf.check_stamp_clock(enc, live=False)[0]
        # The command half reads the diagnostics only: 1000 samples/s would crowd them out
        # of a loaded probe.
        for sub in probe.sensor_subs:
            probe.destroy_subscription(sub)
        spin(max(0.0, min(wait, 1.5) - duration))
        name, values = (probe.diag[-1][1], probe.diag[-1][2]) if probe.diag else ("", None)
        out += cf.check_diagnostic_keys(spec, values, name)
        # A live back end (real time): its stamps on the wall clock, delivered promptly.
        live = values is not None and values.get("mode", "realtime") != "lockstep"
        clock, lag = cf.check_stamp_clock(enc, live)
        out += clock
        probe.clock_offset_ns = round(lag * 1e9)
        if live and all(r.ok for r in clock):
            out += cf.check_delivery(spec, enc)   # (stamps on another clock: not judged)
        during = [v for when, _, v in probe.diag if window[0] <= when <= window[1] + 500_000_000]
        out += cf.check_rest_pose(spec, enc, all(v.get("watchdog_active") == "true"
                                                 for v in during) if during else None)
        out += Check(probe, spin, command_timeout, min(wait, 5.0)).run(
            spec, volts or spec.check_volts)
        return out
    finally:
        executor.remove_node(probe)
        probe.destroy_node()


def _endpoints(probe: Node, spec: RigSpec, sensors_only: bool
               ) -> dict[str, list[tuple[str, str]]]:
    def profiles(infos: Any, skip: str = "contract_check") -> list[tuple[str, str]]:
        return [(i.qos_profile.reliability.name, i.qos_profile.durability.name)
                for i in infos if i.node_name != skip]

    enc = probe.resolve_topic_name(contract.TOPIC_ENCODERS)
    pubs = probe.get_publishers_info_by_topic(enc)
    out = {"encoders publisher": profiles(pubs)}
    if spec.rig.tacho_joints:
        out["tachometers publisher"] = profiles(probe.get_publishers_info_by_topic(
            probe.resolve_topic_name(contract.TOPIC_TACHOMETERS)))
    if not sensors_only:
        plants = {(i.node_namespace, i.node_name) for i in pubs}
        subs = probe.get_subscriptions_info_by_topic(
            probe.resolve_topic_name(contract.TOPIC_MOTOR_VOLTAGE))
        out["motor_voltage subscriber"] = profiles(
            [i for i in subs if (i.node_namespace, i.node_name) in plants])
    return out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="contract_check", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="Rules: docs/contract.md, 'Conformance'.")
    ap.add_argument("rig", choices=registry.rig_choices(ap.error))
    ap.add_argument("--namespace", help="the back end's namespace (default the rig's)")
    ap.add_argument("--launch", metavar="CMD", help="start the back end from this command "
                    "line, check it, stop it with SIGINT and check that it exits with 0")
    ap.add_argument("--duration", type=float, default=2.0, help="seconds of samples for the "
                    "sensor half (default 2)")
    ap.add_argument("--command-timeout", type=float, default=0.1,
                    help="the back end's watchdog time [s] (default 0.1, the contract's)")
    ap.add_argument("--volts", type=float, nargs="+", help="the low command the check "
                    "sends [V] (default TRMS 0.3 0.1, helicopter 0.5 0.5)")
    ap.add_argument("--sensors-only", action="store_true", help="skip the command half "
                    "(a bag replay)")
    ap.add_argument("--wait", type=float, default=30.0, help="seconds to wait for the first "
                    "sample (default 30); each sample gives the next one a second more")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``contract_check``."""
    args = _parser().parse_args(argv)
    spec = cf.rig_spec(args.rig)
    if args.volts is not None and len(args.volts) != len(spec.rig.command_names):
        print(f"contract_check: --volts takes {len(spec.rig.command_names)} values "
              f"({', '.join(spec.rig.command_names)}), got {len(args.volts)}", file=sys.stderr)
        return 2
    if not all(x > 0 and math.isfinite(x) for x in (args.duration, args.command_timeout,
                                                     args.wait)):
        print("contract_check: --duration, --command-timeout and --wait must be > 0",
              file=sys.stderr)
        return 2
    backend = subprocess.Popen(shlex.split(args.launch)) if args.launch else None
    rclpy.init()
    try:
        results = run_checks(args.rig, args.namespace, args.duration, args.command_timeout,
                             args.sensors_only, tuple(args.volts) if args.volts else None,
                             args.wait, alive=lambda: backend is None or backend.poll() is None)
    finally:
        rclpy.try_shutdown()
        if backend is not None:
            code = stop(backend, 10.0)
    if backend is not None:
        results.append(CheckResult("clean_exit", code == 0, f"exit code {code} on SIGINT "
                                   "(expected 0)"))
    if args.json:
        print(json.dumps([r.__dict__ for r in results], indent=2))
    else:
        for r in results:
            print(r.line())
    return 0 if all(r.ok for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
