"""Real-time scheduling of the nodes: SCHED_FIFO on every thread where permitted,
one warning and normal scheduling where not, and diagnostics that say which."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rotor_base.errors import ConfigError
from rotor_base.rt_sched import apply_realtime_priority

CONFIG = Path(__file__).resolve().parent.parent / "config"
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

# /proc/<pid>/task/<tid>/stat: field 41 is the scheduling policy (1 = SCHED_FIFO).
_POLICY_FIELD = 41 - 3     # counted after the ")" that closes the command name


def thread_policies(pid: int) -> dict[int, int]:
    """Scheduling policy of each thread of a process, as the kernel has it."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            stat = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
        except OSError:
            continue                        # the thread ended meanwhile
        out[int(tid)] = int(stat.rsplit(")", 1)[1].split()[_POLICY_FIELD])
    return out


def _run(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, timeout=60, check=True)
    return [*out.stdout.split("\n", 1)[0].split("|"), out.stderr]


def test_priority_zero_changes_nothing_and_bad_priority_is_refused() -> None:
    assert apply_realtime_priority(0) == "normal"
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    with pytest.raises(ConfigError, match=r"realtime_priority 99 is outside 0\.\.98"):
        apply_realtime_priority(99)


@pytest.mark.fifo
@pytest.mark.process
def test_every_thread_follows_what_is_reported() -> None:
    """A thread started before the call (as DDS starts its own) is moved too."""
    status, policies, _ = _run("""
        import os, threading, time
        from rotor_base.rt_sched import apply_realtime_priority
        stop = threading.Event()
        th = threading.Thread(target=stop.wait); th.start()
        status = apply_realtime_priority(50)
        later = threading.Thread(target=stop.wait); later.start()
        tids = [int(t) for t in os.listdir("/proc/self/task")]
        print(status + "|" + ",".join(str(os.sched_getscheduler(t)) for t in tids))
        stop.set()
    """)
    got = {int(p) for p in policies.split(",")}
    if status == "SCHED_FIFO 50":
        assert got == {os.SCHED_FIFO}
    else:           # an environment without the right: nothing may have changed
        assert status == "normal (SCHED_FIFO 50 not permitted)"
        assert got == {os.SCHED_OTHER}


@pytest.mark.process
def test_without_the_right_one_warning_and_normal_scheduling() -> None:
    status, policy, stderr = _run("""
        import logging, os, resource
        from rotor_base.rt_sched import apply_realtime_priority   # before: nobody can't read it
        if os.getuid() == 0:
            os.setgid(65534); os.setuid(65534)      # nobody: no CAP_SYS_NICE
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
        logging.basicConfig()
        print(apply_realtime_priority(50) + "|" + str(os.sched_getscheduler(0)))
    """)
    assert status == "normal (SCHED_FIFO 50 not permitted)"
    assert int(policy) == os.SCHED_OTHER
    assert stderr.count("SCHED_FIFO is not permitted") == 1
    assert "ulimit -r 50" in stderr


@pytest.mark.process
def test_the_suite_starts_its_processes_without_the_right_to_fifo() -> None:
    """A test not marked fifo starts processes as CI does (conftest._fifo_guard), whatever
    the rights of the user running the suite: the real-time nodes of concurrent tests
    must not starve each other's normal-priority processes."""
    status, policy, _ = _run("""
        import os
        from rotor_base.rt_sched import apply_realtime_priority
        print(apply_realtime_priority(50) + "|" + str(os.sched_getscheduler(0)))
    """)
    assert status == "normal (SCHED_FIFO 50 not permitted)"
    assert int(policy) == os.SCHED_OTHER


@pytest.mark.fifo
@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_plant_diagnostics_report_the_scheduling_its_threads_have(procs, ros_node,
                                                                  mode: str) -> None:
    diags: list[DiagnosticArray] = []
    ros_node.create_subscription(DiagnosticArray, "/trms/diagnostics", diags.append, QOS)
    proc = procs.node("rotor_plant.trms.node", "-p", f"mode:={mode}",
                      params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: len(diags) >= 2, 30), "no diagnostics from the plant"
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    policies = set(thread_policies(proc.pid).values())
    if mode == "lockstep":
        # Lock-step never raises the priority: a busy real-time plant would
        # starve the machine.
        assert values["scheduling"] == "normal"
        assert policies == {os.SCHED_OTHER}
    elif values["scheduling"] == "SCHED_FIFO 50":
        assert policies == {os.SCHED_FIFO}
    else:
        assert values["scheduling"] == "normal (SCHED_FIFO 50 not permitted)"
        assert policies == {os.SCHED_OTHER}
