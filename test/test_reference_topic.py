"""The helicopter's reference on a topic (``rotor_control.reference_node``): every graph
of ``rig heli3dof`` publishes the scenario's reference at each sample, for any controller
to track, and it is the reference the model-following law follows and the figures
measure against (docs/contract.md)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import CONFIG

from rotor_bag.reader import decode, read_bag
from rotor_base import contract
from rotor_base.paramspec import build, load_ros_params
from rotor_base.reference_model import ReferenceParams, TrackingReference
from rotor_base.stamps import msg_ns, stamp_seconds


def reference_by_stamp(bag_path) -> tuple[dict[int, object], list[tuple[int, object]]]:
    """The bag's encoder samples by stamp [ns], and its reference messages in order."""
    bag = read_bag(bag_path)
    enc = {msg_ns(m.header.stamp): m for _, m in decode(bag, "/heli3dof/encoders")}
    ref = [(msg_ns(m.header.stamp), m) for _, m in decode(bag, "/heli3dof/reference")]
    return enc, ref


@pytest.mark.slow
def test_the_graphs_reference_is_the_laws_and_the_figures_at_every_sample(
        recorded_runs) -> None:
    """The shared helicopter run (mfc_node with the identifier, lock-step): one reference
    message per sample, in order, stamped with it; its outputs are the ones mfc_node
    followed (its mfc_state) and, with the rates, what TrackingReference gives offline
    from the same readings, to the bit."""
    bag_path = recorded_runs("heli3dof").bag
    enc, ref = reference_by_stamp(bag_path)
    assert [ns for ns, _ in ref] == sorted(enc)          # none lost, none twice
    state = {msg_ns(m.header.stamp): dict(zip(m.name, m.position, strict=True))
             for _, m in decode(read_bag(bag_path), "/heli3dof/mfc_state")}
    flat = load_ros_params(CONFIG / "mfc.yaml", "mfc_node")
    track = TrackingReference(build(ReferenceParams, {
        k[len("reference."):]: v for k, v in flat.items() if k.startswith("reference.")}))
    for ns, msg in ref:
        assert list(msg.name) == list(contract.REFERENCE_JOINTS)
        law = state[ns]
        assert (msg.position[0], msg.position[1]) == (law["elevation_ref"],
                                                      law["travel_ref"])
        angles = dict(zip(enc[ns].name, enc[ns].position, strict=True))
        offline = track.step(stamp_seconds(ns), angles["elevation"], angles["travel"])
        np.testing.assert_array_equal([*msg.position, *msg.velocity],
                                      [*offline.outputs, *offline.rates])


def test_a_sample_without_the_joints_is_skipped_and_the_next_one_answered(procs,
                                                                          ros_node) -> None:
    """A hostile publisher of encoders: a sample that lacks elevation is counted in
    ``bad_samples`` and not answered; the model goes on from the next good one, over the
    whole interval (the reference is a function of the stamps)."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from rotor_ros.qos import contract_qos, reference_qos

    got: list[JointState] = []
    diags: list[dict[str, str]] = []
    ros_node.create_subscription(JointState, "/heli3dof/reference", got.append,
                                 reference_qos())
    ros_node.create_subscription(
        DiagnosticArray, "/heli3dof/diagnostics",
        lambda m: diags.extend({kv.key: kv.value for kv in s.values} for s in m.status
                               if s.name.endswith(": reference")), contract_qos())
    pub = ros_node.create_publisher(JointState, "/heli3dof/encoders", contract_qos())
    procs.node("rotor_control.reference_node", "-r", "__ns:=/heli3dof")
    assert ros_node.spin_until(lambda: pub.get_subscription_count() >= 1, 60)

    def sample(k: int, names: list[str]) -> JointState:
        msg = JointState(name=names, position=[-0.3] * len(names))
        msg.header.stamp = Time(sec=0, nanosec=2_000_000 * k)
        return msg

    # Sample 0 until it is answered: our writer's match is one side of it (rotor_ros.links).
    deadline = time.monotonic() + 60.0
    while not got and time.monotonic() < deadline:
        pub.publish(sample(0, ["elevation", "pitch", "travel"]))
        ros_node.spin_until(lambda: bool(got), 0.2)
    assert got, "the reference node never answered"
    pub.publish(sample(1, ["pitch", "travel"]))                  # no elevation
    pub.publish(sample(2, ["elevation", "pitch", "travel"]))
    assert ros_node.spin_until(lambda: got[-1].header.stamp.nanosec == 4_000_000 and any(
        int(d.get("bad_samples", "0")) >= 1 for d in diags), 30)
    # One answer per stamp: sample 0, published again until answered (on a loaded machine
    # several copies were in flight), is not answered twice (it was: the reference at
    # rest a second time, taken for sample 2's by this test in a loaded suite).
    assert [m.header.stamp.nanosec for m in got] == [0, 4_000_000]
    track = TrackingReference(ReferenceParams())
    track.step(0.0, -0.3, -0.3)
    want = track.step(0.004, -0.3, -0.3)
    np.testing.assert_array_equal([*got[1].position, *got[1].velocity],
                                  [*want.outputs, *want.rates])
