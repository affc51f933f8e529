"""The first answer reaches the plant: a controller takes the samples only once its
command writer is matched by the plant's reader (rotor_ros.links).

Discovery is not symmetric: the plant saw the controller's readers of its samples and
started while the controller's command writer had not yet matched the plant's reader.
The first answer went to nobody (the topics are volatile), and the lock-step plant
waited its ``lockstep_timeout`` for it (issue 22: 10 s at load 7, then one sample late).
Here the test process is the plant, and it creates its ``motor_voltage`` reader only
after the controller is up: the controller must not have subscribed the samples before.
"""

from __future__ import annotations

import pytest
from conftest import CONFIG
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base import contract
from rotor_ros.messages import joint_state
from rotor_ros.qos import contract_qos

CASES = {
    "tsmc": ("rotor_control.tsmc.node", "tsmc.yaml", contract.TRMS, "tsmc_node: controller"),
    "mfc": ("rotor_control.mfc.node", "mfc.yaml", contract.HELI3DOF, "mfc_node: controller"),
}


LINK_TIMEOUT = 3.0      # plant_link_timeout of the late-plant case [s]


@pytest.mark.parametrize("plant", ["first", "late"])
@pytest.mark.parametrize("law", sorted(CASES))
def test_a_controller_takes_samples_only_once_its_answers_reach_the_plant(
        law, plant, procs, ros_node) -> None:
    """``first``: the plant's sample writers exist before the controller starts. ``late``:
    the plant appears well after ``plant_link_timeout`` (as ``rig`` starts it, last; on a
    loaded machine seconds later): the timeout runs only once a plant exists, so the
    controller still waits for the match instead of joining without it."""
    module, params, rig, status_name = CASES[law]
    ns = rig.namespace
    qos = contract_qos()
    pubs: dict[str, object] = {}

    def plant_writers() -> None:
        pubs["encoders"] = ros_node.create_publisher(JointState, f"{ns}/encoders", qos)
        if rig.tacho_joints:
            pubs["tachometers"] = ros_node.create_publisher(JointState, f"{ns}/tachometers",
                                                            qos)

    waiting: list[tuple[float, str]] = []     # (diagnostics stamp [s], waiting_for)

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name == status_name and values.get("waiting_for"):
                stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                waiting.append((stamp, values["waiting_for"]))

    ros_node.create_subscription(DiagnosticArray, f"{ns}/diagnostics", on_diag, qos)
    if plant == "first":
        plant_writers()
        timeout = 120.0
    else:
        timeout = LINK_TIMEOUT
    procs.node(module, "-p", f"plant_link_timeout:={timeout}", params_file=CONFIG / params)
    assert ros_node.spin_until(lambda: bool(waiting), 60), "no diagnostics from the controller"
    if plant == "late":
        # No plant for twice the timeout: still waiting for one (a joined controller
        # reports no waiting_for).
        first = waiting[0][0]
        assert ros_node.spin_until(lambda: waiting[-1][0] > first + 2 * LINK_TIMEOUT, 60)
        assert all("encoders" in what for _, what in waiting), waiting[-1]
        plant_writers()
    else:
        # The controller says what it waits for: our motor_voltage reader.
        assert "motor_voltage" in waiting[-1][1]
        assert all(p.get_subscription_count() == 0 for p in pubs.values()), \
            "the controller took samples before its answers could reach the plant"

    answers: list[Float64MultiArray] = []
    ros_node.create_subscription(Float64MultiArray, f"{ns}/motor_voltage", answers.append,
                                 qos)
    assert ros_node.spin_until(
        lambda: all(p.get_subscription_count() == 1 for p in pubs.values()), 60)
    # One sample, sent once, as a lock-step plant does: its answer must come.
    stamp = ros_node.get_clock().now().to_msg()
    pubs["encoders"].publish(joint_state(rig.encoder_joints, stamp,
                                         position=[0.0] * len(rig.encoder_joints)))
    if "tachometers" in pubs:
        pubs["tachometers"].publish(joint_state(rig.tacho_joints, stamp,
                                                velocity=[0.0] * len(rig.tacho_joints)))
    assert ros_node.spin_until(lambda: bool(answers), 30), "the first answer was lost"
    assert len(answers[0].data) == len(rig.command_names)


def test_a_gate_joins_once_whatever_ticks_come_after(ros_node) -> None:
    """A tick of the gate's timer that comes after it joined (queued before the timer was
    destroyed, as a late timer's expirations are after a freeze) must not join again: a
    second sample subscription answered each later sample twice (837 answers to a
    lock-step plant's 500 samples, in a loaded suite)."""
    from rotor_ros.links import LinkGate

    joins: list[int] = []
    gate = LinkGate(ros_node, [], 5.0, lambda: joins.append(1))
    assert ros_node.spin_until(lambda: gate.joined, 10)
    for _ in range(3):
        gate._check()                       # the late ticks themselves
    assert joins == [1]


@pytest.mark.parametrize("deaf", ["wrong_type", "best_effort"])
def test_the_identifier_takes_samples_only_once_it_hears_the_controller(
        deaf, procs, ros_node) -> None:
    """Both sides of each match: in adaptive lock-step the identifier's verdicts reach the
    controller (its writer's side) and the controller's ``mfc_state`` reaches the
    identifier (its reader's side). A loaded suite had the controller's writer count the
    identifier's reader before that reader knew the writer: the first states were lost
    and the controller waited 5 s for each of 49 verdicts. Here the controller (the test
    process) publishes ``mfc_state`` in a way the identifier's reader cannot match, as
    a writer that reader has not matched is to it: the identifier must not take the
    samples until a writer it hears comes."""
    import rclpy
    from rclpy.context import Context
    from rclpy.qos import ReliabilityPolicy

    ns = contract.HELI3DOF.namespace
    qos = contract_qos()
    heard = {"waiting": ""}

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "rls_node: identifier":
                heard["waiting"] = {kv.key: kv.value for kv in st.values}.get("waiting_for", "")

    ros_node.create_subscription(DiagnosticArray, f"{ns}/diagnostics", on_diag, qos)
    # The deaf writer in a participant of its own (one participant keeps a topic's first
    # type for good), which needs no spinning: discovery runs in DDS's own threads.
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_node.context.get_domain_id())
    stray_node = rclpy.create_node("stray_controller", namespace=ns, context=ctx)
    if deaf == "wrong_type":
        stray_node.create_publisher(Float64MultiArray, "mfc_state", qos)
    else:
        best_effort = contract_qos()
        best_effort.reliability = ReliabilityPolicy.BEST_EFFORT
        stray_node.create_publisher(JointState, "mfc_state", best_effort)
    stray_node.create_subscription(JointState, "rls_estimates", lambda _m: None, qos)
    procs.node("rotor_ident.rls_node", "-p", "every_sample:=true",
               "-p", "peer_wait_timeout:=120.0", params_file=CONFIG / "rls.yaml")

    def identifier_takes_samples() -> bool:
        return any(i.node_name == "rls_node"
                   for i in ros_node.get_subscriptions_info_by_topic(f"{ns}/encoders"))

    # Its verdicts reach us (the writer's side holds); our states cannot reach it.
    assert ros_node.spin_until(lambda: "mfc_state" in heard["waiting"], 60), heard
    assert not identifier_takes_samples()
    stray_node.destroy_node()
    rclpy.shutdown(context=ctx)
    ros_node.create_subscription(JointState, f"{ns}/rls_estimates", lambda _m: None, qos)
    ros_node.create_publisher(JointState, f"{ns}/mfc_state", qos)
    assert ros_node.spin_until(identifier_takes_samples, 60), heard
