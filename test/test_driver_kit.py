"""The plant shell fails safe: each hole of issue 12 reproduced, and closed.

Pure parts (command guard, watchdog, stale-sample rule) without ROS; the rest as
real processes over Fast DDS.
"""

from __future__ import annotations

import math
import signal
import sys

import pytest
from conftest import CONFIG, ROOT
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base.staleness import SampleAgeParams, is_stale, sample_age
from rotor_driver.kit import CommandGuard, Watchdog

KIT_DRIVER = ROOT / "test" / "kit_driver.py"
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


# ------------------------------------------------------------------ pure parts
@pytest.mark.parametrize(("cmd", "verdict", "applied"), [
    ([0.5, -0.5], "ok", (0.5, -0.5)),
    ([9.0, -1e308], "clamped", (2.5, -2.5)),
    ([math.nan, 0.0], "rejected_nonfinite", None),
    ([0.0, -math.inf], "rejected_nonfinite", None),
    ([1.0], "rejected_length", None),
    ([1.0, 2.0, 3.0], "rejected_length", None),
])
def test_command_guard_rejects_clamps_and_counts(cmd, verdict, applied) -> None:
    guard = CommandGuard(((-2.5, 2.5), (-2.5, 2.5)))
    assert guard.check(cmd) == (verdict, applied)
    counts = guard.counters.as_dict()
    assert counts[verdict if verdict != "ok" else "commands_valid"] == 1
    assert counts["commands_valid"] == (applied is not None)


def test_watchdog_trips_once_per_silence_on_the_callers_clock() -> None:
    wd = Watchdog(0.1)
    assert wd.active
    assert not wd.expired(100.0)
    wd.feed(100.0)
    assert not wd.active
    assert not wd.expired(100.1)
    assert wd.expired(100.2)
    assert wd.active
    assert wd.trips == 1
    assert not wd.expired(100.3)                      # counted once
    wd.feed(100.3)
    wd.force()
    assert wd.active
    assert wd.trips == 1


@pytest.mark.parametrize(("age_s", "stale"), [(0.0, False), (0.099, False), (0.101, True),
                                              (1.0, True), (-0.05, False)])
def test_samples_older_than_max_sample_age_are_stale(age_s, stale) -> None:
    p = SampleAgeParams(max_sample_age=0.1)
    now = 1_800_000_000 * 10**9
    assert is_stale(now - round(age_s * 1e9), now, p) is stale


def test_lockstep_stamps_from_zero_are_never_stale() -> None:
    p = SampleAgeParams()
    now = 1_800_000_000 * 10**9
    assert sample_age(2_000_000, now, p) is None
    assert not is_stale(2_000_000, now, p)


# ----------------------------------------------------------------- helpers
def _plant_status(msg: DiagnosticArray) -> DiagnosticStatus | None:
    return next((s for s in msg.status if s.name.endswith(": plant")), None)


class Diag:
    """Every plant status seen on a namespace's diagnostics."""

    def __init__(self, node, ns: str = "/trms") -> None:
        self.seen: list[DiagnosticStatus] = []
        node.create_subscription(DiagnosticArray, f"{ns}/diagnostics", self._on, QOS)

    def _on(self, msg: DiagnosticArray) -> None:
        status = _plant_status(msg)
        if status is not None:
            self.seen.append(status)

    def values(self, status: DiagnosticStatus | None = None) -> dict[str, str]:
        status = status or (self.seen[-1] if self.seen else None)
        return {kv.key: kv.value for kv in status.values} if status else {}

    def any(self, pred) -> bool:
        return any(pred(s, self.values(s)) for s in self.seen)


def _log(proc) -> str:
    with open(proc.log_path, encoding="utf-8") as f:
        return f.read()


# ------------------------------------------------------------ the holes
def test_a_failing_sample_loop_stops_the_motors_reports_error_and_exits_nonzero(
        procs, ros_node) -> None:
    """The back end raises in the sample loop (a bus error; before the parameter ranges of
    issue 13, absurd parameters made the emulator's state non-finite the same way).
    Before: the thread died, the process stayed up reporting OK."""
    d = Diag(ros_node)
    pub = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
    plant = procs.run([sys.executable, str(KIT_DRIVER), "--fail-at", "1500"])
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 180)

    def commanding() -> bool:
        pub.publish(Float64MultiArray(data=[2.5, 2.5]))
        return plant.poll() is not None
    assert ros_node.spin_until(commanding, 180)
    assert plant.returncode == 1
    ros_node.spin_until(lambda: d.any(lambda s, v: s.level == DiagnosticStatus.ERROR), 5)
    errors = [s for s in d.seen if s.level == DiagnosticStatus.ERROR]
    assert errors, [s.message for s in d.seen]
    assert "failed" in errors[-1].message
    assert "motors off" not in errors[-1].message
    values = d.values(errors[-1])
    assert values["voltage_main"] == values["voltage_tail"] == "0.000000"
    assert "Traceback" not in _log(plant)


