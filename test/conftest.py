"""Shared fixtures: an isolated ROS 2 graph per test (own domain, localhost only),
processes that are always cleaned up, and an in-test rclpy context; the two test tiers.

Tiers (README, "Tests"): ``make test`` runs the fast tier, ``-m "not (dds or process) or
smoke"``; ``make test-all`` runs every test. Markers (registered in pyproject.toml, strict):

- ``dds``: the test starts ROS nodes or an rclpy context. Set here, from the fixtures a test
  takes (:data:`DDS_FIXTURES`), never by hand, so a new DDS test cannot land in the fast
  tier by forgetting a marker.
- ``process``: the test starts another process (a command line, a colcon build). Set by
  hand or by a fixture in :data:`PROCESS_FIXTURES`; :func:`_tier_guard` fails a test that
  starts a process or an rclpy context without being marked, so the markers cannot lie.
- ``smoke``: a ``dds`` or ``process`` test the fast tier runs all the same (one closed loop
  per rig over DDS, the contract check on one emulator, the layer rule).
- ``realtime``: the test's point is wall-clock timing (a real-time back end).
- ``fifo``: the test's point is ``SCHED_FIFO`` itself; only its processes keep the right
  to it (:func:`_fifo_guard`).
- ``slow``: more than about 20 s on this 2-core machine when idle.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import fcntl
import importlib
import io
import json
import os
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from rotor_base.processes import stop as stop_process
from rotor_compose.bringup.graph_run import TRANSPORT_KEYS, graph_env

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"
# A hang guard for one rig run in lock-step, not a speed bound: rig gives a run up itself
# once no sample came for STALL_S (30 s), and otherwise it is as fast as the machine. An
# adaptive 20 s helicopter run beside two CPU hogs and the other worker took over 180 s.
RIG_RUN_GUARD = 900.0
# ROS documents domains 0-101 as safe on Linux (above, the ports reach the ephemeral range).
# 0 is every user's default graph, so tests take 1-101.
DOMAINS = range(1, 102)
DOMAIN_LOCKS = Path(os.environ.get("ROTOR_RIG_DOMAIN_LOCKS", "/tmp/rotor_rig_domains"))
# Fixtures that put a test on a ROS graph (marker dds) or start processes (marker process).
DDS_FIXTURES = frozenset({"ros_env", "procs", "ros_node"})
PROCESS_FIXTURES = frozenset({"colcon_install", "recorded_runs"})


def pytest_configure(config: pytest.Config) -> None:
    """Every graph of the run, in-process participants too, meets on this host only and as
    ``rig`` sets it up (whatever discovery settings the shell has)."""
    outside = {k: v for k, v in os.environ.items() if k not in TRANSPORT_KEYS}
    transport = graph_env(outside)
    os.environ.update({k: transport[k] for k in TRANSPORT_KEYS})


def pytest_addoption(parser: pytest.Parser) -> None:
    """``--rounds N``: how often the tests that repeat a race (stop while running) repeat it.
    The suite runs 2; a hunt for a rare race runs more (``make test-all PYTEST_ARGS=
    "--rounds 6 -k stop_cleanly"``: 6 rounds found the rclpy shutdown race one stop in five)."""
    parser.addoption("--rounds", type=int, default=2, metavar="N",
                     help="rounds of the repeated-race tests (default 2)")


@pytest.fixture
def rounds(request: pytest.FixtureRequest) -> int:
    """The ``--rounds`` option (at least 1)."""
    n = int(request.config.getoption("--rounds"))
    if n < 1:
        raise pytest.UsageError(f"--rounds {n}: expected a whole number >= 1")
    return n


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test by what its fixtures start (see the module docstring)."""
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        if names & DDS_FIXTURES:
            item.add_marker(pytest.mark.dds)
        if names & PROCESS_FIXTURES:
            item.add_marker(pytest.mark.process)


class UnmarkedProcessError(RuntimeError):
    """A test that is not marked ``dds`` or ``process`` started a process or rclpy."""


