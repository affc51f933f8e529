"""Plant-node machinery shared by every emulated rig.

A :class:`PlantNode` owns the timers, the topics and the safety logic
(validation of commands, clamping, watchdog, lock-step handshake) and calls a
pure rig core through :class:`rotor_plant.plant_core.PlantCore`. The physics never runs inside a
message conversion: the node only decides *when* the core advances.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_plant import contract
from rotor_plant.errors import ConfigError
from rotor_plant.paramspec import spec
from rotor_plant.plant_core import Rig, core_for, stamp_ns
from rotor_plant.ros_common import contract_qos
from rotor_plant.ros_params import declare_and_load
from rotor_plant.rt_sched import SchedParams, apply_realtime_priority

# Real time: how long before a sample's instant the sample clock wakes to prepare it [s].
_LEAD = 0.0003


def _wait_until(due_ns: int) -> None:
    """Sleep to ``due_ns`` (system clock), the last 80 us spinning: ``time.sleep``
    overshoots by 50-100 us here, a fifth of the timing budget (measured: 94 % of
    samples within 0.5 ms with sleep alone, 98 % with the spin)."""
    wait = (due_ns - time.time_ns()) * 1e-9
    if wait > 1e-4:
        time.sleep(wait - 8e-5)
    while time.time_ns() < due_ns:
        pass


@dataclass(frozen=True)
class PlantNodeParams:
    """Timing and safety parameters of a plant node."""

    mode: str = spec("realtime", "realtime: integrate against the wall clock; lockstep: "
                     "advance one sample per answered command, publish /clock",
                     choices=("realtime", "lockstep"))
    plant_rate: float = spec(1000.0, "integration rate [Hz] (RK4 step <= 1/plant_rate)",
                             low=10.0, high=100000.0)
    sensor_rate: float = spec(500.0, "sensor sample rate [Hz]", low=1.0, high=10000.0)
    command_timeout: float = spec(0.1, "watchdog: motors off after this long without a "
                                  "valid command [s]", low=0.001, high=60.0)
    lockstep_timeout: float = spec(1.0, "lock-step: advance anyway after this long "
                                   "(wall time) without a command [s]", low=0.001, high=3600.0)
    diagnostics_rate: float = spec(2.0, "diagnostics rate [Hz]", low=0.1, high=100.0)
    seed: int = spec(0, "seed of the sensor-noise generator", low=0, high=2**63 - 1)
    wait_for_controller: bool = spec(False, "real-time mode: start the rig's clock only once a "
                                     "controller is connected (lock-step always waits)")
    await_subscribers: str = spec("", "comma-separated fully qualified node names (for "
                                  "example /trms/rig_monitor) that must also subscribe the "
                                  "samples before the run starts, so that an observer or "
                                  "recorder sees sample 0; empty = only the controller")
    stop_after: float = spec(0.0, "end the run after this much rig time [s]: motors off, "
                             "final diagnostics, node exits; 0 = run until stopped",
                             low=0.0, high=1e7)

    def __post_init__(self) -> None:
        if self.sensor_rate > self.plant_rate:
            raise ConfigError(f"parameter 'sensor_rate' = {self.sensor_rate:g}: expected at "
                              f"most plant_rate = {self.plant_rate:g}")


class PlantNode(Node):
    """A rig exposed on the topic contract.

    Parameters
    ----------
    name : str
        Node name.
    rig_contract : contract.RigContract
    rig_params_cls : type
        The rig's parameter dataclass (its fields are the node's other parameters).
    make_rig : callable
        ``make_rig(rig_params, rng) -> rig`` (a :class:`rotor_plant.plant_core.Rig`).
    reading_cls : type
        The rig's reading dataclass (its ``ANGLES`` and ``SPEEDS`` name the
        fields that sensor faults act on).
    sample_messages : callable
        ``sample_messages(node, reading, stamp)``: the ``(publisher, message)``
        pairs of one sample's reading, in publication order.
    """

    def __init__(self, name: str, rig_contract: contract.RigContract, rig_params_cls: type,
                 make_rig: Callable[[Any, np.random.Generator], Rig], reading_cls: type,
                 sample_messages: Callable[[PlantNode, Any, TimeMsg], list[tuple[Any, Any]]]
                 ) -> None:
        super().__init__(name, namespace=rig_contract.namespace,
                         automatically_declare_parameters_from_overrides=True)
        self.params, self.rig_params, self.sched = declare_and_load(
            self, [(PlantNodeParams, ""), (rig_params_cls, ""), (SchedParams, "")])
        self.scheduling = "normal"
        self.contract = rig_contract
        p = self.params
        self.rig = make_rig(self.rig_params, np.random.default_rng(p.seed))
        self.core = core_for(self.rig, len(rig_contract.command_names), p.sensor_rate,
                             p.plant_rate, p.command_timeout, p.stop_after,
                             self.rig_params.faults, p.seed, reading_cls)
        self._sent = True
        self._sample_messages = sample_messages
        self.lockstep = p.mode == "lockstep"
        self.done = False
        qos = contract_qos()
        pub_qos = contract_qos(contract.PUBLISHER_DEPTH)
        self.pub_encoders = self.create_publisher(JointState, contract.TOPIC_ENCODERS, pub_qos)
        self.pub_tacho = (self.create_publisher(JointState, contract.TOPIC_TACHOMETERS, pub_qos)
                          if rig_contract.tacho_joints else None)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, qos)
        self.sub_cmd = self.create_subscription(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                                self._on_command, qos)
        self.create_timer(1.0 / p.diagnostics_rate, self.publish_diagnostics)
        self.t0_ns = 0
        self.started = False
        self._lock = threading.Lock()
        self._clock_thread: threading.Thread | None = None
        self._stopping = False
        self._due_ns = 0
        self._connected_ticks = 0
        if self.lockstep:
            # Same QoS as the samples (docs/contract.md): a recorder starved for a
            # moment gets the missed ticks resent instead of losing them.
            self.pub_clock = self.create_publisher(Clock, "/clock", pub_qos)
            self.waiting_since = 0.0
            self.create_timer(0.01, self._lockstep_tick)
        elif p.wait_for_controller:
            self._wait_timer = self.create_timer(0.01, self._wait_tick)
        else:
            self._start_realtime()
        self.get_logger().info(
            f"plant up: mode {p.mode}, plant {p.plant_rate:g} Hz, sensors {p.sensor_rate:g} Hz")

    # ----------------------------------------------------------------- commands
    def _on_command(self, msg: Float64MultiArray) -> None:
        values = [float(v) for v in msg.data]
        if self._clock_thread is not None:
            # Real time: the rig is integrated up to the moment the command
            # arrives, so that it takes effect then (as on the real rig).
            with self._lock:
                if not self.core.finished:
                    self.core.advance_to(self._rig_now(), self._on_sample)
                self.core.command(values)
            return
        self.core.command(values)
        if self.lockstep and self.started and not self.core.finished:
            # Any command, valid or not, answers the sample in flight: the
            # handshake must not stall on a bad message (it was counted).
            self._lockstep_advance()

    # ------------------------------------------------------------------ samples
    def _stamp(self, t: float) -> TimeMsg:
        ns = stamp_ns(t, self.t0_ns)
        return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def _on_sample(self, t: float) -> None:
        if self.lockstep:
            self.pub_clock.publish(Clock(clock=self._stamp(t)))
        reading = self.core.sense(self.rig.read())
        self._sent = reading is not None
        if reading is not None:
            messages = self._sample_messages(self, reading, self._stamp(t))
            if self._due_ns:                # real time: hold the messages to their instant
                _wait_until(self._due_ns)
            for pub, msg in messages:
                pub.publish(msg)

    def _finish_if_done(self) -> None:
        if self.core.finished and not self.done:
            self.publish_diagnostics()
            self.done = True
            self.get_logger().info(f"run finished at rig time {self.rig.t:.3f} s")

    def controller_connected(self) -> bool:
        """A node that commands the motors subscribes the samples, all matched.

        Graph information and endpoint matching arrive separately in DDS; both
        are checked so that the first sample is not lost to a half-made match.
        """
        cmd_topic = self.resolve_topic_name(contract.TOPIC_MOTOR_VOLTAGE)
        commanders = {(i.node_namespace, i.node_name)
                      for i in self.get_publishers_info_by_topic(cmd_topic)}
        if not commanders or self.sub_cmd.get_publisher_count() < len(commanders):
            return False
        pubs = [self.pub_encoders] + ([self.pub_tacho] if self.pub_tacho else [])
        required = [n.strip() for n in self.params.await_subscribers.split(",") if n.strip()]
        for pub in pubs:
            subs = self.get_subscriptions_info_by_topic(pub.topic_name)
            if not any((i.node_namespace, i.node_name) in commanders for i in subs):
                return False
            present = {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in subs}
            if any(name not in present for name in required):
                return False
            if pub.get_subscription_count() < len(subs):
                return False
        return True

    def _connected_steadily(self) -> bool:
        # Three consecutive 10 ms checks: a match seen once may still be settling.
        self._connected_ticks = self._connected_ticks + 1 if self.controller_connected() else 0
        return self._connected_ticks >= 3

    def _wait_tick(self) -> None:
        if not self.started and self._connected_steadily():
            self._wait_timer.cancel()
            self._start_realtime()

    def _start_realtime(self) -> None:
        # Real time only: a lock-step plant at SCHED_FIFO would be a busy
        # real-time process starving everything else on the machine.
        self.scheduling = apply_realtime_priority(self.sched.realtime_priority,
                                                  self.get_logger())
        self.started = True
        self.t0_ns = self.get_clock().now().nanoseconds
        # The sample clock runs in a thread of its own that sleeps to each sample's
        # deadline: an executor timer drifts against the wall clock (about 1 us per
        # 1 ms tick here), which put samples up to a tick late. Commands (executor
        # thread) and samples (this thread) share the core under a lock.
        self._clock_thread = threading.Thread(target=self._sample_clock, name="plant-clock",
                                              daemon=True)
        self._clock_thread.start()

    def _rig_now(self) -> float:
        """Rig time [s] of the wall clock now (real-time mode)."""
        return (self.get_clock().now().nanoseconds - self.t0_ns) * 1e-9

    def _sample_clock(self) -> None:
        # Wake a little before each sample, integrate to its instant and build its
        # messages, then publish them at the instant itself: the work is done
        # before the deadline, not after it. A command arriving within that lead
        # takes effect at the sample instant (at most _LEAD late; the 1 ms RK4 step
        # bounds the timing resolution of the rig's inputs anyway).
        while not self.core.finished and not self._stopping:
            t_next = self.core.next_sample
            due_ns = self.t0_ns + round(t_next * 1e9)
            wait = (due_ns - self.get_clock().now().nanoseconds) * 1e-9 - _LEAD
            if wait > 0:
                time.sleep(wait)
            with self._lock:
                if self._stopping:
                    return
                self._due_ns = due_ns
                self.core.advance_to(max(self._rig_now(), t_next), self._on_sample)
                self._due_ns = 0
            self._finish_if_done()

    def destroy_node(self) -> None:
        """Stop the sample clock before the publishers go."""
        # Also called by rclpy's shutdown on a node whose __init__ failed.
        self._stopping = True
        thread = getattr(self, "_clock_thread", None)
        if thread is not None:
            thread.join(timeout=1.0)
        super().destroy_node()

    def _lockstep_tick(self) -> None:
        if self.core.finished:
            return
        now = self.get_clock().now().nanoseconds * 1e-9
        if not self.started:
            # Wait for a controller: someone must answer the samples.
            if self._connected_steadily():
                self.started = True
                self.core.take_sample(self._on_sample)
                self.waiting_since = now
                if not self._sent:
                    self._lockstep_advance()
            return
        if now - self.waiting_since > self.params.lockstep_timeout:
            self.core.counters.lockstep_timeouts += 1
            self._lockstep_advance()

    def _lockstep_advance(self) -> None:
        # A sample dropped by an injected fault has no answer to wait for.
        self.core.step_sample(self._on_sample)
        while not self._sent and not self.core.finished:
            self.core.step_sample(self._on_sample)
        self.waiting_since = self.get_clock().now().nanoseconds * 1e-9
        self._finish_if_done()

    # -------------------------------------------------------------- diagnostics
    def diagnostic_values(self) -> dict[str, str]:
        """Key-values of the plant's diagnostic status."""
        core = self.core
        out = {"mode": self.params.mode, "scheduling": self.scheduling,
               "rig_time": f"{self.rig.t:.6f}",
               "finished": str(core.finished).lower(),
               "watchdog_active": str(core.watchdog_active).lower()}
        out.update({k: str(v) for k, v in core.counters.as_dict().items()})
        faults = core.faults
        out["faults_active"] = ",".join(faults.active(self.rig.t)) if faults else ""
        if faults is not None:
            out.update({k: str(v) for k, v in faults.counts.items()})
        out.update({f"voltage_{n}": f"{x:.6f}"
                    for n, x in zip(self.contract.command_names, self.rig.voltage,
                                    strict=True)})
        return out

    def publish_diagnostics(self) -> None:
        """Publish the plant status on ``diagnostics``."""
        level, message = DiagnosticStatus.OK, "running"
        if self.core.finished:
            message = "run finished"
        elif self.core.watchdog_active:
            level, message = DiagnosticStatus.WARN, "motors off: no valid command (watchdog)"
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: plant",
                                  message=message, hardware_id="emulator",
                                  values=[KeyValue(key=k, value=x)
                                          for k, x in self.diagnostic_values().items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._stamp(self.rig.t)
        self.pub_diag.publish(msg)
