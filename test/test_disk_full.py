"""The recorder on a full disk, and the repair of a bag that was never closed.

Disk full is made two ways: a file-size limit (RLIMIT_FSIZE: the write fails with
EFBIG; Python ignores SIGXFSZ) and, where the test runs as root, a tmpfs of a
few hundred KiB (ENOSPC, the real thing)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import ROOT
from mcap.reader import make_reader
from rclpy._rclpy_pybind11 import RCLError
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from rotor_bag.reader import read_bag
from rotor_bag.writer import EXIT_WRITE_FAILED

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LIMIT = 256 * 1024


def _limited(limit: int | None, *args: str) -> list[str]:
    """``python -m ARGS``, under a file-size limit of ``limit`` bytes if given (set in
    the child itself: preexec_fn is unsafe in a process with threads)."""
    if limit is None:
        return [sys.executable, *args]
    return [sys.executable, "-c", "import os, resource, sys; "
            f"resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit})); "
            "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])", *args]


@contextlib.contextmanager
def _small_disk(tmp_path: Path, how: str) -> Iterator[tuple[Path, int | None]]:
    """A directory where writing more than about LIMIT bytes fails, and the file-size
    limit that makes it so (None: the file system itself is small)."""
    if how == "rlimit":
        yield tmp_path, LIMIT
        return
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    where = tmp_path / "small"
    where.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={LIMIT}", "tmpfs",
                              str(where)], capture_output=True, check=False)
    if mounted.returncode:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.decode().strip()})")
    try:
        yield where, None
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def _joint(k: int) -> JointState:
    msg = JointState(name=["a", "b"], position=[0.001 * k, -1.5 * k], velocity=[float(k)])
    msg.header.stamp.sec, msg.header.stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
    return msg


@pytest.mark.parametrize("how", ["rlimit", "tmpfs"])
def test_a_full_disk_stops_the_recorder_with_one_line(how, ros_env, ros_node,
                                                      tmp_path: Path) -> None:
    with _small_disk(tmp_path, how) as (where, limit):
        path = where / "run.mcap"
        log = tmp_path / "rec.log"
        with open(log, "wb") as out:
            rec = subprocess.Popen(_limited(limit, "-m", "rotor_bag.recorder_node",
                                            "--ros-args", "-p", f"path:={path}", "-p",
                                            "regex:=^/t/", "-p", "chunk_size:=4096", "-p",
                                            "flush_period:=0.1"),
                                   env=ros_env, stdout=out, stderr=subprocess.STDOUT)
        try:
            pub = ros_node.create_publisher(JointState, "/t/data", RELIABLE)
            assert ros_node.spin_until(lambda: pub.get_subscription_count() == 1, 60)
            k = 0
            # Random-ish payloads (names grow): zstd cannot squeeze them to nothing.
            while rec.poll() is None and k < 200_000:
                msg = _joint(k)
                msg.name = [f"{k * 7919:x}" * 8, str(k)]
                try:
                    pub.publish(msg)
                except RCLError:
                    # A reliable writer whose history is full of samples the starved
                    # recorder has not acknowledged refuses after its blocking time (seen
                    # beside two CPU hogs): this probe waits and goes on; the recorder's
                    # exit is the test's point.
                    ros_node.spin_until(lambda: rec.poll() is not None, 0.05)
                    continue
                k += 1
                if k % 50 == 0:
                    ros_node.spin_until(lambda: rec.poll() is not None, 0.01)
            assert rec.wait(60) == EXIT_WRITE_FAILED
        finally:
            if rec.poll() is None:
                rec.kill()
                rec.wait()
        lines = [ln for ln in log.read_text().splitlines() if ln.strip()]
        assert not any("Traceback" in ln for ln in lines), lines
        fatal = [ln for ln in lines if "FATAL" in ln]
        assert len(fatal) == 1, lines
        errno_word = "File too large" if how == "rlimit" else "No space left on device"
        assert errno_word in fatal[0]
        assert str(path) in fatal[0]
        # What reached the disk is a bag the review reads, incomplete (exit 3).
        bag = read_bag(path)
        assert not bag.complete
        assert bag.count("/t/data") > 100
        review = subprocess.run([sys.executable, "-m", "rotor_bag.review", str(path)],
                                cwd=ROOT, capture_output=True, text=True, timeout=120,
                                check=False)
        assert review.returncode == 3, review.stderr
        assert "Traceback" not in review.stderr


@pytest.mark.parametrize("how", ["rlimit", "tmpfs"])
def test_a_full_disk_at_start_refuses_in_one_line(how, ros_env, tmp_path: Path) -> None:
    with _small_disk(tmp_path, how) as (where, limit):
        if limit is None:                     # fill the small file system to the brim
            with contextlib.suppress(OSError), open(where / "filler", "wb") as f:
                while True:
                    f.write(bytes(4096))
                    f.flush()
        path = where / "run.mcap"
        out = subprocess.run(_limited(0 if limit else None, "-m", "rotor_bag.recorder_node",
                                      "--ros-args", "-p", f"path:={path}"), env=ros_env,
                             capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 2
    lines = [ln for ln in (out.stdout + out.stderr).splitlines() if ln.strip()]
    if limit is not None:
        # A file-size limit of 0 also stops Fast DDS's shared-memory files: its own
        # complaints are not ours.
        lines = [ln for ln in lines if "RTPS_" not in ln]
    assert len(lines) == 1, lines
    assert "refusing to start" in lines[0]
    assert ("File too large" if limit else "No space left on device") in lines[0]
    assert "recording to" not in out.stdout + out.stderr


def _independent_readers(path: Path) -> dict[str, int]:
    with path.open("rb") as f:
        indexed = sum(1 for _ in make_reader(f).iter_messages())
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_KILTED)) as r:
        rosbags = sum(1 for _ in r.messages())
    return {"mcap": indexed, "rosbags": rosbags}


def test_bag_repair_makes_a_killed_recording_whole(procs, ros_node, tmp_path: Path) -> None:
    import signal

    path = tmp_path / "killed.mcap"
    rec = procs.node("rotor_bag.recorder_node", "-p", f"path:={path}", "-p", "regex:=^/t/",
                     "-p", "chunk_size:=4096", "-p", "flush_period:=0.1")
    pub = ros_node.create_publisher(JointState, "/t/data", RELIABLE)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() == 1, 60)
    for k in range(2000):
        pub.publish(_joint(k))
        if k % 100 == 0:
            ros_node.spin_until(lambda: False, 0.005)
    ros_node.spin_until(lambda: False, 1.0)              # > flush_period
    rec.send_signal(signal.SIGKILL)
    rec.wait(30)
    killed = read_bag(path)
    assert not killed.complete
    with path.open("rb") as f, pytest.raises(Exception):  # noqa: B017, PT011
        list(make_reader(f).iter_messages())            # what standard readers make of it
    fixed = tmp_path / "fixed.mcap"
    out = subprocess.run([sys.executable, "-m", "rotor_bag.repair", str(path), str(fixed)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    n = killed.count("/t/data")
    assert f"{n} messages" in out.stdout
    assert _independent_readers(fixed) == {"mcap": n, "rosbags": n}
    repaired = read_bag(fixed)
    assert repaired.complete
    assert repaired.messages["/t/data"] == killed.messages["/t/data"]
    assert repaired.metadata[:len(killed.metadata)] == killed.metadata
    again = subprocess.run([sys.executable, "-m", "rotor_bag.repair", str(path), str(fixed)],
                           cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert again.returncode == 2
    assert "exists" in again.stderr
