"""Stopping the processes a command started (``rig``, ``contract_check``, ``trms_udp_pair``).

A node is asked first (a signal its ``main`` turns into a clean exit: motors off, bag
closed, exit 0) and ended only when it does not exit in time, so that the exit code says
which happened: the node's own code, -15 (it took only SIGTERM), -6 (aborted) or -9
(killed).

A node that does not exit on SIGINT in time is sent SIGTERM, as ``ros2 launch`` does
(its ``sigterm_timeout``): rclpy's handlers take both. A plain-rclpy controller
(``rclpy.spin`` under rclpy's default handlers) stayed in its wait after a SIGINT in two
suites out of many (sessions 14 and 17), a rare miss of rclpy's, not of the node's.

A node that outlives that too is sent SIGABRT before SIGKILL: a Python process with
``faulthandler`` on (``PYTHONFAULTHANDLER``, which
:func:`rotor_compose.bringup.graph_run.graph_env` sets for every node; our nodes' executor
turns it on too) writes where each of its threads was to its stderr (``rig --log``) as it
dies, so a node that hangs on its way out says where.
"""

from __future__ import annotations

import signal
import subprocess
from typing import Any

TERM_WAIT_S = 2.0     # after SIGTERM: time for a clean exit before SIGABRT [s]
ABORT_WAIT_S = 2.0    # after SIGABRT: time to write the tracebacks before SIGKILL [s]


def stop(proc: subprocess.Popen[Any], timeout: float, sig: int = signal.SIGINT) -> int:
    """Send ``sig``, wait up to ``timeout`` [s] for the exit, else SIGTERM and, after
    :data:`TERM_WAIT_S`, SIGABRT and, after :data:`ABORT_WAIT_S`, SIGKILL; the exit code.

    A process that already exited keeps its own code; one that SIGTERM ended returns
    -15 (or its own code, when it handles SIGTERM: rclpy's nodes exit 0), an aborted
    one -6, a killed one -9.
    """
    if proc.poll() is None:
        proc.send_signal(sig)
        for wait, then in ((timeout, signal.SIGTERM), (TERM_WAIT_S, signal.SIGABRT),
                           (ABORT_WAIT_S, signal.SIGKILL)):
            try:
                proc.wait(wait)
                break
            except subprocess.TimeoutExpired:
                proc.send_signal(then)
        else:
            proc.wait(5.0)
    return int(proc.returncode)


def stop_all(procs: dict[str, subprocess.Popen[Any]], timeout: float,
             sig: int = signal.SIGINT) -> dict[str, int]:
    """:func:`stop` for several processes at once: each is sent ``sig`` before any is
    waited for, so their clean exits overlap; then each in turn is waited for up to
    ``timeout`` [s] (and killed after it). The exit codes by name."""
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(sig)
    return {name: stop(proc, timeout, sig) for name, proc in procs.items()}
