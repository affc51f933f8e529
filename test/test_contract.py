"""One contract test, every plant back end: the emulators and a bag replay.

What a controller relies on (docs/contract.md): the topics and their types,
the joint names in order, angles in rad and speeds in rad/s (finite, in
range), one sample every Ts = 2 ms of stamp time, tachometer samples stamped
like the encoder sample they belong to. A real-rig driver must pass it too.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIG, ROOT
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from rotor_plant import contract

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
RIGS = {"trms": contract.TRMS, "heli3dof": contract.HELI3DOF}
N = 300


def _stamp(m: JointState) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def check_contract(rig: contract.RigContract, enc: list[JointState],
                   tach: list[JointState], topics: dict[str, list[str]]) -> None:
    """Assert the topic contract on samples seen from one back end."""
    ns = rig.namespace
    assert topics[f"{ns}/{contract.TOPIC_ENCODERS}"] == ["sensor_msgs/msg/JointState"]
    assert topics.get(f"{ns}/{contract.TOPIC_MOTOR_VOLTAGE}",
                      ["std_msgs/msg/Float64MultiArray"]) == ["std_msgs/msg/Float64MultiArray"]
    assert len(enc) >= N
    stamps = np.array([_stamp(m) for m in enc])
    steps = np.diff(stamps)
    assert np.all(steps > 0)                                 # strictly increasing
    assert np.median(steps) == 2_000_000                     # Ts = 2 ms
    np.testing.assert_allclose(steps / 2e6, np.round(steps / 2e6), atol=1e-3)
    for m in enc:
        assert tuple(m.name) == rig.encoder_joints
        assert len(m.position) == len(rig.encoder_joints)
        assert all(math.isfinite(a) and abs(a) < 2 * math.pi for a in m.position)  # rad
    if not rig.tacho_joints:
        assert not tach                                      # nothing published there
        return
    by_stamp = {_stamp(m): m for m in tach}
    paired = [by_stamp[s] for s in stamps if s in by_stamp]
    assert len(paired) >= 0.99 * len(enc)
    for m in paired:
        assert tuple(m.name) == rig.tacho_joints
        assert len(m.velocity) == len(rig.tacho_joints)
        assert all(math.isfinite(v) and abs(v) < 2000.0 for v in m.velocity)   # rad/s


def _collect(ros_node, rig: contract.RigContract) -> tuple[list, list]:
    enc: list[JointState] = []
    tach: list[JointState] = []
    ros_node.create_subscription(JointState, f"{rig.namespace}/encoders", enc.append, QOS)
    # Listen on tachometers for every rig: a back end must not publish them if the
    # rig has none.
    ros_node.create_subscription(JointState, f"{rig.namespace}/tachometers", tach.append, QOS)
    return enc, tach


def _record(ros_env, tmp_path, rig: str):
    bag = tmp_path / f"{rig}.mcap"
    res = subprocess.run([sys.executable, "-m", "rotor_plant.bringup", rig, "--mode",
                          "lockstep", "--duration", "2", "--bag", str(bag)], env=ros_env,
                         cwd=ROOT, capture_output=True, text=True, timeout=180, check=False)
    assert res.returncode == 0, res.stderr
    return bag


BACKENDS = [("emulator", "trms"), ("emulator", "heli3dof"), ("bag_replay", "trms"),
            ("bag_replay", "heli3dof")]


@pytest.mark.parametrize(("backend", "rig"), BACKENDS, ids=[f"{b}-{r}" for b, r in BACKENDS])
def test_plant_back_end_keeps_the_topic_contract(backend, rig, procs, ros_node, ros_env,
                                                 tmp_path) -> None:
    c = RIGS[rig]
    if backend == "emulator":
        enc, tach = _collect(ros_node, c)
        node = "rotor_plant.trms_node" if rig == "trms" else "rotor_plant.heli3dof_node"
        procs.node(node, "-r", f"__ns:={c.namespace}", "-p", "stop_after:=2.0",
                   params_file=CONFIG / f"{rig}.yaml")
    else:
        bag = _record(ros_env, tmp_path, rig)
        enc, tach = _collect(ros_node, c)
        procs.node("rotor_bag.replay_node", "-p", f"bag:={bag}", "-p",
                   "wait_for_subscribers:=1", "-p", "rate:=2.0")
    assert ros_node.spin_until(lambda: len(enc) >= N and (not c.tacho_joints
                                                          or len(tach) >= N), 60), len(enc)
    check_contract(c, enc, tach, dict(ros_node.get_topic_names_and_types()))
