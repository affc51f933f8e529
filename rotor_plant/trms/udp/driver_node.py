"""``trms_udp_driver``: the example driver on the kit, a TRMS whose firmware is at the
other end of a UDP socket (``trms_udp_firmware``; docs/drivers.md).

    trms_udp_firmware --port 47800 &
    trms_udp_driver --ros-args --params-file config/trms_udp.yaml

The node is the kit's shell around :class:`rotor_plant.trms.udp.link.UdpLink`: the
contract, command validation, watchdog and diagnostics are the shell's. It adds
when to START the stream (at once, or once a controller is connected) and the
link's policy: a link silent for ``link_timeout`` is dead, motors off, ERROR
naming it, exit code 1 (as the shell does for any dead back end).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.rt_sched import SchedParams, apply_realtime_priority
from rotor_driver.connect_node import ControllerWait
from rotor_plant.trms.udp.errors import LinkError
from rotor_plant.trms.udp.link import UdpDriverParams, UdpLink
from rotor_ros.params import declare_and_load
from rotor_ros.runner import run_node, stop_requested

#: The TRMS amplifier's input range [V] (docs/contract.md).
TRMS_LIMITS = ((-2.5, 2.5), (-2.5, 2.5))
#: The contract's sample period [s].
TRMS_TS = 0.002


class UdpTrmsDriver(ControllerWait):
    """The TRMS driver node (named ``trms_node``: its status is ``trms_node: plant``)."""

    def __init__(self) -> None:
        super().__init__("trms_node", contract.TRMS)
        self.params, self.sched = declare_and_load(self, [(UdpDriverParams, ""),
                                                          (SchedParams, "")])
        p = self.params
        self.await_subscribers = p.await_subscribers
        self.scheduling = "normal"
        self.get_logger().info(f"waiting for the firmware at udp://{p.host}:{p.port}")
        try:
            self.link = UdpLink(p.host, p.port, TRMS_LIMITS, TRMS_TS, p.link_timeout,
                                p.connect_timeout, p.stop_after, cancelled=stop_requested)
            self.attach(self.link, p.command_timeout, p.diagnostics_rate, sample_thread=False,
                        stall_after=max(p.command_timeout, 10 * TRMS_TS))
        except InterruptedError as err:
            # SIGINT or SIGTERM while waiting: stop now, as asked (exit 0).
            raise KeyboardInterrupt(str(err)) from err
        except LinkError as err:
            # Nothing to drive: one line and exit code 2, as for a bad parameter.
            raise ConfigError(str(err)) from err
        if not p.wait_for_controller:
            self._start()
        self.get_logger().info(f"driver up: firmware {self.link.hardware_id}")

    def on_supervise(self, now: float) -> None:
        """``wait_for_controller``: START once a controller is steadily connected;
        while streaming, keep the firmware's stream (KEEPALIVE)."""
        if (self.params.wait_for_controller and not self.sampling_started and not self.done
                and self._connected_steadily()):
            self._start()
        self.link.keepalive(now)

    def _start(self) -> None:
        def prepare() -> None:
            self.scheduling = apply_realtime_priority(self.sched.realtime_priority,
                                                      self.get_logger())
            self.link.start_stream()
        self.start_sampling(prepare)

    def diagnostic_values(self) -> dict[str, str]:
        """The shell's keys, the link's, and what the start waits for."""
        out = super().diagnostic_values()
        out["scheduling"] = self.scheduling
        if not self.sampling_started:
            out["waiting_for"] = self.waiting_for
        return out


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``trms_udp_driver``."""
    sys.exit(run_node(UdpTrmsDriver, args))


if __name__ == "__main__":
    main()
