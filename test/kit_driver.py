"""A short driver on the kit, for the conformance tests: a fake TRMS (or, with ``--rig
heli3dof``, a fake helicopter) whose angles integrate the voltages, stamped with its
acquisition time (the wall clock, not a grid of k Ts), and broken on request to show
that ``contract_check`` catches it.

    python test/kit_driver.py [--rig heli3dof] [--break MODE]

The honest helicopter's travel reads 7 rad (a free axis turned past 2 pi) and its
elevation rests at -0.336 rad on whole counts; ``--break jitter`` is honest too (wake-up
jitter in the acquisition stamps, up to 0.35 Ts).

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
BREAKS = ("none", "ignores_commands", "no_watchdog", "no_clamping", "wrong_stamps",
          "wrong_limits", "slow_watchdog", "monotonic_stamps", "future_stamps", "batched",
          "receipt_stamps", "jitter", "no_rest_offset")


class FakeRig:
    """Hardware: each angle's rate proportional to a voltage; TRMS rotor speeds too."""

    sample_period = TS
    finished = False

    def __init__(self, rig: str, broken: str, stall_at: int, fail_at: int = 0) -> None:
        self.heli = rig == "heli3dof"
        self.hardware_id = "fake-heli" if self.heli else "fake-trms"
        self.counts = (4096, 4096, 8192) if self.heli else (4096, 4096)
        limits = ((0.0, 5.0),) * 2 if self.heli else ((-2.5, 2.5),) * 2
        self.voltage_limits = ((-5.0, 3.4),) * 2 if broken == "wrong_limits" else limits
        self.broken = broken
        self.stall_at = stall_at
        self.fail_at = fail_at
        self.volts = (0.0, 0.0)
        q = 2 * math.pi / 4096
        # The helicopter at rest on its stop (whole counts), its travel turned past 2 pi.
        rest = 0.0 if broken == "no_rest_offset" else round(-0.336 / q) * q
        self.angles = [rest, 0.0, 7.0] if self.heli else [0.0, 0.0]
        self.k = 0
        self.next_ns = 0
        self.last_stamp = 0

    def open(self) -> None:
        self.next_ns = time.time_ns()
        self.wall_to_monotonic = time.time_ns() - time.monotonic_ns()

    def _wait(self, ts_ns: int) -> None:
        if self.broken in ("batched", "receipt_stamps") and self.k % 40:
            return                                   # a link that delivers 40 at a time
        ahead = 39 * ts_ns if self.broken in ("batched", "receipt_stamps") else 0
        time.sleep(max(0.0, (self.next_ns + ahead - time.time_ns()) * 1e-9))

    def read_sample(self) -> Sample:
        ts_ns = round(TS * 1e9)
        self.next_ns += ts_ns
        while self.next_ns < time.time_ns() - ts_ns // 2 - 80 * ts_ns * (
                self.broken in ("batched", "receipt_stamps")):
            self.next_ns += ts_ns                    # late: the hardware sampled without us
        self._wait(ts_ns)
        self.k += 1
        if self.k == self.fail_at:
            raise OSError("bus error: the rig stopped answering")
        if self.k == self.stall_at:
            time.sleep(1.0)                          # a hung bus: no sample for 1 s
            self.next_ns = time.time_ns()
        motor = (0, 0, 1) if self.heli else (0, 1)
        for i, m in enumerate(motor):
            if not (self.heli and i == 0):
                self.angles[i] = max(-1.0, min(8.0, self.angles[i] + 0.01 * self.volts[m] * TS))
        stamp = self._stamp()
        self.last_stamp = stamp
        qs = [2 * math.pi / c for c in self.counts]
        angles = tuple(q * round(a / q) for a, q in zip(self.angles, qs, strict=True))
        speeds = () if self.heli else (100.0 * self.volts[0], 100.0 * self.volts[1])
        return Sample.at(stamp, angles, speeds)

    def _stamp(self) -> int:
        # The acquisition time on the rig's clock: the schedule plus up to +-0.1 ms of
        # jitter, never an exact multiple of Ts.
        stamp = self.next_ns + (self.k * 37_003) % 200_000 - 100_000
        if self.broken == "jitter" and self.k % 97 == 0:
            stamp += 700_000 if self.k % 2 else -700_000      # a late or early wake-up
        elif self.broken == "wrong_stamps" and self.k % 7 == 0:
            stamp = self.last_stamp                  # a repeated stamp
        elif self.broken == "monotonic_stamps":
            stamp -= self.wall_to_monotonic          # the same schedule, on CLOCK_MONOTONIC
        elif self.broken == "future_stamps":
            stamp += 500_000_000
        elif self.broken == "receipt_stamps":
            stamp = time.time_ns()
        return stamp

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
    """The driver node: the shell around :class:`FakeRig`, broken as asked."""

    def __init__(self, broken: str, stall_at: int = 0, fail_at: int = 0,
                 rig: str = "trms") -> None:
        heli = rig == "heli3dof"
        super().__init__("heli3dof_node" if heli else "trms_node",
                         contract.HELI3DOF if heli else contract.TRMS)
        self.broken = broken
        # As a real driver should (docs/drivers.md): its sample thread under SCHED_FIFO,
        # or a loaded machine makes it miss samples. Where that is not permitted (CI),
        # it runs at normal priority and the checks must still hold.
        self.scheduling = apply_realtime_priority(50, self.get_logger())
        self.attach(FakeRig(rig, broken, stall_at, fail_at),
                    command_timeout=0.35 if broken == "slow_watchdog" else 0.1,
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
    ap.add_argument("--break", dest="broken", default="none", choices=BREAKS)
    ap.add_argument("--rig", default="trms", choices=("trms", "heli3dof"))
    ap.add_argument("--stall-at", type=int, default=0, help="block 1 s before sample N")
    ap.add_argument("--fail-at", type=int, default=0, help="the bus fails at sample N")
    args, rest = ap.parse_known_args()
    sys.exit(run_node(lambda: KitDriver(args.broken, args.stall_at, args.fail_at, args.rig),
                      [sys.argv[0], *rest]))


if __name__ == "__main__":
    main()