def test_a_stalled_sample_loop_turns_the_motors_off_while_commands_keep_coming(
        procs, ros_node) -> None:
    """The kit's watchdog lives in its own thread: a sample loop that blocks (a hung bus)
    for 1 s turns the motors off though a controller keeps commanding, and reports it."""
    d = Diag(ros_node)
    pub = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
    procs.run([sys.executable, str(ROOT / "test" / "kit_driver.py"), "--stall-at", "1500"])

    def stalled() -> bool:
        pub.publish(Float64MultiArray(data=[0.5, 0.5]))
        return d.any(lambda s, v: "stalled" in s.message)
    assert ros_node.spin_until(stalled, 180)
    during = next(s for s in d.seen if "stalled" in s.message)
    assert during.level == DiagnosticStatus.ERROR
    assert d.values(during)["voltage_main"] == "0.000000"

    def recovered() -> bool:
        pub.publish(Float64MultiArray(data=[0.5, 0.5]))
        return d.seen[-1].message == "running" and d.values()["voltage_main"] == "0.500000"
    assert ros_node.spin_until(recovered, 20)


def test_a_second_command_source_is_reported(procs, ros_node) -> None:
    d = Diag(ros_node)
    controller = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
    stray = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
    procs.node("rotor_plant.trms.node", params_file=CONFIG / "trms.yaml")

    def reported() -> bool:
        controller.publish(Float64MultiArray(data=[0.2, 0.0]))
        stray.publish(Float64MultiArray(data=[2.5, 2.5]))
        return d.any(lambda s, v: v.get("command_publishers") == "2")
    assert ros_node.spin_until(reported, 180)
    status = next(s for s in d.seen if d.values(s).get("command_publishers") == "2")
    assert status.level == DiagnosticStatus.WARN
    assert "2 command sources" in status.message


def test_a_second_plant_in_the_namespace_is_reported_as_an_error(procs, ros_node) -> None:
    d = Diag(ros_node)
    for _ in range(2):
        procs.node("rotor_plant.trms.node", params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: d.any(lambda s, v: v.get("plant_publishers") == "2"),
                               180)
    status = next(s for s in d.seen if d.values(s).get("plant_publishers") == "2")
    assert status.level == DiagnosticStatus.ERROR
    assert "2 plants" in status.message


def test_lockstep_with_two_command_sources_is_held_and_extras_counted(procs, ros_node) -> None:
    """Two controllers answering each sample advanced the plant twice per sample."""
    d = Diag(ros_node)
    pubs = [ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
            for _ in range(2)]
    seen: list[JointState] = []

    def answer(msg: JointState) -> None:
        seen.append(msg)
        for pub in pubs:
            pub.publish(Float64MultiArray(data=[0.0, 0.0]))

    ros_node.create_subscription(JointState, "/trms/encoders", answer, QOS)
    ros_node.create_subscription(JointState, "/trms/tachometers", lambda m: None, QOS)
    procs.node("rotor_plant.trms.node", "-p", "mode:=lockstep",
               params_file=CONFIG / "trms.yaml")
    def held_reports() -> list:
        return [s for s in d.seen if "lock-step held" in s.message]

    # Held, and steadily so: the first report can be taken while the sample in flight
    # when the hold began is still being counted (501 then 502 under load).
    assert ros_node.spin_until(lambda: len(held_reports()) >= 2 and d.values(
        held_reports()[-1])["samples"] == d.values(held_reports()[-2])["samples"], 180)
    held = held_reports()[-1]
    assert held.level == DiagnosticStatus.ERROR
    extras = int(d.values(held)["extra_answers"])
    for pub in pubs:                              # answers to a held handshake
        pub.publish(Float64MultiArray(data=[0.0, 0.0]))
    assert ros_node.spin_until(
        lambda: int(d.values().get("extra_answers", 0)) >= extras + 2, 30)
    # Held: the extra answers advanced nothing (rig time and samples stand still).
    assert d.values()["rig_time"] == d.values(held)["rig_time"]
    assert d.values()["samples"] == d.values(held)["samples"]


