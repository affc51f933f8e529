"""Shared fixtures: an isolated ROS 2 graph per test (own domain, localhost only),
processes that are always cleaned up, and an in-test rclpy context."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"
_domains = itertools.count((os.getpid() * 7) % 60)


@pytest.fixture
def ros_env(tmp_path: Path) -> dict[str, str]:
    """Environment of one isolated graph: its own ROS_DOMAIN_ID, localhost discovery."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(100 + next(_domains) % 100),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
               FASTDDS_DEFAULT_PROFILES_FILE=str(CONFIG / "fastdds_fast_discovery.xml"),
               ROS_LOG_DIR=str(tmp_path / "roslog"),
               PYTHONUNBUFFERED="1")
    return env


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
        if proc.poll() is None:
            proc.send_signal(sig)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout)
        return int(proc.returncode)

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
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("test_probe", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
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


def assert_lockstep_equals_sim(ros_env: dict[str, str], tmp_path: Path, args: list[str],
                               shape: tuple[int, int], rig_extra: tuple[str, ...] = ()
                               ) -> None:
    """``rig ARGS --mode lockstep`` over DDS and ``rotor_sim ARGS`` give the same rows."""
    import numpy as np

    rig = subprocess.run([sys.executable, "-m", "rotor_plant.bringup", *args, "--mode",
                          "lockstep", "--csv", str(tmp_path / "rig.csv"), *rig_extra],
                         env=ros_env, cwd=ROOT, capture_output=True, text=True, timeout=180,
                         check=False)
    assert rig.returncode == 0, rig.stderr
    sim = subprocess.run([sys.executable, "-m", "rotor_plant.sim", *args, "--csv",
                          str(tmp_path / "sim.csv")], env=ros_env, cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=False)
    assert sim.returncode == 0, sim.stderr
    a = np.loadtxt(tmp_path / "rig.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "sim.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape == shape
    np.testing.assert_array_equal(a, b)
