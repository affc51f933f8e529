"""The emulated plant node: a rig core behind the driver kit's shell.

:class:`PlantNode` is a :class:`rotor_driver.shell_node.PlantShell` whose
hardware is the emulated rig (:class:`rotor_plant.emulated.EmulatedHardware`).
The shell owns command validation, the steady-clock watchdog, diagnostics and
the exit paths; this module adds what only an emulator can do: start the
rig's clock when a controller connects, and lock-step (the rig waits for the
answer to each sample, publishes ``/clock``), through the same
:class:`rotor_plant.plant_core.PlantCore` as ``rotor_sim``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.rt_sched import SchedParams, apply_realtime_priority
from rotor_base.stamps import stamp_ns
from rotor_driver.connect_node import ControllerWait
from rotor_driver.shell_node import held_values, stamp_msg
from rotor_plant.emulated import EmulatedHardware, PlantKind, check_state, reading_sample
from rotor_plant.plant_core import core_for
from rotor_plant.plant_params import PlantNodeParams
from rotor_ros.params import declare_and_load
from rotor_ros.qos import contract_qos

# Lock-step: how long one call waits for the readers' acknowledgements before the
# executor gets the thread back (the 10 ms tick retries) [s].
_ACK_SLICE = 0.05
# Lock-step: samples published since every reader had them all, beyond which the plant
# waits for them: four fifths of the writers' history, so that what a slow reader lacks
# is still there to be repaired. Readers acknowledge when a writer's heartbeat asks,
# every 3 s by default in Fast DDS (wait_for_all_acked after one sample: p50 3.0 s
# here), so the plant looks without waiting at every sample and waits only at the
# limit. While samples stream the latest is always in flight, so the look rarely
# succeeds and the plant waits about one heartbeat period per 800 samples: a 20 s
# recorded TRMS run went from 2.23x to 0.49x real time at load 8
# (benchmarks/recorded_lockstep.py), so it is off unless the plant's file asks.
# A 20 ms heartbeat in the participant profile made acknowledgements fast, but then
# a restarted plant's first samples missed the recorder in 2 of 3 runs of
# test_killing_and_restarting_nodes.
_ACK_LIMIT = contract.PUBLISHER_DEPTH * 4 // 5


class PlantNode(ControllerWait):
    """An emulated rig on the topic contract.

    Parameters
    ----------
    kind : PlantKind
        The rig: its node name, contract, parameter dataclass (whose fields are the
        node's other parameters), the rig's constructor ``rig(params, rng)`` and its
        reading (whose ``ANGLES`` and ``SPEEDS`` are the sample's and what sensor faults
        act on).
    """

    def __init__(self, kind: PlantKind) -> None:
        name, rig_contract, rig_params_cls = kind.node_name, kind.contract, kind.params
        make_rig, reading_cls = kind.rig, kind.reading
        super().__init__(name, rig_contract)
        self.params, self.rig_params, self.sched = declare_and_load(
            self, [(PlantNodeParams, ""), (rig_params_cls, ""), (SchedParams, "")])
        p = self.params
        self.mode = p.mode
        self.lockstep = p.mode == "lockstep"
        if self.lockstep and self.get_parameter("use_sim_time").value:
            # The lock-step plant is the clock: on ROS time its own timers would wait
            # for a /clock that only it publishes.
            raise ConfigError("parameter 'use_sim_time' = true on a lock-step plant: "
                              "expected false (the plant publishes /clock)")
        self.scheduling = "normal"
        self.rig = make_rig(self.rig_params, np.random.default_rng(p.seed))
        self.core = core_for(self.rig, len(rig_contract.command_names), p.sensor_rate,
                             p.plant_rate, p.command_timeout, p.stop_after,
                             self.rig_params.faults, p.seed, reading_cls)
        self.emulated = EmulatedHardware(self.core, reading_sample, self.rig.voltage_limits)
        self.started = False
        self.extra_answers = 0
        self.await_subscribers = p.await_subscribers
        self._sent = True
        self._awaiting = False           # lock-step: a sample is out, unanswered
        self._advance_due = False        # lock-step: answered, waiting for the readers' acks
        self.ack_waits = 0               # lock-step: advances held for a reader's ack
        self._unchecked = 0              # lock-step: samples since the readers had them all
        realtime_now = not self.lockstep and not p.wait_for_controller
        self.attach(self.emulated, p.command_timeout, p.diagnostics_rate,
                    sample_thread=False)
        if self.lockstep:
            # Same QoS as the samples (docs/contract.md): a recorder starved for a
            # moment gets the missed ticks resent instead of losing them.
            self.pub_clock = self.create_publisher(Clock, "/clock",
                                                   contract_qos(contract.PUBLISHER_DEPTH))
            self.waiting_since = time.monotonic()
            self.create_timer(0.01, self._lockstep_tick)
        elif realtime_now:
            self._start_realtime()
        self.get_logger().info(
            f"plant up: mode {p.mode}, plant {p.plant_rate:g} Hz, sensors {p.sensor_rate:g} Hz")

    # ------------------------------------------------------------- connection
    def controller_connected(self) -> bool:
        """The controller (and ``await_subscribers``) subscribe the samples, all matched;
        in lock-step also the ``await_clock`` nodes subscribe /clock."""
        return super().controller_connected() and self._clock_subscribed()

    def _clock_subscribed(self) -> bool:
        """Lock-step: the ``await_clock`` nodes subscribe /clock, all matched."""
        clock_names = [n.strip() for n in self.params.await_clock.split(",") if n.strip()]
        if self.lockstep and clock_names:
            # /clock appears with this plant: a recorder takes it at its next discovery tick,
            # and the first ticks were lost to it under load (101 of 30000 in a 60 s run).
            subs = self.get_subscriptions_info_by_topic(self.pub_clock.topic_name)
            present = {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in subs}
            missing = [name for name in clock_names if name not in present]
            if missing:
                return self._waiting(f"{', '.join(missing)} to subscribe /clock (await_clock)")
            if self.pub_clock.get_subscription_count() < len(subs):
                return self._waiting("the matches of /clock")
        self.waiting_for = ""
        return True

    def on_supervise(self, now: float) -> None:
        """Real time with ``wait_for_controller``: start the clock once connected
        (from the steady-clock supervisor, so also under ``use_sim_time``)."""
        if (not self.lockstep and self.params.wait_for_controller and not self.started
                and self._connected_steadily()):
            self._start_realtime()

    def _start_realtime(self) -> None:
        def prepare() -> None:
            # Real time only: a lock-step plant at SCHED_FIFO would be a busy
            # real-time process starving everything else on the machine.
            self.scheduling = apply_realtime_priority(self.sched.realtime_priority,
                                                      self.get_logger())
            self.started = True
            self.emulated.start_clock()
        self.start_sampling(prepare)

    # --------------------------------------------------------------- commands
    def on_verdict(self, verdict: str, volts: tuple[float, ...] | None) -> None:
        """Real time: apply. Lock-step: one answer per sample; an answer with no
        sample in flight (or from one of several command sources) is counted in
        ``extra_answers`` and not applied."""
        if not self.lockstep:
            super().on_verdict(verdict, volts)
            return
        if self.core.finished:
            return
        if not self._awaiting or self.command_publishers > 1 or self._advance_due:
            self.extra_answers += 1
            return
        if volts is not None:
            held = self.core.held
            self.core.apply(volts)        # validated by the shell's guard
            if self.core.held != held:
                # The motors came on again: said before the next sample goes out, so
                # the controller starts over from it as rotor_sim's does.
                self.publish_diagnostics()
        # Any command, valid or not, answers the sample in flight: the handshake
        # must not stall on a bad message (it was counted).
        self._lockstep_advance()

    # ---------------------------------------------------------------- samples
    def _stamp(self, t: float) -> TimeMsg:
        return stamp_msg(stamp_ns(t))

    def _on_sample(self, t: float) -> None:
        self.pub_clock.publish(Clock(clock=self._stamp(t)))
        check_state(self.rig)
        reading = self.core.sense(self.rig.read())
        self._sent = reading is not None
        if reading is not None:
            self.publish_sample(self.emulated.to_sample(reading, stamp_ns(t)))

    def _lockstep_tick(self) -> None:
        if self.core.finished or self.done:
            return
        now = time.monotonic()
        if self.command_publishers > 1:
            self.waiting_since = now     # held, not timed out: see level_and_message
            return
        if not self.started:
            # Wait for a controller: someone must answer the samples.
            if self._connected_steadily():
                self.started = True
                self._awaiting = True
                self._guarded(lambda: self.core.take_sample(self._on_sample))
                self.waiting_since = now
                if not self._sent:
                    self._lockstep_advance()
            return
        if self._advance_due:
            self._lockstep_advance()
            return
        if now - self.waiting_since > self.params.lockstep_timeout:
            self.core.counters.lockstep_timeouts += 1
            self._lockstep_advance()

    def _readers_have_it(self, timeout: float, report: bool = True) -> bool:
        """Lock-step: whether every reliable reader acknowledged what the plant sent.

        The plant's writers keep ``contract.PUBLISHER_DEPTH`` samples for repair. Lock-step
        runs as fast as the controller answers (2-3x real time here), so a reader starved
        of CPU for a fraction of a second (the recorder on a loaded machine, or frozen)
        fell further behind than that and lost samples (a helper measured 16-30 % of a
        60 s bag at load 130; a recorder frozen 8 s lost 18689 of 40000). Waiting here (at most
        ``timeout`` s a call; ``report``: say whom for) once ``_ACK_LIMIT`` samples are
        unacknowledged makes the slowest reliable reader pace the run, as the controller
        does; rig time stands still meanwhile, so the trajectory is unchanged.
        Best-effort readers are never waited for.
        """
        if not self.params.lockstep_acked:
            return True
        pubs = [self.pub_clock, self.pub_encoders] + ([self.pub_tacho] if self.pub_tacho else [])
        for pub in pubs:
            if not pub.wait_for_all_acked(Duration(seconds=timeout)):
                if not report:
                    return False
                readers = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in
                                  self.get_subscriptions_info_by_topic(pub.topic_name)
                                  if i.qos_profile.reliability == ReliabilityPolicy.RELIABLE})
                self._waiting(f"the acknowledgement of {pub.topic_name} by "
                              f"{', '.join(readers) or 'a reader'} (lockstep_acked)")
                return False
        return True

    def _lockstep_advance(self) -> None:
        self._unchecked += 1
        if self.params.lockstep_acked and self._readers_have_it(0.0, report=False):
            self._unchecked = 0
        if self._unchecked >= _ACK_LIMIT:
            if not self._readers_have_it(_ACK_SLICE):
                if not self._advance_due:
                    self.ack_waits += 1
                self._advance_due = True
                self.waiting_since = time.monotonic()  # a slow reader is no lock-step timeout
                self._unchecked -= 1                   # counted once per sample
                return
            self._unchecked = 0
        self._advance_due = False
        self.waiting_for = ""

        # A sample dropped by an injected fault has no answer to wait for.
        def step() -> None:
            self.core.step_sample(self._on_sample)
            while not self._sent and not self.core.finished:
                self.core.step_sample(self._on_sample)
        self._guarded(step)
        self.waiting_since = time.monotonic()
        if self.core.finished and not self.done:
            self._awaiting = False
            self.finish()

    def _guarded(self, step: Callable[[], None]) -> None:
        """Run a lock-step step; a failure of the rig core stops the motors and the node."""
        try:
            step()
        except Exception as err:
            self._awaiting = False
            self.fail(f"sample loop failed: {type(err).__name__}: {err}")

    # ------------------------------------------------------------ diagnostics
    def supervises_watchdog(self) -> bool:
        """Lock-step: the core's rig-time watchdog (rig time stands still between
        samples, so a slow controller must not change the trajectory)."""
        return not self.lockstep

    def watchdog_values(self) -> dict[str, str]:
        """Lock-step: the core's watchdog; real time: the shell's."""
        if not self.lockstep:
            return super().watchdog_values()
        return {"watchdog_active": str(self.core.watchdog_active).lower(),
                "watchdog_trips": str(self.core.counters.watchdog_trips),
                **held_values(self.core.held)}

    def diagnostic_values(self) -> dict[str, str]:
        """The shell's keys, the emulator's, and the lock-step handshake's."""
        out = super().diagnostic_values()
        out["scheduling"] = self.scheduling
        if self.lockstep:
            out["extra_answers"] = str(self.extra_answers)
            out["ack_waits"] = str(self.ack_waits)
        if not self.started or self._advance_due:
            out["waiting_for"] = self.waiting_for
        return out

    def level_and_message(self, values: dict[str, str]) -> tuple[int, str]:
        """Lock-step with several command sources is held: ERROR, naming them."""
        if self.lockstep and self.command_publishers > 1 and not self.error:
            sources = ", ".join(self.command_sources())
            return DiagnosticStatus.ERROR, (f"lock-step held: {self.command_publishers} command "
                                            f"sources on motor_voltage ({sources}); expected one")
        return super().level_and_message(values)

    def diagnostics_stamp(self) -> TimeMsg:
        """Lock-step: rig time (the graph's clock); real time: the wall clock."""
        if self.lockstep:
            return self._stamp(self.rig.t)
        return super().diagnostics_stamp()
