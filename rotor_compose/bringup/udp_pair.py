"""``trms_udp_pair``: the example UDP rig as one command, firmware and driver, for
``contract_check --launch``, ``rig``-like runs and a quick try (docs/drivers.md).

    trms_udp_pair [--port N] [FIRMWARE OPTIONS] [--ros-args DRIVER ROS ARGS]

Starts ``trms_udp_firmware`` (with the options before ``--ros-args``) and
``trms_udp_driver`` (with ``--params-file config/trms_udp.yaml`` and the ROS
arguments) on one UDP port (default: one the firmware binds, ``--port 0``, and
reports through ``--port-file``; the driver starts once it is known). SIGINT or SIGTERM goes to
the driver first (motors off, STOP), then to the firmware. Exits with the
driver's code, else the firmware's; when either ends by itself the other is
stopped.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from rotor_base.processes import stop
from rotor_base.resources import default_config


def free_port(host: str = "127.0.0.1") -> int:
    """A UDP port free on ``host`` now (the kernel's choice). Another process may take it
    before it is bound: for the firmware, use ``--port 0`` and :func:`bound_port`."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


class FirmwareStartError(RuntimeError):
    """The firmware ended, or did not bind, before saying its port."""


def bound_port(port_file: Path, firmware: subprocess.Popen[bytes], timeout: float) -> int:
    """The port the firmware bound, from its ``--port-file``, once it is written.

    Raises
    ------
    FirmwareStartError
        The firmware exited (its code is in the message) or ``timeout`` [s] passed.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if port_file.exists():
            return int(port_file.read_text(encoding="utf-8"))
        if firmware.poll() is not None:
            raise FirmwareStartError(f"the firmware exited with code {firmware.returncode} "
                                     "before binding its port")
        time.sleep(0.02)
    raise FirmwareStartError(f"the firmware did not bind a port within {timeout:g} s")


def commands(argv: Sequence[str], port_file: Path) -> tuple[list[str], str | None, list[str]]:
    """The firmware's command line, its port (None: the kernel's choice, written to
    ``port_file``) and the driver's ROS arguments, of a ``trms_udp_pair`` command line."""
    argv = list(argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    fw_args, ros_args = argv[:cut], argv[cut + 1:]
    port = None
    for i, arg in enumerate(fw_args):
        if arg == "--port" and i + 1 < len(fw_args):
            port = fw_args[i + 1]
        elif arg.startswith("--port="):
            port = arg.split("=", 1)[1]
    if port is None:
        # Bound by the firmware itself: a port picked here could be taken meanwhile.
        fw_args += ["--port", "0", "--port-file", str(port_file)]
    firmware = [sys.executable, "-m", "rotor_plant.trms.udp.firmware", *fw_args]
    return firmware, port, ros_args


def driver_command(port: str, ros_args: Sequence[str]) -> list[str]:
    """The driver's command line for the firmware on ``port``."""
    return [sys.executable, "-m", "rotor_plant.trms.udp.driver_node", "--ros-args",
            "--params-file", str(default_config("trms_udp.yaml")), "-p", f"port:={port}",
            *ros_args]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``trms_udp_pair``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    signals: list[int] = []
    for handled in (signal.SIGINT, signal.SIGTERM):
        signal.signal(handled, lambda signum, frame: signals.append(signum))
    with tempfile.TemporaryDirectory(prefix="trms_udp_pair_") as tmp:
        fw_cmd, port, ros_args = commands(argv, Path(tmp) / "port")
        firmware = subprocess.Popen(fw_cmd)
        if port is None:
            try:
                port = str(bound_port(Path(tmp) / "port", firmware, 120.0))
            except FirmwareStartError as err:
                sys.stderr.write(f"trms_udp_pair: {err}\n")
                stop(firmware, 10.0)
                return 2
        driver = subprocess.Popen(driver_command(port, ros_args))
        while not signals and firmware.poll() is None and driver.poll() is None:
            time.sleep(0.05)
        # The driver first: it turns the motors off over the link while the firmware
        # listens.
        sig = signals[0] if signals else int(signal.SIGINT)
        code = stop(driver, 15.0, sig)
        fw_code = stop(firmware, 10.0)
    return code or fw_code


if __name__ == "__main__":
    sys.exit(main())
