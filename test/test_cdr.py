"""The bag tools decode without ROS (rotor_bag.cdr): from the definitions the bag stores,
message for message what ROS's own type support makes of the same bytes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_bag import cdr
from rotor_bag.msgdefs import full_definition
from rotor_bag.reader import decode, message_class, read_bag


def same(ours: Any, ros: Any, where: str = "msg") -> None:
    """``ours`` (rosbags' dataclass) holds what ``ros`` (rclpy's message) holds, field by
    field, floats to the bit; a ROS ``byte`` is a number in ours, one byte in rclpy's."""
    fields = getattr(ros, "get_fields_and_field_types", None)
    if fields is not None:
        assert cdr.fields(ours) == list(fields()), where
        for name in fields():
            same(getattr(ours, name), getattr(ros, name), f"{where}.{name}")
    elif isinstance(ros, (bytes, bytearray)):
        assert ours == int.from_bytes(ros, "little"), where
    elif isinstance(ros, str):
        assert ours == ros, where
    elif hasattr(ros, "__len__"):
        assert len(ours) == len(ros), where
        for i, (a, b) in enumerate(zip(ours, ros, strict=True)):
            same(a, b, f"{where}[{i}]")
    else:
        assert ours == ros or (np.isnan(ours) and np.isnan(ros)), (where, ours, ros)


def _decoder(ros_type: str) -> Any:
    return cdr.decoder(ros_type, "ros2msg", full_definition(ros_type).encode(), known=True)


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
names = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)


@settings(max_examples=60, deadline=None)
@given(joints=st.lists(names, max_size=5), values=st.lists(floats, max_size=5),
       sec=st.integers(0, 2**31 - 1), nanosec=st.integers(0, 999_999_999),
       frame=names)
def test_joint_states_decode_as_ros_decodes_them(joints, values, sec, nanosec, frame) -> None:
    m = JointState(name=joints, position=values, velocity=values[:2], effort=[])
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nanosec, frame
    raw = serialize_message(m)
    same(_decoder("sensor_msgs/msg/JointState")(raw), deserialize_message(raw, JointState))


@settings(max_examples=30, deadline=None)
@given(data=st.lists(floats, max_size=8))
def test_commands_decode_as_ros_decodes_them(data) -> None:
    raw = serialize_message(Float64MultiArray(data=data))
    same(_decoder("std_msgs/msg/Float64MultiArray")(raw),
         deserialize_message(raw, Float64MultiArray))


@settings(max_examples=30, deadline=None)
@given(level=st.sampled_from([0, 1, 2, 3]), keys=st.lists(st.tuples(names, names), max_size=4),
       name=names)
def test_diagnostics_decode_as_ros_decodes_them(level, keys, name) -> None:
    m = DiagnosticArray(status=[DiagnosticStatus(
        level=bytes([level]), name=name, message="m", hardware_id="h",
        values=[KeyValue(key=k, value=v) for k, v in keys])])
    raw = serialize_message(m)
    same(_decoder("diagnostic_msgs/msg/DiagnosticArray")(raw),
         deserialize_message(raw, DiagnosticArray))


def test_bytes_that_do_not_decode_raise_and_a_foreign_encoding_is_named() -> None:
    raw = serialize_message(JointState(name=["pitch"], position=[1.0]))
    dec = _decoder("sensor_msgs/msg/JointState")
    for bad in (raw[: len(raw) // 2], b"\x07\x07\x00\x00" + raw[4:], b""):
        with pytest.raises(Exception):  # noqa: B017, PT011  (the reader skips and counts)
            dec(bad)
    with pytest.raises(cdr.SchemaError, match="encoded as 'jsonschema'"):
        cdr.decoder("sensor_msgs/msg/JointState", "jsonschema", b"{}", known=True)
    with pytest.raises(cdr.SchemaError, match="JointState is not ROS 2's"):
        cdr.decoder("sensor_msgs/msg/JointState", "ros2msg", b"float64 x\n", known=True)
    # A type the tools do not read by field name decodes by whatever its schema says.
    odd = cdr.decoder("sensor_msgs/msg/JointState", "ros2msg", b"float64 x\n", known=False)
    assert odd(b"\x00\x01\x00\x00" + np.float64(2.5).tobytes()).x == 2.5


@pytest.mark.slow
@pytest.mark.parametrize("rig", ["trms", "heli3dof"])
def test_a_recorded_run_decodes_as_ros_decodes_it(rig, recorded_runs) -> None:
    """Every message of both rigs' recorded runs (the suite's shared lock-step runs, every
    topic the recorder took): what rclpy's type support gives."""
    bag = read_bag(recorded_runs(rig).bag)
    checked = 0
    for topic, records in bag.messages.items():
        cls = message_class(bag.types[topic])
        ours = decode(bag, topic)
        assert len(ours) == len(records), topic
        assert topic not in bag.skipped, topic
        for (log_time, msg), (log_ros, _, raw) in zip(ours, records, strict=True):
            assert log_time == log_ros
            same(msg, deserialize_message(raw, cls), topic)
        checked += len(records)
    assert checked > 10_000
