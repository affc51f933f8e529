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


@pytest.mark.parametrize("law", sorted(CASES))
def test_a_controller_takes_samples_only_once_its_answers_reach_the_plant(
        law, procs, ros_node) -> None:
    module, params, rig, status_name = CASES[law]
    ns = rig.namespace
    qos = contract_qos()
    pubs = {"encoders": ros_node.create_publisher(JointState, f"{ns}/encoders", qos)}
    if rig.tacho_joints:
        pubs["tachometers"] = ros_node.create_publisher(JointState, f"{ns}/tachometers", qos)
    waiting: list[str] = []

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name == status_name and values.get("waiting_for"):
                waiting.append(values["waiting_for"])

    ros_node.create_subscription(DiagnosticArray, f"{ns}/diagnostics", on_diag, qos)
    procs.node(module, "-p", "plant_link_timeout:=120.0", params_file=CONFIG / params)
    # The controller is up and says what it waits for: our motor_voltage reader.
    assert ros_node.spin_until(lambda: bool(waiting), 60), "no diagnostics from the controller"
    assert "motor_voltage" in waiting[-1]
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