@pytest.fixture(autouse=True)
def _tier_guard(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """Hold the fast tier's promise test by test: a test without the ``dds`` or ``process``
    marker that starts a process or an rclpy context fails, naming the marker it needs."""
    node = request.node
    if node.get_closest_marker("dds") or node.get_closest_marker("process"):
        return

    def refuse(what: str, marker: str) -> Callable[..., Any]:
        def raiser(*args: Any, **kwargs: Any) -> Any:
            raise UnmarkedProcessError(
                f"{node.nodeid} {what} but is not marked {marker!r}: mark it "
                f"@pytest.mark.{marker} (the fast tier runs only unmarked tests)")
        return raiser

    monkeypatch.setattr(subprocess.Popen, "__init__", refuse("starts a process", "process"))
    monkeypatch.setattr(os, "fork", refuse("forks a process", "process"))
    if "rclpy" in sys.modules:
        monkeypatch.setattr(sys.modules["rclpy"], "init", refuse("starts rclpy", "dds"))


class LeakedSchedulingError(AssertionError):
    """A test left the test process under another scheduling policy."""


@pytest.fixture(autouse=True)
def _scheduling_guard(request: pytest.FixtureRequest) -> Iterator[None]:
    """A node built in the test process (a plant, a controller) moves every thread of the
    process to SCHED_FIFO unless told ``realtime_priority:=0``; the later tests of the
    worker then ran real-time, and their processes inherited it (test_rt_sched failed
    for what a test before it did). The test that does so fails, and the policy is put
    back for the others."""
    before = os.sched_getscheduler(0)
    yield
    after = os.sched_getscheduler(0)
    if after == before:
        return
    for task in Path("/proc/self/task").iterdir():
        with contextlib.suppress(OSError):
            os.sched_setscheduler(int(task.name), before, os.sched_param(0))
    raise LeakedSchedulingError(
        f"{request.node.nodeid} left the test process under scheduling policy "
        f"{after} (was {before}): give the nodes it builds in this "
        "process realtime_priority:=0")


# prctl(2) and capability(7): PR_CAPBSET_DROP takes a capability out of the bounding set,
# so that no program the process executes holds it, root included.
_PR_CAPBSET_DROP = 24
_CAP_SYS_NICE = 23
_prctl = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True).prctl


def _without_the_right_to_fifo() -> None:
    """Run in a child between fork and exec: it and all it starts lose the right to
    SCHED_FIFO, as on CI (an rtprio limit of 0 for a user; for root, whose CAP_SYS_NICE
    ignores that limit, the capability leaves the bounding set). Only C calls on
    objects made before the fork: nothing here takes a lock another thread could hold."""
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    _prctl(_PR_CAPBSET_DROP, _CAP_SYS_NICE, 0, 0, 0)   # EPERM without CAP_SETPCAP: fine


