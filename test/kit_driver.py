"""A short driver on the kit, for the conformance tests: a fake TRMS whose angles
integrate the voltages, stamped with its acquisition time (the wall clock, not a
grid of k Ts), and broken on request to show that ``contract_check`` catches it.

    python test/kit_driver.py [--break ignores_commands|no_watchdog|no_clamping|wrong_stamps]

It is also what docs/drivers.md describes: a Hardware class and a few lines of node.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from rotor_base import contract
from rotor_base.rt_sched import apply_realtime_priority
from rotor_driver.kit import CommandGuard, Sample
from rotor_driver.shell_node import PlantShell
from rotor_ros.runner import run_node

TS = 0.002
Q = 2 * math.pi / 4096


class FakeTrms:
    """Hardware: pitch and yaw rates proportional to the voltages; rotor speeds too."""

    hardware_id = "fake-trms"
    voltage_limits = ((-2.5, 2.5), (-2.5, 2.5))
    sample_period = TS
    finished = False

    def __init__(self, wrong_stamps: bool, stall_at: int, fail_at: int = 0) -> None:
        self.stall_at = stall_at
        self.fail_at = fail_at
        self.volts = (0.0, 0.0)
        self.angles = [0.0, 0.0]
        self.k = 0
        self.next_ns = 0
        self.wrong_stamps = wrong_stamps
        self.last_stamp = 0

    def open(self) -> None:
        self.next_ns = time.time_ns()

    def read_sample(self) -> Sample:
        ts_ns = round(TS * 1e9)
        self.next_ns += ts_ns
        while self.next_ns < time.time_ns() - ts_ns // 2:
            self.next_ns += ts_ns                    # late: the hardware sampled without us
        time.sleep(max(0.0, (self.next_ns - time.time_ns()) * 1e-9))
        self.k += 1
        if self.k == self.fail_at:
            raise OSError("bus error: the rig stopped answering")
        if self.k == self.stall_at:
            time.sleep(1.0)                          # a hung bus: no sample for 1 s
            self.next_ns = time.time_ns()
        for i in range(2):
            self.angles[i] = max(-1.0, min(1.0, self.angles[i] + 0.01 * self.volts[i] * TS))
        # The acquisition time on the rig's clock: the schedule plus up to +-0.1 ms of
        # jitter, never an exact multiple of Ts.
        stamp = self.next_ns + (self.k * 37_003) % 200_000 - 100_000
        if self.wrong_stamps and self.k % 7 == 0:
            stamp = self.last_stamp                  # a repeated stamp
        self.last_stamp = stamp
        return Sample.at(stamp, tuple(Q * round(a / Q) for a in self.angles),
                         (100.0 * self.volts[0], 100.0 * self.volts[1]))

    def write(self, volts: tuple[float, ...]) -> None:
        self.volts = (volts[0], volts[1])

    def motors_off(self) -> None:
        self.volts = (0.0, 0.0)

    def close(self) -> None:
        self.motors_off()

    def applied_voltage(self) -> tuple[float, ...]:
        return self.volts

    def status(self) -> dict[str, str]:
        return {}


class KitDriver(PlantShell):
    """The driver node: the shell around :class:`FakeTrms`, broken as asked."""

    def __init__(self, broken: str, stall_at: int = 0, fail_at: int = 0) -> None:
        super().__init__("trms_node", contract.TRMS)
        self.broken = broken
        # As a real driver should (docs/drivers.md): its sample thread under SCHED_FIFO,
        # or a loaded machine makes it miss samples. Where that is not permitted (CI),
        # it runs at normal priority and the checks must still hold.
        self.scheduling = apply_realtime_priority(50, self.get_logger())
        self.attach(FakeTrms(broken == "wrong_stamps", stall_at, fail_at), command_timeout=0.1,
                    diagnostics_rate=5.0)
        if broken == "no_clamping":
            self.guard = CommandGuard(((-math.inf, math.inf),) * 2)

    def on_verdict(self, verdict: str, volts: tuple[float, ...] | None) -> None:
        if self.broken != "ignores_commands":
            super().on_verdict(verdict, volts)

    def supervises_watchdog(self) -> bool:
        return self.broken != "no_watchdog"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--break", dest="broken", default="none",
                    choices=("none", "ignores_commands", "no_watchdog", "no_clamping",
                             "wrong_stamps"))
    ap.add_argument("--stall-at", type=int, default=0, help="block 1 s before sample N")
    ap.add_argument("--fail-at", type=int, default=0, help="the bus fails at sample N")
    args, rest = ap.parse_known_args()
    sys.exit(run_node(lambda: KitDriver(args.broken, args.stall_at, args.fail_at),
                      [sys.argv[0], *rest]))


if __name__ == "__main__":
    main()
