"""The bound on a supervisor's steps (rotor_base.hang_guard): a step that outlives its
bound ends the supervisor with EXIT_HUNG, its processes stopped and every thread's
traceback written; a supervisor that keeps arming is left alone."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rotor_base.hang_guard import BACKSTOP_S, EXIT_HUNG, HangGuard

ROOT = Path(__file__).resolve().parents[1]


def test_a_step_past_its_bound_is_named_with_where_each_thread_was(tmp_path: Path) -> None:
    codes: list[int] = []
    out = tmp_path / "guard.txt"
    with out.open("w") as stream, HangGuard(dict, stream, "sup", codes.append) as guard:
        for _ in range(6):           # kept armed: 1.5 s of 0.5 s bounds, no trip
            guard.arm(0.5, "a step that keeps arming")
            time.sleep(0.25)
        assert codes == []
        guard.arm(0.3, "waiting for a call that never returns")
        deadline = time.monotonic() + 30.0
        while not codes and time.monotonic() < deadline:
            time.sleep(0.05)     # this frame is where the main thread "hangs"
    assert codes == [EXIT_HUNG]
    text = out.read_text()
    assert text.startswith("sup: hung: waiting for a call that never returns took more "
                           "than 0.3 s")
    # The traceback points at the hung frame, so that a CI log says where it hung.
    assert "test_a_step_past_its_bound_is_named_with_where_each_thread_was" in text


def test_disarmed_guard_does_not_trip(tmp_path: Path) -> None:
    codes: list[int] = []
    with (tmp_path / "g.txt").open("w") as stream, \
            HangGuard(dict, stream, "sup", codes.append) as guard:
        guard.arm(0.2, "a step")
        guard.disarm()
        time.sleep(1.2)
    assert codes == []


SUPERVISOR = textwrap.dedent("""
    import ctypes, subprocess, sys, time
    from rotor_base.hang_guard import HangGuard
    # Its output not on the supervisor's pipes: the test reads those to their end.
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    print(child.pid, flush=True)
    with HangGuard(lambda: {"child": child}) as guard:
        guard.arm(1.0, "a step")
        time.sleep(0.8)
        guard.arm(1.0, "a call that never returns")
        if sys.argv[1] == "holding":
            # A call that keeps the interpreter lock: the guard's thread cannot run.
            ctypes.PyDLL(None).sleep(600)
        else:
            time.sleep(600)
""")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (exited, not yet reaped by init) counts as gone.
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.process
def test_a_hung_supervisor_stops_its_processes_and_exits_hung() -> None:
    sup = subprocess.run([sys.executable, "-c", SUPERVISOR, "releasing"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=False)
    assert sup.returncode == EXIT_HUNG, sup.stderr
    child = int(sup.stdout.split()[0])
    deadline = time.monotonic() + 10.0
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)
    assert "hung: a call that never returns took more than 1 s" in sup.stderr


@pytest.mark.process
def test_a_call_holding_the_interpreter_lock_is_still_ended_with_tracebacks() -> None:
    sup = subprocess.Popen([sys.executable, "-c", SUPERVISOR, "holding"], cwd=ROOT,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = sup.communicate(timeout=60 + BACKSTOP_S)
    finally:
        if sup.poll() is None:
            sup.kill()
    child = int(out.split()[0])
    try:
        # faulthandler's backstop ends the process itself (exit 1); its child is left.
        assert sup.returncode == 1, err
        assert 'File "<string>"' in err     # where the main thread was
    finally:
        if _alive(child):
            os.kill(child, 9)


IGNORES = textwrap.dedent("""
    import signal, sys, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.argv[1] in ("term too", "abort too"):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if sys.argv[1] == "abort too":
        signal.signal(signal.SIGABRT, signal.SIG_IGN)
    print("up", flush=True)
    time.sleep(600)
""")


@pytest.mark.process
@pytest.mark.parametrize(("how", "code"), [("sigint", -15), ("term too", -6),
                                           ("abort too", -9)])
def test_a_node_that_does_not_stop_when_asked_says_where_it_was(how: str, code: int) -> None:
    """processes.stop: SIGINT, then SIGTERM (as ros2 launch escalates), then SIGABRT (a
    Python node with faulthandler on, as graph_env sets it, writes every thread's
    traceback), then SIGKILL."""
    from rotor_base.processes import stop
    from rotor_compose.bringup.graph_run import graph_env

    proc = subprocess.Popen([sys.executable, "-c", IGNORES, how], env=graph_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline() == "up\n"
        assert stop(proc, 0.5) == code
        err = proc.stderr.read() if proc.stderr is not None else ""
        if code == -6:
            assert "Fatal Python error: Aborted" in err, err
            assert 'File "<string>"' in err, err      # where the main thread was
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