@pytest.fixture(autouse=True)
def _fifo_guard(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every process a test starts runs without the right to SCHED_FIFO unless the test is
    marked ``fifo``. With three workers on two cores, the real-time nodes of two tests
    (each plant and controller at priority 50) starved the normal-priority processes of a
    third: idle runs 8 and 9 of session 12 lost the end of the UDP driver's closed loop
    (10.9 s of 12 s, the controller answering 27 % of the samples) while the same test
    beside two CPU hogs without the right (CI's case) kept the full span. So the suite
    runs as CI does, and the tests of the scheduling itself keep the right."""
    node = request.node
    if node.get_closest_marker("fifo"):
        return
    original = subprocess.Popen.__init__

    def without_fifo(self: subprocess.Popen[Any], *args: Any, **kwargs: Any) -> None:
        given = kwargs.get("preexec_fn")
        if given is None:
            kwargs["preexec_fn"] = _without_the_right_to_fifo
        else:
            def both() -> None:
                _without_the_right_to_fifo()
                given()
            kwargs["preexec_fn"] = both
        original(self, *args, **kwargs)

    monkeypatch.setattr(subprocess.Popen, "__init__", without_fifo)


def claim_domain() -> tuple[int, int]:
    """Claim a ROS domain no other test on this host holds: an exclusive ``flock`` on one
    file per domain, held until released (or until the process dies, when the kernel drops
    it). Concurrent suites on one host (two CI jobs) therefore never share a domain.

    Returns
    -------
    (domain, fd): the domain id and the open lock file to pass to :func:`release_domain`.
    """
    DOMAIN_LOCKS.mkdir(parents=True, exist_ok=True)
    start = os.getpid() % len(DOMAINS)  # spread concurrent suites over the range
    deadline = time.monotonic() + 120.0
    while True:
        for i in range(len(DOMAINS)):
            domain = DOMAINS[(start + i) % len(DOMAINS)]
            fd = os.open(DOMAIN_LOCKS / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            return domain, fd
        if time.monotonic() > deadline:
            raise RuntimeError(f"all ROS domains {DOMAINS.start}-{DOMAINS.stop - 1} are held "
                               f"by other tests (locks in {DOMAIN_LOCKS})")
        time.sleep(0.5)


def release_domain(fd: int) -> None:
    """Give back a domain claimed with :func:`claim_domain`."""
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


@pytest.fixture
def ros_env(tmp_path: Path) -> Iterator[dict[str, str]]:
    """Environment of one isolated graph: a ROS_DOMAIN_ID no other test on this host holds,
    localhost discovery."""
    domain, fd = claim_domain()
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain),
               ROS_LOG_DIR=str(tmp_path / "roslog"),
               PYTHONUNBUFFERED="1")
    try:
        yield env
    finally:
        leaked = reap_domain(str(domain))
        release_domain(fd)
    if leaked:
        # A node that outlives its test would answer the next test on this domain.
        pytest.fail(f"processes outlived the test on ROS domain {domain}: {leaked}")


class Processes:
    """Start processes; stop every one of them at the end of the test."""

    def __init__(self, env: dict[str, str], logdir: Path) -> None:
        self.env = env
        self.logdir = logdir
        self.procs: list[subprocess.Popen[bytes]] = []

    def node(self, module: str, *ros_args: str, params_file: Path | None = None
             ) -> subprocess.Popen[bytes]:
        cmd = [sys.executable, "-m", module, "--ros-args"]
        if params_file is not None:
            cmd += ["--params-file", str(params_file)]
        return self.run(cmd + list(ros_args))

    def run(self, cmd: list[str]) -> subprocess.Popen[bytes]:
        log = open(self.logdir / f"proc{len(self.procs)}.log", "wb")  # noqa: SIM115
        proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT)
        proc.log_path = log.name  # type: ignore[attr-defined]
        log.close()
        self.procs.append(proc)
        return proc

    def stop(self, proc: subprocess.Popen[bytes], sig: int = signal.SIGINT,
             timeout: float = 10.0) -> int:
        return stop_process(proc, timeout, sig)

    def close(self) -> None:
        for proc in self.procs:
            self.stop(proc)


@pytest.fixture
def procs(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Processes]:
    p = Processes(ros_env, tmp_path)
    yield p
    p.close()


@pytest.fixture
def ros_node(ros_env: dict[str, str]):
    """An rclpy node in the test process on the test's domain, with a spin helper."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("test_probe", context=ctx)
    # The probe is a witness of 1000 messages/s and more: the EventsExecutor (as rig's
    # monitor) takes them at a third of the SingleThreadedExecutor's CPU (4.0 s against
    # 1.3 s for a 6 s plant run here), which a loaded suite is short of; a witness that
    # lags more than its readers' depth loses messages the plant's readers all have.
    executor = EventsExecutor(context=ctx)
    executor.add_node(node)

    def spin_until(cond: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            executor.spin_once(timeout_sec=0.02)
        return cond()

    node.spin_until = spin_until  # type: ignore[attr-defined]
    yield node
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)


@contextlib.contextmanager
def ros_args_in_process(ros_env: dict[str, str], monkeypatch: pytest.MonkeyPatch,
                        name: str, *ros_args: str, realtime: bool = True) -> Iterator[None]:
    """rclpy initialised in the test process as a node's ``main()`` initialises it, with
    ``name --ros-args ROS_ARGS`` (also as ``sys.argv``: our nodes read their given values
    from it) and, for a node with real-time scheduling (``realtime``), ``realtime_priority:=0``
    (built here, it would otherwise move the test process to SCHED_FIFO:
    ``_scheduling_guard``); shut down afterwards."""
    import rclpy

    argv = [name, "--ros-args", *ros_args,
            *(["-p", "realtime_priority:=0"] if realtime else [])]
    monkeypatch.setattr(sys, "argv", argv)
    rclpy.init(args=argv, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    try:
        yield
    finally:
        rclpy.shutdown()


def run_cli(main: Callable[[list[str]], object], *argv: str
            ) -> subprocess.CompletedProcess[str]:
    """Run a console script's ``main(argv)`` in this process as its command line would run:
    what it writes to stdout and stderr, and its exit code (``SystemExit``, or 0).

    The tools' argument parsing, checks and messages are the same code either way; a
    fresh interpreter costs 2-4 s of imports, so the many error-message cases run here and
    each tool keeps one subprocess case for the exit-code contract itself.
    """
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            returned = main(list(argv))
            code = returned if isinstance(returned, int) else 0
        except SystemExit as exit_:
            if exit_.code is None or isinstance(exit_.code, int):
                code = exit_.code or 0
            else:                                   # sys.exit("message"), as Python does
                err.write(f"{exit_.code}\n")
                code = 1
    return subprocess.CompletedProcess(list(argv), code, out.getvalue(), err.getvalue())


def run_module(module: str, *argv: str) -> subprocess.CompletedProcess[str]:
    """``python -m MODULE ARGV`` of an offline tool, run in this process (:func:`run_cli`)."""
    return run_cli(importlib.import_module(module).main, *argv)


# The recorded runs the suite shares (rig's lock-step, so the same bag whoever records it):
# the review, replay and contract tests read them instead of recording their own.
RECORDED_RUNS = {
    "trms": ["trms", "--mode", "lockstep", "--duration", "8", "--seed", "4", "--json"],
    "heli3dof": ["heli3dof", "--mode", "lockstep", "--scenario", "paper_comparison",
                 "--duration", "8", "--adaptation", "integral_disturbance", "--json"],
}


@dataclass(frozen=True)
class RecordedRun:
    """One ``rig ... --bag`` run: its bag folder, rig's JSON summary and stderr, wall time."""

    bag: Path
    summary: dict[str, Any]
    stderr: str
    wall: float


def _record(rig: str, folder: Path) -> RecordedRun:
    domain, fd = claim_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1",
               ROS_LOG_DIR=str(folder / "roslog"))
    bag = folder / "rig"
    try:
        started = time.monotonic()
        res = subprocess.run([sys.executable, "-m", "rotor_compose.bringup.cli",
                              *RECORDED_RUNS[rig],
                              "--bag", str(bag)], env=env, cwd=ROOT, capture_output=True,
                             text=True, timeout=RIG_RUN_GUARD, check=False)
        wall = time.monotonic() - started
    finally:
        leaked = reap_domain(str(domain))
        release_domain(fd)
    if res.returncode != 0 or leaked:
        raise RuntimeError(f"recording the shared {rig} run failed (exit {res.returncode}, "
                           f"leftover processes {leaked}):\n{res.stderr}")
    return RecordedRun(bag, json.loads(res.stdout), res.stderr, wall)


@pytest.fixture(scope="session")
def recorded_runs(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], RecordedRun]:
    """``recorded_runs(rig)``: the rig's shared recorded run (:data:`RECORDED_RUNS`), made
    once per pytest run. Under xdist the workers share it through the run's common temp
    folder, the first to ask records it under a lock, the others wait and read it."""
    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):    # popen-gwN/ lies in the run's own folder
        shared = shared.parent
    made: dict[str, RecordedRun] = {}

    def get(rig: str) -> RecordedRun:
        if rig in made:
            return made[rig]
        folder = shared / f"recorded_{rig}"
        with open(shared / f"recorded_{rig}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            done = folder / "run.json"
            if done.exists():
                info = json.loads(done.read_text())
                run = RecordedRun(Path(info["bag"]), info["summary"], info["stderr"],
                                  info["wall"])
            else:
                folder.mkdir(exist_ok=True)
                run = _record(rig, folder)
                done.write_text(json.dumps({"bag": str(run.bag), "summary": run.summary,
                                            "stderr": run.stderr, "wall": run.wall}))
        made[rig] = run
        return run

    return get


def leftover_nodes(domain: str, with_pid: bool = False) -> list[Any]:
    """Command lines (with ``with_pid``: ``(pid, command line)``) of live processes of this
    project on ROS domain ``domain``."""
    out: list[Any] = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            env = (proc / "environ").read_bytes().split(b"\0")
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z" and f"ROS_DOMAIN_ID={domain}".encode() in env and "rotor_" in cmd:
            out.append((int(proc.name), cmd) if with_pid else cmd)
    return out


def reap_domain(domain: str, grace: float = 5.0) -> list[str]:
    """Wait up to ``grace`` s for this project's processes on ``domain`` to end, then kill
    what is left; returns the command lines of those killed."""
    deadline = time.monotonic() + grace
    while leftover_nodes(domain) and time.monotonic() < deadline:
        time.sleep(0.1)
    killed = []
    for pid, cmd in leftover_nodes(domain, with_pid=True):
        try:
            os.kill(pid, signal.SIGKILL)
            killed.append(cmd)
        except ProcessLookupError:
            pass
    return killed


def assert_lockstep_equals_sim(ros_env: dict[str, str], tmp_path: Path, args: list[str],
                               shape: tuple[int, int], rig_extra: tuple[str, ...] = ()
                               ) -> dict[str, Any]:
    """``rig ARGS --mode lockstep`` over DDS and ``rotor_sim ARGS`` give the same rows;
    returns rig's JSON summary."""
    import numpy as np

    log = tmp_path / "nodes.log"
    rig = subprocess.run([sys.executable, "-m", "rotor_compose.bringup.cli", *args, "--mode",
                          "lockstep", "--csv", str(tmp_path / "rig.csv"), "--json",
                          "--log", str(log), *rig_extra],
                         env=ros_env, cwd=ROOT, capture_output=True, text=True,
                         timeout=RIG_RUN_GUARD,
                         check=False)
    assert rig.returncode == 0, rig.stderr
    assert leftover_nodes(ros_env["ROS_DOMAIN_ID"]) == []
    # Nobody advanced or answered without waiting: the condition for equal rows.
    info = json.loads(rig.stdout)
    # On a failure, what the nodes said (a gate that joined without its peer warns).
    said = log.read_text(errors="replace")[-6000:] if log.exists() else ""
    assert (info["lockstep_timeouts"], info.get("estimate_waits_timed_out", 0)) == (0, 0), \
        rig.stderr[-2000:] + "\n--- nodes.log, its end ---\n" + said
    sim = run_module("rotor_compose.simulation.cli", *args, "--csv", str(tmp_path / "sim.csv"))
    assert sim.returncode == 0, sim.stderr
    a = np.loadtxt(tmp_path / "rig.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "sim.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape == shape
    np.testing.assert_array_equal(a, b)
    return info


def start_firmware(procs: Processes, *fw_args: str) -> tuple[subprocess.Popen[bytes], int]:
    """``trms_udp_firmware`` on a port it binds itself (``--port 0``), and that port.

    A port picked free beforehand could be taken before the firmware binds it (seen: an
    ephemeral port of another test's driver; the firmware exited, the driver waited 150 s).
    """
    from rotor_compose.bringup.udp_pair import bound_port

    port_file = procs.logdir / f"firmware{len(procs.procs)}.port"
    proc = procs.run([sys.executable, "-m", "rotor_plant.trms.udp.firmware", "--port", "0",
                      "--port-file", str(port_file), *fw_args])
    return proc, bound_port(port_file, proc, 180.0)


def skipped_on_the_grid(stamps_ns: Any, ts: float = 0.002) -> int:
    """Assert real-time stamps [ns] are on the k Ts grid, increasing and never repeated;
    return how many grid points they skip.

    What a real-time plant promises on a loaded machine: a sample it could not take in
    time is skipped (and counted in ``missed_samples``), never published late or twice.
    How many it skips depends on the machine, so the tests compare the count with the
    plant's rather than bound it.
    """
    import numpy as np

    steps = np.diff(np.asarray(stamps_ns, dtype=np.int64)) / (ts * 1e9)
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-3)
    assert np.all(np.round(steps) >= 1), steps
    return int(np.sum(np.round(steps) - 1))
