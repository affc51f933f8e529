"""Every node stops cleanly on SIGINT and SIGTERM: exit code 0, no traceback (the UDP
example driver and its firmware too).

rclpy's own signal handlers shut the context down at once, under a timer or the
plant's sample thread still publishing: "publisher's context is invalid"
tracebacks, about one stop in five (tsmc_node with exit code 1). The stops are
repeated (``--rounds``, 2 by default) so that the race, if it came back, would show.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
from conftest import CONFIG, start_firmware
from sensor_msgs.msg import JointState

from rotor_ros.qos import contract_qos


def _clean(proc) -> list[str]:
    with open(proc.log_path, encoding="utf-8") as f:
        text = f.read()
    return [ln for ln in text.splitlines()
            if "Traceback" in ln or "context is invalid" in ln or "Error" in ln]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.slow
def test_plant_and_controller_stop_cleanly_while_running(sig, procs, ros_node, rounds) -> None:
    samples: list[JointState] = []
    ros_node.create_subscription(JointState, "/trms/tsmc_state", samples.append, contract_qos())
    for _ in range(rounds):
        plant = procs.node("rotor_plant.trms.node", params_file=CONFIG / "trms.yaml")
        ctrl = procs.node("rotor_control.tsmc.node", params_file=CONFIG / "tsmc.yaml")
        n0 = len(samples)
        # Stopped in the middle of the loop: samples and commands flowing.
        assert ros_node.spin_until(lambda n0=n0: len(samples) > n0 + 50, 60)
        for proc in (ctrl, plant) if len(samples) % 2 else (plant, ctrl):
            assert procs.stop(proc, sig, timeout=20) == 0, _clean(proc)
            assert _clean(proc) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.slow
def test_udp_driver_firmware_and_controller_stop_cleanly_while_running(sig, procs, ros_node,
                                                                      rounds) -> None:
    """The example driver is the kit's shell: the same exit paths. The firmware is
    stopped last (a rig is switched off after its driver), exit 0, motors off."""
    samples: list[JointState] = []
    ros_node.create_subscription(JointState, "/trms/tsmc_state", samples.append, contract_qos())
    for _ in range(rounds):
        firmware, port = start_firmware(procs, "-p", "initial.at_rest:=false", "-p",
                                        "initial.rotors_at_hover:=true")
        driver = procs.node("rotor_plant.trms.udp.driver_node", "-p", f"port:={port}", "-p",
                            "connect_timeout:=150.0", params_file=CONFIG / "trms_udp.yaml")
        ctrl = procs.node("rotor_control.tsmc.node", "-p", "pitch_offset:=0.0",
                          params_file=CONFIG / "tsmc.yaml")
        n0 = len(samples)
        assert ros_node.spin_until(lambda n0=n0: len(samples) > n0 + 50, 180)
        for proc in (ctrl, driver) if len(samples) % 2 else (driver, ctrl):
            assert procs.stop(proc, sig, timeout=20) == 0, _clean(proc)
            assert _clean(proc) == []
        assert procs.stop(firmware, sig, timeout=20) == 0, _clean(firmware)
        assert _clean(firmware) == []
        with open(firmware.log_path, encoding="utf-8") as f:
            log = f.read()
        # The driver's exit path told the firmware (STOP: motors off), before the firmware's own.
        assert "STOP from" in log
        assert log.index("STOP from") < log.index("stopped: motors off")


@pytest.mark.parametrize(("module", "params"), [
    ("rotor_control.mfc.node", "mfc.yaml"),
    ("rotor_ident.rls_node", "rls.yaml"),
    ("rotor_plant.heli3dof.node", "heli3dof.yaml"),
])
def test_other_nodes_stop_cleanly(module: str, params: str, procs, tmp_path: Path) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        proc = procs.node(module, params_file=CONFIG / params)
        # Up: it has logged its start-up line (a signal during the imports is another case).
        assert _wait_for_log(proc, " up", 60)
        assert procs.stop(proc, sig, timeout=20) == 0, _clean(proc)
        assert _clean(proc) == []


def _wait_for_log(proc, text: str, timeout: float) -> bool:
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with open(proc.log_path, encoding="utf-8") as f:
            if text in f.read():
                return True
        if proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False
