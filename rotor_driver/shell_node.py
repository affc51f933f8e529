"""The plant shell: any :class:`rotor_driver.kit.Hardware` on the topic contract.

The shell owns what every back end needs and what keeps a rig safe, so that a
driver implements only open/close, read a sample and write voltages
(docs/drivers.md):

- ``motor_voltage`` validation: wrong length and non-finite commands rejected,
  out-of-range ones clamped, all counted;
- a watchdog on the steady clock (``time.monotonic``), in a supervisor thread of
  its own: motors off ``command_timeout`` after the last valid command, whatever
  the sample loop, ROS time or ``use_sim_time`` do. The same thread turns the
  motors off and reports ERROR when the sample loop stalls (no sample for
  ``stall_after``) and publishes the diagnostics (an executor timer runs on ROS
  time and stops with ``/clock``);
- a failure of the sample loop (any exception of the back end): motors off,
  ERROR diagnostics, the node exits with code 1;
- command-source tracking: ``command_publishers`` (WARN above 1) and
  ``plant_publishers`` (ERROR above 1: two plants in one namespace) from the graph;
- motors off on every exit path (SIGINT, SIGTERM, exception: ``destroy_node``);
- contract QoS on every topic.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base import contract
from rotor_driver.kit import CommandGuard, Hardware, HeldSpan, Sample, Watchdog
from rotor_ros.messages import joint_state
from rotor_ros.qos import contract_qos

# How often the supervisor thread looks at the watchdog [s] (at most; less when
# command_timeout is short). The reaction time of the watchdog is this plus one write.
_SUPERVISE_PERIOD = 0.005
# How often the graph is asked for command sources and plants [s].
_GRAPH_PERIOD = 0.5


def stamp_msg(ns: int) -> TimeMsg:
    """``builtin_interfaces/Time`` of a stamp [ns]."""
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def held_values(held: tuple[int, int] | None) -> dict[str, str]:
    """The diagnostics' ``held_from``, ``held_to`` [ns] of a span (0, 0: none yet)."""
    a, b = held if held is not None else (0, 0)
    return {"held_from": str(a), "held_to": str(b)}


