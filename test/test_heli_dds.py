"""heli3dof_node, mfc_node and rls_node as real processes over Fast DDS."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIG, RIG_RUN_GUARD, ROOT, assert_lockstep_equals_sim
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from rotor_compose.bringup.graph_run import LOCKSTEP_PATIENCE

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def test_plant_rests_on_its_stop_and_clamps_commands(procs, ros_node) -> None:
    pub = ros_node.create_publisher(Float64MultiArray, "/heli3dof/motor_voltage", QOS)
    seen: list[JointState] = []
    diags: list[DiagnosticArray] = []

    def on_enc(msg: JointState) -> None:
        seen.append(msg)
        pub.publish(Float64MultiArray(data=[7.0, -1.0] if len(seen) == 10 else [0.0, 0.0]))

    ros_node.create_subscription(JointState, "/heli3dof/encoders", on_enc, QOS)
    ros_node.create_subscription(DiagnosticArray, "/heli3dof/diagnostics", diags.append, QOS)
    procs.node("rotor_plant.heli3dof.node", "-p", "mode:=lockstep", "-p", "stop_after:=2.0",
               params_file=CONFIG / "heli3dof.yaml")
    assert ros_node.spin_until(lambda: any(
        d.status[0].message == "run finished" for d in diags), 60), len(seen)
    assert len(seen) == 1000
    assert list(seen[0].name) == ["elevation", "pitch", "travel"]
    q = 2 * math.pi / 4096
    assert abs(seen[-1].position[0] - (-0.336)) <= q / 2
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in seen]
    assert set(np.diff(stamps)) == {2_000_000}
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert values["clamped"] == "1"
    assert values["commands_valid"] == "1000"
    topics = dict(ros_node.get_topic_names_and_types())
    assert "/heli3dof/tachometers" not in topics


def _run(args: list[str], env, cwd=ROOT, timeout=RIG_RUN_GUARD
         ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, check=False)


@pytest.mark.smoke
@pytest.mark.slow
def test_rig_lockstep_without_adaptation_equals_rotor_sim(ros_env, tmp_path) -> None:
    args = ["heli3dof", "--scenario", "paper_comparison", "--duration", "6", "--seed", "2"]
    assert_lockstep_equals_sim(ros_env, tmp_path, args, (3000, 27))


@pytest.mark.slow
def test_identifier_estimates_change_the_law_while_it_runs(ros_env, tmp_path) -> None:
    """Three processes; the controller takes the identifier's estimates and tracks better.
    Adaptive lock-step is deterministic: the controller waits for the identifier's verdict
    on each sample, so the three processes give rotor_sim's rows to the bit (before,
    updates arriving in pairs were lost and runs differed from run to run)."""
    args = ["heli3dof", "--scenario", "paper_comparison", "--duration", "20", "--seed", "1"]
    s = assert_lockstep_equals_sim(ros_env, tmp_path, [*args, "--adaptation",
                                                       "integral_disturbance"], (10000, 27))
    # Updates every T = 10 ms once the windows (2 s) hold valid samples.
    assert s["controller_model_updates"] > 1000
    assert s["final_p"]["p11"] < -0.05                 # the elevation torque was found
    fixed = _run(["rotor_compose.simulation.cli", *args, "--json"], ros_env)
    assert fixed.returncode == 0, fixed.stderr
    none = json.loads(fixed.stdout)
    assert s["rms_error"]["travel"] < 0.7 * none["rms_error"]["travel"]
    assert s["rms_error"]["elevation"] < 0.7 * none["rms_error"]["elevation"]


def test_identifier_reset_service_restores_the_initial_estimates(procs, ros_node) -> None:
    enc = ros_node.create_publisher(JointState, "/heli3dof/encoders", QOS)
    estimates: list[JointState] = []
    diags: list[DiagnosticArray] = []
    ros_node.create_subscription(JointState, "/heli3dof/rls_estimates", estimates.append, QOS)
    ros_node.create_subscription(DiagnosticArray, "/heli3dof/diagnostics", diags.append, QOS)
    procs.node("rotor_ident.rls_node", "-p", "window:=10", params_file=CONFIG / "rls.yaml")
    client = ros_node.create_client(Trigger, "/heli3dof/rls_node/reset")
    assert ros_node.spin_until(client.service_is_ready, 30)
    assert ros_node.spin_until(lambda: enc.get_subscription_count() > 0, 30)
    for k in range(300):                 # 0.6 s of a moving arm: windows of 2 x 0.1 s fill
        msg = JointState(name=["elevation", "pitch", "travel"],
                         position=[0.1 * math.sin(3 * k * 0.002), 0.05, 0.01 * k])
        msg.header.stamp.nanosec = 2_000_000 * k
        enc.publish(msg)
        ros_node.spin_until(lambda: False, 0.001)
    assert ros_node.spin_until(lambda: len(estimates) >= 40, 30), len(estimates)
    names = list(estimates[-1].name)
    assert names[:13] == [f"p{i}" for i in range(1, 14)]
    assert names[13:] == ["trace_elevation", "trace_pitch", "trace_travel", "lambda",
                          "updates"]
    future = client.call_async(Trigger.Request())
    assert ros_node.spin_until(future.done, 30)
    assert future.result().success
    n = len(diags)

    def reset_seen() -> bool:
        return any({kv.key: kv.value for kv in d.status[0].values}["updates"] == "0"
                   for d in diags[n:])

    assert estimates[-1].position[-1] >= 40          # updates counted before the reset
    assert ros_node.spin_until(reset_seen, 10)


def test_a_waiting_controller_answers_without_a_silent_identifier(procs, ros_node) -> None:
    """wait_for_estimates with no identifier: each sample after the first is answered
    after estimate_wait_timeout, counted, never held for good."""
    enc = ros_node.create_publisher(JointState, "/heli3dof/encoders", QOS)
    cmds: list[Float64MultiArray] = []
    diags: list[DiagnosticArray] = []
    ros_node.create_subscription(Float64MultiArray, "/heli3dof/motor_voltage", cmds.append,
                                 QOS)
    ros_node.create_subscription(DiagnosticArray, "/heli3dof/diagnostics", diags.append, QOS)
    procs.node("rotor_control.mfc.node", "-p", "adaptation:=true", "-p",
               "wait_for_estimates:=true", "-p", "estimate_wait_timeout:=0.3",
               params_file=CONFIG / "mfc.yaml")
    assert ros_node.spin_until(lambda: enc.get_subscription_count() > 0, 30)
    for k in range(3):
        msg = JointState(name=["elevation", "pitch", "travel"], position=[-0.3, 0.0, 0.0])
        msg.header.stamp.nanosec = 2_000_000 * k
        enc.publish(msg)
    assert ros_node.spin_until(lambda: len(cmds) == 3, 30), len(cmds)

    def timed_out() -> bool:
        values = ({kv.key: kv.value for kv in diags[-1].status[0].values} if diags else {})
        return values.get("estimate_waits_timed_out") == "2"
    assert ros_node.spin_until(timed_out, 30)


def _latest_values(diags: list[DiagnosticArray], name: str) -> dict[str, str]:
    """Key-values of the newest status ``name`` among ``diags`` ({} if none)."""
    for d in reversed(diags):
        for s in d.status:
            if s.name == name:
                return {kv.key: kv.value for kv in s.values}
    return {}


def test_adaptive_lockstep_starts_only_once_controller_and_identifier_reach_each_other(
        procs, ros_node) -> None:
    """The hole CI found: the plant waits for the readers of its samples only, so the run
    could start before the identifier's rls_estimates writer had matched the controller.
    Its first verdicts reached nobody, the controller held its answers, the plant advanced
    without them past lockstep_timeout, and every later answer was applied one sample late.
    Reproduced here by freezing the controller while the identifier starts: the plant must
    not start until the two have matched, and the run then has no timeout of either kind."""
    diags: list[DiagnosticArray] = []
    samples: list[JointState] = []
    ros_node.create_subscription(DiagnosticArray, "/heli3dof/diagnostics", diags.append, QOS)
    ros_node.create_subscription(JointState, "/heli3dof/encoders", samples.append, QOS)
    # As patient as rig makes a lock-step plant: a node starved of CPU for a second on a
    # loaded machine (CI) has not lost its answer; a timeout here would be the hole.
    procs.node("rotor_plant.heli3dof.node", "-p", "mode:=lockstep", "-p", "stop_after:=1.0",
               "-p", "await_subscribers:=/heli3dof/rls_node", "-p",
               f"lockstep_timeout:={LOCKSTEP_PATIENCE}", params_file=CONFIG / "heli3dof.yaml")
    # estimate_wait_timeout is the controller's patience with a missing identifier: long
    # here, so that the freeze below is not mistaken for one.
    mfc = procs.node("rotor_control.mfc.node", "-p", "adaptation:=true", "-p",
                     "wait_for_estimates:=true", "-p", "estimate_wait_timeout:=60.0",
                     params_file=CONFIG / "mfc.yaml")
    assert ros_node.spin_until(
        lambda: ros_node.count_publishers("/heli3dof/mfc_state") > 0, 30)
    os.kill(mfc.pid, signal.SIGSTOP)
    try:
        procs.node("rotor_ident.rls_node", "-p", "form:=integral_disturbance", "-p",
                   "every_sample:=true", params_file=CONFIG / "rls.yaml")
        assert ros_node.spin_until(
            lambda: bool(_latest_values(diags, "rls_node: identifier")), 30)
        # The freeze lasts until the plant starts (the hole) or for 2 s (no start: fixed).
        ros_node.spin_until(lambda: bool(samples), 2.0)
        started_while_frozen = bool(samples)
    finally:
        os.kill(mfc.pid, signal.SIGCONT)

    def finished() -> bool:
        return _latest_values(diags, "heli3dof_node: plant").get("finished") == "true"

    assert ros_node.spin_until(finished, 120), _latest_values(diags, "heli3dof_node: plant")
    assert not started_while_frozen
    plant = _latest_values(diags, "heli3dof_node: plant")
    assert plant["lockstep_timeouts"] == "0"
    assert plant["samples"] == "500"
    n = len(diags)
    assert ros_node.spin_until(lambda: bool(_latest_values(diags[n:], "mfc_node: controller")),
                               10)
    ctrl = _latest_values(diags[n:], "mfc_node: controller")
    assert (ctrl["samples"], ctrl["estimate_waits_timed_out"]) == ("500", "0")


def test_a_lockstep_identifier_without_a_controller_says_so_then_joins(procs, ros_node
                                                                        ) -> None:
    """every_sample with no controller: diagnostics name what it waits for, and after
    peer_wait_timeout it subscribes the samples anyway (it must not hold a rig for good)."""
    diags: list[DiagnosticArray] = []
    ros_node.create_subscription(DiagnosticArray, "/heli3dof/diagnostics", diags.append, QOS)
    procs.node("rotor_ident.rls_node", "-p", "every_sample:=true", "-p",
               "peer_wait_timeout:=10.0", params_file=CONFIG / "rls.yaml")

    def waiting() -> str:
        return _latest_values(diags, "rls_node: identifier").get("waiting_for", "")

    assert ros_node.spin_until(lambda: "/heli3dof/mfc_state" in waiting(), 30), diags[-1:]
    assert ros_node.count_subscribers("/heli3dof/encoders") == 0
    assert ros_node.spin_until(lambda: ros_node.count_subscribers("/heli3dof/encoders") == 1,
                               30)
    n = len(diags)
    assert ros_node.spin_until(
        lambda: bool(_latest_values(diags[n:], "rls_node: identifier")), 10)
    assert "waiting_for" not in _latest_values(diags[n:], "rls_node: identifier")
