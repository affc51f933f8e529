"""A bound on every step of a supervising process: a call that never returns (into the
middleware, say) becomes a named failure in bounded time, not a terminal or a CI job held
for ever.

``rig`` watches its graph from a monitor node in its own process and every step of a run
is bounded by a timeout of its own, but a call into rclpy or Fast DDS that never returns
is bounded by none of them. (Seen once in CI: ``rig trms --mode lockstep`` printed its
first line and nothing more for 900 s, when the test's guard killed it; its nodes outlived
it.) The guard is a daemon thread: the supervisor arms it before each step with that
step's bound; when a bound passes without the next arming, the guard writes what the
supervisor was doing and the traceback of every thread, stops the supervisor's processes,
and ends the supervisor with :data:`EXIT_HUNG`.

A thread needs the interpreter lock to act. Should the hung call hold it, the guard's
thread cannot run; for that case :mod:`faulthandler` (a thread of C) is armed a few
seconds behind the guard and writes the tracebacks and ends the process by itself,
without stopping its children.
"""

from __future__ import annotations

import faulthandler
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TextIO

from rotor_base.processes import stop

#: Exit code of a supervisor the guard ended: a step outlived its bound.
EXIT_HUNG = 5
CHECK_S = 0.5          # how often the guard looks at its deadline [s]
BACKSTOP_S = 10.0      # faulthandler fires this long after a deadline the guard missed [s]


class HangGuard:
    """Bound the steps of a supervising process.

    Parameters
    ----------
    procs : callable
        The processes to stop when a step hangs (called then, so the newest set counts).
    stream : text file, optional
        Where the account goes (``sys.stderr`` by default).
    prog : str
        Name that begins the account's line.
    on_hang : callable, optional
        Called with the exit code instead of :func:`os._exit` (for tests of the guard in a
        process that must go on).
    """

    def __init__(self, procs: Callable[[], dict[str, subprocess.Popen[Any]]],
                 stream: TextIO | None = None, prog: str = "rig",
                 on_hang: Callable[[int], None] | None = None) -> None:
        self._procs = procs
        self._stream = stream if stream is not None else sys.stderr
        self._prog = prog
        self._on_hang = on_hang if on_hang is not None else os._exit
        self._lock = threading.Lock()
        self._deadline = float("inf")
        self._bound = 0.0
        self._what = ""
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="hang_guard", daemon=True)

    def __enter__(self) -> HangGuard:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disarm()
        self._stopped.set()
        self._thread.join()

    def arm(self, seconds: float, what: str) -> None:
        """The next step, ``what``, must end within ``seconds`` [s] (or the next arming).

        Cheap (a lock and two stores): a poll loop may arm on every turn.
        """
        with self._lock:
            self._deadline = time.monotonic() + seconds
            self._bound, self._what = seconds, what

    def disarm(self) -> None:
        """No step is bounded until the next :meth:`arm`."""
        with self._lock:
            self._deadline = float("inf")
        faulthandler.cancel_dump_traceback_later()

    def _watch(self) -> None:
        backstop = float("inf")
        while not self._stopped.wait(CHECK_S):
            with self._lock:
                deadline, bound, what = self._deadline, self._bound, self._what
            now = time.monotonic()
            if now > deadline:
                self._hung(bound, what)
                return
            if deadline != backstop and deadline != float("inf"):
                # Re-armed at most every CHECK_S, not on every arm(): each re-arming starts
                # a thread of faulthandler's.
                faulthandler.dump_traceback_later(deadline - now + BACKSTOP_S, exit=True,
                                                  file=self._stream)
                backstop = deadline

    def _hung(self, bound: float, what: str) -> None:
        faulthandler.cancel_dump_traceback_later()
        stream = self._stream
        stream.write(f"{self._prog}: hung: {what} took more than {bound:g} s; stopping the "
                     f"processes and exiting {EXIT_HUNG}. Where each thread was:\n")
        stream.flush()
        faulthandler.dump_traceback(file=stream, all_threads=True)
        stream.flush()
        for proc in self._procs().values():
            stop(proc, 5.0)
        self._on_hang(EXIT_HUNG)