class PlantShell(Node):
    """A rig's back end on the topic contract, with the kit's safety machinery.

    Parameters
    ----------
    name : str
        Node name; the diagnostics status is ``"<name>: plant"`` (bag_review finds it so).
    rig_contract : contract.RigContract

    Call :meth:`attach` once the back end exists (a subclass declares its
    parameters first, then builds its hardware from them).
    """

    def __init__(self, name: str, rig_contract: contract.RigContract) -> None:
        super().__init__(name, namespace=rig_contract.namespace,
                         automatically_declare_parameters_from_overrides=True)
        self.contract = rig_contract
        self.done = False
        self.exit_code = 0
        self.error = ""                 # why the shell failed (ERROR, exit 1)
        self.stalled = False
        self.samples = 0
        # Stamps [ns] of the first and the last sample published (while samples is 0:
        # none yet; a lock-step run's first stamp is 0): with
        # ``samples``, the plant's own account of its stream, against which a recording
        # is checked (bag_review's lost samples at the head and tail, rig --bag).
        self.first_stamp = self.last_stamp = 0
        # The last span the watchdog (or a stalled sample loop) held the motors, once a
        # valid command turned them on: the stamps [ns] of the last sample published
        # when they went off and when they came on (``held_from``, ``held_to``).
        self.span = HeldSpan()
        self._hw_held: tuple[int, int] | None = None   # the back end's own, if it says
        self.command_publishers = 0
        self.plant_publishers = 0
        self.mode = "realtime"
        self.hw: Hardware                # set by attach()
        self._hw_lock = threading.Lock()
        self._stopping = threading.Event()
        self._closed = False
        self._threads: list[threading.Thread] = []
        self._last_sample = self._opened = time.monotonic()
        self._start_lock = threading.Lock()
        self._sampling = False          # the sample loop was started (once only)
        self._diag_lock = threading.Lock()
        self._said_last_word = False    # the final diagnostics went out: nothing after

    # ------------------------------------------------------------------ set-up
    def attach(self, hw: Hardware, command_timeout: float, diagnostics_rate: float,
               sample_thread: bool = True, stall_after: float | None = None) -> None:
        """Open ``hw`` and put it on the contract.

        Parameters
        ----------
        hw : Hardware
        command_timeout : float
            Watchdog time [s] (steady clock).
        diagnostics_rate : float
            [Hz].
        sample_thread : bool
            Run the sample loop (``hw.read_sample`` in a thread); False: the
            subclass calls :meth:`publish_sample` itself (lock-step).
        stall_after : float, optional
            No sample for this long [s] is a stalled sample loop: motors off,
            ERROR (default: the larger of ``command_timeout`` and 10 samples).
        """
        self.hw = hw
        self.guard = CommandGuard(hw.voltage_limits)
        self.watchdog = Watchdog(command_timeout)
        self.stall_after = stall_after if stall_after is not None else max(
            command_timeout, 10 * hw.sample_period)
        self._diag_period = 1.0 / diagnostics_rate
        qos = contract_qos()
        pub_qos = contract_qos(contract.PUBLISHER_DEPTH)
        self.pub_encoders = self.create_publisher(JointState, contract.TOPIC_ENCODERS, pub_qos)
        self.pub_tacho = (self.create_publisher(JointState, contract.TOPIC_TACHOMETERS, pub_qos)
                          if self.contract.tacho_joints else None)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, qos)
        self.sub_cmd = self.create_subscription(Float64MultiArray, contract.TOPIC_MOTOR_VOLTAGE,
                                                self._on_command, qos)
        hw.open()
        self._opened = time.monotonic()
        self._spawn(self._supervise, "plant-supervisor")
        if sample_thread:
            self.start_sampling()

    @property
    def sampling_started(self) -> bool:
        """Whether :meth:`start_sampling` has started the sample loop."""
        return self._sampling

    def start_sampling(self, prepare: Callable[[], None] | None = None) -> bool:
        """Start the sample loop (real time), once: False if it was started already.

        Thread-safe: a subclass may ask from its constructor and from the supervisor
        thread (``wait_for_controller``), and two sample loops on one back end publish
        its samples out of order (seen: two loops sharing one emulator's queue).
        ``prepare`` (scheduling, the rig's clock, the firmware's stream) runs first, in
        the caller that wins, before the loop starts; the other caller waits for it.
        """
        with self._start_lock:
            if self._sampling:
                return False
            self._sampling = True
            if prepare is not None:
                prepare()
            self._last_sample = time.monotonic()
            self._spawn(self._sample_loop, "plant-samples")
        return True

    def _spawn(self, target: Any, name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    # ---------------------------------------------------------------- commands
    def _on_command(self, msg: Float64MultiArray) -> None:
        verdict, volts = self.guard.check(list(msg.data))
        self.on_verdict(verdict, volts)

    def on_verdict(self, verdict: str, volts: tuple[float, ...] | None) -> None:
        """Apply a checked command (``volts`` None: rejected). Subclasses add to this."""
        if volts is not None:
            self.apply(volts)

    def apply(self, volts: tuple[float, ...]) -> None:
        """Write ``volts`` to the hardware and feed the watchdog, unless the shell has
        failed, the run is over, or the sample loop stalls (then the motors stay off)."""
        failure = None
        came_on = False
        with self._hw_lock:
            if self.error or self.stalled or self.done or self._closed:
                return
            try:
                self.hw.write(volts)
                self.watchdog.feed(time.monotonic())
            except Exception as err:
                failure = f"write failed: {type(err).__name__}: {err}"
            else:
                came_on = self.span.on(self.last_stamp)
                # A back end whose own watchdog (a firmware's) can hold the motors says
                # so with an optional held() (docs/drivers.md): lost commands trip that
                # one, not ours.
                hw_held = getattr(self.hw, "held", None)
                span = hw_held() if callable(hw_held) else None
                if span is not None and span != self._hw_held:
                    self._hw_held = span
                    came_on = True
        if failure is not None:
            self.fail(failure)
        elif came_on:
            # At once, not at the next periodic status: the controller starts over
            # from it before its next answer (rotor_base.motors_held).
            self.publish_diagnostics()

    def motors_off(self, count_trip: bool = False) -> None:
        """Zero voltage now (thread-safe); ``count_trip``: as the watchdog does."""
        with self._hw_lock:
            self._motors_off_locked()
            if not count_trip:
                self.watchdog.force()

    def _motors_off_locked(self) -> None:
        try:
            self.hw.motors_off()
        except Exception as err:
            self.get_logger().error(f"motors_off failed: {err!r}")

    # ----------------------------------------------------------------- samples
    def publish_sample(self, sample: Sample) -> None:
        """Publish one sample on ``encoders`` (and ``tachometers``), same stamp.

        Raises
        ------
        ValueError
            A non-finite value: the back end has failed (the caller stops the motors).
        """
        if not all(math.isfinite(v) for v in (*sample.angles, *sample.speeds)):
            raise ValueError(f"non-finite sample {sample.angles} {sample.speeds}")
        stamp = stamp_msg(sample.stamp())
        c = self.contract
        self.pub_encoders.publish(joint_state(c.encoder_joints, stamp,
                                              position=sample.angles))
        if self.pub_tacho is not None:
            self.pub_tacho.publish(joint_state(c.tacho_joints, stamp,
                                               velocity=sample.speeds))
        if not self.samples:
            self.first_stamp = sample.stamp()
        self.samples += 1
        self.last_stamp = sample.stamp()
        self._last_sample = time.monotonic()

    def _sample_loop(self) -> None:
        try:
            while not self._stopping.is_set():
                sample = self.hw.read_sample()
                if self._stopping.is_set():
                    return
                if sample is not None:
                    self.publish_sample(sample)
                if getattr(self.hw, "finished", False):
                    self.finish()
                    return
        except Exception as err:
            self.fail(f"sample loop failed: {type(err).__name__}: {err}")

    def finish(self) -> None:
        """The run is over (``stop_after``): motors off, final diagnostics, exit 0."""
        self.motors_off()
        self.publish_diagnostics(final=True)
        self.get_logger().info("run finished")
        self.done = True

    def fail(self, reason: str) -> None:
        """Motors off, ERROR diagnostics, the node exits with code 1."""
        self.error = reason
        self.motors_off()
        self.get_logger().error(f"{reason}: motors off, stopping")
        self.publish_diagnostics(final=True)
        self.exit_code = 1
        self.done = True

    # -------------------------------------------------------------- supervisor
    def _supervise(self) -> None:
        period = min(_SUPERVISE_PERIOD, self.watchdog.timeout / 4)
        next_diag = next_graph = time.monotonic()
        try:
            while not self._stopping.wait(period):
                now = time.monotonic()
                tripped = False
                if self.supervises_watchdog():
                    with self._hw_lock:
                        if not self._closed and self.watchdog.expired(now):
                            self._motors_off_locked()
                            self.span.off(self.last_stamp)
                            tripped = True
                if tripped:
                    self.publish_diagnostics()     # at once: when it tripped, not 2 Hz
                self._check_stall(now)
                self.on_supervise(now)
                if now >= next_graph:
                    next_graph = now + _GRAPH_PERIOD
                    self._check_graph()
                if now >= next_diag:
                    next_diag = now + self._diag_period
                    self.publish_diagnostics()
        except Exception as err:
            self.fail(f"supervisor failed: {type(err).__name__}: {err}")

    def on_supervise(self, now: float) -> None:
        """Called on every supervisor tick (steady clock, ``now`` [s]); for subclasses."""

    def supervises_watchdog(self) -> bool:
        """Whether the steady-clock watchdog drives the motors (a lock-step emulator
        keeps its own on rig time, which stands still between samples)."""
        return True

    def sampling_expected(self) -> bool:
        """Whether samples should be flowing now (stall detection applies)."""
        return any(t.name == "plant-samples" for t in self._threads) and not self.done

    def _check_stall(self, now: float) -> None:
        if not self.sampling_expected():
            return
        late = now - self._last_sample
        if late > self.stall_after and not self.stalled:
            with self._hw_lock:
                self.stalled = True
                self._motors_off_locked()
                if not self.watchdog.active:
                    self.span.off(self.last_stamp)
                self.watchdog.force()
            self.get_logger().error(f"no sample for {late:.3f} s: motors off until samples "
                                    "resume")
        elif late <= self.stall_after and self.stalled:
            self.stalled = False
            self.get_logger().warning("samples resumed; motors on at the next command")

    def _check_graph(self) -> None:
        cmd = self.resolve_topic_name(contract.TOPIC_MOTOR_VOLTAGE)
        enc = self.resolve_topic_name(contract.TOPIC_ENCODERS)
        n_cmd = len(self.command_sources())
        n_plant = len({bytes(i.endpoint_gid) for i in self.get_publishers_info_by_topic(enc)})
        if n_cmd > 1 and n_cmd != self.command_publishers:
            names = self.command_sources()
            self.get_logger().warning(f"{n_cmd} publishers on {cmd}: {', '.join(names)}")
        if n_plant > 1 and n_plant != self.plant_publishers:
            self.get_logger().error(f"{n_plant} publishers on {enc}: another plant in this "
                                    "namespace")
        self.command_publishers, self.plant_publishers = n_cmd, n_plant

    def command_sources(self) -> list[str]:
        """Fully qualified names of the nodes publishing ``motor_voltage``."""
        cmd = self.resolve_topic_name(contract.TOPIC_MOTOR_VOLTAGE)
        # One entry per endpoint (a publisher's gid), however often discovery lists it;
        # a best-effort publisher never matches the shell's reliable subscription, so it
        # commands nothing.
        sources = {bytes(i.endpoint_gid): f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                   for i in self.get_publishers_info_by_topic(cmd)
                   if i.qos_profile.reliability != ReliabilityPolicy.BEST_EFFORT}
        return sorted(sources.values())

    # ------------------------------------------------------------- diagnostics
    def watchdog_values(self) -> dict[str, str]:
        """``watchdog_active``, ``watchdog_trips`` and the last span held, ``held_from``
        and ``held_to`` (ns, 0 before any; a lock-step emulator overrides)."""
        spans = [h for h in (self.span.last, self._hw_held) if h is not None]
        return {"watchdog_active": str(self.watchdog.active).lower(),
                "watchdog_trips": str(self.watchdog.trips),
                **held_values(max(spans, key=lambda h: h[1]) if spans else None)}

    def diagnostic_values(self) -> dict[str, str]:
        """Key-values of the plant's status: the back end's, then the shell's."""
        # The contract's keys a real rig has no use for, at their neutral values; a
        # back end's status() replaces them (the emulator's rig time, missed samples).
        out = {"mode": self.mode, "rig_time": f"{time.monotonic() - self._opened:.6f}",
               "finished": str(self.done and not self.error).lower(),
               "lockstep_timeouts": "0", "missed_samples": "0"}
        try:
            out.update(self.hw.status())
        except Exception as err:
            out["hardware_status_error"] = repr(err)
        out.update(self.watchdog_values())
        out.update({k: str(v) for k, v in self.guard.counters.as_dict().items()})
        out["samples"] = str(self.samples)
        out["first_stamp"] = str(self.first_stamp)
        out["last_stamp"] = str(self.last_stamp)
        out["command_publishers"] = str(self.command_publishers)
        out["plant_publishers"] = str(self.plant_publishers)
        try:
            volts = self.hw.applied_voltage()
        except Exception as err:
            volts = ()
            out["hardware_status_error"] = repr(err)
        out.update({f"voltage_{n}": f"{x:.6f}"
                    for n, x in zip(self.contract.command_names, volts, strict=False)})
        if self.error:
            out["error"] = self.error
        return out

    def level_and_message(self, values: dict[str, str]) -> tuple[int, str]:
        """Diagnostic level and message of the plant now (the first that applies)."""
        finished = values.get("finished") == "true" or (self.done and not self.error)
        rules = [
            (bool(self.error), DiagnosticStatus.ERROR, self.error),
            (self.stalled, DiagnosticStatus.ERROR, "sample loop stalled: motors off"),
            (self.plant_publishers > 1, DiagnosticStatus.ERROR,
             f"{self.plant_publishers} plants publish encoders in this namespace"),
            (finished, DiagnosticStatus.OK, "run finished"),
            (self.command_publishers > 1, DiagnosticStatus.WARN,
             f"{self.command_publishers} command sources on motor_voltage"),
            (values.get("watchdog_active") == "true", DiagnosticStatus.WARN,
             "motors off: no valid command (watchdog)"),
        ]
        for applies, level, message in rules:
            if applies:
                return level, message
        return DiagnosticStatus.OK, "running"

    def diagnostics_stamp(self) -> TimeMsg:
        """Stamp of the diagnostics: the wall clock (a lock-step emulator: rig time)."""
        return stamp_msg(time.time_ns())

    def publish_diagnostics(self, final: bool = False) -> None:
        """Publish the plant status on ``diagnostics`` (thread-safe); ``final``: the
        node is about to exit, wait (up to 1 s) until the subscribers have it.

        The final status is the plant's last word, the account a recording is checked
        against: no periodic status is published after it (a failure still is). Each
        status is made and published under one lock. Before, the supervisor's periodic
        status, made just before the sample loop's final one and published just after
        it, came last ("running", 5449 of 5450 samples), and rig could not check the bag
        (once in three idle suites).
        """
        with self._diag_lock:
            if (self._closed or (self._said_last_word and not final)
                    or getattr(self, "hw", None) is None or not self.context.ok()):
                return
            values = self.diagnostic_values()
            level, message = self.level_and_message(values)
            status = DiagnosticStatus(level=level, name=f"{self.get_name()}: plant",
                                      message=message, hardware_id=self.hw.hardware_id,
                                      values=[KeyValue(key=k, value=x)
                                              for k, x in values.items()])
            msg = DiagnosticArray(status=[status])
            msg.header.stamp = self.diagnostics_stamp()
            self.pub_diag.publish(msg)
            self._said_last_word = self._said_last_word or final
        if final:
            self.pub_diag.wait_for_all_acked(Duration(seconds=1.0))

    # ---------------------------------------------------------------- shutdown
    def stop_publishing(self) -> None:
        """Stop the sample loop and the supervisor (motors off first): from here on
        nothing new is published.

        ``run_node`` calls this before it waits for the readers to acknowledge what
        was sent. Waiting while the sample thread still published let the last one
        to three samples of a plant stopped with SIGINT miss a reader (6 of 16 stops
        under load: the recorder or an independent subscriber lacked them).
        """
        # Also called by rclpy's shutdown on a node whose __init__ failed.
        self._stopping = getattr(self, "_stopping", threading.Event())
        self._stopping.set()
        hw = getattr(self, "hw", None)
        if hw is not None and not self._closed:
            with self._hw_lock:
                self._motors_off_locked()
        for thread in getattr(self, "_threads", []):
            if thread is not threading.current_thread():
                thread.join(timeout=2.0)

    def destroy_node(self) -> None:
        """Every exit path: stop the threads, motors off, close the hardware."""
        self.stop_publishing()
        hw = getattr(self, "hw", None)
        if hw is not None and not self._closed:
            with self._hw_lock:
                self._closed = True
                try:
                    hw.close()
                except Exception as err:
                    self.get_logger().error(f"closing the hardware failed: {err!r}")
        super().destroy_node()
