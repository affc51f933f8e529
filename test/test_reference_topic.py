"""The helicopter's reference on a topic (``rotor_control.reference_node``): every graph
of ``rig heli3dof`` publishes the scenario's reference at each sample, for any controller
to track, and it is the reference the model-following law follows and the figures
measure against (docs/contract.md)."""

from __future__ import annotations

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
