"""How a graph's processes meet: on this host only, over UDP on 127.0.0.1, never over Fast
DDS's shared memory (a process restarted after a SIGKILL over it could match and hear
nothing, eProsima/Fast-DDS#5053), and still found by a participant of other settings."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from conftest import CONFIG

from rotor_compose.bringup.graph_run import graph_env

LOCALHOST_PROFILE = str(CONFIG / "fastdds_localhost.xml")


@pytest.mark.parametrize("shell", [{}, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}])
def test_localhost_discovery_is_the_loopback_profile_not_rmws_shared_memory(shell) -> None:
    env = graph_env(dict(shell, PATH="/bin"))
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == LOCALHOST_PROFILE
    # LOCALHOST would make rmw_fastrtps replace the profile's transports by SHM + UDP.
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert env["PATH"] == "/bin"


def test_another_range_or_the_users_own_profile_is_kept() -> None:
    subnet = graph_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    assert subnet["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert subnet["FASTDDS_DEFAULT_PROFILES_FILE"] == str(CONFIG / "fastdds_fast_discovery.xml")
    own = {"FASTDDS_DEFAULT_PROFILES_FILE": "/etc/mine.xml", "RMW_IMPLEMENTATION": "rmw_x"}
    # (and faulthandler on: a node aborted for not exiting says where it hung)
    assert graph_env(own) == dict(own, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                                  PYTHONFAULTHANDLER="1")
    assert graph_env({"PYTHONFAULTHANDLER": ""})["PYTHONFAULTHANDLER"] == ""    # the user's
    base = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    graph_env(base)
    assert base == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def test_the_two_profiles_agree_on_discovery_and_heartbeats() -> None:
    """fastdds_localhost.xml is fastdds_fast_discovery.xml plus a transport: keep them alike."""
    import xml.etree.ElementTree as ET

    def timing(name: str) -> list[tuple[str, str]]:
        root = ET.parse(CONFIG / name).getroot()
        keep = ("initialAnnouncements", "heartbeat_period")
        return sorted((el.tag.split("}")[-1], ET.tostring(el, encoding="unicode").split(">", 1)[1])
                      for el in root.iter() if el.tag.split("}")[-1] in keep)

    assert timing("fastdds_localhost.xml") == timing("fastdds_fast_discovery.xml")
    assert len(timing("fastdds_localhost.xml")) == 2


def _sockets(pid: int) -> tuple[list[str], list[str]]:
    """The process's shared-memory mappings and the local addresses of its UDP sockets."""
    shm = [line.split()[-1] for line in Path(f"/proc/{pid}/maps").read_text().splitlines()
           if "/dev/shm/fastdds" in line]
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    local = []
    for table in ("udp", "udp6"):
        for row in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
            cols = row.split()
            if cols[9] in inodes:
                local.append(cols[1].split(":")[0])
    return shm, local


def test_a_nodes_participant_maps_no_shared_memory_and_listens_on_loopback_only(
        procs, ros_node) -> None:
    from sensor_msgs.msg import JointState

    got: list[object] = []
    ros_node.create_subscription(JointState, "/trms/encoders", got.append, 10)
    plant = procs.node("rotor_plant.trms.node", params_file=CONFIG / "trms.yaml")
    # Matched and heard: the set-up still carries a graph (the plant publishes on its own).
    assert ros_node.spin_until(lambda: len(got) >= 10, 60), "no encoder sample reached us"
    deadline = time.monotonic() + 10
    while True:
        shm, local = _sockets(plant.pid)
        if local or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert shm == []
    assert local, "the plant holds no UDP socket"
    # 0100007F is 127.0.0.1 as /proc/net/udp writes it (little-endian hex).
    assert set(local) == {"0100007F"}, f"UDP sockets bound beyond loopback: {local}"
    # The test process itself (its rclpy participant, as the rig's monitor) is set alike.
    shm_here, local_here = _sockets(os.getpid())
    assert shm_here == []
    assert set(local_here) <= {"0100007F"}