@pytest.mark.parametrize("stray", ["transient_local_subscriber", "best_effort_publisher"])
def test_lockstep_does_not_wait_for_an_endpoint_that_can_never_match(stray, procs,
                                                                     ros_node) -> None:
    if stray == "transient_local_subscriber":
        ros_node.create_subscription(JointState, "/trms/encoders", lambda m: None, QoSProfile(
            depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    else:
        ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    seen: list[JointState] = []
    pub = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)

    def answer(msg: JointState) -> None:
        seen.append(msg)
        pub.publish(Float64MultiArray(data=[0.0, 0.0]))

    ros_node.create_subscription(JointState, "/trms/encoders", answer, QOS)
    ros_node.create_subscription(JointState, "/trms/tachometers", lambda m: None, QOS)
    plant = procs.node("rotor_plant.trms.node", "-p", "mode:=lockstep", "-p",
                       "stop_after:=0.5", params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: plant.poll() is not None, 240), len(seen)
    assert plant.returncode == 0
    assert len(seen) == 250
    assert "it can never match" in _log(plant)


def test_lockstep_waiting_says_for_what(procs, ros_node) -> None:
    d = Diag(ros_node)
    procs.node("rotor_plant.trms.node", "-p", "mode:=lockstep",
               params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: bool(d.values().get("waiting_for")), 180)
    assert "/trms/motor_voltage" in d.values()["waiting_for"]


def test_a_lockstep_plant_refuses_use_sim_time(procs) -> None:
    plant = procs.node("rotor_plant.trms.node", "-p", "mode:=lockstep", "-p",
                       "use_sim_time:=true", params_file=CONFIG / "trms.yaml")
    assert plant.wait(180) == 2
    assert "use_sim_time" in _log(plant)


def test_a_frozen_controller_does_not_answer_the_backlog(procs, ros_node) -> None:
    """SIGSTOP for 1 s: the controller used to answer 0.5-1 s old samples at full
    voltage and the plant re-energised on them. Now no sample stamped more than
    max_sample_age (0.1 s) before the controller resumed is answered."""
    answered: list[int] = []
    ros_node.create_subscription(JointState, "/trms/tsmc_state", lambda m: answered.append(
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), QOS)
    d = Diag(ros_node)
    procs.node("rotor_plant.trms.node", "-p", "initial.at_rest:=false", "-p",
               "initial.rotors_at_hover:=true", params_file=CONFIG / "trms.yaml")
    ctrl = procs.node("rotor_control.tsmc.node", "-p", "pitch_offset:=0.0",
                      params_file=CONFIG / "tsmc.yaml")
    assert ros_node.spin_until(lambda: len(answered) > 500, 180)
    import time as _time

    ctrl.send_signal(signal.SIGSTOP)
    stopped_ns = _time.time_ns()
    ros_node.spin_until(lambda: False, 1.0)
    assert ros_node.spin_until(lambda: d.values().get("watchdog_active") == "true", 5)
    resumed_ns = _time.time_ns()
    ctrl.send_signal(signal.SIGCONT)
    n = len(answered)
    assert ros_node.spin_until(lambda: len(answered) > n + 200, 30)
    backlog = [s for s in answered if stopped_ns + 10**8 < s < resumed_ns - 10**8]
    assert not backlog, f"{len(backlog)} samples answered from the frozen second"


def test_the_sample_loop_starts_once_whoever_asks(ros_env) -> None:
    """The hole a loaded suite without SCHED_FIFO found: a real-time plant's constructor
    and its supervisor thread could both start the rig (wait_for_controller false and a
    reader already matched): two sample loops on one queue published the samples out of
    order (contract_check: "19 steps not increasing"), and the rig's clock restarted.
    Here the constructor starts it and two more threads ask at once."""
    import threading

    import rclpy

    from rotor_plant.trms.node import make_node

    rclpy.init(args=["--ros-args", "--params-file", str(CONFIG / "trms.yaml"), "-p",
                     "realtime_priority:=0"], domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = make_node()
    try:
        t0 = node.emulated.t0_ns
        assert node.started
        assert t0 > 0
        barrier = threading.Barrier(2)

        def ask() -> None:
            barrier.wait()
            node._start_realtime()

        askers = [threading.Thread(target=ask) for _ in range(2)]
        for t in askers:
            t.start()
        for t in askers:
            t.join(10)
        loops = [t for t in threading.enumerate() if t.name == "plant-samples"]
        assert len(loops) == 1
        assert node.emulated.t0_ns == t0                 # the rig's clock did not restart
        # The supervisor starts the rig only when asked to wait for a controller.
        node._connected_steadily = lambda: True          # type: ignore[method-assign]
        node.on_supervise(0.0)
        assert [t.name for t in threading.enumerate()].count("plant-samples") == 1
    finally:
        node.stop_publishing()
        node.destroy_node()
        rclpy.shutdown()
